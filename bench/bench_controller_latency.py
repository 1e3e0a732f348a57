#!/usr/bin/env python3
"""Round trip joint_states → effort_commands through the torque_controller process, side by side
with a bare rclpy echo node, same QoS, same machine, same run.

Six processes run at the same time, each in its own namespace:
* ``/ctl``: the ``torque_controller`` console script on the Franka Panda (URDF from
  example-robot-data, the 7 arm joints), ``computed_torque``, default parameters otherwise
  (controller_state and controller_terms are published after every command, diagnostics at 1 Hz)
  except ``state_timeout: 0`` (the pinger leaves each target alone while it pings the other);
  ``/ctl_rclpy``: the same with ``state_decoder: rclpy`` (every joint_states read by rclpy's
  ``deserialize_message`` instead of by its byte layout): what the layout decoder buys;
* ``/echo``: a bare rclpy node (this file with ``--echo``): subscribes ``joint_states``
  (sensor_msgs/JointState), publishes its positions as ``effort_commands``
  (std_msgs/Float64MultiArray), spun by ``rclpy.spin``: the issue's reference;
* ``/events``: the same bare echo on rclpy's ``EventsExecutor``, driven as every node of the
  package is (:func:`robot_dynamics.ros.spin.spin`: ``spin_once`` in a loop);
* ``/lean``: the floor (this file with ``--lean-echo``): the same echo with no executor at all
  (one wait set, the message taken and answered directly): the least any rclpy process can add,
  i.e. what the machine and DDS cost by themselves;
* ``/pyct``: the **Python floor** of a controller (this file with ``--python-floor``): the least
  computed torque a Python node can answer with, on the same executor as the controller: raw
  bytes read at their known offsets (:class:`~robot_dynamics.ros.raw.LayoutDecoder`), the same
  Panda model's RNEA for ``K_p (q_d − q) − K_d q̇``, saturation, the bytes of the answer patched
  (:class:`~robot_dynamics.ros.raw.SerializedTemplate`); no checks, no names, no side topics.
  It tells what the bars leave for any controller written in Python on this machine: the
  controller does all this target does and more, and a Python floor above 1.1 × the EventsExecutor echo
  means that bar is out of reach for Python code here, whatever the controller does.

The pinger (this process) publishes a 7-joint JointState (names, positions, velocities; stamped
with the wall clock) and waits for the Float64MultiArray that answers it, timing the round trip
with ``perf_counter_ns``; it waits on an rclpy wait set of its own and takes the answer directly
(rclpy's executor would add 0.1–0.2 ms of the pinger's own to every figure). Pings alternate
between the targets in blocks (``--block``), so bursts of load on the shared machine hit all
three alike; pings are paced (``--period-ms``, like a 1 kHz plant in lockstep: the next state is
sent no earlier than one period after the previous one). A ping without an answer within 100 ms counts as lost and the pinger drains late answers
before going on.

Before the round trips, the CPU cost of one callback of each node is measured in this process
(no transport): what the controller adds to the echo's work, independent of the load; back to
back (warm) and one call after each idle period (as in the loop: on a VM the second is several
times the first).

The bars: issue 4's, the controller's median round trip ≤ 1.3 × the echo's and its p99 ≤ 2 ms
(bare echo here ≈ 0.35 ms best-effort, see shared/notes/performance-anchors.md); issue 12's, the
controller's median ≤ 1.1 × the EventsExecutor echo's and ≤ 1.0 × the ``rclpy.spin`` echo's, its
p99 ≤ 1.2 × the floor's; beside them the Python floor's ratios and what ``state_decoder``
buys (doc/torque_controller.md, Performance). Runs each QoS
given (default: best_effort depth 1, then reliable depth 10) with fresh processes.
Writes bench/results/controller_latency.json and prints a table.

    python bench/bench_controller_latency.py [--pings 4000] [--warmup 300] [--block 20]
        [--period-ms 1.0] [--qos best_effort,reliable] [--json PATH]

The figures are a property of the machine as much as of the code: on a shared 2-core VM both
round trips grow with the load (read the load average printed with them), and the work the
controller does beyond the echo (checks, law, two more messages) costs more there too.
"""
from __future__ import annotations

import argparse
import gc
import json
import math
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))   # the source tree, when run from a checkout

from robot_dynamics.paths import example_robot_urdf  # noqa: E402
from robot_dynamics.testing import NodeProcess, isolate_ros  # noqa: E402

PANDA_JOINTS = [f'panda_joint{i}' for i in range(1, 8)]
MEDIAN_BAR = 1.3
P99_BAR_MS = 2.0
DEPTH = {'best_effort': 1, 'reliable': 10}
TARGETS = ('controller', 'echo', 'events_echo', 'floor', 'python_floor', 'controller_rclpy')
MEDIAN_BAR_EVENTS = 1.1     # controller median / bare EventsExecutor echo median (issue 12)
MEDIAN_BAR_SPIN = 1.0       # controller median / bare rclpy.spin echo median (issue 12)
P99_BAR_FLOOR = 1.2         # controller p99 / floor p99 (issue 12)


def panda_urdf() -> Path:
    try:
        return example_robot_urdf()
    except FileNotFoundError as exc:
        raise SystemExit(f'bench_controller_latency: {exc}')


# --- the bare echo node (run as its own process) -----------------------------------------------

def run_echo(reliability: str, depth: int, events: bool = False) -> int:
    """The bare echo, on ``rclpy.spin`` or (``events``) on rclpy's EventsExecutor driven as the
    nodes drive it (:func:`robot_dynamics.ros.spin.spin`)."""
    import rclpy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from robot_dynamics.ros.topics import qos_profile

    rclpy.init()
    node = rclpy.create_node('bare_echo')
    qos = qos_profile(reliability, depth)
    pub = node.create_publisher(Float64MultiArray, 'effort_commands', qos)
    out = Float64MultiArray()

    def echo(msg):
        out.data = msg.position
        pub.publish(out)

    node.create_subscription(JointState, 'joint_states', echo, qos)
    if events:
        from robot_dynamics.ros.spin import spin
        return serve(node, spin)
    return serve(node, rclpy.spin)


def serve(node, spin) -> int:
    """Spin ``node`` until Ctrl-C or shutdown, in the Jazzy form of ros2/examples' main()."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    try:
        spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def run_lean_echo(reliability: str, depth: int) -> int:
    """The floor: the least an rclpy process can do per message (its own wait set, the message
    taken and answered directly, no executor). Not a node design: a measure of the machine."""
    import gc

    import rclpy
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from robot_dynamics.ros.topics import qos_profile

    rclpy.init()
    node = rclpy.create_node('lean_echo')
    qos = qos_profile(reliability, depth)
    pub = node.create_publisher(Float64MultiArray, 'effort_commands', qos)
    sub = node.create_subscription(JointState, 'joint_states', lambda m: None, qos)
    out = Float64MultiArray()
    ws = _rclpy.WaitSet(1, 0, 0, 0, 0, 0, node.context.handle)
    gc.collect()
    gc.freeze()
    try:
        while rclpy.ok():
            ws.clear_entities()
            ws.add_subscription(sub.handle)
            ws.wait(100_000_000)
            with sub.handle:
                got = sub.handle.take_message(JointState, False)
            if got is not None:
                out.data = got[0].position
                pub.publish(out)
    except KeyboardInterrupt:
        pass
    except Exception:
        if rclpy.ok():
            raise
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def run_python_floor(reliability: str, depth: int) -> int:
    """The Python floor of a controller (see the module docstring): computed torque on the Panda
    from the raw bytes, on the executor every node of the package runs on."""
    import rclpy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from robot_dynamics.model import load_model
    from robot_dynamics.ros.raw import LayoutDecoder, SerializedTemplate
    from robot_dynamics.ros.spin import spin
    from robot_dynamics.ros.topics import qos_profile

    model = load_model(str(panda_urdf()), joints=PANDA_JOINTS)
    rnea = model.inverse_dynamics
    q_d = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
    kp, kd = 400.0, 40.0              # the controller's defaults for computed_torque
    hi = np.asarray(model.limits.effort, dtype=float)
    lo = -hi
    decoder = LayoutDecoder('sensor_msgs/msg/JointState', ('position', 'velocity'))
    template = SerializedTemplate(Float64MultiArray(), {'data': len(PANDA_JOINTS)}, stamp=False)
    out = template.arrays['data']

    rclpy.init()
    node = rclpy.create_node('python_floor')
    qos = qos_profile(reliability, depth)
    pub = node.create_publisher(Float64MultiArray, 'effort_commands', qos)

    def answer(buf):
        f = decoder.decode(buf)
        q, qd = f['position'], f['velocity']
        tau = rnea(q, qd, kp * (q_d - q) - kd * qd)
        np.clip(tau, lo, hi, out=out)
        template.publish(pub)

    node.create_subscription(JointState, 'joint_states', answer, qos, raw=True)
    gc.collect()
    gc.freeze()
    return serve(node, spin)


# --- the pinger --------------------------------------------------------------------------------

class Target:
    def __init__(self, node, ns, qos):
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray
        self.ns = ns
        self.pub = node.create_publisher(JointState, f'{ns}/joint_states', qos)
        self.sub = node.create_subscription(Float64MultiArray, f'{ns}/effort_commands', lambda m: None, qos)
        self.rtt_ns = []
        self.lost = 0


class Receiver:
    """The pinger's receive side: one rclpy wait set on the answer subscriptions and /diagnostics,
    messages taken directly (rclpy's executor would add 0.1–0.2 ms of its own to every round trip
    it times, the same for both targets)."""

    def __init__(self, node, targets, diag_sub, diag_list):
        from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
        self.subs = [t.sub for t in targets] + [diag_sub]
        self.ws = _rclpy.WaitSet(len(self.subs), 0, 0, 0, 0, 0, node.context.handle)
        self.diag_sub, self.diag = diag_sub, diag_list

    def wait_answer(self, target, limit_ns):
        """perf_counter_ns when ``target``'s answer was taken, or None at ``limit_ns``."""
        ws, subs = self.ws, self.subs
        while True:
            left = limit_ns - time.perf_counter_ns()
            if left <= 0:
                return None
            ws.clear_entities()
            for s in subs:
                ws.add_subscription(s.handle)
            ws.wait(min(left, 50_000_000))
            ready = ws.get_ready_entities('subscription')
            got = None
            for s in subs:
                if s.handle.pointer in ready:
                    with s.handle:
                        m = s.handle.take_message(s.msg_type, False)
                    if m is None:
                        continue
                    if s is target.sub:
                        got = time.perf_counter_ns()
                    elif s is self.diag_sub:
                        self.diag.append(m[0])
            if got is not None:
                return got


def percentiles(rtt_ns) -> dict:
    a = np.asarray(rtt_ns, dtype=float) * 1e-6    # ms
    return {'n': int(a.size), 'median_ms': float(np.median(a)), 'mean_ms': float(a.mean()),
            'p90_ms': float(np.percentile(a, 90)), 'p99_ms': float(np.percentile(a, 99)),
            'p99_9_ms': float(np.percentile(a, 99.9)), 'max_ms': float(a.max()), 'min_ms': float(a.min())}


def run_pair(reliability, args, log_dir):
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState

    from robot_dynamics.ros.topics import qos_profile

    depth = DEPTH[reliability]
    qos = qos_profile(reliability, depth)
    def controller(ns, decoder):
        return NodeProcess('torque_controller', log_dir=log_dir, remaps={'__ns': ns}, params={
            'model': str(panda_urdf()), 'joints': PANDA_JOINTS, 'control_law': 'computed_torque',
            # the pinger leaves a target alone while it pings the other one: no stale-state stops
            'state_timeout': 0.0, 'state_decoder': decoder,
            'state_qos_reliability': reliability, 'state_qos_depth': depth,
            'command_qos_reliability': reliability, 'command_qos_depth': depth})

    ctl = controller('/ctl', 'layout')
    ctl_rclpy = controller('/ctl_rclpy', 'rclpy')
    import subprocess
    helpers, logs = [], []
    for role, ns in (('--echo', '/echo'), ('--events-echo', '/events'), ('--lean-echo', '/lean'),
                     ('--python-floor', '/pyct')):
        logs.append(open(Path(log_dir) / f'{role[2:]}_{reliability}.log', 'wb'))
        helpers.append(subprocess.Popen([sys.executable, str(Path(__file__).resolve()), role, '--reliability',
                                         reliability, '--depth', str(depth), '--ros-args', '-r', f'__ns:={ns}'],
                                        stdout=logs[-1], stderr=subprocess.STDOUT, start_new_session=True))
    node = rclpy.create_node(f'latency_pinger_{reliability}')
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    diag = []
    diag_sub = node.create_subscription(DiagnosticArray, '/diagnostics', diag.append, 10)
    targets = {'controller': Target(node, '/ctl', qos), 'echo': Target(node, '/echo', qos),
               'events_echo': Target(node, '/events', qos), 'floor': Target(node, '/lean', qos),
               'python_floor': Target(node, '/pyct', qos), 'controller_rclpy': Target(node, '/ctl_rclpy', qos)}
    rx = Receiver(node, targets.values(), diag_sub, diag)
    try:
        deadline = time.monotonic() + 60
        while not all(t.pub.get_subscription_count() and t.sub.get_publisher_count() for t in targets.values()):
            if time.monotonic() > deadline or ctl.returncode is not None or ctl_rclpy.returncode is not None \
                    or any(h.poll() is not None for h in helpers):
                raise SystemExit(f'bench: the nodes did not come up:\n{ctl.output()}')
            ex.spin_once(timeout_sec=0.05)
        msg = JointState()
        msg.name = list(PANDA_JOINTS)
        q0 = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
        period_ns = int(args.period_ms * 1e6)
        order = []
        total = args.warmup + args.pings
        k = 0
        while k < total:
            for name in TARGETS:
                for i in range(args.block):
                    order.append((name, k + i))
            k += args.block
        last_pub = 0
        gc.collect()
        gc.freeze()      # the pinger's own heap out of the collector's full passes while it times
        for name, seq in order:
            t = targets[name]
            q = q0 + 1e-6 * (seq % 1000)
            msg.position = q.tolist()
            msg.velocity = [0.0] * 7
            wait = last_pub + period_ns - time.perf_counter_ns()
            if wait > 0:
                time.sleep(wait * 1e-9)
            now = time.time_ns()
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(now, 1_000_000_000)
            t0 = time.perf_counter_ns()
            t.pub.publish(msg)
            last_pub = t0
            got = rx.wait_answer(t, t0 + 100_000_000)
            if got is None:
                t.lost += 1
                rx.wait_answer(t, time.perf_counter_ns() + 200_000_000)    # drain a late answer
                continue
            if seq >= args.warmup:
                t.rtt_ns.append(got - t0)
        # the controller's own view of its callback: its /diagnostics reports during the run
        own = {}
        for arr in diag:
            for s in arr.status:
                if s.name == '/ctl/torque_controller: control loop':
                    v = {kv.key: kv.value for kv in s.values}
                    if v.get('compute_time_median_us', 'nan') != 'nan':
                        for key, val in v.items():
                            if key.startswith(('compute_time', 'callback_time', 'latency')):
                                own.setdefault(key, []).append(float(val))
        own = {k: float(np.median(v)) for k, v in own.items()}
    finally:
        node.destroy_node()
        ctl.stop()
        ctl_rclpy.stop()
        for h in helpers:
            try:
                os.killpg(h.pid, 2)
                h.wait(10)
            except Exception:
                h.kill()
        for f in logs:
            f.close()
    res = {name: dict(percentiles(t.rtt_ns), lost=t.lost) for name, t in targets.items()}
    c, e = res['controller'], res['echo']
    res['ratio_median'] = c['median_ms'] / e['median_ms']
    res['ratio_p99'] = c['p99_ms'] / e['p99_ms']
    res['bar_median_ok'] = res['ratio_median'] <= MEDIAN_BAR
    res['bar_p99_ok'] = c['p99_ms'] <= P99_BAR_MS
    ev, fl = res['events_echo'], res['floor']
    res['ratio_median_events'] = c['median_ms'] / ev['median_ms']
    res['ratio_p99_floor'] = c['p99_ms'] / fl['p99_ms']
    res['bar_median_events_ok'] = res['ratio_median_events'] <= MEDIAN_BAR_EVENTS
    res['bar_median_spin_ok'] = res['ratio_median'] <= MEDIAN_BAR_SPIN
    res['bar_p99_floor_ok'] = res['ratio_p99_floor'] <= P99_BAR_FLOOR
    py = res['python_floor']
    res['python_floor_ratio_median_events'] = py['median_ms'] / ev['median_ms']
    res['python_floor_ratio_p99_floor'] = py['p99_ms'] / fl['p99_ms']
    res['controller_over_python_floor_median'] = c['median_ms'] / py['median_ms']
    cr = res['controller_rclpy']
    # what reading joint_states by its layout buys, as a share of the rclpy-read controller's round trip
    res['layout_decoder_gain_median'] = 1.0 - c['median_ms'] / cr['median_ms']
    res['controller_self_report'] = own   # medians over its 1 s reports
    res['qos'] = {'reliability': reliability, 'depth': depth}
    return res


def callback_cost(args) -> dict:
    """CPU time of one joint_states callback, in this process, without DDS transport: the
    controller's (built with make_node on a private context, no subscribers on its outputs)
    next to the bare echo's, both from the same serialized message (the echo's time includes
    rclpy's deserialization, which its executor does before the callback), interleaved in
    batches of 100;
    median over the batches of the thread's CPU time per call (robust to other processes)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.parameter import Parameter
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from robot_dynamics.nodes.torque_controller import make_node

    ctx = Context()
    rclpy.init(context=ctx)
    try:
        node = make_node(context=ctx, parameter_overrides=[
            Parameter('model', value=str(panda_urdf())), Parameter('joints', value=PANDA_JOINTS),
            Parameter('control_law', value='computed_torque'), Parameter('state_timeout', value=0.0)])
        ctl_cb = next(s.callback for s in node.subscriptions if s.topic_name.endswith('/joint_states'))
        echo_pub = node.create_publisher(Float64MultiArray, '/bench_echo_out', 1)
        out = Float64MultiArray()

        def echo_cb(msg):
            out.data = msg.position
            echo_pub.publish(out)

        m = JointState(name=list(PANDA_JOINTS), position=[0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785],
                       velocity=[0.0] * 7)
        raw = serialize_message(m)
        batch, rounds = 100, max(20, args.pings // 100)
        per = {'controller': [], 'echo': []}

        def echo_from_bytes(data):     # what rclpy does for the echo: deserialize, then its callback
            echo_cb(deserialize_message(data, JointState))

        for _ in range(rounds + 2):
            # both from the serialized message: the controller's subscription is raw (it reads
            # the bytes itself), the echo's gets rclpy's deserialized message
            for name, cb in (('controller', ctl_cb), ('echo', echo_from_bytes)):
                msgs = [bytes(raw) for _ in range(batch)]
                c0 = time.thread_time_ns()
                for msg in msgs:
                    cb(msg)
                per[name].append((time.thread_time_ns() - c0) / batch * 1e-3)
        # the same calls one at a time after an idle millisecond, as in a 1 kHz loop: on this VM
        # code that runs after the CPU went idle runs several times slower (cold caches, a vCPU
        # that was descheduled), which is what the round trips above pay on every message
        idle = {'controller': [], 'echo': []}
        for _ in range(max(100, args.pings // 20)):
            for name, cb in (('controller', ctl_cb), ('echo', echo_from_bytes)):
                msg = bytes(raw)
                time.sleep(args.period_ms * 1e-3)
                c0 = time.thread_time_ns()
                cb(msg)
                idle[name].append((time.thread_time_ns() - c0) * 1e-3)
        # the node's own split of its callback: up to the publication of effort_commands
        loop = next(st for st in node.diagnostics().status if st.name.endswith(': control loop'))
        own = {kv.key: kv.value for kv in loop.values}
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
    res = {name: {'median_us': float(np.median(v[2:])), 'p10_us': float(np.percentile(v[2:], 10)),
                  'p90_us': float(np.percentile(v[2:], 90))} for name, v in per.items()}
    res['extra_us'] = res['controller']['median_us'] - res['echo']['median_us']
    res['after_idle'] = {name: {'median_us': float(np.median(v[10:])), 'p90_us': float(np.percentile(v[10:], 90))}
                         for name, v in idle.items()}
    res['controller_before_publish_wall_us'] = float(own['compute_time_median_us'])
    return res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    ap.add_argument('--echo', action='store_true', help='run as the bare echo node (internal)')
    ap.add_argument('--lean-echo', action='store_true', help='run as the floor echo (internal)')
    ap.add_argument('--events-echo', action='store_true', help='run as the EventsExecutor echo (internal)')
    ap.add_argument('--python-floor', action='store_true', help='run as the Python floor of a controller (internal)')
    ap.add_argument('--reliability', default='best_effort')
    ap.add_argument('--depth', type=int, default=1)
    ap.add_argument('--pings', type=int, default=4000, help='measured round trips per target and QoS')
    ap.add_argument('--warmup', type=int, default=300, help='unmeasured round trips per target first')
    ap.add_argument('--block', type=int, default=20, help='consecutive pings to one target')
    ap.add_argument('--period-ms', type=float, default=1.0, help='minimum time between two pings (ms)')
    ap.add_argument('--qos', default='best_effort,reliable', help='comma-separated: best_effort, reliable')
    ap.add_argument('--json', default=str(HERE / 'results' / 'controller_latency.json'))
    argv = list(sys.argv[1:] if argv is None else argv)
    own = argv[:argv.index('--ros-args')] if '--ros-args' in argv else argv
    args = ap.parse_args(own)
    if args.echo:
        return run_echo(args.reliability, args.depth)
    if args.events_echo:
        return run_echo(args.reliability, args.depth, events=True)
    if args.python_floor:
        return run_python_floor(args.reliability, args.depth)
    if args.lean_echo:
        return run_lean_echo(args.reliability, args.depth)

    isolate_ros()
    import tempfile

    import rclpy
    rclpy.init()
    log_dir = tempfile.mkdtemp(prefix='bench_ctl_')
    results = {'machine': {'cpus': os.cpu_count(), 'python': platform.python_version(),
                           'numpy': np.__version__,
                           'loadavg_before': os.getloadavg()},
               'settings': {'pings': args.pings, 'warmup': args.warmup, 'block': args.block,
                            'period_ms': args.period_ms, 'model': 'panda (7 arm joints)',
                            'law': 'computed_torque'},
               'bars': {'median_ratio_max': MEDIAN_BAR, 'p99_max_ms': P99_BAR_MS,
                        'median_ratio_events_max': MEDIAN_BAR_EVENTS, 'median_ratio_spin_max': MEDIAN_BAR_SPIN,
                        'p99_ratio_floor_max': P99_BAR_FLOOR}, 'runs': {}}
    print('callback CPU cost in-process ...', flush=True)
    results['callback_cpu'] = callback_cost(args)
    try:
        for rel in [q.strip() for q in args.qos.split(',') if q.strip()]:
            if rel not in DEPTH:
                raise SystemExit(f'--qos: unknown reliability {rel!r}; use best_effort, reliable')
            print(f'running {rel} (depth {DEPTH[rel]}): {args.pings} pings per target ...', flush=True)
            results['runs'][rel] = run_pair(rel, args, log_dir)
    finally:
        rclpy.try_shutdown()
    results['machine']['loadavg_after'] = os.getloadavg()
    results['logs'] = log_dir

    print()
    print(f'Round trip joint_states -> effort_commands, Panda computed_torque, {args.pings} pings per target, '
          f'paced at >= {args.period_ms} ms, load avg {results["machine"]["loadavg_before"][0]:.2f} '
          f'-> {results["machine"]["loadavg_after"][0]:.2f} on {os.cpu_count()} CPUs')
    print(f'{"qos":<12} {"target":<11} {"min":>7} {"median":>8} {"p90":>8} {"p99":>8} {"p99.9":>8} {"max":>8} '
          f'{"lost":>5}  (ms)')
    for rel, r in results['runs'].items():
        for name in ('floor', 'echo', 'events_echo', 'python_floor', 'controller', 'controller_rclpy'):
            s = r[name]
            print(f'{rel:<12} {name:<11} {s["min_ms"]:7.3f} {s["median_ms"]:8.3f} {s["p90_ms"]:8.3f} {s["p99_ms"]:8.3f} '
                  f'{s["p99_9_ms"]:8.3f} {s["max_ms"]:8.2f} {s["lost"]:5d}')
        ok_m = 'ok' if r['bar_median_ok'] else 'MISSED'
        ok_p = 'ok' if r['bar_p99_ok'] else 'MISSED'
        print(f'{"":<12} median ratio controller/echo {r["ratio_median"]:.3f} (bar <= {MEDIAN_BAR}: {ok_m}); '
              f'controller p99 {r["controller"]["p99_ms"]:.3f} ms (bar <= {P99_BAR_MS} ms: {ok_p})')
        print(f'{"":<12} issue 12: controller/events_echo median {r["ratio_median_events"]:.3f} '
              f'(<= {MEDIAN_BAR_EVENTS}: {"ok" if r["bar_median_events_ok"] else "MISSED"}), '
              f'controller/echo median {r["ratio_median"]:.3f} '
              f'(<= {MEDIAN_BAR_SPIN}: {"ok" if r["bar_median_spin_ok"] else "MISSED"}), '
              f'controller/floor p99 {r["ratio_p99_floor"]:.3f} '
              f'(<= {P99_BAR_FLOOR}: {"ok" if r["bar_p99_floor_ok"] else "MISSED"})')
        print(f'{"":<12} Python floor of a controller / events_echo median '
              f'{r["python_floor_ratio_median_events"]:.3f}, its p99 / floor p99 {r["python_floor_ratio_p99_floor"]:.3f} '
              f'(a bar below these is out of reach for Python code here); controller / Python floor median '
              f'{r["controller_over_python_floor_median"]:.3f}')
        print(f'{"":<12} state_decoder layout vs rclpy: the median round trip {100 * r["layout_decoder_gain_median"]:.1f} % '
              f'shorter (issue 12 keeps the layout decoder on the live path only above 5 %)')
        sr = r['controller_self_report']
        if sr:
            print(f'{"":<12} controller self-report (its diagnostics): receipt -> publish median '
                  f'{sr.get("compute_time_median_us", math.nan):.1f} us, whole callback median '
                  f'{sr.get("callback_time_median_us", math.nan):.1f} us')
    cc = results['callback_cpu']
    print(f'joint_states callback from the serialized message, CPU time per call in-process (no transport, '
          f'median of batches): '
          f'controller {cc["controller"]["median_us"]:.1f} us, bare echo {cc["echo"]["median_us"]:.1f} us '
          f'(extra work {cc["extra_us"]:.1f} us; of the controller\'s, {cc["controller_before_publish_wall_us"]:.1f} us '
          f'before effort_commands is published, wall time)')
    ai = cc['after_idle']
    print(f'the same calls one at a time, each after {args.period_ms:g} ms idle (as in a 1 kHz loop): controller '
          f'{ai["controller"]["median_us"]:.1f} us, bare echo {ai["echo"]["median_us"]:.1f} us of CPU (median)')
    out = Path(args.json)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=2))
    print(f'\nwrote {out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
