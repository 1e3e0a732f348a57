r"""The pieces a trajectory is made of. Each starts where the previous one ended (position q₀),
lasts ``duration`` seconds and is sampled at local time t ∈ [0, duration] as (q, q̇, q̈), in rad,
rad/s, rad/s² (m, m/s, m/s² for prismatic joints), vectors of the n joints.

* :class:`Hold` — q = q₀.
* :class:`Step` — q = q_target from t = 0 on (a jump: the classic step-response test input).
* :class:`Sine` — q_i = c_i + A_i sin(2π f_i t + φ_i), c_i = q₀_i − A_i sin φ_i (continuous in
  position at t = 0); q̇_i = 2π f_i A_i cos(·), q̈_i = −(2π f_i)² A_i sin(·).
* :class:`Move` — q = q₀ + (q_f − q₀) s(t) with a normalised profile s (LSPB = trapezoidal
  velocity, or the quintic), so every joint arrives at q_f at t = T, together.
"""
from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from robot_dynamics.trajectory.profiles import LSPB, Quintic

# (q, q̇, q̈): three (n,) arrays at one time, or three (m, n) arrays at m times
Sample = tuple[np.ndarray, np.ndarray, np.ndarray]

TWO_PI = 2.0 * math.pi


def _rows(t):
    """(t as a 1-D array, whether the caller passed a scalar)."""
    arr = np.asarray(t, dtype=float)
    return np.atleast_1d(arr), arr.ndim == 0


def _out(q, qd, qdd, scalar):
    if scalar:
        return q[0], qd[0], qdd[0]
    return q, qd, qdd


class Segment:
    """Common interface: ``kind``, ``name``, ``start``, ``end``, ``duration``, ``sample(t)``."""

    kind = 'segment'

    def __init__(self, start, duration, name=None):
        self.start = np.array(start, dtype=float)
        self.duration = float(duration)
        self.name = name

    @property
    def end(self) -> np.ndarray:
        return self.sample(self.duration)[0]

    @property
    def target(self):
        """The waypoint this segment ends at, if it has one (moves and steps), else None."""
        return None

    def sample(self, t: float | ArrayLike) -> Sample:
        """(q, q̇, q̈) at local time t (scalar → three (n,) arrays; array of m → three (m, n))."""
        raise NotImplementedError

    def peaks(self) -> tuple[np.ndarray, np.ndarray]:
        """(max |q̇_i|, max |q̈_i|) per joint over the segment, from the closed form."""
        raise NotImplementedError

    def position_range(self):
        """(min q_i, max q_i) per joint over the segment."""
        raise NotImplementedError

    def describe(self) -> str:
        return self.kind


class _AtRest(Segment):
    """A segment that holds one position, ``_held``, with q̇ = q̈ = 0."""

    _held: np.ndarray

    def sample(self, t):
        t, scalar = _rows(t)
        q = np.broadcast_to(self._held, (t.size, self._held.size)).copy()
        zero = np.zeros_like(q)
        return _out(q, zero, zero.copy(), scalar)

    def peaks(self):
        z = np.zeros_like(self.start)
        return z, z.copy()


class Hold(_AtRest):
    kind = 'hold'

    def __init__(self, start, duration, name=None):
        super().__init__(start, duration, name)
        self._held = self.start

    def position_range(self):
        return self.start.copy(), self.start.copy()


class Step(_AtRest):
    """Jump to ``target`` at t = 0 and stay there (q̇ = q̈ = 0: the reference is discontinuous)."""

    kind = 'step'

    def __init__(self, start, target, duration, name=None):
        super().__init__(start, duration, name)
        self._target = np.array(target, dtype=float)
        self._held = self._target

    @property
    def target(self):
        return self._target.copy()

    def position_range(self):
        return np.minimum(self.start, self._target), np.maximum(self.start, self._target)


class Sine(Segment):
    """q_i = c_i + A_i sin(2π f_i t + φ_i), centred so q(0) = q₀. A in rad, f in Hz, φ in rad."""

    kind = 'sine'

    def __init__(self, start, amplitude, frequency, duration, phase=0.0, name=None):
        super().__init__(start, duration, name)
        n = self.start.size
        self.amplitude = np.broadcast_to(np.asarray(amplitude, dtype=float), (n,)).copy()
        self.frequency = np.broadcast_to(np.asarray(frequency, dtype=float), (n,)).copy()
        self.phase = np.broadcast_to(np.asarray(phase, dtype=float), (n,)).copy()
        self.centre = self.start - self.amplitude * np.sin(self.phase)
        self._w = TWO_PI * self.frequency

    def sample(self, t):
        t, scalar = _rows(t)
        arg = self._w * t[:, None] + self.phase
        s, c = np.sin(arg), np.cos(arg)
        q = self.centre + self.amplitude * s
        qd = self.amplitude * self._w * c
        qdd = -self.amplitude * self._w ** 2 * s
        return _out(q, qd, qdd, scalar)

    def peaks(self):
        a = np.abs(self.amplitude)
        return a * self._w, a * self._w ** 2

    def position_range(self):
        """Exact extremes of the sine over [0, duration]: the end points and every crest/trough
        the phase passes through."""
        lo, hi = np.empty_like(self.start), np.empty_like(self.start)
        for i in range(self.start.size):
            a, w, p = self.amplitude[i], self._w[i], self.phase[i]
            p_end = p + w * self.duration
            vals = [math.sin(p), math.sin(p_end)]
            if w > 0:
                # crests at π/2 + 2kπ, troughs at −π/2 + 2kπ inside [p, p_end]
                for base in (0.5 * math.pi, -0.5 * math.pi):
                    k = math.ceil((p - base) / TWO_PI)
                    if base + k * TWO_PI <= p_end:
                        vals.append(math.sin(base))
            v = a * np.array(vals)
            lo[i] = self.centre[i] + v.min()
            hi[i] = self.centre[i] + v.max()
        return lo, hi

    def describe(self) -> str:
        return 'sine'


class Move(Segment):
    """Point-to-point move q = q₀ + Δq s(t), Δq = target − q₀, with a normalised profile
    (:class:`~robot_dynamics.trajectory.profiles.LSPB` or :class:`~robot_dynamics.trajectory.profiles.Quintic`)."""

    def __init__(self, start, target, profile, name=None):
        super().__init__(start, profile.duration, name)
        self._target = np.array(target, dtype=float)
        self.delta = self._target - self.start
        self.profile = profile
        self.kind = 'trapezoid' if isinstance(profile, LSPB) else 'quintic'

    @property
    def target(self):
        return self._target.copy()

    def sample(self, t):
        t, scalar = _rows(t)
        s, sd, sdd = self.profile(t)
        q = self.start + np.outer(s, self.delta)
        qd = np.outer(sd, self.delta)
        qdd = np.outer(sdd, self.delta)
        if not scalar:
            # land exactly on the waypoint (no rounding residue) at and after T
            q[t >= self.duration] = self._target
        elif t[0] >= self.duration:
            q[0] = self._target
        return _out(q, qd, qdd, scalar)

    @property
    def end(self) -> np.ndarray:
        return self._target.copy()

    def peaks(self):
        d = np.abs(self.delta)
        return d * self.profile.peak_rate, d * self.profile.peak_acceleration

    def position_range(self):
        return np.minimum(self.start, self._target), np.maximum(self.start, self._target)

    def describe(self) -> str:
        if isinstance(self.profile, LSPB):
            return f'trapezoid (blend {self.profile.blend_time:.3g} s)'
        return 'quintic'


__all__ = ['Hold', 'Move', 'Segment', 'Sine', 'Step', 'LSPB', 'Quintic']
