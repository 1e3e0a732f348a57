#!/usr/bin/env python3
"""The simulated plant's speed, for UR5e (bundled) and Franka Panda (example-robot-data, 7 arm
joints), in one run, each figure next to its reference measured in the same run:

1. **Pure simulator** (no ROS): steps per second of ``Simulator.step`` with semi-implicit Euler
   and RK4 at 1 ms, the arm held by a constant torque (no stop or stick–slip step: checked),
   timed in batches of 1000 steps in this thread's CPU time (robust to the other processes of a
   shared machine; wall time beside it), next to the bare ``RobotModel.forward_dynamics`` call
   it is built on. Target: ≥ 100 000 steps/s for Panda with semi-implicit Euler.
2. **Lock-step loop, two processes**: ``simulated_plant`` (lockstep) and ``torque_controller``
   (computed torque, holding its first measured position, default parameters, so it also
   publishes controller_state and controller_terms after every command; and once more with
   ``publish_terms:=false``), steps per wall second read from the plant's /diagnostics over a
   window, next to two bare rclpy processes doing the same exchange (a plant that publishes an
   n-joint JointState when it gets a Float64MultiArray, an echo that answers each JointState),
   same QoS (reliable, depth 10). Bare pair and plant+controller alternate (``--repeats``
   times) so bursts of load hit both. Target: ≥ 0.8 × the bare pair.
3. **Real time at 1 kHz**: ``simulated_plant`` (realtime, dt 1 ms) with ``torque_controller``
   for ``--realtime-seconds`` (default 60): the share of cycles whose command arrived before the
   next step and the period jitter |period − 1 ms| (p50, p99), from the plant's own loop
   statistics; next to a bare rclpy pair (a 1 kHz steady timer publishing an n-joint JointState,
   an echo) measured with the same statistics class. Target: a share no worse than the bare
   pair's.

Writes bench/results/plant.json and prints a table. ``--quick`` shortens every part (a smoke run:
its numbers are noisier). The bare processes are this file run with ``--role``.

    python bench/bench_plant.py [--quick] [--robots ur5e,panda] [--realtime-seconds 60]
        [--lockstep-seconds 10] [--repeats 2] [--json PATH]
"""
from __future__ import annotations

import argparse
import itertools
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))   # the source tree, when run from a checkout

import numpy as np  # noqa: E402

from robot_dynamics.paths import example_robot_urdf  # noqa: E402
from robot_dynamics.status_names import is_status_of  # noqa: E402

PANDA_JOINTS = [f'panda_joint{i}' for i in range(1, 8)]
HOME = {'ur5e': [0.0, -1.57, 1.57, -1.57, -1.57, 0.0], 'panda': [0.0, -0.5, 0.0, -2.0, 0.0, 1.5, 0.7]}
TARGET_STEPS = 100_000
TARGET_LOCKSTEP_RATIO = 0.8


def panda_urdf() -> Path:
    try:
        return example_robot_urdf()
    except FileNotFoundError as exc:
        raise SystemExit(f'bench_plant: {exc}')


def model_params(robot):
    """Parameters that give both nodes the robot (and the joint list for Panda)."""
    if robot == 'panda':
        return {'model': str(panda_urdf()), 'joints': PANDA_JOINTS}
    return {'model': robot}


def load(robot):
    import robot_dynamics as rd
    if robot == 'panda':
        return rd.load_model(panda_urdf(), joints=PANDA_JOINTS)
    return rd.load_model(robot)


# --- 1. the pure simulator ------------------------------------------------------------------------

def bench_simulator(robot, repeats, batch=1000):
    from robot_dynamics.sim import Simulator

    model = load(robot)
    q0 = np.array(HOME[robot])
    tau = model.gravity_torque(q0)
    out = {}
    for integrator in ('semi_implicit_euler', 'rk4'):
        sim = Simulator(model.copy(), integrator=integrator, q0=q0)
        cpu, wall, nonsmooth = [], [], 0
        for _ in range(repeats):
            sim.reset()
            step = sim.step
            c0, w0 = time.thread_time(), time.perf_counter()
            for _ in range(batch):
                step(tau)
            cpu.append((time.thread_time() - c0) / batch)
            wall.append((time.perf_counter() - w0) / batch)
            nonsmooth += sim.counters['nonsmooth_steps']
            assert sim.fault is None, sim.fault
        out[integrator] = {'steps_per_s_cpu': 1.0 / statistics.median(cpu),
                           'steps_per_s_wall': 1.0 / statistics.median(wall),
                           'us_per_step_cpu': statistics.median(cpu) * 1e6,
                           'us_per_step_cpu_p10_p90': [float(np.percentile(cpu, 10)) * 1e6,
                                                       float(np.percentile(cpu, 90)) * 1e6],
                           'nonsmooth_steps': nonsmooth, 'batches': repeats, 'batch': batch}
    fd = model.forward_dynamics
    qd = np.zeros(model.dof)
    cpu = []
    for _ in range(repeats):
        c0 = time.thread_time()
        for _ in range(batch):
            fd(q0, qd, tau)
        cpu.append((time.thread_time() - c0) / batch)
    out['forward_dynamics_us_cpu'] = statistics.median(cpu) * 1e6
    out['dof'] = model.dof
    return out


# --- the bare processes (run as this file with --role) ----------------------------------------------

def _bare_node(name, joints, qos_depth=10):
    import rclpy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from robot_dynamics.ros.topics import qos_profile

    rclpy.init()
    node = rclpy.create_node(name)
    qos = qos_profile('reliable', qos_depth)
    state = JointState(name=[f'j{i}' for i in range(joints)], position=[0.1] * joints,
                       velocity=[0.0] * joints, effort=[0.0] * joints)
    return rclpy, node, qos, state, JointState, Float64MultiArray


def role_echo(args) -> int:
    """The project's bare echo (the one bench_controller_latency.py measures the controller
    against): answers each JointState with its positions as a Float64MultiArray."""
    from bench_controller_latency import run_echo
    return run_echo('reliable', 10)


def _spin(rclpy, node) -> int:
    from rclpy.executors import ExternalShutdownException
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def _report(payload):
    print(json.dumps({'t': time.monotonic(), **payload}), flush=True)


def role_lockstep_plant(args) -> int:
    """Publish a state, wait for the answer, publish the next; reports its count of round trips
    every 0.25 s (JSON lines) until stopped."""
    rclpy, node, qos, state, JointState, Float64MultiArray = _bare_node('bare_lockstep_plant', args.joints)
    pub = node.create_publisher(JointState, 'joint_states', qos)
    info = {'k': 0, 'started': False, 'last': 0.0, 'republished': 0}

    def publish():
        state.header.stamp.sec, state.header.stamp.nanosec = divmod(info['k'] * 1_000_000, 1_000_000_000)
        pub.publish(state)
        info['last'] = time.monotonic()

    def on_command(msg):
        info['k'] += 1
        publish()

    sub = node.create_subscription(Float64MultiArray, 'effort_commands', on_command, qos)

    def tick():
        if not info['started']:
            if pub.get_subscription_count() >= 1 and sub.get_publisher_count() >= 1:
                info['started'] = True
                publish()
        elif time.monotonic() - info['last'] > 0.5:
            info['republished'] += 1
            publish()

    def report():
        _report({'steps': info['k'], 'republished': info['republished']})

    node.create_timer(0.05, tick)
    node.create_timer(0.25, report)
    return _spin(rclpy, node)


def role_realtime_plant(args) -> int:
    """A 1 kHz steady timer publishing a state once the echo answers; counts the cycles answered
    before the next tick with the plant's own statistics class; reports the cumulative figures
    every 0.25 s (JSON lines) until stopped."""
    from rclpy.clock import Clock, ClockType

    from robot_dynamics.loop_stats import LoopStats

    rclpy, node, qos, state, JointState, Float64MultiArray = _bare_node('bare_realtime_plant', args.joints)
    pub = node.create_publisher(JointState, 'joint_states', qos)
    stats = LoopStats(args.period)
    info = {'k': 0, 'running': False}

    def on_command(msg):
        stats.command_arrived()
        info['running'] = True

    def tick():
        if info['running']:
            stats.tick(time.monotonic())
            info['k'] += 1
        state.header.stamp.sec, state.header.stamp.nanosec = divmod(info['k'] * 1_000_000, 1_000_000_000)
        pub.publish(state)
        if info['running']:
            stats.state_published()

    def report():
        _report({'steps': info['k'], 'loop_cycles': stats.cycles, 'loop_answered': stats.answered,
                 'loop_jitter_p50_us': stats.jitter_percentile(50), 'loop_jitter_p99_us': stats.jitter_percentile(99),
                 'loop_jitter_max_us': stats.max_error, 'running': info['running']})

    node.create_subscription(Float64MultiArray, 'effort_commands', on_command, qos)
    node.create_timer(args.period, tick, clock=Clock(clock_type=ClockType.STEADY_TIME))
    node.create_timer(0.25, report, clock=Clock(clock_type=ClockType.STEADY_TIME))
    return _spin(rclpy, node)


# --- running pairs ----------------------------------------------------------------------------------

CLOCK_TICKS = os.sysconf('SC_CLK_TCK')
RUN = itertools.count(1)


def cpu_seconds(pid) -> float:
    """User + system CPU time of a process so far (from /proc; 10 ms resolution)."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLOCK_TICKS


class Proc:
    """This file with a --role, as its own process (own session), output kept."""

    def __init__(self, role, log_dir, *extra):
        self.path = Path(log_dir) / f'{role}.log'
        self.log = open(self.path, 'w')
        self.p = subprocess.Popen([sys.executable, str(Path(__file__).resolve()), '--role', role, *extra],
                                  stdout=self.log, stderr=subprocess.STDOUT, start_new_session=True)
        self.pid = self.p.pid

    @property
    def returncode(self):
        return self.p.poll()

    def latest(self):
        """The newest JSON report line, or None."""
        self.log.flush()
        lines = [ln for ln in self.path.read_text(errors='replace').splitlines() if ln.startswith('{')]
        return json.loads(lines[-1]) if lines else None

    def output(self):
        return self.path.read_text(errors='replace')

    def stop(self):
        import signal
        if self.p.poll() is None:
            os.killpg(self.p.pid, signal.SIGINT)
            try:
                self.p.wait(10)
            except subprocess.TimeoutExpired:
                os.killpg(self.p.pid, signal.SIGKILL)
                self.p.wait(10)
        self.log.close()


def plant_diagnostics(messages, node='simulated_plant'):
    """(publication time in s on the plant's wall clock, key/values) of the newest status of the
    plant node ``node``."""
    for msg in reversed(messages):
        for status in msg.status:
            if is_status_of(status.name, node):
                t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
                return t, {kv.key: kv.value for kv in status.values}
    return None


def window(sample, procs, probe, mode, seconds, warmup):
    """Wait until the loop runs, warm up, then sample (time, figures) and every process's CPU
    time at the start and the end of a window of ``seconds``."""
    def running():
        found = sample()
        return found is not None and int(found[1]['steps']) > 0 and \
            (mode == 'lockstep' or str(found[1]['running']) == 'True')

    if not probe.wait_until(lambda: running() or any(p.returncode is not None for p in procs), 90) \
            or any(p.returncode is not None for p in procs):
        raise RuntimeError('the loop did not start:\n' + '\n'.join(p.output()[-1500:] for p in procs))
    probe.spin_for(warmup)
    first = sample(), [cpu_seconds(getattr(p, "pid", None) or p.proc.pid) for p in procs]
    probe.spin_for(seconds)
    last = sample(), [cpu_seconds(getattr(p, "pid", None) or p.proc.pid) for p in procs]
    return first, last


def figures(first, last, mode):
    """Steps per second, CPU µs per step of each process, and (realtime) the loop figures."""
    ((t0, d0), cpu0), ((t1, d1), cpu1) = first, last
    steps = int(d1['steps']) - int(d0['steps'])
    out = {'steps_per_s': steps / (t1 - t0), 'steps': steps, 'seconds': t1 - t0,
           'cpu_us_per_step': [(c1 - c0) / steps * 1e6 if steps else float('nan') for c0, c1 in zip(cpu0, cpu1)]}
    if mode == 'realtime':
        cycles = int(d1['loop_cycles']) - int(d0['loop_cycles'])
        answered = int(d1['loop_answered']) - int(d0['loop_answered'])
        out.update({'answered_share': answered / cycles if cycles else float('nan'), 'cycles': cycles,
                    'jitter_p50_us': float(d1['loop_jitter_p50_us']),
                    'jitter_p99_us': float(d1['loop_jitter_p99_us']),
                    'jitter_max_us': float(d1['loop_jitter_max_us'])})
        if 'commands_timeouts' in d1:
            out['commands_timeouts'] = int(d1['commands_timeouts'])
    return out


def bare_pair(probe, mode, n, seconds, warmup, log_dir):
    """The two bare processes: the plant role's own reports give the figures."""
    echo = Proc('echo', log_dir, '--joints', str(n))
    plant = Proc(f'{mode}-plant', log_dir, '--joints', str(n))
    try:
        def sample():
            r = plant.latest()
            return None if r is None else (r['t'], r)
        return figures(*window(sample, [plant, echo], probe, mode, seconds, warmup), mode)
    finally:
        plant.stop()
        echo.stop()


def node_pair(probe, diags, robot, mode, seconds, warmup, log_dir, controller_extra=None):
    """simulated_plant + torque_controller (``diags``: the probe's /diagnostics bucket; the
    plant's diagnostics carry the figures, stamped on its wall clock)."""
    from robot_dynamics.testing import NodeProcess

    common = model_params(robot)
    diags.clear()
    name = f'plant_{next(RUN)}'        # a name per run: late diagnostics of the previous run cannot mix in
    ctl = NodeProcess('torque_controller', params={**common, 'control_law': 'computed_torque',
                                                   **(controller_extra or {})}, log_dir=log_dir)
    plant = NodeProcess('simulated_plant', params={**common, 'mode': mode, 'initial_positions': HOME[robot],
                                                   'diagnostics_period': 0.25}, log_dir=log_dir, node_name=name)
    try:
        result = figures(*window(lambda: plant_diagnostics(diags, name), [plant, ctl], probe, mode, seconds,
                                 warmup), mode)
        d = plant_diagnostics(diags, name)[1]
        if d.get('fault'):
            raise RuntimeError(f'plant fault: {d["fault"]}')
        return result
    finally:
        plant.stop()
        ctl.stop()


def environment():
    import pinocchio as pin
    try:
        load_avg = os.getloadavg()
    except OSError:
        load_avg = None
    return {'python': platform.python_version(), 'pinocchio': pin.__version__, 'numpy': np.__version__,
            'cpus': os.cpu_count(), 'loadavg': load_avg}


def fmt(x, spec='.0f'):
    return format(x, spec) if isinstance(x, (int, float)) and x == x else '-'


def table(res) -> str:
    lines = ['1. pure simulator, steps/s (thread CPU time, median of batches of 1000; wall in brackets)', '',
             f'{"robot":8} {"dof":>3} {"semi-implicit Euler":>28} {"RK4":>24} {"FD call µs":>11} {"target":>16}']
    for robot, r in res['simulator'].items():
        sie, rk4 = r['semi_implicit_euler'], r['rk4']
        ok = 'met' if sie['steps_per_s_cpu'] >= TARGET_STEPS else 'MISSED'
        lines.append(f'{robot:8} {r["dof"]:>3} {sie["steps_per_s_cpu"]:>12,.0f} [{sie["steps_per_s_wall"]:>9,.0f}] '
                     f'{sie["us_per_step_cpu"]:4.1f}µs {rk4["steps_per_s_cpu"]:>10,.0f} [{rk4["steps_per_s_wall"]:>8,.0f}] '
                     f'{r["forward_dynamics_us_cpu"]:>10.2f} {("≥100k: " + ok) if robot == "panda" else "":>16}')
    lines += ['', '2. lock-step loop, steps (round trips) per wall second, two processes (median of repeats);',
              '   CPU µs per step of each process: plant side / answering side', '',
              f'{"robot":8} {"bare rclpy pair":>16} {"plant+controller":>17} {"ratio":>6} '
              f'{"controller w/o terms":>21} {"ratio":>6} {"target ≥0.8×":>13}']
    for robot, r in res['lockstep'].items():
        ok = 'met' if r['ratio'] >= TARGET_LOCKSTEP_RATIO else 'MISSED'
        lines.append(f'{robot:8} {r["bare"]:>16,.0f} {r["plant_controller"]:>17,.0f} {r["ratio"]:>6.2f} '
                     f'{r["plant_controller_no_terms"]:>21,.0f} {r["ratio_no_terms"]:>6.2f} {ok:>13}')
        c = r['cpu_us_per_step']
        lines.append(f'{"  CPU µs":8} {c["bare"][0]:>7.0f} / {c["bare"][1]:<6.0f} '
                     f'{c["plant_controller"][0]:>8.0f} / {c["plant_controller"][1]:<6.0f} {"":6} '
                     f'{c["plant_controller_no_terms"][0]:>12.0f} / {c["plant_controller_no_terms"][1]:<6.0f}')
    lines += ['', f'3. real time, dt = 1 ms, {res["realtime_seconds"]:g} s: share of cycles answered before the next '
                  'step; |period − 1 ms| p50 / p99 (max) µs; steps/s', '',
              f'{"robot":8} {"pair":17} {"answered":>9} {"p50":>6} {"p99":>7} {"max":>8} {"steps/s":>8} '
              f'{"CPU µs/step plant / other":>26}']
    for robot, r in res['realtime'].items():
        for label, key in (('bare rclpy pair', 'bare'), ('plant+controller', 'plant_controller')):
            x = r[key]
            lines.append(f'{robot:8} {label:17} {100 * x["answered_share"]:>8.2f}% {fmt(x["jitter_p50_us"]):>6} '
                         f'{fmt(x["jitter_p99_us"]):>7} {fmt(x["jitter_max_us"]):>8} '
                         f'{fmt(x["steps_per_s"]):>8} {x["cpu_us_per_step"][0]:>13.0f} / {x["cpu_us_per_step"][1]:<6.0f}')
        lines.append(f'{"":8} {"difference":17} {100 * r["share_difference"]:>+8.2f} pt '
                     f'({"no worse: met" if r["share_difference"] >= -0.005 else "worse than the bare pair"})')
    return '\n'.join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--quick', action='store_true', help='short run (smoke test): 5 s real time, 3 s windows')
    parser.add_argument('--robots', default='ur5e,panda', help='comma-separated: ur5e, panda')
    parser.add_argument('--realtime-seconds', type=float, default=None, help='real-time window per pair (60)')
    parser.add_argument('--lockstep-seconds', type=float, default=None, help='lock-step window per run (10)')
    parser.add_argument('--repeats', type=int, default=None, help='alternations of bare pair and plant (2)')
    parser.add_argument('--json', type=Path, default=HERE / 'results' / 'plant.json')
    parser.add_argument('--role', choices=['echo', 'lockstep-plant', 'realtime-plant'], help=argparse.SUPPRESS)
    parser.add_argument('--joints', type=int, default=7, help=argparse.SUPPRESS)
    parser.add_argument('--duration', type=float, default=10.0, help=argparse.SUPPRESS)
    parser.add_argument('--warmup', type=int, default=500, help=argparse.SUPPRESS)
    parser.add_argument('--period', type=float, default=0.001, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)

    from robot_dynamics.testing import RosProbe, isolate_ros
    isolate_ros()
    if args.role:
        return {'echo': role_echo, 'lockstep-plant': role_lockstep_plant,
                'realtime-plant': role_realtime_plant}[args.role](args)

    rt_seconds = args.realtime_seconds or (5.0 if args.quick else 60.0)
    ls_seconds = args.lockstep_seconds or (3.0 if args.quick else 10.0)
    repeats = args.repeats or (1 if args.quick else 2)
    robots = [r.strip() for r in args.robots.split(',') if r.strip()]
    log_dir = Path(os.environ.get('TMPDIR', '/tmp')) / f'bench_plant_{os.getpid()}'
    log_dir.mkdir(parents=True, exist_ok=True)
    res = {'benchmark': 'simulated plant', 'quick': args.quick, 'realtime_seconds': rt_seconds,
           'lockstep_seconds': ls_seconds, 'repeats': repeats, 'environment_start': environment(),
           'time': time.strftime('%Y-%m-%dT%H:%M:%S%z'),
           'targets': {'simulator_steps_per_s_panda_semi_implicit_euler': TARGET_STEPS,
                       'lockstep_ratio_to_bare_pair': TARGET_LOCKSTEP_RATIO,
                       'realtime_answered_share': 'no worse than the bare pair'},
           'simulator': {}, 'lockstep': {}, 'realtime': {}}

    print('1. pure simulator ...', flush=True)
    for robot in robots:
        res['simulator'][robot] = bench_simulator(robot, repeats=30 if args.quick else 150)

    from diagnostic_msgs.msg import DiagnosticArray
    probe = RosProbe('bench_plant')
    diags = probe.collect(DiagnosticArray, '/diagnostics')
    try:
        for robot in robots:
            n = len(HOME[robot])
            print(f'2. lock-step, {robot} ...', flush=True)
            runs = {'bare': [], 'plant_controller': [], 'plant_controller_no_terms': []}
            for _ in range(repeats):
                runs['bare'].append(bare_pair(probe, 'lockstep', n, ls_seconds, 1.0, log_dir))
                runs['plant_controller'].append(node_pair(probe, diags, robot, 'lockstep', ls_seconds, 1.0, log_dir))
                runs['plant_controller_no_terms'].append(
                    node_pair(probe, diags, robot, 'lockstep', ls_seconds, 1.0, log_dir, {'publish_terms': False}))
            r = {k: statistics.median(x['steps_per_s'] for x in v) for k, v in runs.items()}
            r['cpu_us_per_step'] = {k: [statistics.median(x['cpu_us_per_step'][i] for x in v) for i in range(2)]
                                    for k, v in runs.items()}
            r['ratio'] = r['plant_controller'] / r['bare']
            r['ratio_no_terms'] = r['plant_controller_no_terms'] / r['bare']
            r['runs'] = runs
            res['lockstep'][robot] = r
        for robot in robots:
            n = len(HOME[robot])
            print(f'3. real time, {robot}: bare pair {rt_seconds:g} s, then plant+controller {rt_seconds:g} s ...',
                  flush=True)
            bare = bare_pair(probe, 'realtime', n, rt_seconds, 2.0, log_dir)
            pair = node_pair(probe, diags, robot, 'realtime', rt_seconds, 2.0, log_dir)
            res['realtime'][robot] = {'bare': bare, 'plant_controller': pair,
                                      'share_difference': pair['answered_share'] - bare['answered_share']}
    finally:
        probe.close()

    res['environment_end'] = environment()
    print()
    print(table(res))
    env0, env1 = res['environment_start'], res['environment_end']
    print(f'\nPython {env0["python"]}, Pinocchio {env0["pinocchio"]}, {env0["cpus"]} CPUs; load average at the '
          f'start {env0["loadavg"]}, at the end {env1["loadavg"]}')
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(res, indent=2) + '\n')
    print(f'wrote {args.json}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
