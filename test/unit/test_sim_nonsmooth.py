"""Joint stops, stick–slip friction and effort limits of the simulator."""
import math

import numpy as np
import pytest
import yaml

import robot_dynamics as rd
from robot_dynamics.paths import robots_dir
from robot_dynamics.sim import DEFAULT_STOP_FREQUENCY, DEFAULT_STOP_TOLERANCE, Simulator
from test.unit.erd_models import load_panda
from test.unit.test_sim_physics import pendulum

INTEGRATORS = ['semi_implicit_euler', 'rk4']


def planar(friction=0.0, gravity=None):
    raw = yaml.safe_load((robots_dir() / 'planar_2r.yaml').read_text())
    for link in raw['links']:
        link['friction'] = friction
    if gravity is not None:
        raw['gravity'] = gravity
    return rd.load_model(raw)


def penetration(sim):
    q = sim.q
    return float(max(np.max(q - sim.upper), np.max(sim.lower - q), 0.0))


# --- joint stops ------------------------------------------------------------------------------

@pytest.mark.parametrize('integrator', INTEGRATORS)
def test_joint_driven_into_its_stop_stays_within_the_tolerance(integrator):
    """Planar elbow pushed into its upper stop (2.8 rad) with its full effort (40 N m) for 3 s,
    the shoulder held by gravity compensation: the penetration never exceeds the tolerance,
    the joint comes to rest in the stop, and settles at the spring's static deflection
    τ W₂₂/ω_s² (the stop stiffness is ω_s²/W₂₂)."""
    model = planar()
    sim = Simulator(model, integrator=integrator, q0=[0.0, 2.0])
    worst = 0.0
    for _ in range(3000):
        tau = model.gravity_torque(sim.q) * np.array([1.0, 0.0]) + np.array([0.0, 40.0])
        assert sim.step(tau)
        worst = max(worst, penetration(sim))
    assert 0.0 < worst <= DEFAULT_STOP_TOLERANCE
    assert abs(sim.qd[1]) < 1e-4
    W = np.linalg.inv(model.mass_matrix(sim.q))
    static = 40.0 * W[1, 1] / DEFAULT_STOP_FREQUENCY ** 2
    assert sim.q[1] - 2.8 == pytest.approx(static, rel=0.2)
    assert sim.stop_torque[1] < 0.0          # the stop pushes back
    assert sim.applied_torque[1] == 40.0     # the effort field is the actuator's, not the stop's


def test_light_joint_at_full_effort_meets_the_hard_layer():
    """Panda's wrist (7 mNm² inertia, 12 N m): the soft spring alone would let it overshoot;
    the hard layer holds it at the tolerance."""
    model = load_panda()
    q0 = np.array([0.0, -0.5, 0.0, -2.0, 0.0, 1.5, 2.5])
    sim = Simulator(model, q0=q0)
    worst = 0.0
    for _ in range(2000):
        tau = model.gravity_torque(sim.q)
        tau[6] += 12.0
        assert sim.step(tau)
        worst = max(worst, penetration(sim))
    assert worst <= DEFAULT_STOP_TOLERANCE + 1e-12
    assert abs(sim.qd[6]) < 1e-3


@pytest.mark.parametrize('integrator', INTEGRATORS)
@pytest.mark.parametrize('speed', [1.0, 6.0, 20.0, 50.0])
def test_impact_never_gains_energy_and_stays_within_the_tolerance(integrator, speed):
    """No gravity, no torque: the elbow hits its stop at up to 8× its velocity limit. The
    energy never exceeds its initial value (the stop is inelastic: critically damped), and the
    penetration stays within the tolerance."""
    sim = Simulator(planar(gravity=[0.0, 0.0, 0.0]), integrator=integrator, q0=[0.0, 2.5],
                    qd0=[0.0, speed])
    e0 = sim.energy()
    worst_e, worst_p = e0, 0.0
    for _ in range(1000):
        assert sim.step(np.zeros(2))
        worst_e = max(worst_e, sim.energy())
        worst_p = max(worst_p, penetration(sim))
    assert sim.counters['stop_steps'] > 0
    assert worst_e <= e0 * (1.0 + 1e-9)
    assert sim.energy() < 0.2 * e0           # most of the approach energy went into the stop
    assert 0.0 < worst_p <= DEFAULT_STOP_TOLERANCE + 1e-12


@pytest.mark.parametrize('integrator', INTEGRATORS)
def test_stops_and_friction_never_add_energy_over_many_contacts(integrator):
    """Random fast starts with Coulomb friction and no gravity, 2 s each: between any two
    states outside every stop the kinetic energy never grows (inside a stop its spring may
    give back what it absorbed in that contact, never more)."""
    model = planar(friction=2.0, gravity=[0.0, 0.0, 0.0])
    rng = np.random.default_rng(0)
    contacts = 0
    for _ in range(4):
        sim = Simulator(model.copy(), integrator=integrator, q0=rng.uniform(-1, 1, 2),
                        qd0=rng.uniform(-8, 8, 2))
        last = sim.energy()
        for _ in range(2000):
            assert sim.step(np.zeros(2))
            p = penetration(sim)
            assert p <= DEFAULT_STOP_TOLERANCE + 1e-12
            if p == 0.0:
                e = sim.energy()
                assert e <= last * (1.0 + 1e-12) + 1e-15
                last = e
        contacts += sim.counters['stop_steps']
    assert contacts > 0


def test_stops_can_be_switched_off():
    sim = Simulator(planar(gravity=[0.0, 0.0, 0.0]), q0=[0.0, 2.5], qd0=[0.0, 3.0], joint_limits=False)
    sim.run(500)
    assert sim.q[1] > 2.8 + 10 * DEFAULT_STOP_TOLERANCE
    assert sim.counters['stop_steps'] == 0


# --- Coulomb friction -------------------------------------------------------------------------

@pytest.mark.parametrize('integrator', INTEGRATORS)
def test_friction_holds_a_joint_whose_load_is_below_it(integrator):
    """Pendulum held horizontal by nothing but friction: gravity torque m g r = 5.89 N m < F = 7:
    not a nanoradian of creep (a smoothed sign would let it creep)."""
    sim = Simulator(pendulum(friction=7.0), integrator=integrator, q0=[0.0])
    sim.run(2000)
    assert sim.q[0] == 0.0 and sim.qd[0] == 0.0
    assert sim.counters['stick_steps'] == 2000


@pytest.mark.parametrize('integrator', INTEGRATORS)
def test_friction_breaks_away_and_the_joint_stops_where_the_work_balances(integrator):
    """F = 5 N m < m g r: the pendulum starts sliding down from horizontal, decelerates once
    the gravity torque falls below F and sticks at the angle x where gravity's work equals
    friction's: m g r sin x = F x (x = 0.9733 rad); it stays there, exactly at rest."""
    m, r, F = 1.5, 0.4, 5.0
    sim = Simulator(pendulum(mass=m, friction=F), integrator=integrator, q0=[0.0])
    sim.run(3000)
    x = 0.97                                  # solve m g r sin x = F x by Newton
    for _ in range(50):
        x -= (m * 9.81 * r * math.sin(x) - F * x) / (m * 9.81 * r * math.cos(x) - F)
    assert sim.qd[0] == 0.0
    assert -sim.q[0] == pytest.approx(x, abs=2e-3)
    q_stuck = sim.q[0]
    sim.run(500)
    assert sim.q[0] == q_stuck


def test_sliding_friction_decelerates_at_f_over_j_then_sticks():
    """Hanging pendulum (gravity off) sliding at 2 rad/s with F = 3 N m: v(t) = 2 − (F/J) t
    until it stops, then v = 0 exactly, with no chattering."""
    model = pendulum(friction=3.0)
    model.gravity = [0.0, 0.0, 0.0]
    J = 0.02 + 1.5 * 0.4 ** 2
    sim = Simulator(model, q0=[-math.pi / 2], qd0=[2.0])
    t, _, v = sim.run(1000)
    stop_time = 2.0 / (3.0 / J)
    moving = t < stop_time - 2e-3
    np.testing.assert_allclose(v[moving, 0], 2.0 - (3.0 / J) * t[moving], atol=1e-9)
    assert np.all(v[t > stop_time + 2e-3, 0] == 0.0)


def test_coupled_friction_holds_the_arm_under_a_small_load():
    """Both planar joints with F = 30 N m, which exceeds their gravity torques at this pose:
    the coupled stick–slip solution holds the whole arm still."""
    model = planar(friction=30.0)
    q0 = np.array([0.3, -0.4])
    assert np.all(np.abs(model.gravity_torque(q0)) < 30.0)
    sim = Simulator(model, q0=q0)
    sim.run(1000)
    assert np.array_equal(sim.q, q0) and np.all(sim.qd == 0.0)


# --- effort limits ----------------------------------------------------------------------------

def test_effort_is_saturated_and_counted():
    model = planar()
    sim = Simulator(model, q0=[0.0, 0.0])
    sim.step(np.array([500.0, -500.0]))
    assert sim.applied_torque.tolist() == [80.0, -40.0]
    assert sim.counters['saturated_steps'] == 1
    sim.step(np.array([1.0, 1.0]))
    assert sim.applied_torque.tolist() == [1.0, 1.0]
    assert sim.counters['saturated_steps'] == 1
    custom = Simulator(model.copy(), effort_limits=5.0)
    custom.step(np.array([10.0, -1.0]))
    assert custom.applied_torque.tolist() == [5.0, -1.0]
