"""The simulator against physics: energy, the pendulum's period, gravity compensation, mismatch.

The integrator tests run 10 s of simulated time at 1 ms (10 000 steps), as the issue asks.
"""
import math

import numpy as np
import pytest
from scipy.optimize import minimize

import robot_dynamics as rd
from robot_dynamics.sim import Simulator

G = 9.81


def pendulum(mass=1.5, length=0.8, com=0.5, izz=0.02, friction=0.0, damping=0.0, limits=None):
    """One revolute link (standard DH, gravity along -y0): the COM sits ``com`` × length from the
    joint along the link; J about the joint = izz + m r²."""
    link = {'name': 'link1', 'joint': 'revolute', 'theta': 0.0, 'd': 0.0, 'a': length, 'alpha': 0.0,
            'mass': mass, 'com': [-(1.0 - com) * length, 0.0, 0.0],
            'inertia': {'ixx': 0.001, 'iyy': izz, 'izz': izz, 'ixy': 0.0, 'ixz': 0.0, 'iyz': 0.0},
            'damping': damping, 'friction': friction}
    if limits is not None:
        link['limits'] = limits
    return rd.load_model({'name': 'pendulum', 'convention': 'standard', 'gravity': [0.0, -G, 0.0],
                          'links': [link]})


def hanging_configuration(model):
    """The configuration of least potential energy (the arm hanging down)."""
    res = minimize(lambda q: model.potential_energy(q), np.full(model.dof, 0.1), method='BFGS')
    return res.x


def energy_drift(sim, seconds=10.0):
    """max |E(t) − E(0)| over the run, and the largest kinetic energy reached (J)."""
    n = sim.n
    e0 = sim.energy()
    worst, k_max = 0.0, 0.0
    for _ in range(int(round(seconds / sim.dt))):
        assert sim.step(np.zeros(n)), sim.fault
        q, qd = sim.q, sim.qd
        worst = max(worst, abs(sim.model.total_energy(q, qd) - e0))
        k_max = max(k_max, sim.model.kinetic_energy(q, qd))
    return worst, k_max


def test_rk4_conserves_energy_on_the_planar_arm():
    """No damping, zero torque, RK4 at 1 ms for 10 s: the energy drift is below 0.1 % of the
    energy in motion (the largest kinetic energy reached), and the stops are never touched."""
    model = rd.load_model('planar_2r')
    sim = Simulator(model, dt=1e-3, integrator='rk4', q0=[-math.pi / 2 + 1.0, 0.8])
    drift, k_max = energy_drift(sim)
    assert sim.counters['stop_steps'] == 0 and sim.counters['nonsmooth_steps'] == 0
    assert k_max > 10.0                      # a real double-pendulum swing (about 15 J)
    assert drift < 1e-3 * k_max              # measured: 1.5e-9 J, i.e. 1e-10 of K_max


def test_rk4_conserves_energy_on_ur5e():
    """The same on the bundled UR5e swinging about its hanging configuration. A limp UR5e whips
    its light wrists past its 2π stops and to tens of rad/s, so this integrator test runs
    without stops and with a wide velocity bound (the stops have their own tests)."""
    model = rd.load_model('ur5e')
    q0 = hanging_configuration(model) + np.array([0.5, -0.5, 0.8, -0.6, 0.4, 0.0])
    sim = Simulator(model, dt=1e-3, integrator='rk4', q0=q0, joint_limits=False, velocity_bound=1e3)
    drift, k_max = energy_drift(sim)
    assert k_max > 3.0
    assert drift < 1e-3 * k_max              # measured: ~1e-7 J, i.e. 1e-8 of K_max


def test_semi_implicit_euler_keeps_the_energy_error_bounded():
    """Symplectic Euler does not conserve energy exactly, but its error oscillates without
    secular drift: on a 1 rad pendulum swing the largest error over the last 2 s of 10 s is no
    larger than over the first 2 s (to 10 %), and a few per mille of the energy in motion; on the
    chaotic planar arm it stays under 5 % of K_max."""
    model = pendulum()
    sim = Simulator(model, q0=[-math.pi / 2 + 1.0])
    e0 = sim.energy()
    _, q, qd = sim.run(10_000)
    err = np.abs([model.total_energy(a, b) - e0 for a, b in zip(q, qd)])
    k_max = max(model.kinetic_energy(a, b) for a, b in zip(q, qd))
    assert err[-2000:].max() < 1.1 * err[:2000].max()
    assert err.max() < 5e-3 * k_max
    arm, k_arm = energy_drift(Simulator(rd.load_model('planar_2r'), q0=[-math.pi / 2 + 1.0, 0.8]))
    assert arm < 0.05 * k_arm


@pytest.mark.parametrize('integrator', ['rk4', 'semi_implicit_euler'])
def test_pendulum_small_oscillation_period(integrator):
    """T = 2π √(J / (m g r)) within 0.1 %, J the inertia about the joint, r the joint–COM
    distance; amplitude 1e-3 rad (the finite-amplitude correction θ₀²/16 is 6e-8)."""
    m, length, com, izz = 1.5, 0.8, 0.5, 0.02
    model = pendulum(m, length, com, izz)
    r = com * length
    J = izz + m * r * r
    expected = 2.0 * math.pi * math.sqrt(J / (m * G * r))
    down = -math.pi / 2
    sim = Simulator(model, dt=1e-3, integrator=integrator, q0=[down + 1e-3])
    t, q, _ = sim.run(10_000)
    x = q[:, 0] - down
    # upward zero crossings, linearly interpolated
    idx = np.flatnonzero((x[:-1] < 0.0) & (x[1:] >= 0.0))
    crossings = t[idx] + (t[idx + 1] - t[idx]) * (-x[idx]) / (x[idx + 1] - x[idx])
    assert len(crossings) >= 5
    measured = (crossings[-1] - crossings[0]) / (len(crossings) - 1)
    assert abs(measured - expected) / expected < 1e-3


@pytest.mark.parametrize('name, q0', [('planar_2r', [0.4, -0.7]),
                                      ('ur5e', [0.3, -1.2, 1.1, -0.9, 0.6, 0.2]),
                                      ('puma560', [0.2, 0.5, -0.4, 0.3, 0.6, -0.2])])
@pytest.mark.parametrize('integrator', ['rk4', 'semi_implicit_euler'])
def test_gravity_torque_as_input_holds_the_arm(name, q0, integrator):
    """τ = g(q) each step (the `gravity` law): the arm stays where it is, drift < 1e-6 rad over
    10 s."""
    model = rd.load_model(name)
    sim = Simulator(model, integrator=integrator, q0=q0)
    for _ in range(10_000):
        assert sim.step(model.gravity_torque(sim.q))
    assert np.abs(sim.q - np.array(q0)).max() < 1e-6


def test_mass_mismatch_makes_the_nominal_gravity_torque_wrong():
    """A plant built from model.scaled(1.1, payload) sags under the nominal model's g(q); its
    own g(q) holds it."""
    nominal = rd.load_model('planar_2r')
    heavy = nominal.scaled(mass_scale=1.1, payload_mass=0.5)
    q0 = np.array([0.4, -0.7])
    sim = Simulator(heavy, q0=q0)
    for _ in range(300):
        sim.step(nominal.gravity_torque(sim.q))
    assert np.abs(sim.q - q0).max() > 1e-2
    held = Simulator(nominal.scaled(mass_scale=1.1, payload_mass=0.5), q0=q0)
    for _ in range(300):
        held.step(held.model.gravity_torque(held.q))
    assert np.abs(held.q - q0).max() < 1e-9


def test_hot_path_acceleration_is_the_models_forward_dynamics():
    """The step's inlined ABA call applies the same law as RobotModel.forward_dynamics (damping
    and Coulomb friction included), to rounding."""
    rng = np.random.default_rng(3)
    models = [rd.load_model('puma560'), pendulum(friction=0.7, damping=0.2)]
    for model in models:
        sim = Simulator(model.copy())
        for _ in range(20):
            q, qd, tau = rng.normal(size=(3, model.dof))
            np.testing.assert_allclose(sim._accel(q, qd, tau), model.forward_dynamics(q, qd, tau),
                                       rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize('integrator', ['rk4', 'semi_implicit_euler'])
def test_runs_repeat_bit_for_bit(integrator):
    model = rd.load_model('ur5e')

    def run():
        sim = Simulator(model.copy(), integrator=integrator, q0=[0.3, -1.2, 1.1, -0.9, 0.6, 0.2])
        return sim.run(2000, tau=lambda s: 0.9 * s.model.gravity_torque(s.q))

    a, b = run(), run()
    for x, y in zip(a, b):
        assert x.tobytes() == y.tobytes()
