r"""Follow a plan given as points — a trajectory_msgs/JointTrajectory's — at any time t.

A :class:`PlanSampler` interpolates between consecutive points (t_i, q_i, q̇_i, q̈_i) with the
quintic Hermite polynomial that matches position, velocity and acceleration at both ends
(cubic Hermite when the points carry no accelerations, linear when they carry positions only).
On the interval [t_i, t_i + h], with τ = t − t_i and Δ = q_{i+1} − q_i:

    q(τ) = q_i + q̇_i τ + ½ q̈_i τ² + c₃ τ³ + c₄ τ⁴ + c₅ τ⁵
    c₃ = (20 Δ − (8 q̇_{i+1} + 12 q̇_i) h − (3 q̈_i − q̈_{i+1}) h²) / (2 h³)
    c₄ = (−30 Δ + (14 q̇_{i+1} + 16 q̇_i) h + (3 q̈_i − 2 q̈_{i+1}) h²) / (2 h⁴)
    c₅ = (12 Δ − 6 (q̇_{i+1} + q̇_i) h − (q̈_i − q̈_{i+1}) h²) / (2 h⁵)

which reproduces any polynomial of degree ≤ 5 exactly. The setpoint generator's plan has a point
at every segment boundary, every LSPB blend corner and just before every step, so holds, steps,
trapezoids and quintics come back exactly (to rounding) and sines to ~1e-9 rad at 10 ms spacing
(:meth:`~robot_dynamics.trajectory.Trajectory.plan_times`). This lets a controller in lock-step
sample the reference at each measured state's own stamp instead of using whatever setpoint
arrived last. Before the first point the plan rests at it; after the last, at the last. No rclpy.
"""
from __future__ import annotations

import bisect
import math

import numpy as np

from robot_dynamics.trajectory.segments import Sample


class PlanSampler:
    """Interpolate a plan of m ≥ 1 points for n joints.

    Args:
        times: (m,) increasing times, s (``time_from_start``).
        positions: (m, n).
        velocities, accelerations: (m, n) or None/empty (then a lower-order interpolation).
        joint_names: optional names (n).
        origin_ns: optional: the plan's t = 0 on some clock (JointTrajectory ``header.stamp``).
    Raises ValueError for inconsistent shapes, non-finite values or times that do not increase.
    """

    def __init__(self, times, positions, velocities=None, accelerations=None, joint_names=None, origin_ns=None):
        t = np.asarray(times, dtype=float).ravel()
        q = np.asarray(positions, dtype=float)
        if q.ndim != 2 or q.shape[0] != t.size or t.size == 0:
            raise ValueError(f'positions must be (m, n) with m = len(times) = {t.size} >= 1, got shape {q.shape}')
        m, n = q.shape
        v = self._optional(velocities, (m, n), 'velocities')
        a = self._optional(accelerations, (m, n), 'accelerations')
        if a is not None and v is None:
            raise ValueError('accelerations without velocities: give both, or velocities only, or neither')
        for name, arr in (('times', t), ('positions', q), ('velocities', v), ('accelerations', a)):
            if arr is not None and not np.isfinite(arr).all():
                raise ValueError(f'{name} must be finite')
        if m > 1 and not np.all(np.diff(t) > 0):
            i = int(np.flatnonzero(np.diff(t) <= 0)[0])
            raise ValueError(f'times must increase: point {i + 1} at {t[i + 1]} s follows {t[i]} s')
        if joint_names is not None and len(joint_names) != n:
            raise ValueError(f'{len(joint_names)} joint names for {n} joints')
        self.times = t
        self.positions = q
        self.joint_names = tuple(joint_names) if joint_names is not None else None
        self.origin_ns = origin_ns
        self.dof = n
        self.order = 5 if a is not None else (3 if v is not None else 1)
        self.duration = float(t[-1] - t[0]) if m else 0.0
        self._t = t.tolist()
        self._zero = np.zeros(n)
        self._coef = self._coefficients(t, q, v, a) if m > 1 else None

    @staticmethod
    def _optional(arr, shape, name):
        if arr is None:
            return None
        arr = np.asarray(arr, dtype=float)
        if arr.size == 0:
            return None
        if arr.shape != shape:
            raise ValueError(f'{name} must be {shape} like the positions, got {arr.shape}')
        return arr

    @staticmethod
    def _coefficients(t, q, v, a):
        """(m − 1, 6, n) polynomial coefficients c₀..c₅ per interval."""
        h = np.diff(t)[:, None]
        q0, q1 = q[:-1], q[1:]
        d = q1 - q0
        c = np.zeros((len(h), 6, q.shape[1]))
        c[:, 0] = q0
        if v is None:                     # linear
            c[:, 1] = d / h
            return c
        v0, v1 = v[:-1], v[1:]
        c[:, 1] = v0
        if a is None:                     # cubic Hermite
            c[:, 2] = (3 * d - (2 * v0 + v1) * h) / h ** 2
            c[:, 3] = (-2 * d + (v0 + v1) * h) / h ** 3
            return c
        a0, a1 = a[:-1], a[1:]
        c[:, 2] = 0.5 * a0
        c[:, 3] = (20 * d - (8 * v1 + 12 * v0) * h - (3 * a0 - a1) * h ** 2) / (2 * h ** 3)
        c[:, 4] = (-30 * d + (14 * v1 + 16 * v0) * h + (3 * a0 - 2 * a1) * h ** 2) / (2 * h ** 4)
        c[:, 5] = (12 * d - 6 * (v1 + v0) * h - (a0 - a1) * h ** 2) / (2 * h ** 5)
        return c

    @classmethod
    def from_message(cls, msg) -> PlanSampler:
        """From a trajectory_msgs/JointTrajectory (or anything with its fields)."""
        pts = msg.points
        if not pts:
            raise ValueError('the JointTrajectory has no points')
        times = [p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 for p in pts]
        q = [list(p.positions) for p in pts]
        v = [list(p.velocities) for p in pts] if all(len(p.velocities) for p in pts) else None
        a = [list(p.accelerations) for p in pts] if v is not None and all(len(p.accelerations) for p in pts) else None
        stamp = msg.header.stamp
        return cls(times, q, v, a, joint_names=list(msg.joint_names),
                   origin_ns=stamp.sec * 1_000_000_000 + stamp.nanosec)

    def sample(self, t: float) -> Sample:
        """(q, q̇, q̈) at plan time ``t`` (s): three (n,) arrays."""
        t = float(t)
        if not math.isfinite(t):
            raise ValueError(f'plan time must be finite, got {t}')
        if self._coef is None or t <= self._t[0]:
            return self.positions[0].copy(), self._zero.copy(), self._zero.copy()
        if t >= self._t[-1]:
            return self.positions[-1].copy(), self._zero.copy(), self._zero.copy()
        i = bisect.bisect_right(self._t, t) - 1
        c = self._coef[i]
        x = t - self._t[i]
        q = c[0] + x * (c[1] + x * (c[2] + x * (c[3] + x * (c[4] + x * c[5]))))
        qd = c[1] + x * (2 * c[2] + x * (3 * c[3] + x * (4 * c[4] + x * 5 * c[5])))
        qdd = 2 * c[2] + x * (6 * c[3] + x * (12 * c[4] + x * 20 * c[5]))
        return q, qd, qdd

    def sample_at_stamp(self, stamp_ns: int) -> Sample:
        """(q, q̇, q̈) at the clock time ``stamp_ns`` (needs ``origin_ns``)."""
        if self.origin_ns is None:
            raise ValueError('this plan has no origin stamp')
        return self.sample((int(stamp_ns) - int(self.origin_ns)) * 1e-9)
