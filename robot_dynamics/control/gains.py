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
