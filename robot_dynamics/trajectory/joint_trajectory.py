r"""A ``trajectory_msgs/JointTrajectory`` as the joint_trajectory_controller (JTC) samples it.

:func:`check_trajectory` turns the fields of a message (joint names, per point positions,
velocities, accelerations and ``time_from_start``) into a :class:`JointTrajectory` in the
controller's joint order, or refuses it with a :class:`TrajectoryRejected` (``cause`` for the
counter, the text for the log). :meth:`JointTrajectory.sample` gives q, q̇ and the analytic q̈
at any time, segment by segment as JTC's ``splines`` interpolation does:

* the degree of a segment comes from what **both** of its ends give: positions only → linear,
  positions + velocities → cubic (Hermite), positions + velocities + accelerations → quintic;
* an unstamped trajectory (``start_ns`` 0) starts at its first sample, a stamped one at its
  stamp;
* the first segment runs from the state at the start time (:meth:`JointTrajectory.begin`:
  the measured q, q̇, with q̈ = 0) to the first point; a first point at ``time_from_start`` ≤
  the time already elapsed at the start has no first segment;
* before the start time the start state is held; after the last point the last point's
  position is held (q̇ = q̈ = 0).

Refused (the cause in brackets): no joint names or a name twice [``duplicate_joint``], a name
that is not controlled [``unknown_joint``], a controlled joint missing [``missing_joint``],
a point without one position per joint or with velocities / accelerations neither empty nor
one per joint [``wrong_length``], a non-finite value [``non_finite``], a finite value beyond the
input bounds of :mod:`robot_dynamics.bounds` (position, velocity, acceleration) [``out_of_range``],
``time_from_start`` negative or not strictly increasing [``time_not_increasing``], given joint
limits a point's position outside them [``outside_limits``]. A trajectory
without points ("stop") is accepted whatever its ``joint_names``. Points given only as velocities
(JTC integrates them) are refused too [``wrong_length``]: this controller needs positions.

Times are integer nanoseconds (the node's clock). No rclpy here.
"""
from __future__ import annotations

import numpy as np

from robot_dynamics.bounds import ACCELERATION_BOUND, OUT_OF_RANGE, POSITION_BOUND, VELOCITY_BOUND, detail

CAUSES = ('unknown_joint', 'missing_joint', 'duplicate_joint', 'wrong_length', 'non_finite',
          'out_of_range', 'time_not_increasing', 'outside_limits')
LINEAR, CUBIC, QUINTIC = 'linear', 'cubic', 'quintic'


class TrajectoryRejected(ValueError):
    """A trajectory that cannot be used: ``cause`` (one of :data:`CAUSES`) and the reason."""

    def __init__(self, cause: str, message: str):
        super().__init__(message)
        self.cause = cause


def check_trajectory(joints, names, points, start_ns: int, lower=None, upper=None) -> 'JointTrajectory':
    """The trajectory of a message, in the order of ``joints``.

    Args:
        joints: the controlled joint names (the output order).
        names: ``joint_names`` of the message.
        points: a sequence of ``(positions, velocities, accelerations, time_from_start_ns)``
            (sequences of floats, each in ``names`` order; velocities / accelerations may be empty).
        start_ns: the start time on the node's clock (the header stamp); 0 = at the first
            sample (:meth:`JointTrajectory.begin`), as JTC starts an unstamped trajectory.
        lower, upper: optional joint position limits (rad or m, in ``joints`` order; ±inf = none):
            a point outside them is refused (the spline between points is not checked here).

    Raises:
        TrajectoryRejected: with the cause and a reason naming the joint, point and field.
    """
    joints = list(joints)
    names = list(names)
    n = len(joints)
    if not points:
        return JointTrajectory(joints, np.zeros(0), np.zeros((0, n)), np.zeros((0, n)), np.zeros((0, n)),
                               np.zeros(0, bool), np.zeros(0, bool), start_ns)
    dup = sorted({j for j in names if names.count(j) > 1})
    if dup:
        raise TrajectoryRejected('duplicate_joint', f'joint_names lists {dup} more than once')
    unknown = [j for j in names if j not in joints]
    if unknown:
        raise TrajectoryRejected('unknown_joint', f'joint_names has {unknown}, not controlled here '
                                 f'(controlled joints: {joints})')
    missing = [j for j in joints if j not in names]
    if missing:
        raise TrajectoryRejected('missing_joint', f'joint_names lacks {missing}: every controlled joint '
                                 f'must be in the trajectory (controlled joints: {joints})')
    order = np.array([names.index(j) for j in joints], dtype=np.intp)
    m = len(points)
    P, V, A = np.zeros((m, n)), np.zeros((m, n)), np.zeros((m, n))
    has_v, has_a = np.zeros(m, bool), np.zeros(m, bool)
    t = np.zeros(m)
    prev = None
    for k, (pos, vel, acc, tfs_ns) in enumerate(points):
        if len(pos) != n:
            raise TrajectoryRejected('wrong_length', f'points[{k}].positions has {len(pos)} values, expected '
                                     f'{n} (one per joint_names entry)')
        for field, arr, dest, flag in (('velocities', vel, V, has_v), ('accelerations', acc, A, has_a)):
            if len(arr) not in (0, n):
                raise TrajectoryRejected('wrong_length', f'points[{k}].{field} has {len(arr)} values, '
                                         f'expected 0 or {n}')
            if len(arr):
                dest[k] = np.asarray(arr, dtype=float)[order]
                flag[k] = True
        P[k] = np.asarray(pos, dtype=float)[order]
        if not (np.isfinite(P[k]).all() and np.isfinite(V[k]).all() and np.isfinite(A[k]).all()):
            raise TrajectoryRejected('non_finite', f'points[{k}] has a non-finite position, velocity or '
                                     'acceleration')
        if (np.abs(P[k]).max() > POSITION_BOUND or np.abs(V[k]).max() > VELOCITY_BOUND
                or np.abs(A[k]).max() > ACCELERATION_BOUND):
            raise TrajectoryRejected(OUT_OF_RANGE, f'points[{k}] has ' + detail(
                OUT_OF_RANGE, joints, position=P[k], velocity=V[k], acceleration=A[k]))
        if lower is not None:
            _check_limits(k, joints, P[k], lower, upper)
        tfs_ns = int(tfs_ns)
        if tfs_ns < 0 or (prev is not None and tfs_ns <= prev):
            why = 'is negative' if tfs_ns < 0 else f'is not after points[{k - 1}] ({prev * 1e-9:g} s)'
            raise TrajectoryRejected('time_not_increasing',
                                     f'points[{k}].time_from_start = {tfs_ns * 1e-9:g} s {why}')
        prev = tfs_ns
        t[k] = tfs_ns
    return JointTrajectory(joints, t, P, V, A, has_v, has_a, start_ns)


def _check_limits(k, joints, q, lower, upper):
    for i, (v, lo, hi) in enumerate(zip(q, lower, upper)):
        if not lo <= v <= hi:
            side, limit = ('below its lower', lo) if v < lo else ('above its upper', hi)
            raise TrajectoryRejected('outside_limits', f'points[{k}].positions: {joints[i]} = {v:.6g} is {side} '
                                     f'limit {limit:.6g} (the model\'s joint limits: a trajectory must stay '
                                     'within them; a setpoint would be clamped)')


def segment(kind, T, qa, va, aa, qb, vb, ab, tau):
    """q, q̇, q̈ at ``tau`` (s, clamped to [0, T]) on a segment of duration ``T`` from state a to b."""
    tau = min(max(tau, 0.0), T)
    if kind == LINEAR:
        v = (qb - qa) / T
        return qa + v * tau, v, np.zeros_like(qa)
    if kind == CUBIC:
        dq = qb - qa
        c2 = (3.0 * dq - (2.0 * va + vb) * T) / T ** 2
        c3 = (-2.0 * dq + (va + vb) * T) / T ** 3
        return (qa + tau * (va + tau * (c2 + tau * c3)), va + tau * (2.0 * c2 + 3.0 * c3 * tau),
                2.0 * c2 + 6.0 * c3 * tau)
    # quintic: q(0), q'(0), q''(0), q(T), q'(T), q''(T) matched
    T2, T3 = T * T, T ** 3
    h = qb - qa - va * T - 0.5 * aa * T2
    dv = vb - va - aa * T
    da = ab - aa
    c3 = (10.0 * h - 4.0 * dv * T + 0.5 * da * T2) / T3
    c4 = (-15.0 * h + 7.0 * dv * T - da * T2) / (T3 * T)
    c5 = (6.0 * h - 3.0 * dv * T + 0.5 * da * T2) / (T3 * T2)
    q = qa + tau * (va + tau * (0.5 * aa + tau * (c3 + tau * (c4 + tau * c5))))
    qd = va + tau * (aa + tau * (3.0 * c3 + tau * (4.0 * c4 + 5.0 * c5 * tau)))
    qdd = aa + tau * (6.0 * c3 + tau * (12.0 * c4 + 20.0 * c5 * tau))
    return q, qd, qdd


class JointTrajectory:
    """A checked trajectory (see :func:`check_trajectory`); arrays in ``joints`` order, times in
    ns from the start. ``empty`` (no points) means "stop": the caller holds its position."""

    def __init__(self, joints, t_ns, P, V, A, has_v, has_a, start_ns):
        self.joints = tuple(joints)
        self.t_ns = np.asarray(t_ns, dtype=np.int64)
        self.P, self.V, self.A = P, V, A
        self.has_v, self.has_a = has_v, has_a
        self.start_ns = int(start_ns)
        self._begin = None            # (t_ns absolute, q, qd) of the first segment

    @property
    def empty(self) -> bool:
        return len(self.t_ns) == 0

    @property
    def end_ns(self) -> int:
        """Absolute time of the last point (the start time for an empty trajectory)."""
        return self.start_ns + (int(self.t_ns[-1]) if len(self.t_ns) else 0)

    def kind(self, k: int) -> str:
        """The interpolation from point k to k+1 (k = -1: from the start state to point 0)."""
        v = self.has_v[k + 1] and (k < 0 or self.has_v[k])
        a = self.has_a[k + 1] and (k < 0 or self.has_a[k])
        return QUINTIC if v and a else CUBIC if v else LINEAR

    def begin(self, now_ns: int, q, qd):
        """Fix the start state: the state (q, q̇; q̈ = 0) at ``now_ns`` ≥ ``start_ns``, the
        first time the trajectory is sampled (an unstamped trajectory starts then)."""
        if self.start_ns == 0:
            self.start_ns = int(now_ns)
        self._begin = (int(now_ns), np.array(q, dtype=float), np.array(qd, dtype=float))

    def sample(self, now_ns: int):
        """(q, q̇, q̈) at ``now_ns`` (absolute, node clock); :meth:`begin` first."""
        if self._begin is None:
            raise RuntimeError('JointTrajectory.sample before begin()')
        t0, q0, v0 = self._begin
        rel = now_ns - self.start_ns
        tk = self.t_ns
        z = np.zeros_like(q0)
        if now_ns < t0:               # before the start state (a sample from the past)
            return q0.copy(), z, z.copy()
        if rel >= tk[-1]:
            return self.P[-1].copy(), z, z.copy()
        k = int(np.searchsorted(tk, rel, side='right')) - 1     # segment k -> k+1 (k = -1: first)
        if k < 0:                     # (begun before the first point's time: rel < tk[0])
            ta = t0 - self.start_ns
            qa, va, aa = q0, v0, z
        else:
            ta = int(tk[k])
            qa, va, aa = self.P[k], self.V[k], self.A[k]
        kind = self.kind(k)
        if kind == LINEAR:
            va = aa = z
        elif kind == CUBIC:
            aa = z
        b = k + 1
        T = (int(tk[b]) - ta) * 1e-9
        return segment(kind, T, qa, va, aa, self.P[b], self.V[b], self.A[b], (rel - ta) * 1e-9)


def duration_ns(sec: int, nanosec: int) -> int:
    """A builtin_interfaces/Duration as integer ns."""
    return int(sec) * 1_000_000_000 + int(nanosec)


__all__ = ['CAUSES', 'JointTrajectory', 'TrajectoryRejected', 'check_trajectory', 'segment', 'duration_ns',
           'LINEAR', 'CUBIC', 'QUINTIC']
