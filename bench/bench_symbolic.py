#!/usr/bin/env python3
"""Time of ``robot-dynamics derive`` (derive + print) per model and format, and checks.

The bars: the spherical RRP arm (``rrp_dh_fk`` of the textbook models: 3 joints, the third
prismatic) and a 3R spatial arm (``test/data/symbolic/spatial_3r.yaml``: the articulated arm of
Spong 3.3 with 25 named parameters) each derive **and simplify** in under 30 s; the 6-joint
``puma560`` and ``ur5e`` derive and print (JSON, Python, LaTeX) in at most 30 s of CPU each, and
with ``--simplify`` in at most 120 s (issue 14). The planar elbow and the modified-DH RPR test arm
(full inertia tensors, numeric twist angles) are timed too, for reference.

For the Python format the child also measures the generated module's ``inverse_dynamics`` against
evaluating the expanded JSON expressions (``sympy.lambdify`` of them, NumPy), at the same states:
the speed-up of sharing common subexpressions (bar: at least 10x).

Every measurement runs in a fresh Python process (SymPy caches results within a process, so a
second derivation in the same process would be unfairly fast); the child reports the wall-clock
and CPU time of derive + JSON printing, excluding the interpreter and import start-up, which it
reports separately. After timing, the child checks the printed JSON against Pinocchio at random
states (max relative error reported), so the simplified 3-joint forms are verified too.

Writes bench/results/symbolic.json and prints a table (median over the repeats).

    python bench/bench_symbolic.py [--repeats 3] [--cases rrp_dh_fk spatial_3r ...] [--json PATH]
        [--formats json python latex] [--no-simplify-6]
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
TIMED = ('rrp_dh_fk', 'spatial_3r')          # the first issue's two arms (bar applies when simplified)
SIX = ('puma560', 'ur5e')                    # issue 14: 30 s CPU per format, 120 s simplified
BAR_SIX_S, BAR_SIX_SIMPLIFIED_S = 30.0, 120.0
BAR_SPEEDUP = 10.0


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


def child(path: str, simplify: bool, fmt: str = 'json') -> dict:
    """Run in the fresh process: time derive + print in ``fmt``, then check against Pinocchio."""
    t0 = time.perf_counter()
    import numpy as np
    import sympy as sp

    import robot_dynamics as rd
    from robot_dynamics.symbolic import derive, to_json
    from robot_dynamics.symbolic.printers import FORMATS
    startup = time.perf_counter() - t0
    wall0, cpu0 = time.perf_counter(), time.process_time()
    result = derive(path, simplify=simplify)
    text = FORMATS[fmt](result)
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    # check (not timed): the printed JSON at random states against Pinocchio
    json_text = text if fmt == 'json' else to_json(result)
    obj = json.loads(json_text)
    n = result.dof
    names = [f'{p}{i}' for p in ('q', 'qd', 'qdd') for i in range(1, n + 1)] + list(obj['parameters'])
    local = {k: sp.Symbol(k) for k in names}
    syms = [local[k] for k in names]
    f_D = sp.lambdify(syms, sp.Matrix([[sp.parse_expr(s, local_dict=local) for s in row]
                                       for row in obj['mass_matrix']]), 'numpy')
    f_tau = sp.lambdify(syms, [sp.parse_expr(s, local_dict=local) for s in obj['inverse_dynamics']], 'numpy')
    model = rd.load_model(path)
    rng = np.random.default_rng(1)
    worst = 0.0
    states = [rng.uniform(-2, 2, (3, n)) for _ in range(5)]
    for q, qd, qdd in states:
        args = [*q, *qd, *qdd, *obj['parameters'].values()]
        for a, b in ((f_D(*args), model.mass_matrix(q)),
                     (np.ravel(f_tau(*args)), model.inverse_dynamics(q, qd, qdd))):
            worst = max(worst, float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300)))
    out = {'wall_s': wall, 'cpu_s': cpu, 'startup_s': startup, 'timings': result.timings,
           'max_rel_error': worst, 'dof': n, 'chars': len(text), 'format': fmt}
    if fmt == 'python':                  # the generated module against the expanded expressions
        generated = {}
        exec(compile(text, '<generated>', 'exec'), generated)
        for q, qd, qdd in states:
            b = model.inverse_dynamics(q, qd, qdd)
            a = generated['inverse_dynamics'](q, qd, qdd)
            worst = max(worst, float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300)))
        out['max_rel_error'] = worst

        def per_call(fn, seconds=1.0):
            calls, t = 0, time.perf_counter()
            while time.perf_counter() - t < seconds:
                for q, qd, qdd in states:
                    fn(q, qd, qdd)
                calls += len(states)
            return (time.perf_counter() - t) / calls
        values = list(obj['parameters'].values())
        expanded = per_call(lambda q, qd, qdd: f_tau(*q, *qd, *qdd, *values))
        shared = per_call(generated['inverse_dynamics'])
        out.update(expanded_call_s=expanded, generated_call_s=shared, speedup=expanded / shared)
    return out


def measure(name: str, simplify: bool, repeats: int, fmt: str = 'json') -> dict:
    path = case_path(name)
    runs = []
    for _ in range(repeats):
        out = subprocess.run([sys.executable, str(Path(__file__).resolve()), '--child', str(path),
                              '--format', fmt]
                             + (['--simplify'] if simplify else []),
                             capture_output=True, text=True, timeout=900, cwd=REPO)
        if out.returncode != 0:
            raise SystemExit(f'bench_symbolic: {name} failed:\n{out.stderr}')
        runs.append(json.loads(out.stdout.strip().splitlines()[-1]))
    wall = [r['wall_s'] for r in runs]
    cpu = [r['cpu_s'] for r in runs]
    if name in SIX:
        bar, bar_kind = (BAR_SIX_SIMPLIFIED_S if simplify else BAR_SIX_S), 'cpu'
    else:
        bar, bar_kind = (BAR_S if (simplify and name in TIMED) else None), 'wall'
    speed = [r['speedup'] for r in runs if 'speedup' in r]
    return {'case': name, 'path': str(path), 'simplify': simplify, 'dof': runs[0]['dof'], 'format': fmt,
            'speedup_median': statistics.median(speed) if speed else None,
            'wall_median_s': statistics.median(wall), 'wall_max_s': max(wall),
            'cpu_median_s': statistics.median(cpu), 'cpu_max_s': max(cpu),
            'startup_median_s': statistics.median(r['startup_s'] for r in runs),
            'max_rel_error': max(r['max_rel_error'] for r in runs), 'chars': runs[0]['chars'],
            'steps_median_s': {k: statistics.median(r['timings'][k] for r in runs) for k in runs[0]['timings']},
            'bar_s': bar, 'bar_kind': bar_kind, 'runs': runs}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--repeats', type=int, default=3)
    p.add_argument('--cases', nargs='+',
                   default=['rrp_dh_fk', 'spatial_3r', 'planar_elbow', 'modified_rpr', 'puma560', 'ur5e'])
    p.add_argument('--formats', nargs='+', default=['json', 'python', 'latex'],
                   choices=['json', 'python', 'latex'],
                   help='formats timed for the 6-joint arms (the others: json)')
    p.add_argument('--no-simplify-6', action='store_true', help='skip --simplify of the 6-joint arms')
    p.add_argument('--format', default='json', help=argparse.SUPPRESS)
    p.add_argument('--json', default=str(HERE / 'results' / 'symbolic.json'))
    p.add_argument('--child', help=argparse.SUPPRESS)
    p.add_argument('--simplify', action='store_true', help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.child:
        print(json.dumps(child(args.child, args.simplify, args.format)))
        return 0

    rows = []
    for name in args.cases:
        plan = [(True, 'json'), (False, 'json')]
        if name in SIX:
            plan = [(False, f) for f in args.formats] + ([] if args.no_simplify_6 else [(True, 'json')])
        for simplify, fmt in plan:
            mode = 'simplified' if simplify else 'expanded'
            print(f'bench_symbolic: {name} {fmt} ({mode}) x{args.repeats} '
                  f'(load average {os.getloadavg()[0]:.2f}) ...', file=sys.stderr, flush=True)
            rows.append(measure(name, simplify, args.repeats, fmt))

    def within(r):
        if r['bar_s'] is None:
            return True
        return (r['cpu_max_s'] if r['bar_kind'] == 'cpu' else r['wall_max_s']) <= r['bar_s']
    ok = all(within(r) for r in rows)
    fast = all(r['speedup_median'] is None or r['speedup_median'] >= BAR_SPEEDUP for r in rows)
    accurate = all(r['max_rel_error'] < 1e-12 for r in rows)
    ok = ok and fast
    report = {'bench': 'symbolic', 'bar_s': BAR_S, 'passed': ok and accurate, 'repeats': args.repeats,
              'machine': {'platform': platform.platform(), 'python': platform.python_version(),
                          'cpus': os.cpu_count(), 'loadavg': os.getloadavg()},
              'rows': rows}
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(report, indent=2))

    print(f'\nrobot-dynamics derive: derive + JSON print, fresh process per run, median of {args.repeats} '
          f'(load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs)')
    head = (f'{"case":14} {"dof":>3} {"format":>6} {"mode":>10} {"wall s":>8} {"max s":>7} {"cpu s":>7} '
            f'{"cpu max":>7} {"bar":>8} {"chars":>9} {"speed-up":>8} {"max rel err":>12}')
    print(head)
    print('-' * len(head))
    for r in rows:
        bar = f'{r["bar_s"]:.0f} {r["bar_kind"]}' if r['bar_s'] else '-'
        speed = f'{r["speedup_median"]:.1f}x' if r['speedup_median'] else '-'
        mode = 'simplified' if r['simplify'] else 'expanded'
        print(f'{r["case"]:14} {r["dof"]:>3} {r["format"]:>6} {mode:>10} '
              f'{r["wall_median_s"]:8.2f} {r["wall_max_s"]:7.2f} {r["cpu_median_s"]:7.2f} '
              f'{r["cpu_max_s"]:7.2f} '
              f'{bar:>8} {r["chars"]:>9} {speed:>8} {r["max_rel_error"]:12.1e}')
    print(f'\nbars (every run): RRP and 3R derive and simplify in < {BAR_S:.0f} s wall, 6-joint arms '
          f'{BAR_SIX_S:.0f} s CPU per format and {BAR_SIX_SIMPLIFIED_S:.0f} s simplified, generated code '
          f'>= {BAR_SPEEDUP:.0f}x faster than the expanded expressions: {"PASS" if ok else "FAIL"}; printed '
          f'JSON (and generated code) agree with Pinocchio to 1e-12: {"PASS" if accurate else "FAIL"}. '
          f'Wrote {args.json}')
    return 0 if ok and accurate else 1


if __name__ == '__main__':
    sys.exit(main())
