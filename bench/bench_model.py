#!/usr/bin/env python3
"""Per-call time of the model API next to the same raw Pinocchio call, Franka Panda (7 arm joints).

For each function the API call (input checks included) and its raw Pinocchio counterpart run in
the same process, interleaved: every repeat times a short batch of calls of each entry, in a
shuffled order, so a burst of load on the machine hits all entries alike. Reported: the median
per-call time over the repeats (µs), its spread (p10–p90 of the repeats) and the ratio API / raw.
The headline is the thread's CPU time (it stops while the thread is descheduled, so the other
processes of a shared 2-core machine do not inflate it); the wall-clock ratio is given beside it
and both are in the JSON.

Panda's URDF gives every joint a viscous damping of 0.003 N m s/rad, so inverse_dynamics adds
damping·q̇ to RNEA (and forward_dynamics subtracts it before ABA). The first raw reference is the
bare Pinocchio call; the second ("raw + damping") adds the same numpy operation, i.e. what a user
calling Pinocchio directly would have to write to get the same torque.

The issue's bar: API time ≤ 2 × raw Pinocchio (raw RNEA here ≈ 1.1 µs, see
shared/notes/performance-anchors.md).

Batches (second table): ``inverse_dynamics`` and ``gravity_torque`` of (N, n) arrays, N states of
a trajectory, in samples per second (wall clock), next to raw Pinocchio: a Python loop over
``pin.rnea`` / ``pin.computeGeneralizedGravity`` (what a user writes without the API) and the C++
batch ``pin.rneaInParallel`` on one thread. The API runs on ``model.batch_threads`` threads:
1 (the default) and 2 are reported. Bars: batch inverse dynamics ≥ 0.8 M samples/s, batch
gravity ≥ 1 M samples/s, on one thread, judged (like the per-call table) on the samples per
second of CPU time, which hold on a loaded machine; the wall-clock rate is beside it.
Interleaved repeats, median.

Writes bench/results/model.json and prints the tables.

    python bench/bench_model.py [--repeats 201] [--batch 300] [--json PATH]
    python bench/bench_model.py --batch-only [--samples 20000] [--batch-repeats 21]   # ~10 s idle
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import random
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

import robot_dynamics as rd
from robot_dynamics.paths import example_robot_urdf

HERE = Path(__file__).resolve().parent
BAR = 2.0
PANDA_JOINTS = [f'panda_joint{i}' for i in range(1, 8)]


def panda_urdf() -> Path:
    try:
        return example_robot_urdf()
    except FileNotFoundError as exc:
        raise SystemExit(f'bench_model: {exc}')


def time_batch(f, args, n) -> tuple[float, float]:
    """(wall, cpu) seconds per call of f(*args), over a batch of n calls. The CPU time of this
    thread does not advance while the thread is descheduled, so it is robust to the other
    processes of a shared machine; the wall time is what a caller waits."""
    c0 = time.thread_time()
    t0 = time.perf_counter()
    for _ in range(n):
        f(*args)
    t1 = time.perf_counter()
    c1 = time.thread_time()
    return (t1 - t0) / n, (c1 - c0) / n


def noop(*_args):
    return None


def build_entries(m):
    """[(function, label, callable, args)] for the API and its raw references."""
    model, data = m.model, m.data
    rng = np.random.default_rng(0)
    q = rng.uniform(m.limits.lower, m.limits.upper)
    qd = rng.uniform(-1.0, 1.0, m.dof)
    qdd = rng.uniform(-2.0, 2.0, m.dof)
    tau = m.inverse_dynamics(q, qd, qdd)
    damping = m.damping
    tool = m.frame_id(None)
    LWA = pin.LOCAL_WORLD_ALIGNED

    def rnea_damped(model, data, q, qd, qdd):
        t = pin.rnea(model, data, q, qd, qdd)
        t += damping * qd
        return t

    def aba_damped(model, data, q, qd, tau):
        return pin.aba(model, data, q, qd, tau - damping * qd)

    # the API results equal the references (the bench measures the same computation)
    assert np.allclose(m.inverse_dynamics(q, qd, qdd), rnea_damped(model, data, q, qd, qdd), atol=1e-12)
    assert np.allclose(m.forward_dynamics(q, qd, tau), aba_damped(model, data, q, qd, tau), atol=1e-9)
    assert np.allclose(m.mass_matrix(q), pin.crba(model, data, q), atol=1e-12)
    assert np.allclose(m.gravity_torque(q), pin.computeGeneralizedGravity(model, data, q), atol=1e-12)
    assert np.allclose(m.jacobian(q), pin.computeFrameJacobian(model, data, q, tool, LWA), atol=1e-12)

    # the same arm with its URDF joint damping set to zero: the API's own overhead, no extra physics
    pm0 = model.copy()
    pm0.damping[:] = 0.0
    m0 = rd.RobotModel(pm0, name='panda (damping 0)', link_names=m.link_names, tool_frame=m.tool_frame,
                       limits=m.limits)
    assert np.allclose(m0.inverse_dynamics(q, qd, qdd), pin.rnea(m0.model, m0.data, q, qd, qdd), atol=1e-12)

    return [
        ('inverse_dynamics', 'api', m.inverse_dynamics, (q, qd, qdd)),
        ('inverse_dyn. (damping 0)', 'api', m0.inverse_dynamics, (q, qd, qdd)),
        ('inverse_dyn. (damping 0)', 'raw', pin.rnea, (m0.model, m0.data, q, qd, qdd)),
        ('inverse_dynamics', 'raw', pin.rnea, (model, data, q, qd, qdd)),
        ('inverse_dynamics', 'raw+damping', rnea_damped, (model, data, q, qd, qdd)),
        ('mass_matrix', 'api', m.mass_matrix, (q,)),
        ('mass_matrix', 'raw', pin.crba, (model, data, q)),
        ('gravity_torque', 'api', m.gravity_torque, (q,)),
        ('gravity_torque', 'raw', pin.computeGeneralizedGravity, (model, data, q)),
        ('forward_dynamics', 'api', m.forward_dynamics, (q, qd, tau)),
        ('forward_dynamics', 'raw', pin.aba, (model, data, q, qd, tau)),
        ('forward_dynamics', 'raw+damping', aba_damped, (model, data, q, qd, tau)),
        ('nonlinear_effects', 'api', m.nonlinear_effects, (q, qd)),
        ('nonlinear_effects', 'raw', pin.nonLinearEffects, (model, data, q, qd)),
        ('jacobian', 'api', m.jacobian, (q,)),
        ('jacobian', 'raw', pin.computeFrameJacobian, (model, data, q, tool, LWA)),
        ('(empty call, 3 args)', 'harness', noop, (q, qd, qdd)),
    ]


def run(repeats: int, batch: int, seed: int = 1):
    m = rd.load_model(panda_urdf(), joints=PANDA_JOINTS)
    entries = build_entries(m)
    for _, _, f, args in entries:       # warm-up
        time_batch(f, args, batch // 4)
    wall = {(fn, label): [] for fn, label, _, _ in entries}
    cpu = {(fn, label): [] for fn, label, _, _ in entries}
    order = list(range(len(entries)))
    rnd = random.Random(seed)
    for _ in range(repeats):
        rnd.shuffle(order)
        for i in order:
            fn, label, f, args = entries[i]
            w, c = time_batch(f, args, batch)
            wall[(fn, label)].append(w * 1e6)
            cpu[(fn, label)].append(c * 1e6)
    return m, wall, cpu


BATCH_BARS = {'inverse_dynamics': 0.8e6, 'gravity_torque': 1.0e6}


def batch_entries(m, N, seed=2):
    """[(function, label, callable)] of the batch benchmark, each computing N samples."""
    rng = np.random.default_rng(seed)
    Q = rng.uniform(m.limits.lower, m.limits.upper, (N, m.dof))
    QD = rng.uniform(-1.0, 1.0, (N, m.dof))
    QDD = rng.uniform(-2.0, 2.0, (N, m.dof))
    model, data = m.model, m.data
    damping = m.damping
    one = m.copy()
    one.batch_threads = 1
    m = m.copy()
    m.batch_threads = 2
    pool = pin.ModelPool(model, 1)
    Qc, QDc, QDDc = (np.asfortranarray(x.T) for x in (Q, QD, QDD))
    out_c = np.empty((m.dof, N), order='F')

    def rnea_loop():
        out = np.empty((N, m.dof))
        for k in range(N):
            out[k] = pin.rnea(model, data, Q[k], QD[k], QDD[k])
        out += damping * QD
        return out

    def gravity_loop():
        out = np.empty((N, m.dof))
        for k in range(N):
            out[k] = pin.computeGeneralizedGravity(model, data, Q[k])
        return out

    def rnea_parallel():
        pin.rneaInParallel(1, pool, Qc, QDc, QDDc, out_c)
        return out_c.T + damping * QD

    # the batch results equal the one-sample results (the bench measures the same computation)
    assert np.allclose(m.inverse_dynamics(Q, QD, QDD), rnea_loop(), atol=1e-9)
    assert np.allclose(rnea_parallel(), rnea_loop(), atol=1e-9)
    assert np.allclose(m.gravity_torque(Q), gravity_loop(), atol=1e-9)
    assert np.allclose(one.gravity_torque(Q), gravity_loop(), atol=1e-9)
    return [
        ('inverse_dynamics', f'API, {m.batch_threads} threads', lambda: m.inverse_dynamics(Q, QD, QDD)),
        ('inverse_dynamics', 'API, 1 thread', lambda: one.inverse_dynamics(Q, QD, QDD)),
        ('inverse_dynamics', 'raw rneaInParallel, 1 thread', rnea_parallel),
        ('inverse_dynamics', 'raw Python loop of pin.rnea', rnea_loop),
        ('gravity_torque', f'API, {m.batch_threads} threads', lambda: m.gravity_torque(Q)),
        ('gravity_torque', 'API, 1 thread', lambda: one.gravity_torque(Q)),
        ('gravity_torque', 'raw Python loop of computeGeneralizedGravity', gravity_loop),
    ]


def run_batch(m, N, repeats, seed=3):
    entries = batch_entries(m, N)
    times = {(fn, label): [] for fn, label, _ in entries}
    cpu = {(fn, label): [] for fn, label, _ in entries}
    order = list(range(len(entries)))
    rnd = random.Random(seed)
    for _ in range(repeats):
        rnd.shuffle(order)
        for i in order:
            fn, label, f = entries[i]
            c0, t0 = time.process_time(), time.perf_counter()
            f()
            t1, c1 = time.perf_counter(), time.process_time()
            times[(fn, label)].append(t1 - t0)
            cpu[(fn, label)].append(c1 - c0)
    rows = []
    for (fn, label), ts in times.items():
        t = statistics.median(ts)
        rows.append({'function': fn, 'label': label, 'samples': N, 'median_s': t,
                     'samples_per_s': N / t, 'p10_samples_per_s': N / sorted(ts)[int(0.9 * (len(ts) - 1))],
                     'p90_samples_per_s': N / sorted(ts)[int(0.1 * (len(ts) - 1))],
                     'cpu_per_wall': statistics.median(cpu[(fn, label)]) / t,
                     'samples_per_cpu_s': N / max(statistics.median(cpu[(fn, label)]), 1e-9)})
    for r in rows:
        if r['label'] == 'API, 1 thread' and r['function'] in BATCH_BARS:
            r['bar_samples_per_s'] = BATCH_BARS[r['function']]
            # judged on CPU time, as the per-call table: the code's rate, not the machine's load
            r['meets_bar'] = r['samples_per_cpu_s'] >= BATCH_BARS[r['function']]
    return rows


def batch_table(rows, repeats) -> str:
    N = rows[0]['samples']
    lines = [f'Panda 7-DOF batches of N = {N} samples ((N, 7) arrays), wall clock, median of {repeats} '
             'interleaved repeats (p10–p90)', '',
             f'{"function":17} {"how":46} {"M samples/s":>12} {"p10–p90":>13} {"CPU/wall":>8} '
             f'{"M/CPU-s":>8} {"bar (CPU)":>10}']
    for r in rows:
        bar = (f'≥{r["bar_samples_per_s"] / 1e6:.1f} {"yes" if r["meets_bar"] else "NO"}'
               if 'meets_bar' in r else '')
        lines.append(f'{r["function"]:17} {r["label"]:46} {r["samples_per_s"] / 1e6:12.3f} '
                     f'{r["p10_samples_per_s"] / 1e6:6.2f}–{r["p90_samples_per_s"] / 1e6:<6.2f} '
                     f'{r["cpu_per_wall"]:8.2f} {r["samples_per_cpu_s"] / 1e6:8.3f} {bar:>10}')
    lines += ['', 'M/CPU-s: samples per second of process CPU time (all threads): the throughput of one '
                  'core, robust to the load of a shared machine;',
              'CPU/wall < threads means the process waited for a CPU']
    return '\n'.join(lines)


def stats(xs):
    xs = sorted(xs)
    k = len(xs)
    return {'median_us': statistics.median(xs), 'p10_us': xs[int(0.1 * (k - 1))],
            'p90_us': xs[int(0.9 * (k - 1))], 'min_us': xs[0], 'max_us': xs[-1]}


def summarise(wall, cpu):
    """Per function and label: CPU-time statistics (the headline) and wall-time statistics."""
    rows = {}
    for key in cpu:
        fn, label = key
        rows.setdefault(fn, {})[label] = dict(stats(cpu[key]), wall=stats(wall[key]))
    for fn, r in rows.items():
        if 'api' in r and 'raw' in r:
            r['ratio_api_raw'] = r['api']['median_us'] / r['raw']['median_us']
            r['ratio_api_raw_wall'] = r['api']['wall']['median_us'] / r['raw']['wall']['median_us']
            r['overhead_us'] = r['api']['median_us'] - r['raw']['median_us']
            if 'raw+damping' in r:
                r['ratio_api_raw_damping'] = r['api']['median_us'] / r['raw+damping']['median_us']
            # the bar is set for the three functions; the others are reported
            if fn in ('inverse_dynamics', 'mass_matrix', 'gravity_torque'):
                r['meets_bar'] = r['ratio_api_raw'] <= BAR
    return rows


def environment():
    keys = ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS', 'MKL_NUM_THREADS', 'PYTHONHASHSEED')
    try:
        load = os.getloadavg()
    except OSError:
        load = None
    return {'python': platform.python_version(), 'pinocchio': pin.__version__, 'numpy': np.__version__,
            'machine': platform.machine(), 'cpus': os.cpu_count(), 'loadavg': load,
            'env': {k: os.environ.get(k) for k in keys}}


def table(rows, repeats, batch) -> str:
    lines = [f'Panda 7-DOF, µs per call (thread CPU time): median of {repeats} interleaved repeats × '
             f'{batch} calls (p10–p90 in brackets); last column: the same ratio in wall time', '',
             f'{"function":22} {"API":>17} {"raw Pinocchio":>17} {"raw + damping":>17} {"API/raw":>8} '
             f'{"bar ≤2×":>8} {"wall":>6} {"API/(raw+damping)":>18}']

    def cell(r):
        return f'{r["median_us"]:6.2f} [{r["p10_us"]:.2f}–{r["p90_us"]:.2f}]' if r else ''

    for fn, r in rows.items():
        if fn.startswith('('):
            continue
        ratio = f'{r["ratio_api_raw"]:.2f}' if 'ratio_api_raw' in r else ''
        bar = {True: 'yes', False: 'NO'}.get(r.get('meets_bar'), '-')
        wall = f'{r["ratio_api_raw_wall"]:.2f}' if 'ratio_api_raw_wall' in r else ''
        damped = f'{r["ratio_api_raw_damping"]:.2f}' if 'ratio_api_raw_damping' in r else ''
        lines.append(f'{fn:22} {cell(r.get("api")):>17} {cell(r.get("raw")):>17} '
                     f'{cell(r.get("raw+damping")):>17} {ratio:>8} {bar:>8} {wall:>6} {damped:>18}')
    empty = rows.get('(empty call, 3 args)', {}).get('harness')
    if empty:
        lines += ['', f'timing harness (empty Python call with 3 arguments): {empty["median_us"]:.3f} µs/call, '
                      'included in every figure above']
    return '\n'.join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--repeats', type=int, default=201, help='interleaved repeats (default 201)')
    parser.add_argument('--batch', type=int, default=300, help='calls per timed batch (default 300)')
    parser.add_argument('--json', type=Path, default=HERE / 'results' / 'model.json',
                        help='where to write the results (default bench/results/model.json)')
    parser.add_argument('--batch-only', action='store_true',
                        help='only the batch table (about 10 s), not the per-call one')
    parser.add_argument('--samples', type=int, default=20000, help='samples per batch call (default 20000)')
    parser.add_argument('--batch-repeats', type=int, default=21,
                        help='repeats of the batch table (default 21)')
    args = parser.parse_args(argv)
    if args.repeats < 3 or args.batch < 10 or args.samples < 100 or args.batch_repeats < 3:
        parser.error('--repeats and --batch-repeats must be >= 3, --batch >= 10, --samples >= 100')
    load_before = os.getloadavg()
    rows = None
    if args.batch_only:
        m = rd.load_model(panda_urdf(), joints=PANDA_JOINTS)
    else:
        m, wall, cpu = run(args.repeats, args.batch)
        rows = summarise(wall, cpu)
        print(table(rows, args.repeats, args.batch))
        print()
    batch_rows = run_batch(m, args.samples, args.batch_repeats)
    print(batch_table(batch_rows, args.batch_repeats))
    env = environment()
    print(f'\nenvironment: Python {env["python"]}, Pinocchio {env["pinocchio"]}, numpy {env["numpy"]}, '
          f'{env["cpus"]} CPUs, load average {env["loadavg"]} (at the start {list(load_before)}), '
          f'thread env {env["env"]}')
    result = {'benchmark': 'model API vs raw Pinocchio', 'robot': 'panda (7 arm joints, fingers locked)',
              'dof': m.dof, 'damping': m.damping.tolist(), 'repeats': args.repeats, 'batch': args.batch,
              'bar_ratio': BAR, 'functions': rows, 'batches': batch_rows, 'environment': env,
              'loadavg_at_start': list(load_before), 'time': time.strftime('%Y-%m-%dT%H:%M:%S%z')}
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=2) + '\n')
    print(f'wrote {args.json}')
    missed = [fn for fn, r in (rows or {}).items() if r.get('meets_bar') is False]
    missed += [f'batch {r["function"]} ({r["label"]})' for r in batch_rows if r.get('meets_bar') is False]
    if missed:
        print(f'bar missed: {", ".join(missed)}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
