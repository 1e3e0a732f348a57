"""What the plant does when its commands stop (``on_command_timeout``), in the pure core: the
command input (robot_dynamics.sim.command) and the simulator's brakes, stepped in simulated time
as the lock-step plant does (no ROS)."""
import numpy as np
import pytest

import robot_dynamics as rd
from robot_dynamics.sim import Simulator
from robot_dynamics.sim.command import BRAKE, FRESH, HOLD_LAST, NEVER, TIMED_OUT, ZERO_TORQUE, CommandInput

DT = 1e-3
TIMEOUT = 0.05
Q0 = [0.3, 0.4]
FRESH_STEPS = int(round(TIMEOUT / DT)) + 1     # steps at t = 0 .. TIMEOUT: the command is fresh


def plant(mode):
    model = rd.load_model('planar_2r')
    sim = Simulator(model, dt=DT, q0=Q0)
    cmd = CommandInput(2, timeout=TIMEOUT, on_timeout=mode)
    # a command that moves the arm (gravity held, plus a push), sent once at t = 0
    push = model.gravity_torque(np.array(Q0)) + np.array([1.0, -0.5])
    assert cmd.offer(push.tolist(), sim.t) is None
    return sim, cmd, push


def run(sim, cmd, steps):
    """Step as the plant does: the command input's torque (None: brakes) at the simulated time."""
    applied = []
    for _ in range(steps):
        assert sim.step(cmd.torque(sim.t)), sim.fault
        applied.append(np.array(sim.applied_torque))
    return applied


def test_brake_holds_q_exactly_with_zero_velocity_and_the_holding_torque_then_releases():
    sim, cmd, push = plant(BRAKE)
    run(sim, cmd, FRESH_STEPS)          # fresh: the arm moves
    assert cmd.status == FRESH and np.abs(sim.qd).min() > 1e-3
    q_engaged = sim.q
    applied = run(sim, cmd, 200)                     # 0.2 s without a command
    assert cmd.status == TIMED_OUT and cmd.engaged == BRAKE and sim.braked
    assert [e[0] for e in cmd.events] == ['timed_out']
    assert cmd.counters['timeouts'] == 1 and cmd.engaged_counts == {BRAKE: 1, ZERO_TORQUE: 0, HOLD_LAST: 0}
    np.testing.assert_array_equal(sim.q, q_engaged)          # held exactly where the brakes engaged
    np.testing.assert_array_equal(sim.qd, np.zeros(2))
    g = sim.model.gravity_torque(q_engaged)
    assert np.abs(g).max() > 1.0
    for a in applied:                                         # the brakes' holding torque, every step
        np.testing.assert_array_equal(a, g)
    assert sim.counters['brake_steps'] == 200
    # a good command again: released, it moves from the held position at rest
    cmd.offer([0.0, 0.0], sim.t)
    assert cmd.status == FRESH and cmd.engaged == '' and cmd.events[-1] == ('resumed', None)
    run(sim, cmd, 1)
    assert not sim.braked and sim.applied_torque.tolist() == [0.0, 0.0]
    free = Simulator(sim.model, dt=DT, q0=q_engaged)          # the same step from (q_engaged, 0)
    free.step([0.0, 0.0])
    np.testing.assert_array_equal(sim.q, free.q)
    np.testing.assert_array_equal(sim.qd, free.qd)


def test_zero_torque_lets_the_arm_fall_under_gravity_then_resumes():
    sim, cmd, push = plant(ZERO_TORQUE)
    run(sim, cmd, FRESH_STEPS)
    q1, qd1 = sim.q, sim.qd
    applied = run(sim, cmd, 200)
    assert cmd.engaged == ZERO_TORQUE and cmd.engaged_counts[ZERO_TORQUE] == 1 and not sim.braked
    assert all(a.tolist() == [0.0, 0.0] for a in applied)
    limp = Simulator(sim.model, dt=DT, q0=q1, qd0=qd1)         # what a limp arm does from there
    limp.run(200)
    np.testing.assert_array_equal(sim.q, limp.q)
    assert np.linalg.norm(sim.q - q1) > 0.1                   # it fell
    assert limp.model.potential_energy(sim.q) < limp.model.potential_energy(q1)
    cmd.offer(push.tolist(), sim.t)
    run(sim, cmd, 1)
    np.testing.assert_array_equal(sim.applied_torque, push)
    assert cmd.status == FRESH and cmd.events[-1] == ('resumed', None)


def test_hold_last_keeps_applying_the_last_command_then_takes_the_next():
    sim, cmd, push = plant(HOLD_LAST)
    applied = run(sim, cmd, FRESH_STEPS + 200)
    assert cmd.status == TIMED_OUT and cmd.engaged == HOLD_LAST and cmd.engaged_counts[HOLD_LAST] == 1
    assert [e[0] for e in cmd.events] == ['timed_out']
    for a in applied:
        np.testing.assert_array_equal(a, push)
    same = Simulator(sim.model, dt=DT, q0=Q0)                  # as if the command had never stopped
    same.run(len(applied), push)
    np.testing.assert_array_equal(sim.q, same.q)
    cmd.offer([0.5, 0.25], sim.t)
    run(sim, cmd, 1)
    assert sim.applied_torque.tolist() == [0.5, 0.25] and cmd.events[-1] == ('resumed', None)


@pytest.mark.parametrize('mode', [BRAKE, ZERO_TORQUE, HOLD_LAST])
def test_before_the_first_command_and_after_clear_the_torque_is_zero_in_every_mode(mode):
    cmd = CommandInput(2, timeout=TIMEOUT, on_timeout=mode)
    assert cmd.status == NEVER and cmd.torque(1.0).tolist() == [0.0, 0.0] and cmd.engaged == ''
    cmd.offer([1.0, 1.0], 1.0)
    cmd.torque(2.0)
    cmd.clear()
    assert cmd.torque(2.1).tolist() == [0.0, 0.0]


def test_the_mode_is_checked_and_may_change_while_engaged():
    with pytest.raises(ValueError, match='on_timeout must be one of brake, zero_torque, hold_last'):
        CommandInput(2, timeout=TIMEOUT, on_timeout='coast')
    cmd = CommandInput(2, timeout=TIMEOUT)
    assert cmd.on_timeout == BRAKE                 # the default: the safe one
    cmd.offer([1.0, 2.0], 0.0)
    assert cmd.torque(1.0) is None
    cmd.on_timeout = HOLD_LAST
    assert cmd.torque(1.001).tolist() == [1.0, 2.0] and cmd.engaged == HOLD_LAST
    with pytest.raises(ValueError):
        cmd.on_timeout = 'zero'
    assert cmd.on_timeout == HOLD_LAST
