r"""From samples (t, q, q̇, τ) to an identified, physically consistent model.

1. q̈ (and q̇ when the samples have none) by a Savitzky–Golay derivative: the polynomial of
   order ``polyorder`` fitted by least squares over a centred window of ``window`` samples,
   differentiated at its centre. The window is symmetric, so the filter is zero-phase (no lag).
   From q̇ (default, order 3, 11 samples = 11 ms at 1 kHz) or from q (order 4, 21 samples).
2. Optional down-sampling (every k-th sample, after the derivative).
3. Y(q, q̇, q̈) (:mod:`.parameters`), base parameters by QR, (weighted) least squares
   (:mod:`.estimate`); the effort lag (samples by which ``effort`` trails the state it acted on:
   1 for ``simulated_plant``) is the one of 0..3 with the smallest residual, unless given.
4. The physical full set nearest the nominal model that reproduces the base parameters
   (:mod:`.feasible`), and the model with it (:func:`.parameters.with_parameters`).

No rclpy here.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from robot_dynamics.identification import estimate as est
from robot_dynamics.identification.feasible import DEFAULT_REGULARISATION, feasible_parameters
from robot_dynamics.identification.parameters import (
    DEFAULT_QR_TOLERANCE,
    FRICTION_KINDS,
    IdentificationError,
    Regressor,
    base_parameters,
    layout_of,
    model_parameters,
    with_parameters,
)

if TYPE_CHECKING:
    from robot_dynamics.model.robot_model import RobotModel

LAGS = (0, 1, 2, 3)
SHIFT_ROWS = 50_000           # rows that decide the q̈ timing (the whole run decides the parameters)


@dataclass
class Options:
    friction: tuple = FRICTION_KINDS
    qdd_from: str = 'velocity'            # 'velocity' | 'position'
    window: int = None                    # samples (odd); default 11 (velocity) or 21 (position)
    polyorder: int = None                 # default 3 (velocity) or 4 (position)
    every: int = 1                        # keep every k-th sample
    weighted: bool = True
    qr_tolerance: float = DEFAULT_QR_TOLERANCE
    max_condition: float = est.DEFAULT_MAX_CONDITION
    effort_lag: int = None                # None: chosen among LAGS
    qdd_shift: float = None               # samples the q̈ estimate is moved later: 0 or 0.5; None: the better
    regularisation: float = DEFAULT_REGULARISATION

    def filter_settings(self):
        if self.qdd_from not in ('velocity', 'position'):
            raise IdentificationError(f'qdd_from must be velocity or position, got {self.qdd_from!r}')
        w = self.window or (11 if self.qdd_from == 'velocity' else 21)
        p = self.polyorder or (3 if self.qdd_from == 'velocity' else 4)
        w = int(w) | 1
        if p >= w or p < (1 if self.qdd_from == 'velocity' else 2):
            raise IdentificationError(f'Savitzky-Golay order {p} does not fit a window of {w} samples '
                                      f'(need {2 if self.qdd_from == "position" else 1} <= order < window)')
        return w, p


def derivatives(t: ArrayLike, q: ArrayLike, qd: ArrayLike, options: Options):
    """(q̇, q̈, description). q̇ is taken as given unless it is missing (NaN) or qdd_from='position'."""
    from robot_dynamics.analysis.metrics import savgol_derivative
    t = np.asarray(t, float)
    w, p = options.filter_settings()
    N = q.shape[0]
    if N < w + 2:
        raise IdentificationError(f'{N} samples: too few for a {w}-sample derivative window')
    dt = np.diff(t)
    h = float(np.median(dt))
    if not h > 0:
        raise IdentificationError('the time stamps do not increase')
    if np.max(np.abs(dt - h)) > 0.01 * h:
        raise IdentificationError(f'the samples are not evenly spaced (steps from {dt.min():.3g} to '
                                  f'{dt.max():.3g} s); '
                                  'the derivative filter needs a constant rate (resample the data first)')
    no_velocity = qd is None or not np.isfinite(qd).all()
    if options.qdd_from == 'position' or no_velocity:
        qd_out = savgol_derivative(q, w, p, h, deriv=1)
        qdd = savgol_derivative(q, w, p, h, deriv=2)
        what = (f'q_dot and q_ddot from q by a Savitzky-Golay derivative (order {p}, window {w} samples '
                f'= {w * h * 1e3:.3g} ms, zero-phase)')
        if no_velocity and options.qdd_from != 'position':
            what += ' (the data have no velocities)'
        return qd_out, qdd, what
    qdd = savgol_derivative(qd, w, p, h, deriv=1)
    return np.asarray(qd, float), qdd, (f'q_ddot from q_dot by a Savitzky-Golay derivative (order {p}, '
                                        f'window {w} '
                                        f'samples = {w * h * 1e3:.3g} ms, zero-phase)')


@dataclass
class Identification:
    nominal: object               # RobotModel
    model: object                 # the identified RobotModel (physical parameters)
    layout: object
    base: object
    estimate: object              # est.Estimate
    theta_nominal: np.ndarray
    theta: np.ndarray             # the physical full set
    feasible: object
    derivative: str = ''
    samples_used: int = 0
    qdd_shift: float = 0.0
    notes: list = field(default_factory=list)

    def predict(self, q, qd, qdd, which='identified') -> np.ndarray:
        """τ (N, n) of the identified (or 'nominal') parameters through the regressor."""
        th = self.theta if which == 'identified' else self.theta_nominal
        return Regressor(self.nominal, self.layout)(q, qd, qdd) @ th


def identify_samples(model: RobotModel, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike, tau: ArrayLike,
                     options: Options | None = None, *, taus: dict | None = None,
                     prepared=None) -> Identification:
    """Identify from aligned (N, n) arrays in ``model.joint_names`` order. ``tau[k]`` is the torque
    reported with state k; the effort lag L pairs state k with tau[k + L]. ``taus`` ({lag: (N, n)})
    gives the lag candidates directly (used after down-sampling)."""
    options = options or Options()
    q, qd, qdd, tau = (np.asarray(x, float) for x in (q, qd, qdd, tau))
    if not (q.shape == qd.shape == qdd.shape == tau.shape) or q.ndim != 2 or q.shape[1] != model.dof:
        raise IdentificationError(f'expected (N, {model.dof}) arrays in the joint order '
                                  f'{list(model.joint_names)}, '
                                  f'got {q.shape}, {qd.shape}, {qdd.shape}, {tau.shape}')
    if not np.isfinite(tau).any():
        raise IdentificationError('the data hold no applied torques (effort): identification needs them')
    layout, base, normal = prepared or prepare(model, q, qd, qdd, tau, options, taus)
    theta_nom = model_parameters(model, layout)
    e = est.solve(normal, base.of(theta_nom), weighted=options.weighted, max_condition=options.max_condition,
                  lag=options.effort_lag, names=base.names)
    feas = feasible_parameters(layout, base, e.theta_b, theta_nom, std=e.std,
                               regularisation=options.regularisation)
    identified = with_parameters(model, layout, feas.theta)
    return Identification(nominal=model, model=identified, layout=layout, base=base, estimate=e,
                          theta_nominal=theta_nom, theta=feas.theta, feasible=feas, samples_used=e.samples)


def prepare(model, q, qd, qdd, tau, options, taus=None, base=None):
    """(layout, base parameters, accumulated normal equations)."""
    layout = layout_of(model, options.friction)
    base = base or base_parameters(model, layout, options.qr_tolerance)
    reg = Regressor(model, layout)
    if taus is None:
        lags = LAGS if options.effort_lag is None else (int(options.effort_lag),)
        taus = {L: est.shifted(tau, L) for L in lags}
    return layout, base, est.accumulate(reg, base, q, qd, qdd, taus)


def _ols_rms(normal):
    """The smallest overall OLS residual RMS over the lags of ``normal``."""
    G = normal.G.sum(0)
    best = np.inf
    for li in range(len(normal.lags)):
        th = est._solve(G, normal.b[li].sum(0))[0]
        res = est._residual(normal.G, normal.b[li], normal.t[li], th)
        best = min(best, float(np.sqrt(res.sum() / max(normal.count[li].sum(), 1))))
    return best


def identify_run(model: RobotModel, t: ArrayLike, q: ArrayLike, qd: ArrayLike, tau: ArrayLike,
                 options: Options | None = None) -> Identification:
    """Identify from a recorded run: derivatives, down-sampling, then :func:`identify_samples`."""
    options = options or Options()
    q, tau = np.asarray(q, float), np.asarray(tau, float)
    qd, qdd, what = derivatives(t, q, qd, options)
    w, _p = options.filter_settings()
    h = w // 2                           # the polynomial at the ends extrapolates: leave them out
    qdd[:h] = np.nan
    qdd[q.shape[0] - h:] = np.nan
    lags = LAGS if options.effort_lag is None else (int(options.effort_lag),)
    taus = {L: est.shifted(tau, L) for L in lags}
    k = max(1, int(options.every))
    if k > 1:
        idx = np.arange(0, q.shape[0], k)
        q, qd, qdd, tau = q[idx], qd[idx], qdd[idx], tau[idx]
        taus = {L: T[idx] for L, T in taus.items()}
    shifts = (0.0, 0.5) if options.qdd_shift is None else (float(options.qdd_shift),)
    if any(sh not in (0.0, 0.5) for sh in shifts):
        raise IdentificationError(f'qdd_shift must be 0 or 0.5 samples, got {options.qdd_shift}')
    def shifted_qdd(sh):
        if not sh:
            return qdd
        a = np.full_like(qdd, np.nan)     # the derivative half a sample later: the mean over [k, k+1]
        a[:-1] = 0.5 * (qdd[:-1] + qdd[1:])
        return a

    base = base_parameters(model, layout_of(model, options.friction), options.qr_tolerance)
    candidates = []
    if len(shifts) > 1:               # chosen on at most SHIFT_ROWS rows spread over the run
        step = max(1, -(-q.shape[0] // SHIFT_ROWS))
        sub = slice(0, None, step)
        for sh in shifts:
            a = shifted_qdd(sh)
            normal = prepare(model, q[sub], qd[sub], a[sub], tau[sub], options,
                             {L: T[sub] for L, T in taus.items()}, base=base)[2]
            candidates.append((_ols_rms(normal), sh))
        sh = min(candidates)[1]
    else:
        sh = shifts[0]
    a = shifted_qdd(sh)
    prepared = prepare(model, q, qd, a, tau, options, taus, base=base)
    res = identify_samples(model, q, qd, a, tau, options, taus=taus, prepared=prepared)
    if len(shifts) > 1:
        what += (f'; q_ddot taken half a sample later (the mean over [k, k+1]: residual '
                 f'{candidates[1][0]:.3g} vs {candidates[0][0]:.3g} N m at the sample)' if sh else
                 f'; q_ddot at the sample (residual {candidates[0][0]:.3g} vs {candidates[1][0]:.3g} N m '
                 'half a '
                 f'sample later)')
    res.derivative = what + (f'; every {k}th sample used' if k > 1 else '')
    res.qdd_shift = sh
    return res
