"""The report folder of an analysis, and the side-by-side comparison of several runs.

``write_report(summary, out_dir)`` writes ``report.md`` (tables), ``summary.json`` (every figure),
``series.csv`` (the aligned time series, at most ``csv_rows`` rows: every k-th sample of long
runs; the bag has them all) and the PNG plots of :mod:`robot_dynamics.analysis.plots`.

The comparison of several runs is :mod:`robot_dynamics.analysis.compare`.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from robot_dynamics.analysis.summary import Summary, fmt, format_table, headline_rows

MAX_STEP_ROWS = 100


def md_cell(x) -> str:
    """A table cell: ``|`` escaped (``p99 |dev|`` would otherwise split the column), no line breaks."""
    return str(x).replace('|', '\\|').replace('\n', ' ')


def md_table(head, rows) -> list:
    lines = ['| ' + ' | '.join(md_cell(h) for h in head) + ' |', '|' + '|'.join('---' for _ in head) + '|']
    lines += ['| ' + ' | '.join(md_cell(c) for c in r) + ' |' for r in rows]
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
    if d.get('task_error') is not None:
        e = d['task_error'][::k]
        cols += [np.linalg.norm(e[:, :3], axis=1), np.linalg.norm(e[:, 3:], axis=1)]
        names += ['task_position_error_m', 'task_orientation_error_rad']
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
    lines += md_table(['topic', 'type', 'messages'],
                       [(t, v['type'], v['count']) for t, v in f['bag']['topics'].items()])
    lines += ['', '## Headline', '']
    lines += md_table(['figure', 'overall'] + J, [[r[0], r[1]] + list(r[2]) for r in headline_rows(f)])
    if f.get('steps'):
        lines += ['', '## Step responses', '',
                  'Rise time 10 % → 90 % of the jump, overshoot in % of the jump, settling time to within '
                  '2 % of the jump around the target (times from the jump).', '']
        lines += md_table(['joint', 't [s]', 'from', 'to', 'rise [ms]', 'overshoot [%]', 'settling [ms]'],
                           [(s['joint'], f"{s['time']:.4g}", f"{s['start']:.4g}", f"{s['target']:.4g}",
                             fmt(s['rise_time'], 1e3), fmt(s['overshoot'], 1, 3),
                             fmt(s['settling_time'], 1e3) if s['settled'] else 'not settled')
                            for s in f['steps'][:MAX_STEP_ROWS]])
        if len(f['steps']) > MAX_STEP_ROWS:
            lines += ['', f'({len(f["steps"]) - MAX_STEP_ROWS} more in summary.json)']
    tt = f.get('task_tracking')
    if tt:
        lines += ['', '## Task-space tracking', '',
                  f'Tool frame `{tt["tool_frame"]}` against the pose setpoint in force ({tt["reference"]}; '
                  f'{tt["messages_used"]} of {tt["messages"]} messages used), at {tt["samples"]} states: '
                  f'e_x = [p_d − p; log(R_d Rᵀ)], the error of the cartesian_impedance law.', '']
        lines += md_table(['', 'RMS', 'max', 'final'],
                           [['position ‖p_d − p‖ [m]', fmt(tt['position_rms_m']), fmt(tt['position_max_m']),
                             fmt(tt['position_final_m'])],
                            ['orientation angle ‖log(R_d Rᵀ)‖ [rad]', fmt(tt['orientation_rms_rad']),
                             fmt(tt['orientation_max_rad']), fmt(tt['orientation_final_rad'])]])
    lat = f.get('latency')
    if lat:
        lines += ['', '## Controller latency', '', f'{lat["method"]}; {lat["count"]} answers.', '']
        lines += md_table(['p50 [ms]', 'p99 [ms]', 'max [ms]', 'mean [ms]', 'min [ms]'],
                           [(fmt(lat['p50_ms']), fmt(lat['p99_ms']), fmt(lat['max_ms']), fmt(lat['mean_ms']),
                             fmt(lat['min_ms']))])
    loop = f.get('loop') or {}
    rows = []
    for key, p in loop.items():
        if isinstance(p, dict) and p.get('count'):
            rows.append((key.replace('_', ' '), p['count'], fmt(p['median']), fmt(p['mean']),
                         fmt(p['jitter_std']), fmt(p['jitter_p99']), fmt(p['max']), fmt(p['rate_hz'])))
    if rows:
        lines += ['', '## Loop period', '']
        lines += md_table(['events', 'count', 'median [ms]', 'mean [ms]', 'jitter std [ms]',
                            'p99 |dev| [ms]', 'max [ms]', 'rate [Hz]'], rows)
        if loop.get('unanswered_states') is not None:
            lines += ['', f'States without a controller_state answer: {loop["unanswered_states"]}.']
    res = f.get('residual')
    if res:
        lines += ['', '## Model residual', '',
                  f'r = τ_applied − ID(q, q̇, q̈); q̈: {res["qdd_method"]}; applied torque lag: '
                  f'{res["effort_lag"]} sample(s) ({res["effort_lag_method"]}). Fitted mass scale '
                  f'{fmt(res["mass_scale"])} (the arm behaves like the model with masses × that).', '']
        names = list(res['rms'])
        lines += md_table(['', *names],
                           [['RMS [N m]', *[fmt(res['rms'][j]) for j in names]],
                            ['mean [N m]', *[fmt(res['mean'][j]) for j in names]],
                            ['max [N m]', *[fmt(res['max'][j]) for j in names]],
                            ['median abs [N m]', *[fmt(res['median_abs'][j]) for j in names]],
                            ['RMS / RMS(τ)', *[fmt(res['relative_rms'][j]) for j in names]]])
    pw = f.get('power')
    if pw:
        lines += ['', '## Power and energy', '',
                  f'Net energy {fmt(pw["total_energy_J"])} J, positive work {fmt(pw["total_positive_work_J"])} J, '
                  f'peak total power {fmt(pw["peak_total_power_W"])} W.', '']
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


def print_table(summary: Summary):
    print(format_table(summary.figures))
