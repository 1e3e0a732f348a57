"""PNG plots of an analysed run (matplotlib, Agg backend: no display needed).

Long runs are thinned for drawing to at most ``MAX_POINTS`` points per line by taking every k-th
sample (the figures themselves always use every sample).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

MAX_POINTS = 8000


def _plt():
    import matplotlib
    matplotlib.use('Agg', force=True)
    import matplotlib.pyplot as plt
    return plt


def _every(n):
    return max(1, int(math.ceil(n / MAX_POINTS)))


def _grid(plt, n, title, height=1.9):
    fig, axes = plt.subplots(n, 1, sharex=True, figsize=(9, 1.2 + height * n), squeeze=False)
    fig.suptitle(title)
    return fig, axes[:, 0]


def _save(fig, path):
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    import matplotlib.pyplot as plt
    plt.close(fig)
    return path


def term_colours(names) -> dict:
    """One colour per controller term, the same in every panel (matplotlib's C0, C1, ... in the
    order of the terms), whether or not a panel draws the term."""
    return {name: f'C{i % 10}' for i, name in enumerate(names)}


def command_minus_applied(series, lag=0):
    """τ_commanded[k] − τ_applied[k + lag] (N, n): what the plant did not apply of the command
    answering state k (saturation, a lost command, the plant's own limits); NaN where either is
    missing. ``lag``: samples by which joint_states.effort trails the state it acted on."""
    tau, cmd = series.tau, series.tau_cmd
    applied = np.full_like(tau, np.nan)
    applied[:tau.shape[0] - lag] = tau[lag:]
    return cmd - applied


def log_floor(values, decades=6.0):
    """A lower limit for a log axis of ``values``: the 1st percentile of the positive finite values,
    but at most ``decades`` below the largest (so a zero start or a 1e-21 rounding residue does not
    stretch the axis over twenty decades); None if there is nothing positive."""
    v = np.asarray(values, float)
    v = v[np.isfinite(v) & (v > 0)]
    if v.size == 0:
        return None
    return float(max(np.percentile(v, 1), v.max() * 10.0 ** -decades))


def write_plots(summary, out_dir, stage=None) -> list:
    """Write the plots of a :class:`~robot_dynamics.analysis.analyze.Summary`; return the paths.
    ``stage``: an optional callable(message), told of each plot before it is drawn."""
    say = stage or (lambda message: None)
    plt = _plt()
    out = Path(out_dir)
    s, d = summary.series, summary.derived
    k = _every(s.t.size)
    t = s.t[::k]
    J = s.joints
    paths = []
    say(f'plots: {out}/*.png ({len(J)} joint(s), {t.size} points per line)')
    if s.joint_reference:
        fig, axes = _grid(plt, len(J), f'positions and reference ({s.reference_source})')
        for i, ax in enumerate(axes):
            ax.plot(t, s.q_d[::k, i], label='q_d (reference)', lw=1.0, color='tab:orange')
            ax.plot(t, s.q[::k, i], label='q (measured)', lw=1.0, color='tab:blue')
            ax.set_ylabel(f'{J[i]}\n[rad]')
        axes[0].legend(loc='upper right', fontsize=8)
        axes[-1].set_xlabel('t [s]')
        paths.append(_save(fig, out / 'positions.png'))
        fig, ax = plt.subplots(figsize=(9, 4))
        for i in range(len(J)):
            ax.plot(t, d['error'][::k, i], lw=0.8, label=J[i])
        ax.set_title('tracking error e = q_d - q')
        ax.set_xlabel('t [s]')
        ax.set_ylabel('e [rad]')
        ax.legend(fontsize=8, ncol=min(4, len(J)))
        ax.grid(alpha=0.3)
        paths.append(_save(fig, out / 'errors.png'))
    if d.get('task_error') is not None:
        e = d['task_error'][::k]
        frame = summary.figures['task_tracking']['tool_frame']
        fig, axes = _grid(plt, 2, f"task-space error of the tool frame '{frame}' against pose_setpoint", height=2.2)
        for ax, part, label in ((axes[0], e[:, :3], '|p_d - p| [m]'), (axes[1], e[:, 3:], '|log(R_d R^T)| [rad]')):
            norm = np.linalg.norm(part, axis=1)
            ax.plot(t, norm, lw=0.9, color='tab:red')
            floor = log_floor(norm)
            if floor is not None:
                ax.set_yscale('log')
                ax.set_ylim(bottom=floor / 2)
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
        axes[-1].set_xlabel('t [s]')
        paths.append(_save(fig, out / 'task_errors.png'))
    # the applied torque, and on its own scale (right) what the plant did not apply of the command:
    # the two torques overlap to the width of a line in a healthy run, their difference does not
    lag = d.get('effort_lag', 0) or 0
    diff = command_minus_applied(s, lag)
    fig, axes = _grid(plt, len(J), f'torques: applied, and commanded - applied (lag {lag} sample(s))')
    for i, ax in enumerate(axes):
        applied = not np.isnan(s.tau[:, i]).all()
        tau = s.tau if applied else s.tau_cmd
        lines = ax.plot(t, tau[::k, i], lw=1.0, color='tab:blue',
                        label='applied (joint_states)' if applied else 'commanded (controller_state)')
        ax.set_ylabel(f'{J[i]}\n[N m]')
        if not np.isnan(diff[:, i]).all():
            ax2 = ax.twinx()
            lines += ax2.plot(t, diff[::k, i], lw=0.8, color='tab:red', label='commanded - applied')
            ax2.set_ylabel('cmd - applied\n[N m]', color='tab:red', fontsize=8)
            ax2.tick_params(axis='y', colors='tab:red', labelsize=7)
        if i == 0:
            ax.legend(lines, [ln.get_label() for ln in lines], loc='upper left', fontsize=8)
    axes[-1].set_xlabel('t [s]')
    paths.append(_save(fig, out / 'torques.png'))
    if s.terms:
        colours = term_colours(s.terms)
        fig, axes = _grid(plt, len(J), 'controller terms (controller_terms)')
        for i, ax in enumerate(axes):
            for name, arr in s.terms.items():
                if np.nanmax(np.abs(arr[:, i])) > 0 if not np.isnan(arr[:, i]).all() else False:
                    ax.plot(t, arr[::k, i], lw=0.8, label=name, color=colours[name])
            ax.set_ylabel(f'{J[i]}\n[N m]')
            ax.legend(loc='upper right', fontsize=7, ncol=4)
        axes[-1].set_xlabel('t [s]')
        paths.append(_save(fig, out / 'terms.png'))
    lat = d.get('latency_s')
    if lat is not None and np.isfinite(lat).any():
        v = lat[np.isfinite(lat)] * 1e3
        fig, ax = plt.subplots(figsize=(7, 4))
        hi = np.percentile(v, 99.9)
        ax.hist(np.clip(v, None, hi), bins=80, color='tab:blue')
        lf = summary.figures.get('latency') or {}
        for key, col in (('p50_ms', 'tab:green'), ('p99_ms', 'tab:red')):
            if lf.get(key) is not None:
                ax.axvline(lf[key], color=col, ls='--', label=f'{key[:3]} {lf[key]:.3g} ms')
        ax.set_yscale('log')
        ax.set_xlabel('latency [ms] (clipped at p99.9)')
        ax.set_ylabel('answers')
        ax.set_title('controller latency')
        ax.legend(fontsize=8)
        paths.append(_save(fig, out / 'latency.png'))
    if 'residual' in d:
        names = d.get('residual_joints', J)
        fig, axes = _grid(plt, len(names), 'model residual tau_applied - ID(q, qd, qdd)', height=1.5)
        for i, ax in enumerate(axes):
            ax.plot(t, d['residual'][::k, i], lw=0.8, color='tab:red')
            ax.set_ylabel(f'{names[i]}\n[N m]')
            ax.grid(alpha=0.3)
        axes[-1].set_xlabel('t [s]')
        paths.append(_save(fig, out / 'residual.png'))
    return paths


def write_comparison_plots(summaries, labels, out_dir) -> list:
    """Overlay plots of several runs: |e| (norm over the joints) and ‖τ‖ against time."""
    plt = _plt()
    out = Path(out_dir)
    paths = []
    with_err = [(s, lab) for s, lab in zip(summaries, labels) if s.series is not None and 'error' in s.derived]
    if with_err:
        fig, ax = plt.subplots(figsize=(9, 4))
        norms = []
        for s, lab in with_err:
            k = _every(s.series.t.size)
            norms.append(np.linalg.norm(np.nan_to_num(s.derived['error'][::k]), axis=1))
            ax.plot(s.series.t[::k], norms[-1], lw=0.9, label=lab)
        ax.set_yscale('log')
        floor = log_floor(np.concatenate(norms))
        if floor is not None:
            ax.set_ylim(bottom=floor / 2)
        ax.set_xlabel('t [s]')
        ax.set_ylabel('|e| [rad]')
        ax.set_title('tracking error norm')
        ax.legend()
        ax.grid(alpha=0.3)
        paths.append(_save(fig, out / 'compare_errors.png'))
    with_tau = [(s, lab) for s, lab in zip(summaries, labels) if s.series is not None]
    if with_tau:
        fig, ax = plt.subplots(figsize=(9, 4))
        for s, lab in with_tau:
            k = _every(s.series.t.size)
            tau = s.series.tau if not np.isnan(s.series.tau).all() else s.series.tau_cmd
            ax.plot(s.series.t[::k], np.linalg.norm(np.nan_to_num(tau[::k]), axis=1), lw=0.9, label=lab)
        ax.set_xlabel('t [s]')
        ax.set_ylabel('|tau| [N m]')
        ax.set_title('torque norm')
        ax.legend()
        ax.grid(alpha=0.3)
        paths.append(_save(fig, out / 'compare_torques.png'))
    return paths
