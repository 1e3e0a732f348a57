"""Faults, input checks and resets of the simulator."""
import math

import numpy as np
import pytest

import robot_dynamics as rd
from robot_dynamics.sim import Simulator
from test.unit.test_sim_physics import pendulum


@pytest.mark.parametrize('integrator', ['semi_implicit_euler', 'rk4'])
def test_velocity_bound_is_a_fault_that_keeps_the_last_good_state(integrator):
    """A pendulum dropped from horizontal passes 1 rad/s within a fraction of a second: with
    velocity_bound 1 rad/s the simulator stops there, keeps the last state within the bound,
    says why, and refuses to step until reset."""
    sim = Simulator(pendulum(), integrator=integrator, q0=[0.0], velocity_bound=1.0)
    steps = 0
    while sim.step(np.zeros(1)):
        steps += 1
        assert steps < 5000
    fault = sim.fault
    assert fault.reason == 'velocity_bound'
    assert 'joint1' in fault.message and '1' in fault.message
    assert abs(sim.qd[0]) <= 1.0 and sim.steps == steps
    assert fault.q == tuple(sim.q) and fault.qd == tuple(sim.qd)
    assert fault.time == pytest.approx(steps * sim.dt)
    q_kept = sim.q
    assert sim.step(np.zeros(1)) is False
    assert np.array_equal(sim.q, q_kept) and sim.steps == steps
    assert 'velocity_bound at t =' in str(fault)
    sim.reset()
    assert sim.fault is None and sim.steps == 0 and sim.q[0] == 0.0
    assert sim.step(np.zeros(1))


@pytest.mark.parametrize('integrator', ['semi_implicit_euler', 'rk4'])
def test_an_overflowing_state_is_a_non_finite_fault(integrator):
    """Puma 560 has no effort limits: with the velocity bound out of the way, 1e300 N m drives
    the speeds past 1e280 rad/s and the Coriolis terms overflow within a step or two. The
    simulator keeps the (finite) state it had."""
    model = rd.load_model('puma560')
    sim = Simulator(model, integrator=integrator, velocity_bound=1e308)
    with np.errstate(all='ignore'):
        for _ in range(5):
            q, qd = sim.q, sim.qd
            if not sim.step(np.full(6, 1e300)):
                break
    assert sim.fault is not None and sim.fault.reason == 'non_finite'
    assert np.array_equal(sim.q, q) and np.array_equal(sim.qd, qd)
    assert np.isfinite(sim.q).all() and np.isfinite(sim.qd).all()


def test_bad_torque_is_a_caller_error_not_a_fault():
    sim = Simulator(rd.load_model('planar_2r'))
    for bad in ([1.0], [1.0, math.nan], [[1.0, 2.0]], [math.inf, 0.0], 'ab'):
        with pytest.raises(ValueError, match='tau: expected 2 finite numbers'):
            sim.step(bad)
    assert sim.fault is None and sim.steps == 0


@pytest.mark.parametrize('kwargs, message', [
    ({'dt': 0.0}, 'dt must be'), ({'dt': math.nan}, 'dt must be'),
    ({'integrator': 'euler'}, 'integrator must be one of semi_implicit_euler, rk4'),
    ({'q0': [0.0, 3.0]}, r'initial positions outside the joint limits: joint2=3 not in \[-2.8, 2.8\]'),
    ({'q0': [0.0]}, 'initial positions: expected 2 values'),
    ({'qd0': [0.0, math.nan]}, 'initial velocities: every value must be finite'),
    ({'qd0': [0.0, 500.0]}, 'initial velocities above the velocity bound'),
    ({'stop_tolerance': 0.0}, 'stop_tolerance must be'),
    ({'stop_frequency': -1.0}, 'stop_frequency must be'),
    ({'effort_limits': [1.0, 0.0]}, 'effort_limits must be > 0'),
    ({'effort_limits': [1.0, 2.0, 3.0]}, 'effort_limits: expected one value or 2 values'),
    ({'velocity_bound': math.inf}, 'velocity_bound must be finite'),
])
def test_bad_configuration_is_refused_with_a_reason(kwargs, message):
    with pytest.raises(ValueError, match=message):
        Simulator(rd.load_model('planar_2r'), **kwargs)


def test_reset_returns_to_the_initial_state_and_can_keep_the_clock():
    sim = Simulator(rd.load_model('planar_2r'), q0=[0.1, 0.2], qd0=[0.5, 0.0])
    sim.run(100)
    assert sim.steps == 100 and not np.allclose(sim.q, [0.1, 0.2])
    sim.reset(keep_time=True)
    assert sim.steps == 100 and sim.t == pytest.approx(0.1)
    assert sim.q.tolist() == [0.1, 0.2] and sim.qd.tolist() == [0.5, 0.0]
    sim.set_initial_state([0.0, -0.3])
    sim.reset()
    assert sim.steps == 0 and sim.q.tolist() == [0.0, -0.3] and sim.qd.tolist() == [0.0, 0.0]


def test_state_is_a_read_only_live_view():
    sim = Simulator(rd.load_model('planar_2r'), q0=[0.1, 0.2], qd0=[0.3, 0.0])
    view = sim.state
    assert view.tolist() == [0.1, 0.2, 0.3, 0.0]
    sim.step(np.zeros(2))
    assert view.tolist() == sim.q.tolist() + sim.qd.tolist()
    with pytest.raises(ValueError):
        view[0] = 1.0


def test_run_returns_the_visited_states():
    sim = Simulator(rd.load_model('planar_2r'), q0=[0.1, 0.2])
    t, q, qd = sim.run(10)
    assert t.shape == (11,) and q.shape == (11, 2) and qd.shape == (11, 2)
    assert t[0] == 0.0 and t[-1] == pytest.approx(0.01)
    assert q[0].tolist() == [0.1, 0.2] and np.array_equal(q[-1], sim.q)
