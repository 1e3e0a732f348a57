"""Joint vectors from message-like arrays, matched **by name** into a fixed joint order.

A ``sensor_msgs/JointState`` carries ``name`` (a list of strings) and ``position``, ``velocity``,
``effort`` (sequences of floats, each either empty or as long as ``name``), in whatever order its
publisher chose. :class:`JointMap` turns such arrays into vectors in a target order (the model's
``joint_names``), and says exactly what is wrong with a message it refuses. It takes plain
sequences (``list``, ``array.array``, numpy arrays), never message types, so it is testable and
usable without ROS.

Causes of refusal (the ``cause`` of :class:`InputRejected`, also the names of the per-cause
counters in the controller's diagnostics):

=================== ==========================================================================
``length_mismatch`` a non-empty array whose length differs from ``len(name)``
``missing_position`` ``position`` is empty
``missing_velocity`` ``velocity`` is empty where the consumer needs it (measured state)
``non_finite``      NaN or ±Inf anywhere in ``position``, ``velocity`` or ``effort`` (every
                    entry, also of joints that are otherwise ignored)
``out_of_range``    a finite value beyond the bounds of :mod:`robot_dynamics.bounds`
                    (|position| <= 1e6, |velocity| <= 1e6, |effort| <= 1e9, SI units), checked
                    like ``non_finite``: physically absurd, so a fault, never computed with
``duplicate_joint`` a name occurs twice
``unknown_joint``   a name not in the target order (only where extra names are not allowed)
``missing_joint``   a joint of the target order is absent
=================== ==========================================================================

A refusal quotes at most a few names and values (:func:`robot_dynamics.bounds.quote_names`),
whatever the size of the message. The name → index resolution is cached for the last ``name``
list seen, so a stream of messages
with the same names (the normal case) costs one list comparison per message.
No rclpy here.
"""
from __future__ import annotations

import math

import numpy as np

from robot_dynamics.bounds import (
    EFFORT_BOUND,
    NON_FINITE,
    POSITION_BOUND,
    VELOCITY_BOUND,
    detail,
    quote_names,
    verdict,
)
from robot_dynamics.exceptions import JointMismatch

CAUSES = ('non_finite', 'out_of_range', 'length_mismatch', 'missing_position', 'missing_velocity',
          'unknown_joint', 'duplicate_joint', 'missing_joint')


class InputRejected(ValueError):
    """A message-like input that cannot be used; ``cause`` is one of :data:`CAUSES` (or another
    short identifier chosen by the caller), ``str(exc)`` says what and which joints."""

    def __init__(self, cause: str, message: str):
        super().__init__(message)
        self.cause = cause


def finite(values) -> bool:
    """True when every entry of a 1-D float sequence is finite.

    ``sum`` propagates NaN and ±Inf (Inf − Inf is NaN), so one Python ``sum`` and one
    ``math.isfinite`` replace an elementwise test (0.1 µs instead of 1 µs for 7 entries). A
    sum that overflows from huge finite entries (> 1e308 in total) is reported as non-finite,
    which is the right answer for a joint vector too. (numpy arrays: ``np.isfinite``.)
    """
    if isinstance(values, np.ndarray):
        return bool(np.isfinite(values).all())
    return math.isfinite(sum(values))


class JointMap:
    """Resolves ``name`` lists against a target joint order and gathers vectors in that order.

    Args:
        joints: the target order (e.g. ``model.joint_names``); names must be unique.
        allow_extra: ignore names that are not in ``joints`` (for measured states that also
            carry a gripper's or another arm's joints). When False they are refused
            (``unknown_joint``).

    Raises:
        JointMismatch: ``joints`` is empty or has duplicates.
    """

    def __init__(self, joints, *, allow_extra: bool = False):
        self.joints = tuple(str(j) for j in joints)
        if not self.joints:
            raise JointMismatch('JointMap: the target joint list is empty')
        dup = sorted({j for j in self.joints if self.joints.count(j) > 1})
        if dup:
            raise JointMismatch(f'JointMap: duplicate target joint name(s) {dup}')
        self.n = len(self.joints)
        self.allow_extra = allow_extra
        self._target = {j: i for i, j in enumerate(self.joints)}
        self._last_names = None
        self._last_index = None
        self._last_identity = False
        self._last_extra = ()

    # --- name resolution ---------------------------------------------------------------------

    def resolve(self, names) -> np.ndarray:
        """The index array ``idx`` with ``values[idx]`` in target order (``idx[i]`` = position
        of ``joints[i]`` in ``names``).

        Raises:
            InputRejected: ``duplicate_joint``, ``unknown_joint`` or ``missing_joint``.
        """
        if names == self._last_names:
            return self._last_index
        names = list(names)
        where = {}
        dups = []
        for k, nm in enumerate(names):
            if nm in where:
                dups.append(nm)
            where[nm] = k
        if dups:
            raise InputRejected('duplicate_joint', f'duplicate joint name(s) {quote_names(sorted(set(dups)))} '
                                                   f'in {quote_names(names)}')
        extra = tuple(nm for nm in names if nm not in self._target)
        if extra and not self.allow_extra:
            raise InputRejected('unknown_joint', f'unknown joint name(s) {quote_names(extra)}; '
                                                 f'expected the joints {quote_names(self.joints)}')
        missing = [j for j in self.joints if j not in where]
        if missing:
            raise InputRejected('missing_joint',
                                f'joint(s) {quote_names(missing)} missing from {quote_names(names)}')
        index = np.array([where[j] for j in self.joints], dtype=np.intp)
        self._last_names = names
        self._last_index = index
        self._last_identity = len(names) == self.n and bool(np.all(index == np.arange(self.n)))
        self._last_extra = extra
        return index

    @property
    def ignored(self) -> tuple:
        """Names of the last resolved list that are not target joints (ignored)."""
        return self._last_extra

    # --- gathering ---------------------------------------------------------------------------

    def gather(self, names, position, velocity=(), effort=(), *, require_velocity: bool = False):
        """Check one message-like set of arrays and return ``(q, qd, effort)`` in target order.

        ``qd`` and ``effort`` are None where the message leaves them empty. Every returned
        array is a new float64 array (the caller may keep it).

        Raises:
            InputRejected: see the module docstring for the causes, checked in this order:
            lengths, finiteness and range, names, and the ``missing_*`` cases.
        """
        m = len(names)
        np_ = len(position)
        nv = len(velocity)
        ne = len(effort)
        if (np_ and np_ != m) or (nv and nv != m) or (ne and ne != m):
            raise InputRejected('length_mismatch',
                                f'{m} names but {np_} positions, {nv} velocities, {ne} efforts '
                                f'(each must be empty or {m})')
        bad = (verdict(position, POSITION_BOUND), verdict(velocity, VELOCITY_BOUND),
               verdict(effort, EFFORT_BOUND))
        if bad != _GOOD:
            cause = NON_FINITE if NON_FINITE in bad else 'out_of_range'
            what = 'non-finite value(s): ' if cause == NON_FINITE else 'value(s) out of range: '
            raise InputRejected(cause, what + detail(cause, names, position=position, velocity=velocity,
                                                     effort=effort))
        if not np_:
            raise InputRejected('missing_position', f'position is empty (names {quote_names(names)})')
        if require_velocity and not nv:
            raise InputRejected('missing_velocity', f'velocity is empty (names {quote_names(names)}); '
                                                    'the measured state needs joint velocities')
        idx = self.resolve(names)
        identity = self._last_identity
        q = _take(position, idx, identity)
        qd = _take(velocity, idx, identity) if nv else None
        tau = _take(effort, idx, identity) if ne else None
        return q, qd, tau


_GOOD = (None, None, None)


def _take(values, idx, identity) -> np.ndarray:
    a = np.asarray(values, dtype=np.float64)
    return a.copy() if identity else a[idx]
