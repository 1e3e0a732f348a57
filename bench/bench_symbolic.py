#!/usr/bin/env python3
"""Time of ``robot-dynamics derive`` (derive + print) on the issue's two arms, and a check.

The issue's bar: the spherical RRP arm (``rrp_dh_fk`` of the textbook models: 3 joints, the
third prismatic) and a 3R spatial arm (``test/data/symbolic/spatial_3r.yaml``: the articulated
arm of Spong 3.3 with 25 named parameters) each derive **and simplify** in under 30 s.
The planar elbow and the modified-DH RPR test arm (full inertia tensors, numeric twist angles:
the hardest case for the simplifier) are timed too, for reference.

Every measurement runs in a fresh Python process (SymPy caches results within a process, so a
second derivation in the same process would be unfairly fast); the child reports the wall-clock
and CPU time of derive + JSON printing, excluding the interpreter and import start-up, which it
reports separately. After timing, the child checks the printed JSON against Pinocchio at random
states (max relative error reported), so the simplified 3-joint forms are verified too.

Writes bench/results/symbolic.json and prints a table (median over the repeats).

    python bench/bench_symbolic.py [--repeats 3] [--cases rrp_dh_fk spatial_3r ...] [--json PATH]
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
BAR_S = 30.0
TIMED = ('rrp_dh_fk', 'spatial_3r')          # the issue's two arms (bar applies)


def textbook_models() -> Path:
    for p in [os.environ.get('ROBOT_DYNAMICS_TEXTBOOK'), REPO / 'test' / 'data' / 'textbook',
              REPO.parent / 'shared' / 'textbook']:
        if p and (Path(p) / 'models').is_dir():
            return Path(p) / 'models'
    raise SystemExit('bench_symbolic: textbook models not found (set ROBOT_DYNAMICS_TEXTBOOK)')


def case_path(name: str) -> Path:
    candidates = [REPO / 'test' / 'data' / 'symbolic' / f'{name}.yaml', REPO / 'config' / 'robots' / f'{name}.yaml']
    for p in candidates:
        if p.is_file():
            return p
    return textbook_models() / f'{name}.yaml'


def child(path: str, simplify: bool) -> dict:
    """Run in the fresh process: time derive + print, then check against Pinocchio."""
    t0 = time.perf_counter()
    import numpy as np
    import sympy as sp
    import robot_dynamics as rd
    from robot_dynamics.symbolic import derive, to_json
    startup = time.perf_counter() - t0
    wall0, cpu0 = time.perf_counter(), time.process_time()
    result = derive(path, simplify=simplify)
    text = to_json(result)
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    # check (not timed): the printed JSON at random states against Pinocchio
    obj = json.loads(text)
    n = result.dof
    names = [f'{p}{i}' for p in ('q', 'qd', 'qdd') for i in range(1, n + 1)] + list(obj['parameters'])
    local = {k: sp.Symbol(k) for k in names}
    syms = [local[k] for k in names]
    f_D = sp.lambdify(syms, sp.Matrix([[sp.parse_expr(s, local_dict=local) for s in row]
                                       for row in obj['mass_matrix']]), 'numpy')
    f_tau = sp.lambdify(syms, sp.Matrix([sp.parse_expr(s, local_dict=local) for s in obj['inverse_dynamics']]),
                        'numpy')
    model = rd.load_model(path)
    rng = np.random.default_rng(1)
    worst = 0.0
    for _ in range(5):
        q, qd, qdd = rng.uniform(-2, 2, (3, n))
        args = [*q, *qd, *qdd, *obj['parameters'].values()]
        for a, b in ((f_D(*args), model.mass_matrix(q)),
                     (np.ravel(f_tau(*args)), model.inverse_dynamics(q, qd, qdd))):
            worst = max(worst, float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300)))
    return {'wall_s': wall, 'cpu_s': cpu, 'startup_s': startup, 'timings': result.timings,
            'max_rel_error': worst, 'dof': n, 'json_chars': len(text)}


def measure(name: str, simplify: bool, repeats: int) -> dict:
    path = case_path(name)
    runs = []
    for _ in range(repeats):
        out = subprocess.run([sys.executable, str(Path(__file__).resolve()), '--child', str(path)]
                             + (['--simplify'] if simplify else []),
                             capture_output=True, text=True, timeout=900, cwd=REPO)
        if out.returncode != 0:
            raise SystemExit(f'bench_symbolic: {name} failed:\n{out.stderr}')
        runs.append(json.loads(out.stdout.strip().splitlines()[-1]))
    wall = [r['wall_s'] for r in runs]
    cpu = [r['cpu_s'] for r in runs]
    return {'case': name, 'path': str(path), 'simplify': simplify, 'dof': runs[0]['dof'],
            'wall_median_s': statistics.median(wall), 'wall_max_s': max(wall),
            'cpu_median_s': statistics.median(cpu), 'startup_median_s': statistics.median(r['startup_s'] for r in runs),
            'max_rel_error': max(r['max_rel_error'] for r in runs), 'json_chars': runs[0]['json_chars'],
            'steps_median_s': {k: statistics.median(r['timings'][k] for r in runs) for k in runs[0]['timings']},
            'bar_s': BAR_S if (simplify and name in TIMED) else None, 'runs': runs}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--repeats', type=int, default=3)
    p.add_argument('--cases', nargs='+', default=['rrp_dh_fk', 'spatial_3r', 'planar_elbow', 'modified_rpr'])
    p.add_argument('--json', default=str(HERE / 'results' / 'symbolic.json'))
    p.add_argument('--child', help=argparse.SUPPRESS)
    p.add_argument('--simplify', action='store_true', help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.child:
        print(json.dumps(child(args.child, args.simplify)))
        return 0

    rows = []
    for name in args.cases:
        for simplify in (True, False):
            print(f'bench_symbolic: {name} ({"simplified" if simplify else "expanded"}) x{args.repeats} ...',
                  file=sys.stderr, flush=True)
            rows.append(measure(name, simplify, args.repeats))
    ok = all(r['bar_s'] is None or r['wall_max_s'] < r['bar_s'] for r in rows)
    accurate = all(r['max_rel_error'] < 1e-12 for r in rows)
    report = {'bench': 'symbolic', 'bar_s': BAR_S, 'passed': ok and accurate, 'repeats': args.repeats,
              'machine': {'platform': platform.platform(), 'python': platform.python_version(),
                          'cpus': os.cpu_count(), 'loadavg': os.getloadavg()},
              'rows': rows}
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(report, indent=2))

    print(f'\nrobot-dynamics derive: derive + JSON print, fresh process per run, median of {args.repeats} '
          f'(load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs)')
    head = f'{"case":14} {"dof":>3} {"mode":>10} {"wall s":>8} {"max s":>7} {"cpu s":>7} {"bar":>5} {"max rel err":>12}'
    print(head)
    print('-' * len(head))
    for r in rows:
        bar = f'{r["bar_s"]:.0f}' if r['bar_s'] else '-'
        print(f'{r["case"]:14} {r["dof"]:>3} {"simplified" if r["simplify"] else "expanded":>10} '
              f'{r["wall_median_s"]:8.2f} {r["wall_max_s"]:7.2f} {r["cpu_median_s"]:7.2f} {bar:>5} '
              f'{r["max_rel_error"]:12.1e}')
    print(f'\nbar: the RRP and 3R arms derive and simplify in < {BAR_S:.0f} s (every run): '
          f'{"PASS" if ok else "FAIL"}; printed JSON agrees with Pinocchio to 1e-12: '
          f'{"PASS" if accurate else "FAIL"}. Wrote {args.json}')
    return 0 if ok and accurate else 1


if __name__ == '__main__':
    sys.exit(main())
