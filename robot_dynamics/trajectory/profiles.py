r"""Normalised time-scaling profiles s(t): 0 → 1, the shapes every move is built from.

A point-to-point move from q₀ to q_f (vectors, n joints) is q(t) = q₀ + (q_f − q₀) s(t). All joints
share the one s(t), so they start together, **arrive together** and move along the straight line
between the two waypoints in joint space. A joint limit |q̇_i| ≤ V_i, |q̈_i| ≤ A_i becomes a limit
on s: ṡ ≤ V_i / |Δq_i| and s̈ ≤ A_i / |Δq_i|, so the profile is planned once with the tightest
joint's ratio (:func:`normalised_limits`). No rclpy, no ROS: plain NumPy and ``math``.

Two shapes (Spong, Hutchinson & Vidyasagar, *Robot Modeling and Control*, 5.5):

* :class:`LSPB`, the linear segment with parabolic blends (trapezoidal velocity): constant
  acceleration ``a`` for the blend time t_b = v/a, cruise at ``v``, constant deceleration to rest
  at T = 1/v + v/a. If v²/a ≥ 1 the cruise phase vanishes (triangular profile: t_b = T/2 = 1/√a,
  peak ṡ = √a).
* :class:`Quintic`, the minimum-jerk polynomial s(τ) = 10τ³ − 15τ⁴ + 6τ⁵, τ = t/T: zero
  velocity **and** acceleration at both ends; peak ṡ = 15/(8T) at τ = ½, peak |s̈| = 10/(√3 T²)
  at τ = (3 ∓ √3)/6.
"""
from __future__ import annotations

import math

import numpy as np

# peak values of the normalised quintic: max ṡ·T and max |s̈|·T²
QUINTIC_PEAK_VELOCITY = 15.0 / 8.0
QUINTIC_PEAK_ACCELERATION = 10.0 / math.sqrt(3.0)

# with only a duration given, an LSPB spends this share of T in each blend (v = 1/(T(1 − b)))
DEFAULT_BLEND_FRACTION = 1.0 / 3.0

# s: a time this close to an LSPB blend corner counts as the corner (takes the value on its right)
_CORNER_EPS = 1e-10

# relative slack when a stated duration is compared with the minimum one
_TIME_TOLERANCE = 1e-9


class ProfileError(ValueError):
    """A profile that cannot be built with the given limits/duration (the message says why)."""


def normalised_limits(delta, max_velocity, max_acceleration):
    """The limits on ṡ and s̈ that keep every joint within its own: min_i V_i/|Δq_i| and
    min_i A_i/|Δq_i| over the joints that move (``inf`` where nothing limits)."""
    delta = np.abs(np.asarray(delta, dtype=float))
    moving = delta > 0.0
    if not moving.any():
        return math.inf, math.inf
    v = np.asarray(max_velocity, dtype=float) * np.ones_like(delta)
    a = np.asarray(max_acceleration, dtype=float) * np.ones_like(delta)
    return float(np.min(v[moving] / delta[moving])), float(np.min(a[moving] / delta[moving]))


class LSPB:
    """The normalised trapezoidal profile: s(0) = 0, s(T) = 1, ṡ(0) = ṡ(T) = 0.

    Args:
        v: cruise rate ṡ (1/s), > 0.
        a: blend acceleration s̈ (1/s²), > 0, with v²/a ≤ 1 (else there is no cruise phase;
           then pass v = √a: the triangular profile).
    The duration is T = 1/v + v/a and the blend time t_b = v/a.
    """

    def __init__(self, v: float, a: float):
        if not (v > 0.0 and a > 0.0 and math.isfinite(v) and math.isfinite(a)):
            raise ProfileError(f'LSPB needs a finite cruise rate and acceleration > 0, got v={v}, a={a}')
        if v * v / a > 1.0 + 1e-12:
            raise ProfileError(f'LSPB with v={v}, a={a} has no cruise phase: use v = sqrt(a)')
        self.v = float(v)
        self.a = float(a)
        self.blend_time = self.v / self.a
        self.duration = 1.0 / self.v + self.blend_time

    @classmethod
    def fastest(cls, v_max: float, a_max: float) -> 'LSPB':
        """The minimum-time profile under ṡ ≤ v_max, s̈ ≤ a_max (both finite)."""
        if not math.isfinite(a_max):
            raise ProfileError('a trapezoidal move without a duration needs a finite max_acceleration '
                               '(max_velocity defaults to the joint velocity limits)')
        if v_max * v_max / a_max >= 1.0:       # never reaches v_max: triangular
            return cls(math.sqrt(a_max), a_max)
        return cls(v_max, a_max)

    @staticmethod
    def minimum_duration(v_max: float, a_max: float) -> float:
        """The shortest T that respects both limits (0 with no finite limit)."""
        if math.isinf(a_max):
            return 0.0 if math.isinf(v_max) else 1.0 / v_max
        if v_max * v_max / a_max >= 1.0:
            return 2.0 / math.sqrt(a_max)
        return 1.0 / v_max + v_max / a_max

    @classmethod
    def with_duration(cls, duration: float, v_max=math.inf, a_max=math.inf,
                      blend_fraction: float = DEFAULT_BLEND_FRACTION) -> 'LSPB':
        """A profile lasting exactly ``duration`` within the limits.

        The blends take ``blend_fraction`` of T each (v = 1/(T(1 − b)), a = v/(bT)) when the limits
        allow it; otherwise the acceleration is set to ``a_max`` and v is the smaller root of
        v² − a T v + a = 0 (the gentlest cruise that still arrives at T). Raises ProfileError if
        T is shorter than :meth:`minimum_duration`.
        """
        T = float(duration)
        if not (math.isfinite(T) and T > 0.0):
            raise ProfileError(f'duration must be a finite number > 0 s, got {duration}')
        if not 0.0 < blend_fraction <= 0.5:
            raise ProfileError(f'blend_fraction must be in (0, 0.5], got {blend_fraction}')
        t_min = cls.minimum_duration(v_max, a_max)
        if T < t_min * (1.0 - _TIME_TOLERANCE):
            raise ProfileError(f'{T:.6g} s is too short: the limits need at least {t_min:.6g} s')
        v = 1.0 / (T * (1.0 - blend_fraction))
        a = v / (blend_fraction * T)
        if v <= v_max and a <= a_max:
            return cls(v, a)
        a = a_max
        disc = max(0.0, a * a * T * T - 4.0 * a)
        v = 0.5 * (a * T - math.sqrt(disc))
        v = min(v, math.sqrt(a))               # the triangular bound, against rounding
        return cls(v, a)

    def __call__(self, t):
        """s, ṡ, s̈ at time(s) ``t`` (s; scalars or arrays). Before 0 and from T on the profile is
        at rest (s = 0 or 1, ṡ = s̈ = 0); s̈ jumps to ±a at the blends' outer ends, by design."""
        raw = np.asarray(t, dtype=float)
        tb, T, v, a = self.blend_time, self.duration, self.v, self.a
        t = np.clip(raw, 0.0, T)
        # at a blend corner (to within rounding of the caller's time arithmetic): the right-hand value
        rise = t < tb - _CORNER_EPS
        fall = t >= T - tb - _CORNER_EPS
        s = np.where(rise, 0.5 * a * t * t,
                     np.where(fall, 1.0 - 0.5 * a * (T - t) ** 2, 0.5 * a * tb * tb + v * (t - tb)))
        sd = np.where(rise, a * t, np.where(fall, a * (T - t), v))
        sdd = np.where(rise, a, np.where(fall, -a, 0.0))
        outside = (raw < 0.0) | (raw >= T)
        sdd = np.where(outside, 0.0, sdd)
        sd = np.where(outside, 0.0, sd)
        return s, sd, sdd

    @property
    def peak_rate(self) -> float:
        return self.v

    @property
    def peak_acceleration(self) -> float:
        return self.a


class Quintic:
    """The normalised minimum-jerk profile s(τ) = 10τ³ − 15τ⁴ + 6τ⁵, τ = t/T."""

    def __init__(self, duration: float):
        T = float(duration)
        if not (math.isfinite(T) and T > 0.0):
            raise ProfileError(f'duration must be a finite number > 0 s, got {duration}')
        self.duration = T

    @staticmethod
    def minimum_duration(v_max: float, a_max: float) -> float:
        """The shortest T with peak ṡ = 15/(8T) ≤ v_max and peak |s̈| = 10/(√3 T²) ≤ a_max."""
        t_v = QUINTIC_PEAK_VELOCITY / v_max if math.isfinite(v_max) else 0.0
        t_a = math.sqrt(QUINTIC_PEAK_ACCELERATION / a_max) if math.isfinite(a_max) else 0.0
        return max(t_v, t_a)

    @classmethod
    def fastest(cls, v_max: float, a_max: float) -> 'Quintic':
        T = cls.minimum_duration(v_max, a_max)
        if T <= 0.0:
            raise ProfileError('a quintic move without a duration needs a finite max_velocity or '
                               'max_acceleration (or joint velocity limits)')
        return cls(T)

    @classmethod
    def with_duration(cls, duration: float, v_max=math.inf, a_max=math.inf) -> 'Quintic':
        q = cls(duration)
        t_min = cls.minimum_duration(v_max, a_max)
        if q.duration < t_min * (1.0 - _TIME_TOLERANCE):
            raise ProfileError(f'{q.duration:.6g} s is too short: the limits need at least {t_min:.6g} s')
        return q

    def __call__(self, t):
        T = self.duration
        tau = np.clip(np.asarray(t, dtype=float) / T, 0.0, 1.0)
        tau2 = tau * tau
        s = tau2 * tau * (10.0 + tau * (-15.0 + 6.0 * tau))
        sd = 30.0 * tau2 * (1.0 - tau) ** 2 / T
        sdd = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / (T * T)
        return s, sd, sdd

    @property
    def peak_rate(self) -> float:
        return QUINTIC_PEAK_VELOCITY / self.duration

    @property
    def peak_acceleration(self) -> float:
        return QUINTIC_PEAK_ACCELERATION / self.duration ** 2
