r"""The reference acceleration q̈_d for computed torque, from a stream of velocity setpoints.

A ``sensor_msgs/JointState`` setpoint has no acceleration field, so q̈_d is either zero or the
backward difference of consecutive velocity setpoints over their time stamps:

    q̈_d,k = (q̇_d,k − q̇_d,k−1) / (t_k − t_{k−1})

held until the next setpoint. The first setpoint, a gap longer than ``max_gap`` (a new
stream after a pause is not an acceleration) and a stamp that does not increase (t_k ≤ t_{k−1})
give q̈_d = 0 and restart the difference from that setpoint.

No rclpy here.
"""
from __future__ import annotations

import numpy as np

from robot_dynamics.control.gains import ControlConfigError

MODES = ('differentiate', 'zero')


class ReferenceAcceleration:
    """q̈_d from velocity setpoints (``mode='differentiate'``) or always zero (``'zero'``).

    Args:
        n: number of joints.
        mode: ``'differentiate'`` or ``'zero'``.
        max_gap: largest stamp difference (s) still differentiated.
    """

    def __init__(self, n: int, mode: str = 'differentiate', max_gap: float = 0.5):
        if mode not in MODES:
            raise ControlConfigError(f'reference_acceleration: must be one of {", ".join(MODES)}, got {mode!r}')
        self.n = n
        self.mode = mode
        self.max_gap_ns = int(max_gap * 1e9)
        self._zero = np.zeros(n)
        self._zero.flags.writeable = False
        self.reset()

    def reset(self):
        """Forget the previous setpoint (the next one gives q̈_d = 0)."""
        self._t = None
        self._v = None

    def update(self, stamp_ns: int, qd: np.ndarray) -> np.ndarray:
        """Take the velocity setpoint ``qd`` (n,) stamped ``stamp_ns`` (integer ns); return q̈_d
        (n,) (a read-only zero array when there is no estimate)."""
        if self.mode == 'zero':
            return self._zero
        t_prev, v_prev = self._t, self._v
        self._t, self._v = stamp_ns, qd
        if t_prev is None:
            return self._zero
        dt = stamp_ns - t_prev
        if dt <= 0 or dt > self.max_gap_ns:
            return self._zero
        return (qd - v_prev) * (1e9 / dt)
