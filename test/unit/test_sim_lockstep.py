"""The lock-step protocol, the command input and the loop statistics (pure, no ROS).

The protocol tests play the plant and a scripted controller against each other message by
message, including the races a real run can produce: a lost first answer, a slow answer that
crosses its republication, a controller that never answers a copy.
"""
import math
from collections import deque

import pytest

from robot_dynamics.loop_stats import LoopStats
from robot_dynamics.sim.command import FRESH, NEVER, TIMED_OUT, CommandInput
from robot_dynamics.sim.lockstep import (
    AWAITING_ANSWER,
    DRAINING,
    HALTED,
    REPUBLISH,
    WAITING_FOR_PEERS,
    Advance,
    LockstepSync,
)


class Loop:
    """A plant whose state is an integer k, a controller that answers state k with 'cmd(k)',
    and two FIFO wires between them (as reliable DDS delivers: in order, never duplicated)."""

    def __init__(self, timeout=0.5):
        self.sync = LockstepSync(timeout)
        self.k = 0
        self.applied = []          # (state k, command applied to step from it)
        self.to_controller = deque()
        self.to_plant = deque()
        self.now = 0.0

    def publish(self, lose=False):
        if not lose:
            self.to_controller.append(self.k)
        self.sync.published(self.now)

    def controller_runs(self, count=None):
        """The controller answers the states queued for it (all, or ``count``)."""
        for _ in range(len(self.to_controller) if count is None else count):
            self.to_plant.append(f'cmd({self.to_controller.popleft()})')

    def plant_receives(self, count=None):
        for _ in range(len(self.to_plant) if count is None else count):
            self.handle(self.sync.on_answer(self.to_plant.popleft(), self.now))

    def tick(self, dt):
        self.now += dt
        action = self.sync.on_tick(self.now)
        if action == REPUBLISH:
            self.publish()
        else:
            self.handle(action)

    def handle(self, action):
        if isinstance(action, Advance):
            self.applied.append((self.k, action.command))
            self.k += 1
            self.publish()

    def in_sync(self):
        return all(cmd == f'cmd({k})' for k, cmd in self.applied)


def test_the_plain_exchange_steps_on_each_answer():
    loop = Loop()
    assert loop.sync.phase == WAITING_FOR_PEERS
    loop.publish()
    for _ in range(100):
        loop.controller_runs()
        loop.plant_receives()
    assert loop.k == 100 and loop.in_sync()
    assert loop.sync.counters['published'] == 101 and loop.sync.counters['republished'] == 0


def test_a_lost_first_state_is_published_again():
    """The controller's reader had not matched yet: the first copy is lost. After the timeout
    the same state goes out again, its answer is used, and the exchange proceeds."""
    loop = Loop(timeout=0.5)
    loop.publish(lose=True)
    loop.tick(0.3)
    loop.controller_runs()
    loop.plant_receives()
    assert loop.k == 0
    loop.tick(0.3)                         # 0.6 s: republished
    assert loop.sync.counters['republished'] == 1
    loop.controller_runs()
    loop.plant_receives()                  # one answer for two copies: drain
    assert loop.sync.phase == DRAINING and loop.k == 0
    loop.tick(0.3)
    assert loop.k == 0
    loop.tick(0.3)                         # quiet for 0.5 s: the other copy was lost
    assert loop.k == 1 and loop.sync.counters['lost_copies'] == 1
    for _ in range(10):
        loop.controller_runs()
        loop.plant_receives()
    assert loop.k == 11 and loop.in_sync()


def test_a_late_duplicate_answer_cannot_shift_the_commands():
    """The answer to state 5 is slow: the plant republishes state 5, then both answers arrive.
    The second one is discarded, never taken as the answer to state 6."""
    loop = Loop(timeout=0.5)
    loop.publish()
    for _ in range(5):
        loop.controller_runs()
        loop.plant_receives()
    assert loop.k == 5
    loop.tick(0.6)                         # no answer yet: republished
    loop.controller_runs()                 # the controller answers both copies, back to back
    loop.plant_receives(1)
    assert loop.k == 5 and loop.sync.phase == DRAINING
    loop.plant_receives(1)                 # the duplicate: all copies answered, step now
    assert loop.k == 6 and loop.sync.counters['duplicates_discarded'] == 1
    for _ in range(20):
        loop.controller_runs()
        loop.plant_receives()
    assert loop.k == 26 and loop.in_sync()


def test_answers_that_cross_the_republication_on_the_wire():
    """The first answer is already on its way when the republication goes out: it arrives while
    the second copy is with the controller. Still one step per state, in sync."""
    loop = Loop(timeout=0.5)
    loop.publish()
    loop.controller_runs()                 # answer to copy 1 in flight
    loop.tick(0.6)                         # the plant has not seen it: republishes
    loop.plant_receives()                  # answer 1 arrives: drain (2 copies, 1 answer)
    assert loop.sync.phase == DRAINING
    loop.controller_runs()
    loop.plant_receives()
    assert loop.k == 1
    for _ in range(5):
        loop.controller_runs()
        loop.plant_receives()
    assert loop.in_sync() and loop.k == 6


def test_many_republications_are_all_drained():
    loop = Loop(timeout=0.1)
    loop.publish()
    for _ in range(4):
        loop.tick(0.11)
    assert loop.sync.copies == 5
    loop.controller_runs()
    loop.plant_receives()
    assert loop.k == 1 and loop.sync.counters['duplicates_discarded'] == 4
    loop.controller_runs()
    loop.plant_receives()
    assert loop.in_sync()


def test_each_duplicate_restarts_the_quiet_period():
    loop = Loop(timeout=0.5)
    loop.publish()
    loop.tick(0.6)
    loop.tick(0.6)                         # three copies out
    loop.controller_runs(1)
    loop.plant_receives()
    loop.tick(0.4)
    loop.controller_runs(1)
    loop.plant_receives()                  # 2 of 3: quiet period starts again
    loop.tick(0.4)
    assert loop.k == 0                     # 0.8 s since the first answer, 0.4 s quiet
    loop.tick(0.2)
    assert loop.k == 1 and loop.sync.counters['lost_copies'] == 1
    loop.controller_runs()                 # the third copy's answer, very late (> timeout)
    assert loop.to_plant                   # ... would be taken for state 1: the documented limit


def test_unsolicited_commands_are_counted_and_dropped():
    sync = LockstepSync(0.5)
    assert sync.on_answer('x', 0.0) is None
    sync.published(0.0)
    assert isinstance(sync.on_answer('a', 0.1), Advance)
    sync.halt()
    assert sync.phase == HALTED and sync.on_answer('b', 0.2) is None and sync.on_tick(5.0) is None
    assert sync.counters['unsolicited'] == 2
    sync.published(1.0)
    assert sync.phase == AWAITING_ANSWER


def test_timeout_must_be_positive():
    with pytest.raises(ValueError, match='timeout must be > 0'):
        LockstepSync(0.0)


# --- command input ----------------------------------------------------------------------------

def test_commands_are_checked_reordered_and_counted():
    cmd = CommandInput(3, timeout=0.1, order=[2, 0, 1])   # command entry i drives model joint order[i]
    assert cmd.offer([1.0, 2.0, 3.0], now=0.0) is None
    assert cmd.torque(0.05).tolist() == [2.0, 3.0, 1.0]
    assert 'wrong length: 2 values, expected 3' in cmd.offer([1.0, 2.0], 0.06)
    assert 'non-finite' in cmd.offer([1.0, math.nan, 0.0], 0.07)
    assert 'non-finite' in cmd.offer([math.inf, 0.0, 0.0], 0.07)
    assert 'not a readable Float64MultiArray (truncated)' == cmd.malformed('truncated')
    assert cmd.counters == {'received': 5, 'accepted': 1, 'wrong_length': 1, 'non_finite': 2, 'out_of_range': 0,
                            'malformed': 1, 'timeouts': 0}
    assert cmd.torque(0.08).tolist() == [2.0, 3.0, 1.0]     # the previous good command stays


def test_a_command_is_held_for_at_most_the_timeout_then_zero_said_once():
    cmd = CommandInput(2, timeout=0.1, on_timeout='zero_torque')
    assert cmd.status == NEVER and cmd.torque(0.0).tolist() == [0.0, 0.0]
    cmd.offer([1.0, -1.0], 1.0)
    assert cmd.status == FRESH and cmd.torque(1.1).tolist() == [1.0, -1.0]
    assert cmd.torque(1.1 + 1e-6).tolist() == [0.0, 0.0]
    assert cmd.status == TIMED_OUT
    cmd.torque(1.2)
    cmd.torque(1.3)
    assert [e[0] for e in cmd.events] == ['timed_out'] and cmd.counters['timeouts'] == 1
    assert cmd.events[0][1] == pytest.approx(0.1 + 1e-6)
    cmd.offer([2.0, 2.0], 1.4)
    assert cmd.events[-1] == ('resumed', None) and cmd.torque(1.4).tolist() == [2.0, 2.0]
    cmd.clear()
    assert cmd.status == NEVER and cmd.torque(1.41).tolist() == [0.0, 0.0]


# --- loop statistics --------------------------------------------------------------------------

def test_loop_stats_count_answered_cycles_and_jitter():
    stats = LoopStats(0.001)
    t = 0.0
    errors = [3e-6] * 98 + [400e-6, 2e-3]
    for i, err in enumerate(errors):
        t += 0.001 + err
        stats.tick(t)
        stats.state_published()
        if i % 10:                         # 9 in 10 cycles get their answer in time
            stats.command_arrived()
    stats.tick(t + 0.001)
    assert stats.cycles == 100 and stats.answered == 90
    assert stats.answered_share == pytest.approx(0.9)
    assert stats.jitter_percentile(50) == 4.0           # 3 µs lands in the [3, 4) µs bin
    assert 400.0 <= stats.jitter_percentile(99) <= 401.0
    assert stats.summary()['jitter_max_us'] == pytest.approx(2000.0)
    stats.command_arrived()                # outside a cycle: ignored
    assert stats.answered == 90
    assert math.isnan(LoopStats(0.001).jitter_percentile(50))
