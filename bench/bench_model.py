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
shared/notes/performance-anchors.md). Writes bench/results/model.json and prints a table.

    python bench/bench_model.py [--repeats 201] [--batch 300] [--json PATH]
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
    args = parser.parse_args(argv)
    if args.repeats < 3 or args.batch < 10:
        parser.error('--repeats must be >= 3 and --batch >= 10')
    m, wall, cpu = run(args.repeats, args.batch)
    rows = summarise(wall, cpu)
    print(table(rows, args.repeats, args.batch))
    env = environment()
    print(f'\nenvironment: Python {env["python"]}, Pinocchio {env["pinocchio"]}, numpy {env["numpy"]}, '
          f'{env["cpus"]} CPUs, load average {env["loadavg"]}, thread env {env["env"]}')
    result = {'benchmark': 'model API vs raw Pinocchio', 'robot': 'panda (7 arm joints, fingers locked)',
              'dof': m.dof, 'damping': m.damping.tolist(), 'repeats': args.repeats, 'batch': args.batch,
              'bar_ratio': BAR, 'functions': rows, 'environment': env,
              'time': time.strftime('%Y-%m-%dT%H:%M:%S%z')}
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=2) + '\n')
    print(f'wrote {args.json}')
    missed = [fn for fn, r in rows.items() if r.get('meets_bar') is False]
    if missed:
        print(f'bar missed (API > {BAR}× raw): {", ".join(missed)}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
