"""Torque commands as the plant receives them: checked, counted, held for a bounded time.

A command is ``n`` finite numbers in the order of the plant's ``joints`` parameter (the layout of
ros2_control's JointGroupEffortController), each within ``|τ| <= 1e9`` N m or N
(:data:`robot_dynamics.bounds.EFFORT_BOUND`: beyond it a command is absurd, not a torque). A bad
one (wrong length, NaN/Inf, out of range, unreadable bytes) is rejected and counted by cause, so
the plant never integrates it; the last good command keeps being applied for
at most ``timeout`` seconds after it arrived, then the plant does what ``on_timeout`` says, and
reports that once per episode (:attr:`CommandInput.events`) until a good command arrives again:

* ``brake`` (the default): the joints are clamped as a real arm's holding brakes clamp them;
  :meth:`CommandInput.torque` returns None, which :meth:`Simulator.step` takes as "brakes
  engaged" (q̇ = 0, q held where the brakes engaged, the brakes supplying g(q));
* ``zero_torque``: zero torque, the arm falls under gravity (limp);
* ``hold_last``: the last good command keeps being applied, however old: a gravity-compensating
  command keeps the arm up, but a command with feedback in it (a PD term, an acceleration) is
  applied to a state it was not computed for, and drives the arm on until commands return.

Before the first good command (and after :meth:`CommandInput.clear`) the torque is zero whatever
``on_timeout`` says (no command has been lost yet). The clock is the caller's: wall time in
real-time mode, simulated time in lock-step mode.
"""
from __future__ import annotations

import numpy as np

from robot_dynamics.bounds import EFFORT_BOUND, NON_FINITE, clip, detail, verdict

NEVER = 'never'          # no good command yet
FRESH = 'fresh'          # a good command within the timeout
TIMED_OUT = 'timed_out'  # the last good command is older than the timeout: on_timeout applies

BRAKE, ZERO_TORQUE, HOLD_LAST = 'brake', 'zero_torque', 'hold_last'
ON_TIMEOUT = (BRAKE, ZERO_TORQUE, HOLD_LAST)
ON_TIMEOUT_TEXT = {BRAKE: 'brakes engaged, joints held', ZERO_TORQUE: 'zero torque',
                   HOLD_LAST: 'holding the last command'}


class CommandInput:
    """Args:
        n: number of joints.
        timeout: seconds a good command is applied after it arrived (> 0).
        order: model index of each entry of a command (None: the model's own order).
        on_timeout: ``'brake'`` | ``'zero_torque'`` | ``'hold_last'`` (see the module docstring);
            may be changed at any time (attribute), it applies from the next :meth:`torque`.
    """

    def __init__(self, n: int, timeout: float, order=None, on_timeout: str = BRAKE):
        self.n = n
        self.timeout = float(timeout)
        self.on_timeout = on_timeout
        self.order = None if order is None or list(order) == list(range(n)) else np.asarray(order)
        self.zero = np.zeros(n)
        self.last = None
        self.last_time = None
        self.status = NEVER
        self.events = []          # ('timed_out', age) / ('resumed', None): say-once messages
        self.counters = {'received': 0, 'accepted': 0, 'wrong_length': 0, 'non_finite': 0,
                         'out_of_range': 0, 'malformed': 0, 'timeouts': 0}
        self.engaged_counts = {mode: 0 for mode in ON_TIMEOUT}   # timeouts by the behaviour engaged
        self._entries = [f'#{i}' for i in range(n)]

    def malformed(self, why: str) -> str:
        """A message that could not be read as a Float64MultiArray at all: counted; the reason."""
        self.counters['received'] += 1
        self.counters['malformed'] += 1
        return f'not a readable Float64MultiArray ({clip(why, 300)})'

    def check(self, data):
        """A command in model order (n,) ndarray, or a reason string (counted)."""
        self.counters['received'] += 1
        if len(data) != self.n:
            self.counters['wrong_length'] += 1
            return f'wrong length: {len(data)} values, expected {self.n}'
        bad = verdict(data, EFFORT_BOUND)
        if bad is not None:
            self.counters[bad] += 1
            what = 'non-finite value(s)' if bad == NON_FINITE else 'value(s) out of range'
            return f'{what}: {detail(bad, self._entries, data=data)}'
        tau = np.array(data, dtype=float)
        if self.order is not None:
            out = np.empty(self.n)
            out[self.order] = tau
            tau = out
        self.counters['accepted'] += 1
        return tau

    def accept(self, tau, now: float) -> None:
        """A checked command (from :meth:`check`) arrived at ``now``."""
        self.last = tau
        self.last_time = now
        if self.status == TIMED_OUT:
            self.events.append(('resumed', None))
        self.status = FRESH

    def offer(self, data, now: float):
        """Check and accept in one go; returns None if accepted, else the reason."""
        tau = self.check(data)
        if isinstance(tau, str):
            return tau
        self.accept(tau, now)
        return None

    @property
    def on_timeout(self) -> str:
        return self._on_timeout

    @on_timeout.setter
    def on_timeout(self, mode: str) -> None:
        if mode not in ON_TIMEOUT:
            raise ValueError(f'on_timeout must be one of {", ".join(ON_TIMEOUT)}, got {mode!r}')
        self._on_timeout = mode

    @property
    def engaged(self) -> str:
        """The timeout behaviour in force now ('' while a command is fresh or none came yet)."""
        return self._on_timeout if self.status == TIMED_OUT else ''

    def torque(self, now: float):
        """The torque to apply at ``now`` (model order): the last good command while it is
        younger than the timeout; after it, by ``on_timeout``: None (brake: the simulator
        clamps the joints), zero, or the last command. Zero before the first command."""
        if self.status == FRESH:
            if now - self.last_time <= self.timeout + 1e-9:   # 1 ns slack: t = k·dt rounding
                return self.last
            self.status = TIMED_OUT
            self.counters['timeouts'] += 1
            self.engaged_counts[self._on_timeout] += 1
            self.events.append(('timed_out', now - self.last_time))
        if self.status == TIMED_OUT:
            if self._on_timeout == BRAKE:
                return None
            if self._on_timeout == HOLD_LAST:
                return self.last
        return self.zero

    def clear(self) -> None:
        """Forget the last command (after a reset): zero torque until the next one."""
        self.last = self.last_time = None
        self.status = NEVER
