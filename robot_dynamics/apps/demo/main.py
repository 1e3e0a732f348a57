"""``robot-dynamics demo`` (see :mod:`robot_dynamics.apps.demo`): the options, the set-up and
the orchestration of the loops; ``--identify`` and ``--lesson`` hand over to those apps."""
from __future__ import annotations

import math
import os
import shutil
import sys
import time
from pathlib import Path

import yaml

from robot_dynamics.apps.demo.loop import DemoError, LoopRun
from robot_dynamics.apps.demo.report import analyse
from robot_dynamics.apps.launcher import LaunchError, load_launch_file
from robot_dynamics.cli.errors import ArgumentParser, runtime_error
from robot_dynamics.control.gains import bandwidth_gains
from robot_dynamics.exceptions import RobotDynamicsError
from robot_dynamics.model.loader import model_and_source
from robot_dynamics.paths import launch_dir
from robot_dynamics.ros_env import DOMAIN_ID_RANGE, localhost_environment
from robot_dynamics.trajectory import build_trajectory
from robot_dynamics.trajectory.tour import choose_trajectory

DEFAULT_LAWS = ('pd_gravity', 'computed_torque')
KNOWN_LAWS = ('gravity', 'pd', 'pd_gravity', 'computed_torque')
DEFAULT_BANDWIDTH = 20.0        # rad/s
LESSONS = {'gravity': 'robot_dynamics.apps.lessons.gravity:main'}
PUBLISHER_DEPTH = 100                 # history kept by the loop's publishers, so a recorder that falls
                                      # behind for a moment still gets every message (reliable QoS)
LOOP_LAUNCH_FILE = 'ur5e_loop.launch.yaml'   # launch/: the loop's nodes and parameters, one description



# --- choices that do not need ROS -------------------------------------------------------------

def demo_gains(model, q0, law, bandwidth):
    """(kp, kd) lists for ``law`` with closed-loop bandwidth ω = ``bandwidth``, critically damped
    (see module docstring): the controller's own default-gain rule
    (:func:`robot_dynamics.control.gains.bandwidth_gains`) at the trajectory's start."""
    kp, kd, _w = bandwidth_gains(model, law, q0, bandwidth, 1.0)
    return kp.tolist(), kd.tolist()


def _launch_argument(value) -> str:
    """A launch argument (a string) that reads back as ``value`` with YAML rules."""
    if isinstance(value, str):
        return value
    return yaml.safe_dump(value, default_flow_style=True).strip().removesuffix('...').strip()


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


class Demo:
    """Runs the demo (see the module docstring); ``run()`` returns the exit status."""

    def __init__(self, options, stream=None):
        self.o = options
        stream = sys.stdout if stream is None else stream     # the one of the call, not of the import
        self.stream = stream
        self.progress = Progress(stream, options.quiet)
        self.out = Path(options.output)

    # -- set-up --
    def prepare(self):
        self.model, self.model_source = model_and_source(self.o.model)
        spec, origin = choose_trajectory(self.model, self.o.trajectory)
        self.trajectory = build_trajectory(spec, model=self.model, source=origin)
        if self.trajectory.duration < self.o.duration:
            origin += f' (lasts {self.trajectory.duration:.2f} s, then rests at its end)'
        if self.o.joint_trajectory:
            origin += ("; sent once as a JointTrajectory on the controller's ~/joint_trajectory, "
                       "the loop on the plant's /clock")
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
        kp, kd = demo_gains(self.model, self.trajectory.start, law, self.o.bandwidth)
        arguments = {'model': self.model_source, 'law': law, 'kp': kp, 'kd': kd, 'dt': float(self.o.dt),
                     'trajectory_file': str(self.plan_file.resolve()),
                     'initial_positions': [float(x) for x in self.trajectory.start],
                     'sim_clock': bool(self.o.sim_clock or self.o.joint_trajectory),
                     'plan': bool(self.o.joint_trajectory), 'qos_depth': PUBLISHER_DEPTH, 'record': False,
                     'lockstep_subscribers': 2}      # plan: the controller and this process's recorder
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
        status = analyse(self, results)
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
    p.add_argument('--joint-trajectory', action='store_true',
                   help="the generator sends its plan once, as trajectory_msgs/JointTrajectory on the "
                        "controller's ~/joint_trajectory (as a motion planner does), instead of relaying "
                        "the states and streaming setpoints; the controller samples its splines at each "
                        "state (analytic feed-forward); runs on the plant's /clock, the laws one after "
                        "the other")
    p.add_argument('--domain-id', type=int, help='ROS_DOMAIN_ID of the first law, N+1 for the next... (default: random private ones)')
    p.add_argument('--start-timeout', type=float, default=60.0,
                   help='wall s to wait for the nodes to start and find each other (default: 60)')
    p.add_argument('--stall-timeout', type=float, default=20.0,
                   help='wall s without simulated time moving before the demo gives up (default: 20)')
    p.add_argument('--stop-timeout', type=float, default=10.0, help='wall s from SIGINT to SIGKILL (default: 10)')
    p.add_argument('--parallel', dest='parallel', action='store_true', default=False,
                   help='run the laws at the same time, each on its own private ROS_DOMAIN_ID (faster; '
                        'the default runs them one after the other: two loops at once have made the two '
                        "recorders in this process lose up to 10 %% of a topic on a loaded machine)")
    p.add_argument('--sequential', dest='parallel', action='store_false',
                   help='run the laws one after the other (the default)')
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
        from robot_dynamics.apps.identify_demo import main as identify_demo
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
    if o.joint_trajectory:
        # two such loops at once (two hops a step, not three: ~30 % more messages a second) made
        # the two recorders in this process fall behind and lose up to 1 % of a topic (gaps of
        # 20-90 sequence numbers, DDS delivering up to 0.6 s late) even at low load
        o.parallel = False
    try:
        return Demo(o).run()
    except (DemoError, RobotDynamicsError) as exc:
        return runtime_error('robot-dynamics demo', exc)
    except KeyboardInterrupt:
        print('robot-dynamics demo: interrupted', file=sys.stderr)
        return 130


if __name__ == '__main__':
    sys.exit(main())
