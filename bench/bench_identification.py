#!/usr/bin/env python3
"""Identification benchmark: a 10-minute 1 kHz 7-joint bag identified, and an excitation designed.

1. **Identify 600 000 states.** The Franka Panda (7 arm joints, URDF from example-robot-data)
   follows a Fourier excitation (5 harmonics at 0.05 Hz, the package's own series) for
   ``--minutes`` at 1 kHz; τ is its inverse dynamics with viscous damping added (batch RNEA).
   ``write_run_bag`` writes joint_states only (q, q̇, effort), then ``robot-dynamics identify``'s
   code (``run_identify``: read, Savitzky–Golay q̈, regressor, base parameters, weighted least
   squares with the effort lag and the q̈ shift chosen, physical set, identified.urdf, report,
   no plots) runs on it. Bar: ≤ 60 s, from opening the bag to the written report.
2. **Excitation design for 6 joints** (ur5e, 5 harmonics): ``design_excitation``. Bar: ≤ 60 s.

Writes bench/results/identification.json and prints a table with the load average.

    python bench/bench_identification.py [--minutes 10] [--skip-identify] [--skip-excite] [--json PATH]
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))   # the source tree, when run from a checkout

PANDA_JOINTS = [f'panda_joint{i}' for i in range(1, 8)]


def loadavg():
    try:
        return [float(x) for x in Path('/proc/loadavg').read_text().split()[:3]]
    except OSError:
        return None


def bench_identify(minutes, keep=None):
    import robot_dynamics as rd
    from robot_dynamics.analysis.dynamics import inverse_dynamics_batch
    from robot_dynamics.analysis.synthetic import write_run_bag
    from robot_dynamics.cli.identify import run_identify
    from robot_dynamics.identification.identify import Options
    from robot_dynamics.paths import example_robot_urdf
    from robot_dynamics.trajectory.fourier import FourierSeries, at_rest_coefficients
    panda = rd.load_model(str(example_robot_urdf()), joints=PANDA_JOINTS)
    rng = np.random.default_rng(0)
    a, b = at_rest_coefficients(*rng.normal(0.0, 0.15, (2, 7, 5)))
    q0 = np.clip(np.array([0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.8]), panda.limits.lower + 0.5,
                 panda.limits.upper - 0.5)
    series = FourierSeries(q0, a, b, 0.05)
    N = int(minutes * 60 * 1000)
    t = np.arange(N) * 1e-3
    tmp = Path(keep) if keep else Path(tempfile.mkdtemp(prefix='bench_ident_'))
    try:
        t0 = time.perf_counter()
        q, qd, qdd = series.sample(t)
        rigid, _f = inverse_dynamics_batch(panda, q, qd, qdd)
        tau = rigid + qd * np.linspace(0.5, 2.0, 7)
        write_run_bag(tmp / 'run', joints=PANDA_JOINTS, stamp_ns=(t * 1e9).round().astype(np.int64),
                      q=q, qd=qd,
                      tau=tau, overwrite=True)
        prep = time.perf_counter() - t0
        t0 = time.perf_counter()
        ident, summary = run_identify(tmp / 'run', panda, tmp / 'out', Options(), plots=False, stream=None)
        took = time.perf_counter() - t0
        return {'states': N, 'joints': 7, 'prepare_seconds': prep, 'identify_seconds': took,
                'stages_seconds': summary['seconds'], 'base_parameters': summary['base_parameters'],
                'condition_number': summary['condition_number'], 'effort_lag': summary['effort_lag'],
                'rms_after_max': max(summary['rms_after'].values()), 'bar_seconds': 60.0, 'ok': took <= 60.0,
                'loadavg_after': loadavg()}
    finally:
        if not keep:
            shutil.rmtree(tmp, ignore_errors=True)


def bench_excite():
    import robot_dynamics as rd
    from robot_dynamics.identification.excitation import design_excitation
    t0 = time.perf_counter()
    res = design_excitation(rd.load_model("ur5e"), harmonics=5, max_seconds=45.0)
    took = time.perf_counter() - t0
    return {'joints': 6, 'harmonics': 5, 'seconds': took, 'condition': res.condition,
            'initial_condition': res.initial_condition, 'bar_seconds': 60.0, 'ok': took <= 60.0,
            'loadavg_after': loadavg()}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--minutes', type=float, default=10.0)
    p.add_argument('--skip-identify', action='store_true')
    p.add_argument('--skip-excite', action='store_true')
    p.add_argument('--keep', help='keep the bag and the output in this folder')
    p.add_argument('--json', default=str(HERE / 'results' / 'identification.json'))
    args = p.parse_args(argv)
    result = {'loadavg_before': loadavg(), 'cpus': os.cpu_count()}
    if not args.skip_identify:
        result['identify'] = bench_identify(args.minutes, args.keep)
    if not args.skip_excite:
        result['excite'] = bench_excite()
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(result, indent=2, default=float) + '\n')
    print(f'load average before: {result["loadavg_before"]}')
    if 'identify' in result:
        r = result['identify']
        print(f'identify {r["states"]} states x {r["joints"]} joints: {r["identify_seconds"]:.1f} s (bar 60 '
              's) '
              f'{"ok" if r["ok"] else "OVER"}; stages '
              f'{json.dumps({k: round(v, 1) for k, v in r["stages_seconds"].items()})}; '
              f'{r["base_parameters"]} base parameters, residual RMS max {r["rms_after_max"]:.3g} N m; '
              f'load {r["loadavg_after"]}')
    if 'excite' in result:
        r = result['excite']
        print(f'excite {r["joints"]} joints: {r["seconds"]:.1f} s (bar 60 s) {"ok" if r["ok"] else "OVER"}; '
              f'cond {r["initial_condition"]:.4g} -> {r["condition"]:.4g}; load {r["loadavg_after"]}')
    print(f'results: {args.json}')
    ok = all(result[k]['ok'] for k in ('identify', 'excite') if k in result)
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
