"""The demo's last step: every bag analysed (``report/<law>/``), the runs compared
(``report/comparison.md``), how each state was answered (:func:`reference_alignment`), the headline
table and ``<output>/report.md``."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from robot_dynamics.analysis.analyze import analyze_bag
from robot_dynamics.analysis.compare import compare_reports
from robot_dynamics.bag.reader import open_bag
from robot_dynamics.ros.serialization import decoded
from robot_dynamics.trajectory.sampled import PlanSampler


def analyse(demo, results) -> int:
    """Analyse every bag (``report/<law>/``), compare them (``report/comparison.md``), write
    ``report.md`` and print the headline table. Returns 0."""
    report_dir = demo.out / 'report'
    summaries = []
    for r in results:
        s = analyze_bag(r.bag, model=demo.model, out_dir=report_dir / r.law, label=r.law)
        summaries.append(s)
        r.alignment = reference_alignment(r.bag)
        a = r.alignment
        if a['states'] and a['own'] < a['states']:
            r.notes.append(f"{a['states'] - a['own']} of {a['states']} states were answered with the reference "
                           f"of the previous step ({a['previous']}), the next ({a['next']}) or another "
                           f"({a['other']}): the relay's setpoint lost the race to the state it belongs to")
    comparison = compare_reports(summaries, report_dir, labels=[r.law for r in results])
    demo.figures = {r.law: s.figures for r, s in zip(results, summaries)}
    table = headline(results, summaries)
    text = write_report(demo, results, summaries, table, comparison)
    demo.stream.write('\n' + table + '\n')
    demo.stream.write(f'\nreport: {text}\ncomparison: {comparison}\n')
    demo.stream.flush()
    return 0

def write_report(demo, results, summaries, table, comparison) -> Path:
    """``<output>/report.md``: what ran, the headline table, saturation, the plots."""
    lines = ['# robot_dynamics demo', '',
             f'Model **{demo.model.name}** ({demo.model.dof} joints: {", ".join(demo.model.joint_names)}), '
             f'plant in lock-step at dt = {demo.o.dt * 1e3:g} ms, {demo.o.duration:g} s of simulated time per '
             f'law from the start of the trajectory.', '',
             f'Trajectory: {demo.trajectory_origin}; played as `trajectory.yaml`:', '', '```',
             demo.trajectory.table(), '```', '',
             f'Gains (closed-loop bandwidth {demo.o.bandwidth:g} rad/s, critically damped):', '']
    lines += ['| law | K_p | K_d |', '|---|---|---|']
    for r in results:
        unit = ('1/s², 1/s (× D(q))' if r.law == 'computed_torque' else 'N m/rad, N m s/rad')
        lines.append(f'| {r.law} | {", ".join(f"{x:.4g}" for x in r.kp)} | '
                     f'{", ".join(f"{x:.4g}" for x in r.kd)} ({unit}) |')
    lines += ['', '## Headline', '', '```', table, '```', '']
    sat_lines = []
    for r, s in zip(results, summaries):
        sat = (s.figures.get('saturation') or {})
        share = sat.get('any')
        if share:
            joints = [j for j, v in (sat.get('per_joint') or {}).items() if v]
            sat_lines.append(f'- **{r.law}: commands saturated in {share * 100:.3g} % of the samples** '
                             f'(joints {", ".join(joints)}).')
        else:
            sat_lines.append(f'- {r.law}: no command saturated.')
    lines += ['## Saturation', ''] + sat_lines + ['']
    notes = [(r.law, n) for r, s in zip(results, summaries) for n in s.notes] + \
            [(r.law, n) for r in results for n in r.notes]
    if notes:
        lines += ['## Notes', ''] + [f'- {law}: {n}' for law, n in notes] + ['']
    lines += ['## Runs', '']
    for r, s in zip(results, summaries):
        lines.append(f'- {r.law}: bag `bags/{r.law}/` ({r.messages} messages), report `report/{r.law}/report.md`, '
                     f'{r.wall_s:.1f} s wall ({demo.o.duration / r.sim_s:.2f}× real time while running), '
                     f'node logs `logs/{r.law}/`')
    pngs = sorted(p.name for p in comparison.parent.glob('compare_*.png'))
    lines += ['', 'Side-by-side tables and plots: [report/comparison.md](report/comparison.md).', '']
    lines += [f'![{Path(p).stem}](report/{p})' for p in pngs]
    path = demo.out / 'report.md'
    path.write_text('\n'.join(lines) + '\n', encoding='utf-8')
    return path


def reference_alignment(bag_path, tolerance=1e-9) -> dict:
    """How each state was answered: the controller's q_d (``controller_state``, stamped with the
    state it answers) against the recorded plan (``trajectory``) sampled at that stamp, and one
    step before/after. Returns {'states', 'own', 'previous', 'next', 'other'} (counts)."""
    plan, rows = None, []
    with open_bag(bag_path) as bag:
        for m, msg in decoded(bag, ['/trajectory', '/controller_state']):
            if m.topic == '/trajectory':
                plan = PlanSampler.from_message(msg)
            else:
                rows.append((msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec,
                             np.asarray(msg.position)))
    out = {'states': len(rows), 'own': 0, 'previous': 0, 'next': 0, 'other': 0}
    if plan is None or not rows:
        return out
    stamps = np.array([r[0] for r in rows])
    step = int(np.median(np.diff(stamps))) if len(stamps) > 1 else 0
    for stamp, q_d in rows:
        for key, shift in (('own', 0), ('previous', -step), ('next', step)):
            if np.max(np.abs(q_d - plan.sample_at_stamp(stamp + shift)[0])) <= tolerance:
                out[key] += 1
                break
        else:
            out['other'] += 1
    return out


def headline(results, summaries) -> str:
    """The demo's headline table: one column per law, and the ratio of the tracking errors."""
    def g(figures, *keys):
        """figures[k1][k2]..., or None where a level is missing."""
        value = figures
        for k in keys:
            value = value.get(k) if isinstance(value, dict) else None
        return value

    def peak(f):
        tq = f.get('torque') or {}
        src = tq.get('commanded') if (tq.get('commanded') or {}).get('samples') else tq.get('applied')
        vals = [v for v in ((src or {}).get('peak') or {}).values() if v is not None]
        return max(vals) if vals else None

    figs = [s.figures for s in summaries]
    rows = [('tracking RMS [rad]', [g(f, 'tracking', 'overall_rms') for f in figs], '.3g'),
            ('tracking max [rad]', [g(f, 'tracking', 'overall_max') for f in figs], '.3g'),
            ('final error [rad]', [g(f, 'tracking', 'overall_final') for f in figs], '.3g'),
            ('torque peak [N m]', [peak(f) for f in figs], '.4g'),
            ('saturated [% of samples]', [None if g(f, 'saturation', 'any') is None else 100 * g(f, 'saturation', 'any')
                                          for f in figs], '.3g'),
            ('states analysed', [f.get('samples') for f in figs], 'd'),
            ('answered with own reference [%]', [None if not r.alignment.get('states') else
                                                 100.0 * r.alignment['own'] / r.alignment['states']
                                                 for r in results], '.4g')]
    head = ['figure'] + [r.law for r in results]
    body = [[name] + ['-' if v is None else format(v, fmt) for v in vals] for name, vals, fmt in rows]
    rms = {r.law: g(f, 'tracking', 'overall_rms') for r, f in zip(results, figs)}
    widths = [max(len(x[i]) for x in [head] + body) for i in range(len(head))]
    out = ['  '.join(h.ljust(w) for h, w in zip(head, widths)), '  '.join('-' * w for w in widths)]
    out += ['  '.join(c.ljust(w) for c, w in zip(b, widths)) for b in body]
    if rms.get('pd_gravity') and rms.get('computed_torque'):
        out.append(f'computed torque tracks {rms["pd_gravity"] / rms["computed_torque"]:.3g}x better than '
                   f'PD + gravity (RMS error ratio)')
    return '\n'.join(out)
