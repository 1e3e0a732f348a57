#!/usr/bin/env python3
"""Bag benchmark: the recorder under three 1 kHz topics, and the analysis of a 10-minute run.

1. **Recorder keeps up.** The ``mcap_recorder`` console script records ``joint_states``,
   ``controller_state`` (sensor_msgs/JointState, 7 joints, position/velocity/effort filled) and
   ``effort_commands`` (std_msgs/Float64MultiArray, 7 values), each published at 1 kHz for 60 s by
   its own process (this file with ``--publisher``), reliable QoS depth 10 (the package's
   default). A publisher sends message k at t0 + k/rate (late ones at once, so a VM stall makes a
   burst and exactly rate × seconds messages go out), then waits until the recorder acknowledged
   everything. The bag is then closed with SIGINT and read back: recorded vs sent per topic,
   every sequence value present once. Also the recorder's CPU time.
2. **A 10-minute 1 kHz bag, analysed whole.** A pure simulation of the Franka Panda (7 arm joints,
   URDF from example-robot-data; semi-implicit Euler at 1 kHz of ``RobotModel.forward_dynamics``,
   PD + gravity compensation with the URDF's effort limits, a reference of steps and sines) gives
   600 000 states; receive times are synthesised (state: stamp + 40-120 µs; answer: + a lognormal
   latency, median 0.35 ms, 0.5 % slow outliers). ``robot_dynamics.analysis.write_run_bag`` writes
   joint_states, controller_state and effort_commands (1.8 M messages, zstd) with the package's
   BagWriter; ``analyze_bag`` then reads and analyses the whole bag and writes the report (plots,
   CSV). Bars: analysis ≤ 30 s; model-residual recomputation (q̈, batch inverse dynamics,
   friction, statistics) ≥ 0.5 M samples/s.
   Side by side, for scale: rclpy ``deserialize_message`` of 20 000 of the JointStates.

Writes bench/results/bag.json and prints a table.

    python bench/bench_bag.py [--seconds 60] [--rate 1000] [--minutes 10] [--skip-record]
        [--skip-analysis] [--keep DIR] [--json PATH]
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))   # the source tree, when run from a checkout

from robot_dynamics.paths import example_robot_urdf  # noqa: E402
from robot_dynamics.testing import NodeProcess, isolate_ros  # noqa: E402

PANDA_JOINTS = [f'panda_joint{i}' for i in range(1, 8)]
TOPICS = {'joint_states': 'state', 'controller_state': 'state', 'effort_commands': 'command'}
ANALYSIS_BAR_S = 30.0
RESIDUAL_BAR = 0.5e6
EPOCH = 1_750_000_000_000_000_000


def panda_urdf() -> Path:
    try:
        return example_robot_urdf()
    except FileNotFoundError as exc:
        raise SystemExit(f'bench_bag: {exc}')


# --- a publisher process ------------------------------------------------------------------------

def run_publisher(topic, kind, rate, seconds, depth=10, catch_up=False, ticks_file=None) -> int:
    import rclpy
    from rclpy.duration import Duration
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from robot_dynamics.ros.topics import qos_profile
    rclpy.init()
    node = rclpy.create_node(f'pub_{topic}')
    if kind == 'state':
        pub = node.create_publisher(JointState, topic, qos_profile('reliable', depth))
        msg = JointState(name=PANDA_JOINTS, position=[0.1] * 7, velocity=[0.2] * 7, effort=[0.3] * 7)
    else:
        pub = node.create_publisher(Float64MultiArray, topic, qos_profile('reliable', depth))
        msg = Float64MultiArray(data=[0.5] * 7)
    deadline = time.monotonic() + 60
    while pub.get_subscription_count() < 1:
        if time.monotonic() > deadline:
            print(json.dumps({'topic': topic, 'error': 'no subscriber after 60 s'}), flush=True)
            return 1
        time.sleep(0.01)
    n = int(rate * seconds)
    t0 = time.monotonic() + 0.2
    late_max = 0.0
    sent, skipped, k = [], 0, 0
    while k < n:
        target = t0 + k / rate
        now = time.monotonic()
        if target > now:
            time.sleep(target - now)
        else:
            late_max = max(late_max, now - target)
            behind = int((now - target) * rate)
            if behind >= 1 and not catch_up:      # like a timer: ticks lost to a stall are skipped
                skipped += min(behind, n - k)
                k += behind
                continue
        sent.append(k)
        if kind == 'state':
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(k * 1_000_000, 10**9)
            msg.position[0] = float(k)
        else:
            msg.data[0] = float(k)
        pub.publish(msg)
        k += 1
    took = time.monotonic() - t0
    acked = pub.wait_for_all_acked(Duration(seconds=30))
    if ticks_file:
        np.save(ticks_file, np.array(sent, dtype=np.int64))
    print(json.dumps({'topic': topic, 'sent': len(sent), 'skipped': skipped, 'seconds': took,
                      'late_max_ms': late_max * 1e3, 'acked': bool(acked)}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def cpu_seconds(pid) -> float:
    try:
        fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')
    except (OSError, IndexError):
        return float('nan')


def readable(path) -> int:
    from robot_dynamics.bag.reader import open_bag
    try:
        with open_bag(path, validate_crcs=False) as b:
            return b.message_count
    except Exception:
        return 0


def bench_recorder(work: Path, rate: float, seconds: float, depth: int = 10, catch_up: bool = False) -> dict:
    env = isolate_ros()
    out = work / 'recorded'
    rec = NodeProcess('mcap_recorder', args=['-o', str(out), *TOPICS], log_dir=work)
    extra = ['--pub-depth', str(depth)] + (['--catch-up'] if catch_up else [])
    pubs = [subprocess.Popen([sys.executable, __file__, '--publisher', topic, kind, str(rate), str(seconds),
                              '--ticks', str(work / f'{topic}.npy'), *extra],
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=dict(env), text=True,
                             start_new_session=True) for topic, kind in TOPICS.items()]
    deadline = time.monotonic() + 120        # the recorder's CPU is counted from its last subscription on
    while time.monotonic() < deadline and rec.output().count('recording /') < len(TOPICS):
        time.sleep(0.05)
    cpu0 = cpu_seconds(rec.proc.pid)
    t0 = time.monotonic()
    reports = []
    for p in pubs:
        text, _ = p.communicate(timeout=seconds + 180)
        line = [x for x in text.splitlines() if x.startswith('{')]
        reports.append(json.loads(line[-1]) if line else {'error': text[-500:]})
    wall = time.monotonic() - t0
    expected = sum(r.get('sent', 0) for r in reports)
    last, still = -1, time.monotonic()
    while time.monotonic() - still < 5 and time.monotonic() - t0 < seconds + 240:
        n = readable(out)
        if n >= expected:
            break
        if n != last:
            last, still = n, time.monotonic()
        time.sleep(0.5)
    cpu = cpu_seconds(rec.proc.pid) - cpu0
    received = sum(readable(out) for _ in [0])
    rc = rec.stop(timeout=30)
    from robot_dynamics.bag.reader import open_bag
    per_topic = {}
    with open_bag(out) as bag:
        cols = bag.read_columns(list(TOPICS))
        for topic, kind in TOPICS.items():
            c = cols['/' + topic]
            vals = c.column('position')[:, 0] if kind == 'state' else c.column('data')[:, 0]
            ticks = np.load(work / f'{topic}.npy') if (work / f'{topic}.npy').exists() else np.zeros(0, np.int64)
            got = np.unique(vals.astype(np.int64))
            missing = np.setdiff1d(ticks, got)
            gaps = np.split(missing, np.flatnonzero(np.diff(missing) > 1) + 1) if missing.size else []
            per_topic[topic] = {'sent': int(ticks.size), 'recorded': len(c), 'distinct': int(got.size),
                                'missing': int(missing.size), 'unexpected': int(np.setdiff1d(got, ticks).size),
                                'longest_gap': int(max((g.size for g in gaps), default=0)),
                                'publisher': next((r for r in reports if r.get('topic') == topic), {})}
        closed = bag.closed
    log = (work / 'mcap_recorder.log').read_text(errors='replace')
    return {'rate_hz': rate, 'seconds': seconds, 'publisher_depth': depth, 'catch_up': catch_up,
            'recorder_summary': next((x for x in log.splitlines() if 'wrote' in x), ''),
            'publish_wall_s': wall, 'recorder_exit': rc, 'closed': closed,
            'recorder_cpu_s': cpu, 'recorder_cpu_share': cpu / wall if wall else None,
            'recorder_cpu_us_per_message': cpu / received * 1e6 if received else None, 'topics': per_topic,
            'lost': int(sum(t['missing'] for t in per_topic.values())),
            'bag_bytes': sum(p.stat().st_size for p in out.glob('*.mcap'))}


# --- the 10-minute run --------------------------------------------------------------------------

def simulate(model, n, dt=1e-3, seed=3):
    """PD + gravity compensation on the Panda, semi-implicit Euler; (t, q_d, qd_d, q, qd, tau_applied, tau_cmd)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * dt
    dof = model.dof
    home = np.array([0.0, -0.4, 0.0, -2.0, 0.0, 1.6, 0.8])
    amp = 0.25 * rng.uniform(0.5, 1.0, dof)
    freq = rng.uniform(0.1, 0.4, dof)
    steps = 0.15 * np.where((np.floor(t / 10.0) % 2)[:, None] == 1, 1.0, 0.0) * rng.choice([-1, 1], dof)
    moving = np.floor(t / 5.0) % 2 == 0          # sines for 5 s, then steps held for 5 s
    q_d = home + np.where(moving[:, None], amp * np.sin(2 * np.pi * freq * t[:, None]), steps)
    qd_d = np.where(moving[:, None], amp * 2 * np.pi * freq * np.cos(2 * np.pi * freq * t[:, None]), 0.0)
    kp = np.array([600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0])
    kd = np.array([50.0, 50.0, 50.0, 50.0, 20.0, 10.0, 4.0])
    lim = model.limits.effort
    q = np.empty((n, dof))
    qd = np.empty((n, dof))
    tau = np.empty((n, dof))
    cmd = np.empty((n, dof))
    x, v, applied = q_d[0].copy(), np.zeros(dof), np.zeros(dof)
    g = model.gravity_torque
    fd = model.forward_dynamics
    for k in range(n):
        q[k], qd[k], tau[k] = x, v, applied
        u = np.clip(kp * (q_d[k] - x) + kd * (qd_d[k] - v) + g(x), -lim, lim)
        cmd[k] = u
        v = v + dt * fd(x, v, u)
        x = x + dt * v
        applied = u
    return t, q_d, qd_d, q, qd, tau, cmd


def bench_analysis(work: Path, minutes: float) -> dict:
    from robot_dynamics import load_model
    from robot_dynamics.analysis import analyze_bag, write_run_bag
    from robot_dynamics.bag.reader import open_bag
    urdf = panda_urdf()
    model = load_model(str(urdf), joints=PANDA_JOINTS)
    n = int(minutes * 60 * 1000)
    t0 = time.perf_counter()
    t, q_d, qd_d, q, qd, tau, cmd = simulate(model, n)
    sim_s = time.perf_counter() - t0
    if not np.isfinite(q).all():
        raise SystemExit('bench_bag: the simulation diverged')
    rng = np.random.default_rng(11)
    stamp = np.arange(n, dtype=np.int64) * 1_000_000
    js_log = EPOCH + stamp + rng.integers(40_000, 120_000, n)
    lat = np.exp(rng.normal(np.log(350e3), 0.25, n))
    slow = rng.random(n) < 0.005
    lat[slow] = rng.uniform(1e6, 3e6, slow.sum())
    cs_log = js_log + lat.astype(np.int64)
    bag = work / 'run10min'
    t0 = time.perf_counter()
    written = write_run_bag(bag, joints=PANDA_JOINTS, stamp_ns=stamp, q=q, qd=qd, tau=tau, log_ns=js_log,
                            q_d=q_d, qd_d=qd_d, tau_cmd=cmd, cs_log_ns=cs_log, model=str(urdf),
                            model_joints=PANDA_JOINTS)
    write_s = time.perf_counter() - t0
    # for scale: the raw columns alone, and rclpy's deserialiser on 20 000 JointStates
    with open_bag(bag) as b:
        t0 = time.perf_counter()
        b.read_columns(['joint_states', 'controller_state', 'effort_commands'])
        columns_s = time.perf_counter() - t0
        from rclpy.serialization import deserialize_message
        from sensor_msgs.msg import JointState
        sample = [m.data for _k, m in zip(range(20000), b.messages('joint_states', order='file'))]
        t0 = time.perf_counter()
        for d in sample:
            deserialize_message(d, JointState)
        rclpy_rate = len(sample) / (time.perf_counter() - t0)
    report = work / 'report'
    t0, c0 = time.perf_counter(), time.process_time()
    summary = analyze_bag(bag, out_dir=report)
    analysis_s, analysis_cpu = time.perf_counter() - t0, time.process_time() - c0
    f = summary.figures
    res = f['residual']
    return {'states': n, 'messages': written.message_count, 'bag_bytes': written.mcap_path.stat().st_size,
            'simulate_s': sim_s, 'write_s': write_s, 'write_rate': written.message_count / write_s,
            'columns_only_s': columns_s, 'columns_rate': written.message_count / columns_s,
            'rclpy_deserialize_rate': rclpy_rate, 'analysis_s': analysis_s, 'timing': f['timing'],
            'residual_rate': res['inverse_dynamics_rate'], 'residual_seconds': res['inverse_dynamics_seconds'],
            'residual_total_rate': n / res['seconds'], 'residual_total_seconds': res['seconds'],
            'analysis_cpu_s': analysis_cpu,
            'figures': {'tracking_rms': f['tracking']['overall_rms'], 'latency_p50_ms': f['latency']['p50_ms'],
                        'latency_p99_ms': f['latency']['p99_ms'], 'saturation_any': (f['saturation'] or {}).get('any'),
                        'residual_relative_rms': res['overall_relative_rms'], 'mass_scale': res['mass_scale'],
                        'steps': len(f['steps']), 'effort_lag': res['effort_lag']},
            'report': str(report)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--publisher', nargs=4, metavar=('TOPIC', 'KIND', 'RATE', 'SECONDS'), help=argparse.SUPPRESS)
    p.add_argument('--seconds', type=float, default=60.0, help='recording time (default 60)')
    p.add_argument('--rate', type=float, default=1000.0, help='publishing rate per topic, Hz (default 1000)')
    p.add_argument('--minutes', type=float, default=10.0, help='length of the analysed run (default 10)')
    p.add_argument('--pub-depth', type=int, default=10, help='publishers\' keep-last depth (default 10)')
    p.add_argument('--catch-up', action='store_true',
                   help='publishers send the ticks a stall delayed in a burst (default: skip them, like a timer)')
    p.add_argument('--ticks', help=argparse.SUPPRESS)
    p.add_argument('--skip-record', action='store_true')
    p.add_argument('--skip-analysis', action='store_true')
    p.add_argument('--keep', help='keep the bags and the report in this folder')
    p.add_argument('--json', default=str(HERE / 'results' / 'bag.json'))
    args = p.parse_args(argv)
    if args.publisher:
        topic, kind, rate, seconds = args.publisher
        return run_publisher(topic, kind, float(rate), float(seconds), args.pub_depth, args.catch_up, args.ticks)
    isolate_ros()
    work = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix='bench_bag_'))
    work.mkdir(parents=True, exist_ok=True)
    result = {'machine': platform.node(), 'python': platform.python_version(), 'cpus': os.cpu_count(),
              'load_before': os.getloadavg()}
    try:
        if not args.skip_record:
            print(f'recording {len(TOPICS)} topics at {args.rate:g} Hz for {args.seconds:g} s ...', flush=True)
            result['recorder'] = bench_recorder(work, args.rate, args.seconds, args.pub_depth, args.catch_up)
        if not args.skip_analysis:
            print(f'simulating, writing and analysing a {args.minutes:g}-minute run ...', flush=True)
            result['analysis'] = bench_analysis(work, args.minutes)
    finally:
        result['load_after'] = os.getloadavg()
        if not args.keep:
            shutil.rmtree(work, ignore_errors=True)
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(result, indent=2, default=float) + '\n')
    ok = True
    print()
    print(f'bench_bag on {result["machine"]} ({result["cpus"]} CPUs), load {result["load_before"][0]:.1f} -> '
          f'{result["load_after"][0]:.1f}')
    r = result.get('recorder')
    if r:
        print(f'recorder, {len(TOPICS)} topics x {r["rate_hz"]:g} Hz x {r["seconds"]:g} s (reliable, publisher '
              f'depth {r["publisher_depth"]}, {"bursts after stalls" if r["catch_up"] else "stalled ticks skipped"}):')
        for topic, v in r['topics'].items():
            pub = v['publisher']
            print(f'  {topic:18s} sent {v["sent"]:6d}  recorded {v["recorded"]:6d}  missing {v["missing"]:4d} '
                  f'(longest run {v["longest_gap"]})  publisher: {pub.get("skipped", 0)} ticks skipped, late max '
                  f'{pub.get("late_max_ms", float("nan")):.0f} ms, acked {pub.get("acked")}')
        print(f'  lost {r["lost"]}; recorder CPU while recording {r["recorder_cpu_s"]:.1f} s = '
              f'{100 * r["recorder_cpu_share"]:.0f} % of one core ({r["recorder_cpu_us_per_message"]:.0f} us a message); '
              f'bag {r["bag_bytes"] / 1e6:.1f} MB, closed {r["closed"]}')
        ok &= r['lost'] == 0 and r['closed']
    a = result.get('analysis')
    if a:
        tm = a['timing']
        print(f'analysis of {a["messages"]} messages ({a["states"]} states, {a["bag_bytes"] / 1e6:.0f} MB):')
        print(f'  simulate {a["simulate_s"]:.1f} s; write {a["write_s"]:.1f} s ({a["write_rate"] / 1e3:.0f} k msgs/s)')
        print(f'  analyze_bag {a["analysis_s"]:.1f} s  (bar {ANALYSIS_BAR_S:g} s): read+decode {tm["read_s"]:.1f} s, '
              f'figures+residual {tm["metrics_s"]:.1f} s, report {tm.get("report_s", 0):.1f} s')
        print(f'  columns alone {a["columns_only_s"]:.1f} s = {a["columns_rate"] / 1e3:.0f} k msgs/s; rclpy '
              f'deserialize_message {a["rclpy_deserialize_rate"] / 1e3:.0f} k msgs/s')
        print(f'  model residual recomputation (q̈, inverse dynamics, friction, statistics): '
              f'{a["residual_total_rate"] / 1e6:.2f} M samples/s (bar {RESIDUAL_BAR / 1e6:g} M/s); the batch '
              f'inverse dynamics alone {a["residual_rate"] / 1e6:.2f} M/s; analysis CPU {a["analysis_cpu_s"]:.1f} s')
        fg = a['figures']
        print(f'  figures: tracking RMS {fg["tracking_rms"]:.4g} rad, latency p50/p99 {fg["latency_p50_ms"]:.3g}/'
              f'{fg["latency_p99_ms"]:.3g} ms, {fg["steps"]} steps, residual {100 * fg["residual_relative_rms"]:.2g} % '
              f'of RMS(tau), mass scale {fg["mass_scale"]:.4f}, effort lag {fg["effort_lag"]}')
        ok &= a['analysis_s'] <= ANALYSIS_BAR_S and a['residual_total_rate'] >= RESIDUAL_BAR
    print(f'results: {args.json}')
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
