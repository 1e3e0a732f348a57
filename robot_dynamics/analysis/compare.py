"""``compare_reports(runs, out_dir, labels=None)``: the side-by-side comparison of several runs.

Writes ``comparison.md`` / ``comparison.json`` (and overlay plots when the runs' series are in
memory): one column per run. A run is a :class:`~robot_dynamics.analysis.summary.Summary`, a
report folder with its ``summary.json``, or a bag (analysed here).
"""
from __future__ import annotations

import json
from pathlib import Path

from robot_dynamics.analysis.analyze import analyze_bag
from robot_dynamics.analysis.report import md_table
from robot_dynamics.analysis.summary import Summary, fmt


def _load(run, label):
    if isinstance(run, Summary):
        return run
    p = Path(run)
    if p.is_dir() and (p / 'summary.json').is_file():
        return Summary(json.loads((p / 'summary.json').read_text()), None, {}, label=label or p.name)
    if p.is_file() and p.suffix == '.json':
        return Summary(json.loads(p.read_text()), None, {}, label=label or p.stem)
    return analyze_bag(p, label=label)


def compare_reports(runs, out_dir, labels=None, plots=True, stage=None) -> Path:
    """Side-by-side comparison of runs (Summary objects, bag paths, or report folders with a
    summary.json). Writes ``comparison.md`` and ``comparison.json`` (+ overlay plots when the
    series are available) into ``out_dir``; returns the path of ``comparison.md``. ``stage``: an
    optional callable(message) told of each phase."""
    say = stage or (lambda message: None)
    runs = list(runs)
    labels = list(labels) if labels else [None] * len(runs)
    summaries = [_load(r, lab) for r, lab in zip(runs, labels)]
    labels = [lab or s.label or f'run {i + 1}' for i, (s, lab) in enumerate(zip(summaries, labels))]
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    figs = [s.figures for s in summaries]

    def g(f, *keys):
        for k in keys:
            if not isinstance(f, dict) or f.get(k) is None:
                return None
            f = f[k]
        return f

    metrics = [
        ('tracking RMS [rad]', lambda f: g(f, 'tracking', 'overall_rms'), 1),
        ('tracking max [rad]', lambda f: g(f, 'tracking', 'overall_max'), 1),
        ('final error [rad]', lambda f: g(f, 'tracking', 'overall_final'), 1),
        ('task position error RMS [m]', lambda f: g(f, 'task_tracking', 'position_rms_m'), 1),
        ('task orientation error RMS [rad]', lambda f: g(f, 'task_tracking', 'orientation_rms_rad'), 1),
        ('torque peak [N m]', lambda f: max([v for v in (g(f, 'torque', 'applied', 'peak') or g(f, 'torque', 'commanded', 'peak') or {}).values() if v is not None], default=None), 1),
        ('saturated [% of samples]', lambda f: g(f, 'saturation', 'any'), 100),
        ('latency p50 [ms]', lambda f: g(f, 'latency', 'p50_ms'), 1),
        ('latency p99 [ms]', lambda f: g(f, 'latency', 'p99_ms'), 1),
        ('latency max [ms]', lambda f: g(f, 'latency', 'max_ms'), 1),
        ('state period [ms]', lambda f: g(f, 'loop', 'joint_states_received', 'median'), 1),
        ('state jitter std [ms]', lambda f: g(f, 'loop', 'joint_states_received', 'jitter_std'), 1),
        ('energy [J]', lambda f: g(f, 'power', 'total_energy_J'), 1),
        ('positive work [J]', lambda f: g(f, 'power', 'total_positive_work_J'), 1),
        ('model residual RMS [N m]', lambda f: g(f, 'residual', 'overall_rms'), 1),
        ('fitted mass scale', lambda f: g(f, 'residual', 'mass_scale'), 1),
    ]
    rows, table = [], {}
    for name, get, scale in metrics:
        vals = [get(f) for f in figs]
        if all(v is None for v in vals):
            continue
        rows.append([name] + [fmt(v, scale) for v in vals])
        table[name] = dict(zip(labels, [None if v is None else v * scale for v in vals]))
    lines = ['# Comparison', '', 'One column per run; figures as in each run\'s report.md.', '']
    lines += md_table(['figure', *labels], rows)
    joints = figs[0].get('joints', [])
    if all(g(f, 'tracking', 'rms') for f in figs):
        lines += ['', '## Tracking RMS per joint [rad]', '']
        lines += md_table(['joint', *labels], [[j] + [fmt(g(f, 'tracking', 'rms').get(j)) for f in figs]
                                                for j in joints])
    steps = [(lab, s) for lab, f in zip(labels, figs) for s in (f.get('steps') or [])]
    if steps:
        lines += ['', '## Step responses', '']
        lines += md_table(['run', 'joint', 't [s]', 'rise [ms]', 'overshoot [%]', 'settling [ms]'],
                           [(lab, s['joint'], f"{s['time']:.4g}", fmt(s['rise_time'], 1e3), fmt(s['overshoot'], 1, 3),
                             fmt(s['settling_time'], 1e3) if s['settled'] else 'not settled') for lab, s in steps])
    if plots:
        from robot_dynamics.analysis.plots import write_comparison_plots
        say(f'comparison plots of {len(summaries)} runs')
        paths = write_comparison_plots(summaries, labels, out)
        if paths:
            lines += ['', '## Plots', ''] + [f'![{p.stem}]({p.name})' for p in paths]
    lines += ['', '## Runs', ''] + [f'- {lab}: `{(f.get("bag") or {}).get("path", "?")}`' for lab, f in zip(labels, figs)]
    path = out / 'comparison.md'
    path.write_text('\n'.join(lines) + '\n', encoding='utf-8')
    (out / 'comparison.json').write_text(json.dumps({'runs': labels, 'figures': table}, indent=2) + '\n',
                                         encoding='utf-8')
    return path
