"""The one-command demo (``robot-dynamics demo``, ``make demo``): closed-loop torque control of a
simulated arm, once per control law, recorded and compared.

For each law (default: ``pd_gravity`` and ``computed_torque``, side by side unless
``--sequential``) the demo starts, as separate processes on loopback DDS with a private
``ROS_DOMAIN_ID`` per law, the ``simulated_plant`` in lock-step
mode, the ``setpoint_generator`` in relay mode (a tour of trapezoidal and quintic moves with one
fast swing; the plant's states reach the controller through it, each followed by the setpoint of
the next state, so every state is answered with the reference at its own stamp) and the
``torque_controller``; the recorder runs inside this process and is subscribed to every topic
before the plant publishes its first state. When ``duration`` seconds of simulated time have
passed since the trajectory started, everything stops and the bag is closed. Then the bags are
analysed and compared: ``<output>/report.md`` (headline table, saturation, notes, plots) and
``<output>/report/`` (the comparison and each run's own report); the headline table is printed.

Gains: both laws get the same closed-loop bandwidth ω (``--bandwidth``, rad/s), critically damped:
computed torque K_p = ω², K_d = 2ω (1/s², 1/s, multiplied by D(q) inside the law); PD + gravity
K_p = ω² D_ii(q₀), K_d = 2ω D_ii(q₀) (N m/rad, N m s/rad) with D(q₀) the mass matrix at the start.
So the comparison shows what the model terms (D q̈_d, C q̇, coupling) buy, not a gain difference.
These are the controller's own default gains (``bandwidth_gains``, with its cap for a 1 ms loop,
which 20 rad/s does not reach), passed explicitly so the report can print them.

``--lesson gravity`` runs the plain-PD lesson instead (:mod:`robot_dynamics.lessons.gravity`).
"""
from __future__ import annotations

import math
import os
import shutil
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from robot_dynamics.cli.errors import ArgumentParser, runtime_error
from robot_dynamics.exceptions import RobotDynamicsError

DEFAULT_LAWS = ('pd_gravity', 'computed_torque')
KNOWN_LAWS = ('gravity', 'pd', 'pd_gravity', 'computed_torque')
DEFAULT_BANDWIDTH = 20.0        # rad/s
LESSONS = {'gravity': 'robot_dynamics.lessons.gravity:main'}
PUBLISHER_DEPTH = 100                 # history kept by the loop's publishers, so a recorder that falls
                                      # behind for a moment still gets every message (reliable QoS)
LOOP_LAUNCH_FILE = 'ur5e_loop.launch.yaml'   # launch/: the loop's nodes and parameters, one description
RECORDED_TOPICS = ('joint_states', 'setpoint', 'effort_commands', 'controller_state', 'controller_terms',
                   'trajectory')


class DemoError(RobotDynamicsError):
    """The demo could not run: the message says what failed and where its logs are."""


# --- choices that do not need ROS -------------------------------------------------------------

def demo_gains(model, q0, law, bandwidth):
    """(kp, kd) lists for ``law`` with closed-loop bandwidth ω = ``bandwidth``, critically damped
    (see module docstring): the controller's own default-gain rule
    (:func:`robot_dynamics.control.gains.bandwidth_gains`) at the trajectory's start."""
    from robot_dynamics.control.gains import bandwidth_gains
    kp, kd, _w = bandwidth_gains(model, law, q0, bandwidth, 1.0)
    return kp.tolist(), kd.tolist()


def _launch_argument(value) -> str:
    """A launch argument (a string) that reads back as ``value`` with YAML rules."""
    if isinstance(value, str):
        return value
    return yaml.safe_dump(value, default_flow_style=True).strip().removesuffix('...').strip()


# --- the monitor: sim time and the plan, from inside this process -----------------------------

class Monitor:
    """A small rclpy node on its own context: follows the plant's ``/diagnostics`` (simulated time,
    steps, fault; a few times a second — cheaper than ``/clock`` at every step) and takes the
    ``trajectory`` plan's stamp (t = 0 of the trajectory, on the simulated clock)."""

    PLANT_STATUS = 'simulated plant'

    def __init__(self, domain_id, name='demo_monitor'):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from trajectory_msgs.msg import JointTrajectory

        from robot_dynamics.nodes.setpoint_generator import PLAN_QOS

        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id,
                   signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        self.node = rclpy.create_node(name, context=self.context)
        self.sim_ns = 0                 # the plant's simulated time, ns
        self.updated = time.monotonic()
        self.plant = {}                 # the plant's last diagnostics values
        self.plan = None
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 10)
        self.node.create_subscription(JointTrajectory, 'trajectory', self._on_plan, PLAN_QOS)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._stop = False
        self._thread = threading.Thread(target=self._spin, daemon=True, name='demo-monitor')
        self._thread.start()

    def _on_diagnostics(self, msg):
        for status in msg.status:
            if self.PLANT_STATUS in status.name:
                values = {kv.key: kv.value for kv in status.values}
                self.plant = values
                try:
                    t = int(round(float(values.get('sim_time', 'nan')) * 1e9))
                except ValueError:
                    continue
                if t != self.sim_ns:
                    self.sim_ns = t
                    self.updated = time.monotonic()

    def _on_plan(self, msg):
        if self.plan is None:
            self.plan = msg

    @property
    def plan_start_ns(self):
        if self.plan is None:
            return None
        return self.plan.header.stamp.sec * 1_000_000_000 + self.plan.header.stamp.nanosec

    @property
    def fault(self) -> str:
        return self.plant.get('fault', '')

    def _spin(self):
        while not self._stop and self.context.ok():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except Exception:
                if self._stop or not self.context.ok():
                    return
                raise

    def count_subscribers(self, topic):
        return self.node.count_subscribers(topic)

    def count_publishers(self, topic):
        return self.node.count_publishers(topic)

    def close(self):
        import rclpy
        self._stop = True
        self._thread.join(5.0)
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


# --- one run ----------------------------------------------------------------------------------

@dataclass
class RunResult:
    law: str
    bag: Path
    t_start_ns: int
    t_end_ns: int
    wall_s: float
    sim_s: float
    messages: int
    kp: list
    kd: list
    logs: Path
    notes: list = field(default_factory=list)
    alignment: dict = field(default_factory=dict)


class Progress:
    """One line per law: a bar when the terminal is interactive, else a line every ~2 s."""

    def __init__(self, stream, quiet=False):
        self.stream = stream
        self.quiet = quiet
        self.tty = hasattr(stream, 'isatty') and stream.isatty()
        self._last = 0.0

    def say(self, text):
        if not self.quiet:
            self.stream.write(text + '\n')
            self.stream.flush()

    def update_many(self, items, total):
        """[(label, simulated s, wall s since it started moving), ...] on one line."""
        if self.quiet:
            return
        parts = [f'{label} {done:5.2f}/{total:.2f} s' for label, done, _ in items]
        slowest = min(done for _, done, _ in items)
        rates = [done / wall for _, done, wall in items if wall > 0 and 0 < done < total]
        speed = f'  ({min(rates):4.2f}x real time)' if rates else ''
        text = '  ' + ' | '.join(parts) + f' simulated{speed}'
        if self.tty:
            self.stream.write('\r' + text)
            self.stream.flush()
        elif time.monotonic() - self._last >= 2.0 or slowest >= total:
            self._last = time.monotonic()
            self.say(text)

    def end_line(self):
        if self.tty and not self.quiet:
            self.stream.write('\n')
            self.stream.flush()


def _tail(path, lines=15):
    try:
        return '\n'.join(Path(path).read_text(errors='replace').splitlines()[-lines:])
    except OSError:
        return '(no log)'


class LoopRun:
    """One law's closed loop: its processes (on their own ``ROS_DOMAIN_ID``), the recorder and the
    monitor in this process, and the phases discovering → starting → running → done, advanced by
    :meth:`poll` (which raises DemoError when something fails)."""

    def __init__(self, demo, law, domain_id):
        from robot_dynamics.launcher import Launch
        from robot_dynamics.ros_env import localhost_environment

        self.demo = demo
        self.o = demo.o
        self.law = law
        self.domain_id = domain_id
        self.env = localhost_environment(domain_id=domain_id)
        self.plant, self.generator, self.controller, self.kp, self.kd = demo.node_specs(law)
        self.logs = demo.out / 'logs' / law
        self.bag_path = demo.out / 'bags' / law
        self.launch = Launch([self.plant, self.generator, self.controller], self.env, output=None,
                             log_dir=self.logs, stop_timeout=self.o.stop_timeout)
        self.recorder = self.monitor = self.written = None
        self.phase = 'new'
        self.t0 = self.t_end = None
        self.t_wall = self.t_run = self.sim_wall = None
        self._deadline = None
        self._stopped = False

    def start(self):
        """Recorder and monitor in this process; the generator and the controller first: the
        plant (lock-step) is started once the recorder has subscribed to every topic."""
        from robot_dynamics.nodes.mcap_recorder import Recorder

        self.t_wall = time.monotonic()
        # a namespace per law keeps the in-process node names (and their loggers) apart; the
        # topics are absolute, so they do not move
        self.recorder = Recorder(self.bag_path, ['/' + t for t in RECORDED_TOPICS], model=self.demo.model_source,
                                 domain_id=self.domain_id, namespace=f'/demo_{self.law}').start()
        from rclpy.logging import LoggingSeverity
        self.recorder.node.get_logger().set_level(LoggingSeverity.WARN)   # the demo prints the progress
        self.monitor = Monitor(self.domain_id, name=f'demo_monitor_{self.law}')
        self.launch.start_one(self.generator)
        self.launch.start_one(self.controller)
        self.phase = 'discovering'
        self._deadline = time.monotonic() + self.o.start_timeout

    @property
    def running_for(self) -> float:
        """Wall s since the trajectory started (0 before)."""
        return 0.0 if self.t_run is None else time.monotonic() - self.t_run

    @property
    def simulated(self) -> float:
        """Simulated seconds since the trajectory started (0 before)."""
        if self.phase == 'done':
            return self.o.duration
        if self.t0 is None:
            return 0.0
        return max(0.0, (self.monitor.sim_ns - self.t0) * 1e-9)

    def _all_logs(self):
        return '\n'.join(f'--- {p.name}:\n{_tail(p.log_path)}' for p in self.launch.processes)

    def poll(self):
        if self.phase in ('new', 'done'):
            return
        for p in self.launch.poll():
            raise DemoError(f'{self.law}: {p.name} {p.describe()} during the run; logs in {self.logs}\n'
                            f'--- {p.name}:\n{_tail(p.log_path)}')
        now = time.monotonic()
        if self.phase == 'discovering':
            wanted = ['/' + t for t in RECORDED_TOPICS]
            if all(self.recorder.node.subscribed.get(t) for t in wanted):
                self.launch.start_one(self.plant)
                self.phase = 'starting'
                self._deadline = now + self.o.start_timeout
            elif now > self._deadline:
                raise DemoError(f'{self.law}: timed out after {self.o.start_timeout:g} s waiting for the setpoint '
                                f'generator and the controller to be discovered; logs in {self.logs}\n'
                                + self._all_logs())
        elif self.phase == 'starting':
            if self.monitor.plan_start_ns is not None:
                self.t0 = self.monitor.plan_start_ns
                self.t_end = self.t0 + int(round(self.o.duration * 1e9))
                self.monitor.updated = now
                self.t_run = now
                self.phase = 'running'
            elif now > self._deadline:
                raise DemoError(f'{self.law}: timed out after {self.o.start_timeout:g} s waiting for the first '
                                f'state; logs in {self.logs}\n' + self._all_logs())
        if self.phase == 'running':
            m = self.monitor
            if m.fault:
                raise DemoError(f'{self.law}: the plant faulted: {m.fault}; logs in {self.logs}')
            if m.sim_ns >= self.t_end:
                self.sim_wall = now - self.t_run
                self.phase = 'done'
            elif now - m.updated > self.o.stall_timeout:
                raise DemoError(f'{self.law}: simulated time stopped at {self.simulated:.3f} s for '
                                f'{self.o.stall_timeout:g} s; logs in {self.logs}\n' + self._all_logs())

    def stop(self):
        """Stop the processes, close the bag, close the monitor (once)."""
        if self._stopped:
            return
        self._stopped = True
        self.launch.stop()
        if self.recorder is not None:
            self.written = self.recorder.stop()
        if self.monitor is not None:
            self.monitor.close()

    def result(self) -> RunResult:
        notes = []
        for p in self.launch.processes:
            if p.failed and p.stopped_by_us:
                # the run is complete and the bag closed: a node that fails while stopping is
                # reported, not fatal (rclpy can raise from a wait interrupted by SIGINT)
                last = _tail(p.log_path, 1)
                notes.append(f'{p.name} {p.describe()} after the run (log: logs/{self.law}/'
                             f'{p.log_path.name}: {last.strip()[:160]})')
                self.demo.progress.say(f'  warning: {self.law}: {notes[-1]}')
            elif p.failed:
                raise DemoError(f'{self.law}: {p.name} {p.describe()}; logs in {self.logs}\n--- {p.name}:\n'
                                f'{_tail(p.log_path)}')
        return RunResult(law=self.law, bag=Path(self.written.path), t_start_ns=self.t0, t_end_ns=self.t_end,
                         wall_s=time.monotonic() - self.t_wall if self.t_wall else 0.0,
                         sim_s=self.sim_wall or float('nan'), messages=self.written.message_count,
                         kp=self.kp, kd=self.kd, logs=self.logs, notes=notes)


class Demo:
    """Runs the demo (see the module docstring); ``run()`` returns the exit status."""

    def __init__(self, options, stream=sys.stdout):
        self.o = options
        self.stream = stream
        self.progress = Progress(stream, options.quiet)
        self.out = Path(options.output)

    # -- set-up --
    def prepare(self):
        from robot_dynamics.model.loader import model_and_source
        from robot_dynamics.ros_env import DOMAIN_ID_RANGE, localhost_environment
        from robot_dynamics.trajectory import build_trajectory
        from robot_dynamics.trajectory.tour import choose_trajectory

        self.model, self.model_source = model_and_source(self.o.model)
        spec, origin = choose_trajectory(self.model, self.o.trajectory)
        self.trajectory = build_trajectory(spec, model=self.model, source=origin)
        if self.trajectory.duration < self.o.duration:
            origin += f' (lasts {self.trajectory.duration:.2f} s, then rests at its end)'
        self.trajectory_origin = origin
        # a clean output folder: only what this demo writes is removed
        self.out.mkdir(parents=True, exist_ok=True)
        for sub in ('bags', 'logs', 'report'):
            shutil.rmtree(self.out / sub, ignore_errors=True)
        (self.out / 'bags').mkdir()
        self.plan_file = self.out / 'trajectory.yaml'
        self.plan_file.write_text(
            f'# The trajectory the demo played ({origin}), every duration resolved.\n'
            + yaml.safe_dump(self.trajectory.to_spec(), sort_keys=False))
        # one private domain per law (the loops may run at the same time)
        if self.o.domain_id is not None:
            self.domains = [self.o.domain_id + i for i in range(len(self.o.laws))]
        else:
            import random
            self.domains = random.SystemRandom().sample(range(DOMAIN_ID_RANGE[0], DOMAIN_ID_RANGE[1] + 1),
                                                        len(self.o.laws))
        # loopback DDS for the recorders and monitors in this process, too
        os.environ.update(localhost_environment(domain_id=self.domains[0]))

    # -- the nodes of one run --
    def node_specs(self, law):
        """(plant, generator, controller, kp, kd): the three nodes of the shipped
        ``launch/ur5e_loop.launch.yaml`` (ROS 2's YAML launch format, the same file
        ``robot-dynamics launch`` and ``ros2 launch`` run) with this run's arguments; the recorder
        runs in this process (``record:=false``)."""
        from robot_dynamics.launcher import LaunchError, load_launch_file
        from robot_dynamics.paths import launch_dir

        kp, kd = demo_gains(self.model, self.trajectory.start, law, self.o.bandwidth)
        arguments = {'model': self.model_source, 'law': law, 'kp': kp, 'kd': kd, 'dt': float(self.o.dt),
                     'trajectory_file': str(self.plan_file.resolve()),
                     'initial_positions': [float(x) for x in self.trajectory.start],
                     'sim_clock': bool(self.o.sim_clock), 'qos_depth': PUBLISHER_DEPTH, 'record': False}
        path = launch_dir() / LOOP_LAUNCH_FILE
        try:
            spec = load_launch_file(path, {k: _launch_argument(v) for k, v in arguments.items()})
        except LaunchError as exc:
            raise DemoError(f'the loop launch file: {exc}') from None
        nodes = {n.name: n for n in spec.nodes}
        missing = [n for n in ('simulated_plant', 'setpoint_generator', 'torque_controller') if n not in nodes]
        if missing:
            raise DemoError(f'{path}: no node named {", ".join(missing)} (the demo starts them in its own order)')
        return nodes['simulated_plant'], nodes['setpoint_generator'], nodes['torque_controller'], kp, kd

    def run(self) -> int:
        t0 = time.monotonic()
        self.prepare()
        mode = 'at the same time' if self.o.parallel and len(self.o.laws) > 1 else 'one after the other'
        self.progress.say(
            f'robot_dynamics demo: {self.model.name} ({self.model.dof} joints), laws {", ".join(self.o.laws)} '
            f'({mode}), {self.o.duration:g} s simulated each at dt = {self.o.dt * 1e3:g} ms (lock-step), '
            f'bandwidth {self.o.bandwidth:g} rad/s\n'
            f'  trajectory: {self.trajectory_origin}\n'
            f'  output: {self.out}/  (ROS_DOMAIN_ID {", ".join(str(d) for d in self.domains)}, DDS on loopback)')
        runs = [LoopRun(self, law, dom) for law, dom in zip(self.o.laws, self.domains)]
        groups = [runs] if self.o.parallel else [[r] for r in runs]
        for group in groups:
            self.run_group(group)
        results = [r.result() for r in runs]
        for r in results:
            self.progress.say(f'  {r.law}: {r.messages} messages recorded in {r.wall_s:.1f} s '
                              f'({self.o.duration / r.sim_s:.2f}x real time while running) -> {r.bag}')
        self.progress.say('analysing ...')
        status = self.analyse(results)
        self.progress.say(f'done in {time.monotonic() - t0:.1f} s: {self.out}/')
        return status

    def run_group(self, group):
        """Run these loops at the same time until each has simulated ``duration``; stop them."""
        try:
            for r in group:
                r.start()
            while True:
                for r in group:
                    r.poll()
                    if r.phase == 'done':
                        r.stop()           # free the CPU for the others
                self.progress.update_many([(r.law, r.simulated, r.running_for) for r in group],
                                          self.o.duration)
                if all(r.phase == 'done' for r in group):
                    break
                time.sleep(0.1)
            self.progress.end_line()
        finally:
            for r in group:
                r.stop()

    def analyse(self, results) -> int:
        """Analyse every bag (``report/<law>/``), compare them (``report/comparison.md``), write
        ``report.md`` and print the headline table. Returns 0."""
        from robot_dynamics.analysis.analyze import analyze_bag
        from robot_dynamics.analysis.compare import compare_reports

        report_dir = self.out / 'report'
        summaries = []
        for r in results:
            s = analyze_bag(r.bag, model=self.model, out_dir=report_dir / r.law, label=r.law)
            summaries.append(s)
            r.alignment = reference_alignment(r.bag)
            a = r.alignment
            if a['states'] and a['own'] < a['states']:
                r.notes.append(f"{a['states'] - a['own']} of {a['states']} states were answered with the reference "
                               f"of the previous step ({a['previous']}), the next ({a['next']}) or another "
                               f"({a['other']}): the relay's setpoint lost the race to the state it belongs to")
        comparison = compare_reports(summaries, report_dir, labels=[r.law for r in results])
        self.figures = {r.law: s.figures for r, s in zip(results, summaries)}
        table = headline(results, summaries)
        text = self.write_report(results, summaries, table, comparison)
        self.stream.write('\n' + table + '\n')
        self.stream.write(f'\nreport: {text}\ncomparison: {comparison}\n')
        self.stream.flush()
        return 0

    def write_report(self, results, summaries, table, comparison) -> Path:
        """``<output>/report.md``: what ran, the headline table, saturation, the plots."""
        lines = ['# robot_dynamics demo', '',
                 f'Model **{self.model.name}** ({self.model.dof} joints: {", ".join(self.model.joint_names)}), '
                 f'plant in lock-step at dt = {self.o.dt * 1e3:g} ms, {self.o.duration:g} s of simulated time per '
                 f'law from the start of the trajectory.', '',
                 f'Trajectory: {self.trajectory_origin}; played as `trajectory.yaml`:', '', '```',
                 self.trajectory.table(), '```', '',
                 f'Gains (closed-loop bandwidth {self.o.bandwidth:g} rad/s, critically damped):', '']
        lines += ['| law | K_p | K_d |', '|---|---|---|']
        for r in results:
            unit = ('1/s², 1/s (× D(q))' if r.law == 'computed_torque' else 'N m/rad, N m s/rad')
            lines.append(f'| {r.law} | {", ".join(f"{x:.4g}" for x in r.kp)} | '
                         f'{", ".join(f"{x:.4g}" for x in r.kd)} ({unit}) |')
        lines += ['', '## Headline', '', '```', table, '```', '']
        sat_lines = []
        for r, s in zip(results, summaries):
            sat = (s.figures.get('saturation') or {})
            share = sat.get('any')
            if share:
                joints = [j for j, v in (sat.get('per_joint') or {}).items() if v]
                sat_lines.append(f'- **{r.law}: commands saturated in {share * 100:.3g} % of the samples** '
                                 f'(joints {", ".join(joints)}).')
            else:
                sat_lines.append(f'- {r.law}: no command saturated.')
        lines += ['## Saturation', ''] + sat_lines + ['']
        notes = [(r.law, n) for r, s in zip(results, summaries) for n in s.notes] + \
                [(r.law, n) for r in results for n in r.notes]
        if notes:
            lines += ['## Notes', ''] + [f'- {law}: {n}' for law, n in notes] + ['']
        lines += ['## Runs', '']
        for r, s in zip(results, summaries):
            lines.append(f'- {r.law}: bag `bags/{r.law}/` ({r.messages} messages), report `report/{r.law}/report.md`, '
                         f'{r.wall_s:.1f} s wall ({self.o.duration / r.sim_s:.2f}× real time while running), '
                         f'node logs `logs/{r.law}/`')
        pngs = sorted(p.name for p in comparison.parent.glob('compare_*.png'))
        lines += ['', 'Side-by-side tables and plots: [report/comparison.md](report/comparison.md).', '']
        lines += [f'![{Path(p).stem}](report/{p})' for p in pngs]
        path = self.out / 'report.md'
        path.write_text('\n'.join(lines) + '\n', encoding='utf-8')
        return path


def reference_alignment(bag_path, tolerance=1e-9) -> dict:
    """How each state was answered: the controller's q_d (``controller_state``, stamped with the
    state it answers) against the recorded plan (``trajectory``) sampled at that stamp, and one
    step before/after. Returns {'states', 'own', 'previous', 'next', 'other'} (counts)."""
    from robot_dynamics.bag.reader import open_bag
    from robot_dynamics.ros.serialization import decoded
    from robot_dynamics.trajectory.sampled import PlanSampler

    plan, rows = None, []
    with open_bag(bag_path) as bag:
        for m, msg in decoded(bag, ['/trajectory', '/controller_state']):
            if m.topic == '/trajectory':
                plan = PlanSampler.from_message(msg)
            else:
                rows.append((msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec,
                             np.asarray(msg.position)))
    out = {'states': len(rows), 'own': 0, 'previous': 0, 'next': 0, 'other': 0}
    if plan is None or not rows:
        return out
    stamps = np.array([r[0] for r in rows])
    step = int(np.median(np.diff(stamps))) if len(stamps) > 1 else 0
    for stamp, q_d in rows:
        for key, shift in (('own', 0), ('previous', -step), ('next', step)):
            if np.max(np.abs(q_d - plan.sample_at_stamp(stamp + shift)[0])) <= tolerance:
                out[key] += 1
                break
        else:
            out['other'] += 1
    return out


def headline(results, summaries) -> str:
    """The demo's headline table: one column per law, and the ratio of the tracking errors."""
    def g(figures, *keys):
        """figures[k1][k2]..., or None where a level is missing."""
        value = figures
        for k in keys:
            value = value.get(k) if isinstance(value, dict) else None
        return value

    def peak(f):
        tq = f.get('torque') or {}
        src = tq.get('commanded') if (tq.get('commanded') or {}).get('samples') else tq.get('applied')
        vals = [v for v in ((src or {}).get('peak') or {}).values() if v is not None]
        return max(vals) if vals else None

    figs = [s.figures for s in summaries]
    rows = [('tracking RMS [rad]', [g(f, 'tracking', 'overall_rms') for f in figs], '.3g'),
            ('tracking max [rad]', [g(f, 'tracking', 'overall_max') for f in figs], '.3g'),
            ('final error [rad]', [g(f, 'tracking', 'overall_final') for f in figs], '.3g'),
            ('torque peak [N m]', [peak(f) for f in figs], '.4g'),
            ('saturated [% of samples]', [None if g(f, 'saturation', 'any') is None else 100 * g(f, 'saturation', 'any')
                                          for f in figs], '.3g'),
            ('states analysed', [f.get('samples') for f in figs], 'd'),
            ('answered with own reference [%]', [None if not r.alignment.get('states') else
                                                 100.0 * r.alignment['own'] / r.alignment['states']
                                                 for r in results], '.4g')]
    head = ['figure'] + [r.law for r in results]
    body = [[name] + ['-' if v is None else format(v, fmt) for v in vals] for name, vals, fmt in rows]
    rms = {r.law: g(f, 'tracking', 'overall_rms') for r, f in zip(results, figs)}
    widths = [max(len(x[i]) for x in [head] + body) for i in range(len(head))]
    out = ['  '.join(h.ljust(w) for h, w in zip(head, widths)), '  '.join('-' * w for w in widths)]
    out += ['  '.join(c.ljust(w) for c, w in zip(b, widths)) for b in body]
    if rms.get('pd_gravity') and rms.get('computed_torque'):
        out.append(f'computed torque tracks {rms["pd_gravity"] / rms["computed_torque"]:.3g}x better than '
                   f'PD + gravity (RMS error ratio)')
    return '\n'.join(out)


def build_parser():
    p = ArgumentParser(
        prog='robot-dynamics demo',
        description='Closed-loop torque control of a simulated arm, once per control law: plant '
                    '(lock-step), setpoint generator (relaying the states to the controller) and torque '
                    'controller as processes, the recorder in this process; then the bags analysed and '
                    'compared in <output>/report.md.',
        epilog='Example: robot-dynamics demo --model puma560 --duration 5 --output /tmp/demo')
    p.add_argument('--model', default='ur5e',
                   help='bundled model name (see `robot-dynamics models`), DH YAML or URDF file (default: ur5e)')
    p.add_argument('--laws', default=','.join(DEFAULT_LAWS),
                   help=f'comma-separated control laws, in order (default: {",".join(DEFAULT_LAWS)}; '
                        f'known: {", ".join(KNOWN_LAWS)})')
    p.add_argument('--duration', type=float, default=10.0,
                   help='simulated seconds per law, from the start of the trajectory (default: 10)')
    p.add_argument('--output', default='demo_output', help='output folder (default: demo_output)')
    p.add_argument('--trajectory', help='trajectory YAML file to play instead of the model\'s tour')
    p.add_argument('--dt', type=float, default=0.001, help='plant integration step, s (default: 0.001)')
    p.add_argument('--bandwidth', type=float, default=DEFAULT_BANDWIDTH,
                   help=f'closed-loop bandwidth of both laws, rad/s (default: {DEFAULT_BANDWIDTH:g})')
    p.add_argument('--sim-clock', action='store_true',
                   help='publish /clock and run the controller on it (costs a /clock message per step; '
                        'the loop needs no clock: it is paced by the lock-step handshake)')
    p.add_argument('--domain-id', type=int, help='ROS_DOMAIN_ID of the first law, N+1 for the next... (default: random private ones)')
    p.add_argument('--start-timeout', type=float, default=60.0,
                   help='wall s to wait for the nodes to start and find each other (default: 60)')
    p.add_argument('--stall-timeout', type=float, default=20.0,
                   help='wall s without simulated time moving before the demo gives up (default: 20)')
    p.add_argument('--stop-timeout', type=float, default=10.0, help='wall s from SIGINT to SIGKILL (default: 10)')
    p.add_argument('--sequential', dest='parallel', action='store_false',
                   help='run the laws one after the other (default: at the same time, each on its own '
                        'private ROS_DOMAIN_ID; the lock-step loops are paced by message latency, so '
                        'two share the CPU well)')
    p.add_argument('--quiet', action='store_true', help='print only the headline table')
    p.add_argument('--identify', action='store_true',
                   help='the identification loop instead: excite, record, identify, control better '
                        '(robot-dynamics demo --identify --help)')
    p.add_argument('--lesson', choices=sorted(LESSONS),
                   help='run a lesson instead (gravity: plain PD vs PD + gravity on a single link); '
                        'the remaining arguments go to the lesson')
    return p


def _run_lesson(name, rest) -> int:
    import importlib
    module_name, func = LESSONS[name].split(':')
    return int(getattr(importlib.import_module(module_name), func)(rest) or 0)


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if '--identify' in argv:          # excite, record, identify, control better (no ROS processes)
        from robot_dynamics.identification.demo_loop import main as identify_demo
        return identify_demo(argv)
    if '--lesson' in argv or any(a.startswith('--lesson=') for a in argv):
        # everything but --lesson NAME goes to the lesson
        i = next(i for i, a in enumerate(argv) if a == '--lesson' or a.startswith('--lesson='))
        if argv[i] == '--lesson':
            if i + 1 >= len(argv):
                build_parser().error('--lesson needs a name (gravity)')
            name, rest = argv[i + 1], argv[:i] + argv[i + 2:]
        else:
            name, rest = argv[i].split('=', 1)[1], argv[:i] + argv[i + 1:]
        if name not in LESSONS:
            build_parser().error(f'unknown lesson {name!r} (lessons: {", ".join(LESSONS)})')
        return _run_lesson(name, rest)
    parser = build_parser()
    o = parser.parse_args(argv)
    o.laws = [x.strip() for x in o.laws.split(',') if x.strip()]
    unknown = [x for x in o.laws if x not in KNOWN_LAWS]
    if not o.laws or unknown:
        parser.error(f'--laws: unknown {unknown} (known: {", ".join(KNOWN_LAWS)})' if unknown else '--laws is empty')
    if len(set(o.laws)) != len(o.laws):
        parser.error(f'--laws lists a law twice: {o.laws}')
    for name in ('duration', 'dt', 'bandwidth', 'start_timeout', 'stall_timeout', 'stop_timeout'):
        v = getattr(o, name)
        if not (math.isfinite(v) and v > 0):
            parser.error(f'--{name.replace("_", "-")} must be a number > 0, got {v}')
    try:
        return Demo(o).run()
    except (DemoError, RobotDynamicsError) as exc:
        return runtime_error('robot-dynamics demo', exc)
    except KeyboardInterrupt:
        print('robot-dynamics demo: interrupted', file=sys.stderr)
        return 130


if __name__ == '__main__':
    sys.exit(main())
