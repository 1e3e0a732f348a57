"""report.md, summary.json and the torque plots of an identification. No rclpy here."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from robot_dynamics.identification.parameters import INERTIAL_NAMES

PLOT_POINTS = 4000


def _g(x, digits=4):
    return f'{x:.{digits}g}'


def validation_figures(ident, data, options):
    """Residual RMS per joint of the nominal and the identified model on other data (same filter,
    the identification's effort lag)."""
    from robot_dynamics.identification.estimate import shifted
    from robot_dynamics.identification.identify import derivatives
    qd, qdd, _what = derivatives(data.t, data.q, data.qd, options)
    if getattr(ident, 'qdd_shift', 0.0):       # the q̈ timing the identification chose
        qdd = np.concatenate([0.5 * (qdd[:-1] + qdd[1:]), np.full((1, qdd.shape[1]), np.nan)])
    w, _p = options.filter_settings()
    h = w // 2
    tau = shifted(data.tau, ident.estimate.lag)
    rows = np.arange(h, data.q.shape[0] - h)
    rows = rows[np.isfinite(tau[rows]).all(1) & np.isfinite(qdd[rows]).all(1)]
    q, qd, qdd, tau = data.q[rows], qd[rows], qdd[rows], tau[rows]
    pred = ident.predict(q, qd, qdd)
    nom = ident.predict(q, qd, qdd, 'nominal')
    rms = lambda e: np.sqrt(np.mean(e ** 2, axis=0))   # noqa: E731
    return {'source': data.source, 'samples': int(rows.size), 'rms_before': rms(tau - nom),
            'rms_after': rms(tau - pred),
            'tau_rms': rms(tau), 'arrays': (data.t[rows], tau, nom, pred)}


def prediction_arrays(ident, data, options):
    return validation_figures(ident, data, options)['arrays']


def plot_torques(path, joints, arrays, title):
    from robot_dynamics.analysis.plots import _plt
    plt = _plt()
    t, tau, nom, pred = arrays
    step = max(1, t.size // PLOT_POINTS)
    n = len(joints)
    fig, axes = plt.subplots(n, 1, figsize=(9, 1.8 * n + 0.6), sharex=True, squeeze=False)
    for j, ax in enumerate(axes[:, 0]):
        ax.plot(t[::step], tau[::step, j], 'k', lw=1.2, label='measured')
        ax.plot(t[::step], nom[::step, j], color='tab:red', lw=0.8, alpha=0.8, label='nominal model')
        ax.plot(t[::step], pred[::step, j], '--', color='tab:blue', lw=0.9, label='identified model')
        ax.set_ylabel(f'{joints[j]}\n[N m]', fontsize=7)
        ax.tick_params(labelsize=7)
    axes[0, 0].legend(fontsize=7, loc='upper right', ncol=3)
    axes[-1, 0].set_xlabel('t [s]')
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def summary_dict(ident, info, validation=None) -> dict:
    e, L = ident.estimate, ident.layout
    joints = list(ident.nominal.joint_names)
    per = lambda v: {j: float(x) for j, x in zip(joints, v)}   # noqa: E731
    theta_nom_b = ident.base.of(ident.theta_nominal)
    out = {
        'model': info.get('model'), 'bag': info.get('bag'), 'written': info.get('written'),
        'samples': e.samples, 'derivative': ident.derivative, 'effort_lag': e.lag,
        'effort_lag_rms': {str(k): v for k, v in e.lag_rms.items()},
        'friction_terms': list(L.friction), 'weighted_least_squares': e.weighted,
        'parameters': L.size, 'base_parameters': ident.base.count, 'qr_tolerance': ident.base.tolerance,
        'condition_number': e.condition, 'scaled_condition_number': e.scaled_condition,
        'rms_before': per(e.rms_before), 'rms_after': per(e.rms_after), 'torque_rms': per(e.tau_rms),
        'base': [{'name': nm, 'nominal': float(a), 'estimate': float(b), 'std': float(s)}
                 for nm, a, b, s in zip(ident.base.names, theta_nom_b, e.theta_b, e.std)],
        'physical': {'method': ident.feasible.status, 'base_mismatch': ident.feasible.base_mismatch},
        'full': {nm: {'nominal': float(a), 'identified': float(b)}
                 for nm, a, b in zip(L.names, ident.theta_nominal, ident.theta)},
        'seconds': info.get('seconds', {}),
    }
    if validation is not None:
        out['validation'] = {'bag': validation['source'], 'samples': validation['samples'],
                             'rms_before': per(validation['rms_before']),
                             'rms_after': per(validation['rms_after']),
                             'torque_rms': per(validation['tau_rms'])}
    return out


def write_report(out_dir, ident, info, validation=None, plots=()) -> Path:
    out_dir = Path(out_dir)
    s = summary_dict(ident, info, validation)
    (out_dir / 'summary.json').write_text(json.dumps(s, indent=1) + '\n')
    e, L = ident.estimate, ident.layout
    joints = list(ident.nominal.joint_names)
    lines = [f'# Identification of {ident.nominal.name}', '',
             f'* data: `{info.get("bag")}`, {e.samples} states; {ident.derivative}',
             f'* effort lag: {e.lag} sample(s) (residual RMS by lag: '
             + ', '.join(f'{k}: {_g(v, 3)} N m' for k, v in e.lag_rms.items()) + ')',
             f'* parameters: {L.size} (10 inertial per link; friction terms: '
             f'{", ".join(L.friction) or "none"}); '
             f'base parameters: {ident.base.count} (QR tolerance {ident.base.tolerance:g})',
             f'* {"weighted" if e.weighted else "ordinary"} least squares; condition number of the base '
             'regressor '
             f'{_g(e.condition)} (column-scaled {_g(e.scaled_condition)})',
             f'* physical parameter set: {ident.feasible.status}; largest base-parameter mismatch '
             f'{ident.feasible.base_mismatch:.2g} (relative)',
             f'* written: `{info.get("written")}`', '',
             '## Torque residual RMS per joint [N m]', '',
             '| joint | torque RMS | nominal model | identified model |'
             + (' validation: nominal | validation: identified |' if validation else ''),
             '|---|---|---|---|' + ('---|---|' if validation else '')]
    for j, name in enumerate(joints):
        row = f'| {name} | {_g(e.tau_rms[j])} | {_g(e.rms_before[j])} | {_g(e.rms_after[j])} |'
        if validation:
            row += f' {_g(validation["rms_before"][j])} | {_g(validation["rms_after"][j])} |'
        lines.append(row)
    lines += ['', '## Base parameters', '',
              '| # | combination | nominal | estimate | std | std [%] |', '|---|---|---|---|---|---|']
    nom_b = ident.base.of(ident.theta_nominal)
    for i, (nm, a, b, sd) in enumerate(zip(ident.base.names, nom_b, e.theta_b, e.std)):
        rel = 100 * sd / abs(b) if abs(b) > 0 else float('inf')
        lines.append(f'| {i + 1} | `{nm}` | {_g(a)} | {_g(b)} | {sd:.2g} | {rel:.2g} |')
    lines += ['', '## Physical parameters per link (nominal → identified)', '',
              '| link | mass [kg] | COM [m] (joint frame) | ' + ' | '.join(
                  {'viscous': 'f_v [N m s]', 'coulomb': 'f_c [N m]', 'armature': 'I_a [kg m²]'}[f]
                  for f in L.friction) + ' |',
              '|---|---|---|' + '---|' * len(L.friction)]
    for k in range(L.n):
        a, b = ident.theta_nominal[10 * k:10 * k + 10], ident.theta[10 * k:10 * k + 10]
        com = lambda p: '(' + ', '.join(f'{x / p[0]:.4f}' for x in p[1:4]) + ')'   # noqa: E731
        row = f'| {ident.nominal.link_names[k]} | {a[0]:.4g} → {b[0]:.4g} | {com(a)} → {com(b)} |'
        for f in L.friction:
            sl = L.friction_slice(f)
            row += f' {ident.theta_nominal[sl][k]:.3g} → {ident.theta[sl][k]:.3g} |'
        lines.append(row)
    lines += ['', f'Inertial parameters per link, in order: {", ".join(INERTIAL_NAMES)} (about the joint '
              'frame origin; all of them in summary.json). Only the base combinations are determined by the '
              'data; the rest is the physical set nearest the nominal model.', '']
    for p in plots:
        lines += [f'![{Path(p).stem}]({Path(p).name})', '']
    path = out_dir / 'report.md'
    path.write_text('\n'.join(lines))
    return path
