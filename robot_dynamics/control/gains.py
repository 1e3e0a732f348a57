"""Per-joint gains and effort limits, with a scalar (or one-element list) applying to every joint.

No rclpy here.
"""
from __future__ import annotations

import math

import numpy as np

from robot_dynamics.exceptions import RobotDynamicsError


class ControlConfigError(RobotDynamicsError, ValueError):
    """A controller setting that cannot be used (negative gain, wrong length, unknown law...).
    The message names the setting, the value and what is expected."""


def per_joint(value, n: int, name: str, *, allow_inf: bool = False, minimum: float = 0.0,
              strict: bool = False) -> np.ndarray:
    """``value`` as an (n,) float array: a scalar or a one-element sequence applies to all
    joints, otherwise exactly ``n`` entries.

    Args:
        minimum: every entry must be ≥ ``minimum`` (> with ``strict``).
        allow_inf: +inf is allowed (e.g. "no effort limit").

    Raises:
        ControlConfigError: naming ``name``, the value and the rule broken.
    """
    try:
        a = np.array(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise ControlConfigError(f'{name}: expected a number or a list of {n} numbers, got {value!r}') from None
    if a.size == 1:
        a = np.full(n, a[0])
    if a.shape != (n,):
        raise ControlConfigError(f'{name}: expected 1 value (applied to every joint) or {n} values '
                                 f'(one per joint), got {a.size}: {a.tolist()}')
    bad_nan = np.isnan(a) | (np.isinf(a) & ~(allow_inf & (a > 0)))
    if bad_nan.any():
        what = 'finite or +inf' if allow_inf else 'finite'
        raise ControlConfigError(f'{name}: every entry must be {what}, got {a.tolist()}')
    low = a <= minimum if strict else a < minimum
    if low.any():
        rel = '>' if strict else '>='
        raise ControlConfigError(f'{name}: every entry must be {rel} {minimum:g}, got {a.tolist()}')
    return a


class Gains:
    """Proportional and derivative gains, (n,) each, finite and ≥ 0.

    Units depend on the law: for ``pd`` and ``pd_gravity`` K_p is in N m/rad and K_d in
    N m s/rad (they produce torque); for ``computed_torque`` they shape the error dynamics
    ë + K_d ė + K_p e = 0, so K_p is in 1/s² and K_d in 1/s (K_p = ω², K_d = 2ζω).
    Prismatic joints: N/m, N s/m (or the same 1/s², 1/s for computed torque).
    """

    __slots__ = ('kp', 'kd')

    def __init__(self, kp, kd, n: int):
        self.kp = per_joint(kp, n, 'kp')
        self.kd = per_joint(kd, n, 'kd')

    def __repr__(self):
        return f'Gains(kp={self.kp.tolist()}, kd={self.kd.tolist()})'


class EffortLimits:
    """Symmetric per-joint saturation |τ_i| ≤ limit_i (N m or N; +inf = no limit).

    ``apply(tau)`` returns ``(tau_sat, saturated)``: τ clipped to [−limit, limit] and the
    boolean mask of the joints that were clipped. The clipped amount is reported by the laws
    as the ``saturation`` term (= commanded − unsaturated), never hidden.
    """

    __slots__ = ('limit', '_neg', 'bounded')

    def __init__(self, limit, n: int):
        self.limit = per_joint(limit, n, 'effort_limits', allow_inf=True, minimum=0.0, strict=True)
        self._neg = -self.limit
        self.bounded = bool(np.isfinite(self.limit).any())

    @classmethod
    def from_model(cls, model, override=None) -> 'EffortLimits':
        """The model's effort limits (inf where the model gives none), or ``override`` (a scalar,
        or n values) when it is given and not empty."""
        if override is not None and len(np.atleast_1d(override)) > 0:
            return cls(override, model.dof)
        lim = np.asarray(model.limits.effort, dtype=float)
        lim = np.where(np.isfinite(lim) & (lim > 0), lim, math.inf)
        return cls(lim, model.dof)

    def apply(self, tau: np.ndarray):
        if not self.bounded:
            return tau, np.zeros(tau.shape, dtype=bool)
        sat = np.minimum(np.maximum(tau, self._neg), self.limit)
        return sat, sat != tau

    def __repr__(self):
        return f'EffortLimits({self.limit.tolist()})'


# --- default gains from a closed-loop bandwidth ------------------------------------------------

CONTROL_PERIOD = 1e-3       # s: the loop period the cap below assumes (1 kHz, the plant's default dt)
MAX_RATE_STEP = 0.5         # the fastest closed-loop rate times CONTROL_PERIOD stays at most this
BANDWIDTH_LAWS = ('pd', 'pd_gravity', 'computed_torque')


def coupling_factor(mass_matrix) -> float:
    """λ_max(D⁻¹ diag(D)) ≥ 1: how much faster than 2ζω the fastest mode of diagonal gains
    K = c·diag(D) is, because the joints are coupled (1 for a diagonal D; 9.1 for the UR5e at
    zero, whose wrist inertias are small next to what moves with them)."""
    D = np.asarray(mass_matrix, dtype=float)
    lam = np.linalg.eigvals(np.linalg.solve(D, np.diag(np.diag(D))))
    return max(1.0, float(lam.real.max()))


def bandwidth_gains(model, law: str, q0, bandwidth: float, damping_ratio: float,
                    period: float = CONTROL_PERIOD):
    """Gains that close the loop with natural frequency ω = ``bandwidth`` (rad/s) and damping
    ratio ζ = ``damping_ratio``; returns ``(kp, kd, omega)``: (n,) arrays in model order and the ω
    used.

    * ``computed_torque``: K_p = ω², K_d = 2ζω (1/s², 1/s): ë + K_d ė + K_p e = 0 on a perfect
      model;
    * ``pd``, ``pd_gravity``: K_p = ω² D_ii(q₀), K_d = 2ζω D_ii(q₀) (N m/rad, N m s/rad), D(q₀)
      the mass matrix at ``q0``: each joint, alone, gets ω and ζ;
    * ``gravity``: zeros (no feedback).

    The cap: a discrete loop is stable only while its fastest rate times the period is small
    (semi-implicit Euler at step h: h·K_d/D_ii < 2, < 1 when the command lags one step). The
    fastest rates of these gains are 2ζω·λ (damping) and ω·√λ (stiffness), λ =
    :func:`coupling_factor` of D(q₀) (1 for computed torque); ω is lowered until both, times
    ``period``, are at most :data:`MAX_RATE_STEP` (0.5). At ω = 20 rad/s, ζ = 1 and 1 ms no
    bundled model is capped (the UR5e's rate is 364 1/s: 0.36).

    Raises:
        ControlConfigError: bandwidth or damping ratio not finite and > 0.
    """
    for name, v in (('bandwidth', bandwidth), ('damping_ratio', damping_ratio)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ControlConfigError(f'{name}: must be a finite number > 0, got {v!r}')
    n = model.dof
    if law not in BANDWIDTH_LAWS:
        return np.zeros(n), np.zeros(n), float(bandwidth)
    if law == 'computed_torque':
        d, lam = np.ones(n), 1.0
    else:
        D = model.mass_matrix(np.asarray(q0, dtype=float))
        d, lam = np.diag(D).copy(), coupling_factor(D)
    # the two rates per unit ω; one that underflows to 0 (a damping ratio of 5e-324) caps nothing
    damping_step, stiffness_step = period * 2.0 * damping_ratio * lam, period * math.sqrt(lam)
    w = min(float(bandwidth), MAX_RATE_STEP / damping_step if damping_step > 0 else math.inf,
            MAX_RATE_STEP / stiffness_step if stiffness_step > 0 else math.inf)
    return w * w * d, 2.0 * damping_ratio * w * d, w
