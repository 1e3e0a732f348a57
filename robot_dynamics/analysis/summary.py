"""What an analysis returns: :class:`Summary` (figures, series, derived arrays, model) and the
headline table of its figures (:func:`headline_rows`, :func:`format_table`).

The bottom of the analysis layer: :mod:`~robot_dynamics.analysis.analyze` computes a Summary,
:mod:`~robot_dynamics.analysis.report` writes it, :mod:`~robot_dynamics.analysis.compare` puts
several side by side; none of them imports a module above it.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np

from robot_dynamics.analysis.run import RunSeries


@dataclass
class Summary:
    """The result of an analysis: ``figures`` (JSON-ready mapping, also ``summary.json``), the
    aligned ``series`` (numpy), the derived arrays, the model used, and where the report went."""

    figures: dict
    series: RunSeries
    derived: dict = field(default_factory=dict)       # error, qdd, residual, latency_s, power ...
    model: object = None
    out_dir: Optional[Path] = None
    label: str = ''

    @property
    def notes(self) -> list:
        return self.figures.get('notes', [])

    def headline(self) -> list:
        """(label, overall value, per-joint values) rows of the headline table, formatted."""
        return headline_rows(self.figures)

    def table(self) -> str:
        return format_table(self.figures)

    def to_json(self) -> str:
        return json.dumps(self.figures, indent=2, default=json_default)


def json_default(x):
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(type(x).__name__)


def clean(x):
    """NaN/inf -> None, numpy -> Python, recursively (JSON has no NaN)."""
    if isinstance(x, dict):
        return {k: clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [clean(v) for v in x]
    if isinstance(x, np.ndarray):
        return clean(x.tolist())
    if isinstance(x, (np.floating, float)):
        v = float(x)
        return v if math.isfinite(v) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


# --- the headline table ---------------------------------------------------------------------------

def fmt(x, scale=1.0, digits=4):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return '-'
    return f'{x * scale:.{digits}g}'


def headline_rows(f) -> list:
    """[(label, overall, [per joint...]), ...] of the main figures (strings)."""
    J = f.get('joints', [])
    rows = []

    def per(d, scale=1.0):
        return [fmt((d or {}).get(j), scale) for j in J]
    tr = f.get('tracking')
    if tr:
        rows.append(('tracking RMS [rad]', fmt(tr['overall_rms']), per(tr['rms'])))
        rows.append(('tracking max [rad]', fmt(tr['overall_max']), per(tr['max'])))
        rows.append(('final error [rad]', fmt(tr['overall_final']), per(tr['final'])))
    tt = f.get('task_tracking')
    if tt:
        for key, what, unit in (('position', 'task position error', 'm'),
                                ('orientation', 'task orientation error', 'rad')):
            rows.append((f'{what} RMS / max / final [{unit}]',
                         f"{fmt(tt[f'{key}_rms_{unit}'])} / {fmt(tt[f'{key}_max_{unit}'])} / "
                         f"{fmt(tt[f'{key}_final_{unit}'])}", [''] * len(J)))
    tq = f.get('torque', {})
    src = 'applied' if tq.get('applied', {}).get('samples') else 'commanded'
    if tq.get(src, {}).get('samples'):
        peaks = [v for v in tq[src]['peak'].values() if v is not None]
        rows.append((f'torque peak [N m] ({src})', fmt(max(peaks) if peaks else None), per(tq[src]['peak'])))
        rows.append((f'torque RMS [N m] ({src})', '', per(tq[src]['rms'])))
    sat = f.get('saturation')
    if sat:
        rows.append(('saturated [% of samples]', fmt(sat['any'], 100, 3), per(sat['per_joint'], 100)))
    res = f.get('residual')
    if res:
        rows.append(('model residual RMS [N m]', fmt(res['overall_rms']), per(res['rms'])))
        rows.append(('fitted mass scale', fmt(res['mass_scale']), [''] * len(J)))
    lat = f.get('latency')
    if lat:
        rows.append(('latency p50/p99/max [ms]', f"{fmt(lat['p50_ms'], 1, 3)} / {fmt(lat['p99_ms'], 1, 3)} / "
                                                 f"{fmt(lat['max_ms'], 1, 3)}", [''] * len(J)))
    loop = f.get('loop', {}).get('joint_states_received')
    if loop and loop.get('count'):
        rows.append(('state period [ms] / jitter', f"{fmt(loop['median'], 1, 4)} / {fmt(loop['jitter_std'], 1, 3)}",
                     [''] * len(J)))
    pw = f.get('power')
    if pw:
        rows.append(('energy [J] (positive work)', f"{fmt(pw['total_energy_J'])} ({fmt(pw['total_positive_work_J'])})",
                     per(pw['energy_J'])))
    steps = f.get('steps') or []
    if len(steps) <= 3:
        for s in steps:
            rows.append((f"step {s['joint']} @ {s['time']:.4g} s: rise/OS/settle",
                         f"{fmt(s['rise_time'], 1e3, 3)} ms / {fmt(s['overshoot'], 1, 3)} % / "
                         f"{fmt(s['settling_time'], 1e3, 4) + ' ms' if s['settled'] else 'not settled'}",
                         [''] * len(J)))
    else:
        def med(key, scale=1.0):
            v = [s[key] for s in steps if s[key] is not None]
            return fmt(float(np.median(v)) if v else None, scale, 3)
        settled = sum(1 for s in steps if s['settled'])
        rows.append((f'{len(steps)} steps: median rise / OS / settle',
                     f"{med('rise_time', 1e3)} ms / {med('overshoot')} % / {med('settling_time', 1e3)} ms "
                     f"({settled} settled)", [''] * len(J)))
    return rows


def format_table(f) -> str:
    """The headline table as text (what ``robot-dynamics analyze`` prints)."""
    rows = headline_rows(f)
    J = f.get('joints', [])
    head = ['figure', 'overall'] + list(J)
    body = [[r[0], r[1]] + list(r[2]) for r in rows]
    widths = [max(len(str(x[i])) for x in [head] + body) for i in range(len(head))]
    lines = [f"run: {f.get('bag', {}).get('path', '?')}  ({f.get('duration_s', 0):.3f} s, {f.get('samples')} states, "
             f"reference: {f.get('reference') or 'none'}, model: "
             f"{(f.get('model') or {}).get('name') or 'none'})"]
    lines.append('  '.join(h.ljust(w) for h, w in zip(head, widths)))
    lines.append('  '.join('-' * w for w in widths))
    for b in body:
        lines.append('  '.join(str(x).ljust(w) for x, w in zip(b, widths)))
    for n in f.get('notes', []):
        lines.append(f'note: {n}')
    return '\n'.join(lines)
