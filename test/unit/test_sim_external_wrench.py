"""The plant's external wrench: W_ext is what the environment exerts ON the tool (base axes,
moment about the tool frame origin), τ_ext = J_toolᵀ W_ext in the forward dynamics. Pinned by a
downward force on the tool of a planar arm at rest, which must act as extra mass at the tool."""
import numpy as np
import pytest

import robot_dynamics as rd
from robot_dynamics.sim import Simulator

Q = np.array([0.4, -0.9])
MASS = 1.5         # kg: the force is its weight


def test_a_downward_force_on_the_tool_acts_as_extra_tool_mass():
    model = rd.load_model('planar_2r')              # gravity along -y0
    loaded = model.scaled(payload_mass=MASS, payload_com=[0.0, 0.0, 0.0])
    weight = MASS * np.asarray(model.gravity)       # the force gravity puts on the payload
    sim = Simulator(model.copy(), q0=Q)
    sim.set_external_wrench(np.concatenate([weight, np.zeros(3)]))
    # the same joint torques as the mass: holding it needs g_loaded, i.e. τ_ext = −(g_loaded − g)
    extra = loaded.gravity_torque(Q) - model.gravity_torque(Q)
    assert np.abs(extra).min() > 1.0
    np.testing.assert_allclose(sim.external_torque(), -extra, rtol=1e-12)
    # at rest under the loaded arm's holding torque the plant stays at rest; under the bare
    # arm's it sags (the force pulls the tool down, along gravity)
    for _ in range(10):
        sim.step(loaded.gravity_torque(Q))
    np.testing.assert_allclose(sim.q, Q, atol=1e-12)
    np.testing.assert_allclose(sim.qd, 0.0, atol=1e-10)
    sim.reset()
    for _ in range(50):
        sim.step(model.gravity_torque(Q))
    drop = model.point_position(sim.q) - model.point_position(Q)
    assert drop @ weight > 0
    assert sim.applied_torque.tolist() == model.gravity_torque(Q).tolist()   # not an actuator torque


def test_zero_clears_it_and_bad_values_are_refused():
    sim = Simulator(rd.load_model('planar_2r'), q0=Q)
    sim.set_external_wrench([1.0, 0, 0, 0, 0, 0])
    assert sim.external_wrench is not None
    sim.set_external_wrench([0.0] * 6)
    assert sim.external_wrench is None and not sim.external_torque().any()
    for bad in ([np.nan] + [0.0] * 5, [1.0] * 5, 'x'):
        with pytest.raises(ValueError, match='external wrench'):
            sim.set_external_wrench(bad)


def test_the_brakes_hold_against_the_external_wrench():
    model = rd.load_model('planar_2r')
    sim = Simulator(model.copy(), q0=Q)
    W = np.array([0.0, -10.0, 0.0, 0.0, 0.0, 0.5])
    sim.set_external_wrench(W)
    sim.step(None)
    np.testing.assert_allclose(sim.applied_torque, model.gravity_torque(Q) - model.jacobian(Q).T @ W)


def test_a_wrench_set_or_cleared_while_the_brakes_hold_changes_their_torque():
    """Regression (issue 16, found fuzzing external_wrench): the brakes' torque was computed when
    they engaged only, so a wrench sent while they held left applied_torque at the old one's."""
    model = rd.load_model('planar_2r')
    sim = Simulator(model.copy(), q0=Q)
    sim.step(None)
    for W in (np.array([0.0, 20.0, 0.0, 0.0, 0.0, 0.0]), np.array([5.0, -3.0, 0.0, 0.0, 0.0, 1.0]), None):
        sim.set_external_wrench(W)
        sim.step(None)
        tau_ext = 0.0 if W is None else model.jacobian(Q).T @ W
        np.testing.assert_allclose(sim.applied_torque, model.gravity_torque(Q) - tau_ext, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(sim.q, Q)
