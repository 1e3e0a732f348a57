"""The report folder of an analysis, and the side-by-side comparison of several runs.

``write_report(summary, out_dir)`` writes ``report.md`` (tables), ``summary.json`` (every figure),
``series.csv`` (the aligned time series, at most ``csv_rows`` rows: every k-th sample of long
runs; the bag has them all) and the PNG plots of :mod:`robot_dynamics.analysis.plots`.

``compare_reports(runs, out_dir, labels=None)`` writes ``comparison.md`` / ``comparison.json``
(and overlay plots when the runs' series are in memory): one column per run.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from robot_dynamics.analysis.analyze import Summary, _fmt, format_table, headline_rows

MAX_STEP_ROWS = 100


def _md_cell(x) -> str:
    """A table cell: ``|`` escaped (``p99 |dev|`` would otherwise split the column), no line breaks."""
    return str(x).replace('|', '\\|').replace('\n', ' ')


def _md_table(head, rows) -> list:
    lines = ['| ' + ' | '.join(_md_cell(h) for h in head) + ' |', '|' + '|'.join('---' for _ in head) + '|']
    lines += ['| ' + ' | '.join(_md_cell(c) for c in r) + ' |' for r in rows]
    return lines


def write_csv(summary: Summary, path, max_rows=20000) -> int:
    """The aligned series (every k-th row if longer than ``max_rows``; 0: all); returns k."""
    s, d = summary.series, summary.derived
    N = s.t.size
    k = 1 if not max_rows or N <= max_rows else int(math.ceil(N / max_rows))
    cols, names = [s.t[::k], s.stamp_ns[::k].astype(float)], ['t_s', 'stamp_ns']
    for label, arr in (('q', s.q), ('qd', s.qd), ('q_d', s.q_d), ('qd_d', s.qd_d), ('tau', s.tau),
                       ('tau_cmd', s.tau_cmd), ('e', d.get('error')), ('residual', d.get('residual'))):
        if arr is None or np.isnan(arr).all():
            continue
        jn = d.get('residual_joints', s.joints) if label == 'residual' else s.joints
        for i, j in enumerate(jn):
            cols.append(arr[::k, i])
            names.append(f'{label}_{j}')
    if d.get('latency_s') is not None:
        cols.append(d['latency_s'][::k] * 1e3)
        names.append('latency_ms')
    data = np.column_stack(cols)
    with open(path, 'w', encoding='utf-8') as f:
        f.write(','.join(names) + '\n')
        np.savetxt(f, data, delimiter=',', fmt='%.10g')
    return k


def write_report(summary: Summary, out_dir, plots=True, csv_rows=20000, stage=None) -> Path:
    """Write report.md, summary.json, series.csv and the plots into ``out_dir``; ``stage``: an
    optional callable(message) told of each phase (plots, report)."""
    say = stage or (lambda message: None)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    f = summary.figures
    plot_paths = []
    if plots:
        from robot_dynamics.analysis.plots import write_plots
        plot_paths = write_plots(summary, out, stage=say)
    say(f'report: {out / "report.md"}, series.csv, summary.json')
    k = write_csv(summary, out / 'series.csv', csv_rows)
    J = f['joints']
    lines = [f'# Run analysis: {Path(f["bag"]["path"]).name}', '',
             f'- bag: `{f["bag"]["path"]}` ({"closed" if f["bag"]["closed"] else "NOT CLOSED"}), '
             f'{f["bag"]["message_count"]} messages, {f["bag"]["duration_s"]:.3f} s',
             f'- states: {f["samples"]} over {f["duration_s"]:.3f} s; reference: {f["reference"] or "none"}',
             f'- model: {(f.get("model") or {}).get("name") or "none"}'
             + (f' (from {f["model"]["from"]}: `{f["model"]["source"]}`)' if f.get('model') else ''),
             '', '## Topics', '']
    lines += _md_table(['topic', 'type', 'messages'],
                       [(t, v['type'], v['count']) for t, v in f['bag']['topics'].items()])
    lines += ['', '## Headline', '']
    lines += _md_table(['figure', 'overall'] + J, [[r[0], r[1]] + list(r[2]) for r in headline_rows(f)])
    if f.get('steps'):
        lines += ['', '## Step responses', '',
                  'Rise time 10 % → 90 % of the jump, overshoot in % of the jump, settling time to within '
                  '2 % of the jump around the target (times from the jump).', '']
        lines += _md_table(['joint', 't [s]', 'from', 'to', 'rise [ms]', 'overshoot [%]', 'settling [ms]'],
                           [(s['joint'], f"{s['time']:.4g}", f"{s['start']:.4g}", f"{s['target']:.4g}",
                             _fmt(s['rise_time'], 1e3), _fmt(s['overshoot'], 1, 3),
                             _fmt(s['settling_time'], 1e3) if s['settled'] else 'not settled')
                            for s in f['steps'][:MAX_STEP_ROWS]])
        if len(f['steps']) > MAX_STEP_ROWS:
            lines += ['', f'({len(f["steps"]) - MAX_STEP_ROWS} more in summary.json)']
    lat = f.get('latency')
    if lat:
        lines += ['', '## Controller latency', '', f'{lat["method"]}; {lat["count"]} answers.', '']
        lines += _md_table(['p50 [ms]', 'p99 [ms]', 'max [ms]', 'mean [ms]', 'min [ms]'],
                           [(_fmt(lat['p50_ms']), _fmt(lat['p99_ms']), _fmt(lat['max_ms']), _fmt(lat['mean_ms']),
                             _fmt(lat['min_ms']))])
    loop = f.get('loop') or {}
    rows = []
    for key, p in loop.items():
        if isinstance(p, dict) and p.get('count'):
            rows.append((key.replace('_', ' '), p['count'], _fmt(p['median']), _fmt(p['mean']),
                         _fmt(p['jitter_std']), _fmt(p['jitter_p99']), _fmt(p['max']), _fmt(p['rate_hz'])))
    if rows:
        lines += ['', '## Loop period', '']
        lines += _md_table(['events', 'count', 'median [ms]', 'mean [ms]', 'jitter std [ms]',
                            'p99 |dev| [ms]', 'max [ms]', 'rate [Hz]'], rows)
        if loop.get('unanswered_states') is not None:
            lines += ['', f'States without a controller_state answer: {loop["unanswered_states"]}.']
    res = f.get('residual')
    if res:
        lines += ['', '## Model residual', '',
                  f'r = τ_applied − ID(q, q̇, q̈); q̈: {res["qdd_method"]}; applied torque lag: '
                  f'{res["effort_lag"]} sample(s) ({res["effort_lag_method"]}). Fitted mass scale '
                  f'{_fmt(res["mass_scale"])} (the arm behaves like the model with masses × that).', '']
        names = list(res['rms'])
        lines += _md_table(['', *names],
                           [['RMS [N m]', *[_fmt(res['rms'][j]) for j in names]],
                            ['mean [N m]', *[_fmt(res['mean'][j]) for j in names]],
                            ['max [N m]', *[_fmt(res['max'][j]) for j in names]],
                            ['median abs [N m]', *[_fmt(res['median_abs'][j]) for j in names]],
                            ['RMS / RMS(τ)', *[_fmt(res['relative_rms'][j]) for j in names]]])
    pw = f.get('power')
    if pw:
        lines += ['', '## Power and energy', '',
                  f'Net energy {_fmt(pw["total_energy_J"])} J, positive work {_fmt(pw["total_positive_work_J"])} J, '
                  f'peak total power {_fmt(pw["peak_total_power_W"])} W.', '']
    if plot_paths:
        lines += ['', '## Plots', ''] + [f'![{p.stem}]({p.name})' for p in plot_paths]
    lines += ['', '## Files', '', '- `summary.json`: every figure', '- `series.csv`: the aligned series'
              + (f' (every {k}th state)' if k > 1 else '')]
    if f.get('notes'):
        lines += ['', '## Notes', ''] + [f'- {n}' for n in f['notes']]
    (out / 'report.md').write_text('\n'.join(lines) + '\n', encoding='utf-8')
    (out / 'summary.json').write_text(summary.to_json() + '\n', encoding='utf-8')
    summary.out_dir = out
    return out


# --- comparison ----------------------------------------------------------------------------------

def _load(run, label):
    if isinstance(run, Summary):
        return run
    p = Path(run)
    if p.is_dir() and (p / 'summary.json').is_file():
        return Summary(json.loads((p / 'summary.json').read_text()), None, {}, label=label or p.name)
    if p.is_file() and p.suffix == '.json':
        return Summary(json.loads(p.read_text()), None, {}, label=label or p.stem)
    from robot_dynamics.analysis.analyze import analyze_bag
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
        rows.append([name] + [_fmt(v, scale) for v in vals])
        table[name] = dict(zip(labels, [None if v is None else v * scale for v in vals]))
    lines = ['# Comparison', '', 'One column per run; figures as in each run\'s report.md.', '']
    lines += _md_table(['figure', *labels], rows)
    joints = figs[0].get('joints', [])
    if all(g(f, 'tracking', 'rms') for f in figs):
        lines += ['', '## Tracking RMS per joint [rad]', '']
        lines += _md_table(['joint', *labels], [[j] + [_fmt(g(f, 'tracking', 'rms').get(j)) for f in figs]
                                                for j in joints])
    steps = [(lab, s) for lab, f in zip(labels, figs) for s in (f.get('steps') or [])]
    if steps:
        lines += ['', '## Step responses', '']
        lines += _md_table(['run', 'joint', 't [s]', 'rise [ms]', 'overshoot [%]', 'settling [ms]'],
                           [(lab, s['joint'], f"{s['time']:.4g}", _fmt(s['rise_time'], 1e3), _fmt(s['overshoot'], 1, 3),
                             _fmt(s['settling_time'], 1e3) if s['settled'] else 'not settled') for lab, s in steps])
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


def print_table(summary: Summary):
    print(format_table(summary.figures))
