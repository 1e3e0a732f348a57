r"""Finite Fourier series, the classic excitation trajectory for identification (Swevers et al. 1997).

Per joint i, with ω_f = 2π f_base and K harmonics::

    q_i(t)  = q_i0 + Σ_k (a_ik / (ω_f k)) sin(ω_f k t) − (b_ik / (ω_f k)) cos(ω_f k t)
    q̇_i(t)  = Σ_k a_ik cos(ω_f k t) + b_ik sin(ω_f k t)
    q̈_i(t)  = Σ_k ω_f k (−a_ik sin(ω_f k t) + b_ik cos(ω_f k t))

periodic with period 1/f_base. As a trajectory segment it starts where the previous one ended,
so q_i0 = q_i(0) + Σ_k b_ik / (ω_f k); it must start (and so end) at rest, Σ_k a_ik = 0 and
Σ_k k b_ik = 0, and it lasts a whole number of periods. Trajectory file segment::

    - {type: fourier, base_frequency: 0.1, periods: 1, a: [[...], ...], b: [[...], ...]}

(``a`` and ``b``: one list of K coefficients per joint, rad/s). No rclpy here.
"""
from __future__ import annotations

import math

import numpy as np

from robot_dynamics.trajectory.segments import TWO_PI, Segment, _out, _rows

REST_TOLERANCE = 1e-9           # |q̇(0)|, |q̈(0)| (relative to the series' scale) counted as rest
SAMPLES_PER_HARMONIC = 64       # dense sampling of one period for the extremes


class FourierSeries:
    """The series alone: q0 (n,), a and b (n, K), base frequency f (Hz)."""

    def __init__(self, q0, a, b, base_frequency):
        self.a = np.atleast_2d(np.asarray(a, float))
        self.b = np.atleast_2d(np.asarray(b, float))
        if self.a.shape != self.b.shape:
            raise ValueError(f'a and b must have the same shape (joints x harmonics), got {self.a.shape} and '
                             f'{self.b.shape}')
        self.q0 = np.broadcast_to(np.asarray(q0, float), (self.a.shape[0],)).copy()
        self.f = float(base_frequency)
        if not (self.f > 0 and math.isfinite(self.f)):
            raise ValueError(f'base_frequency must be a finite number > 0 Hz, got {base_frequency!r}')
        self.w = TWO_PI * self.f
        self.k = np.arange(1, self.a.shape[1] + 1, dtype=float)

    @property
    def period(self) -> float:
        return 1.0 / self.f

    def sample(self, t):
        t = np.atleast_1d(np.asarray(t, float))
        arg = self.w * t[:, None] * self.k[None, :]          # (m, K)
        s, c = np.sin(arg), np.cos(arg)
        wk = self.w * self.k
        q = self.q0 + s @ (self.a / wk).T - c @ (self.b / wk).T
        qd = c @ self.a.T + s @ self.b.T
        qdd = -s @ (self.a * wk).T + c @ (self.b * wk).T
        return q, qd, qdd

    def dense(self, per_harmonic=SAMPLES_PER_HARMONIC):
        m = max(256, per_harmonic * self.a.shape[1])
        return self.sample(np.linspace(0.0, self.period, m, endpoint=False))

    def extremes(self):
        """(min q, max q, max |q̇|, max |q̈|) per joint over a period (densely sampled)."""
        q, qd, qdd = self.dense()
        return q.min(0), q.max(0), np.abs(qd).max(0), np.abs(qdd).max(0)


class Fourier(Segment):
    """A Fourier-series segment of ``periods`` whole periods starting at rest at ``start``."""

    kind = 'fourier'

    def __init__(self, start, a, b, base_frequency, periods=1, name=None):
        a = np.atleast_2d(np.asarray(a, float))
        b = np.atleast_2d(np.asarray(b, float))
        k = np.arange(1, a.shape[1] + 1)
        w = TWO_PI * float(base_frequency)
        start = np.asarray(start, float)
        q0 = start + (b / (w * k)).sum(1)
        self.series = FourierSeries(q0, a, b, base_frequency)
        self.periods = int(periods)
        super().__init__(start, self.periods * self.series.period, name)

    def sample(self, t):
        t, scalar = _rows(t)
        q, qd, qdd = self.series.sample(np.clip(t, 0.0, self.duration))
        return _out(q, qd, qdd, scalar)

    @property
    def end(self):
        return self.start.copy()

    def peaks(self):
        _lo, _hi, v, a = self.series.extremes()
        return v, a

    def position_range(self):
        lo, hi, _v, _a = self.series.extremes()
        return lo, hi

    def describe(self) -> str:
        return f'fourier ({self.series.a.shape[1]} harmonics, {self.series.f:g} Hz, {self.periods} periods)'

    def to_spec(self) -> dict:
        return {'type': 'fourier', 'base_frequency': self.series.f, 'periods': self.periods,
                'a': self.series.a.tolist(), 'b': self.series.b.tolist()}


def rest_violation(a, b, base_frequency):
    """Per joint (|q̇(0)|, |q̈(0)|) = (|Σ_k a_ik|, ω_f |Σ_k k b_ik|)."""
    a, b = np.atleast_2d(a), np.atleast_2d(b)
    k = np.arange(1, a.shape[1] + 1)
    return np.abs(a.sum(1)), TWO_PI * base_frequency * np.abs((b * k).sum(1))


def at_rest_coefficients(a, b):
    """Coefficients with the last harmonic chosen so that the series starts and ends at rest
    (Σ_k a_ik = 0, Σ_k k b_ik = 0); the free ones are the first K−1."""
    a, b = np.array(a, float), np.array(b, float)
    K = a.shape[1]
    a[:, -1] = -a[:, :-1].sum(1)
    b[:, -1] = -(b[:, :-1] * np.arange(1, K)).sum(1) / K
    return a, b
