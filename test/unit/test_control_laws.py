"""The control laws against hand-computed values (the planar elbow's closed-form D, C, g) and
against the physics they promise: computed torque on a perfect model gives ë + K_d ė + K_p e = 0,
plain PD settles where K_p e_ss = g(q_ss), PD + gravity at q_d. No ROS."""
import math

import erd_models
import numpy as np
import pytest

import robot_dynamics as rd
from robot_dynamics.control import (
    LAWS,
    TERMS,
    ControlConfigError,
    EffortLimits,
    Gains,
    Setpoint,
    State,
    make_law,
)
from robot_dynamics.control.laws import ComputedTorque, PDGravity

G = 9.81
# planar_2r (config/robots/planar_2r.yaml): uniform bars, gravity along -y0
M1, M2, L1, L2, LC1, LC2 = 2.0, 1.2, 1.0, 0.8, 0.5, 0.4
I1, I2 = 1.0 / 6.0, 0.064


def elbow_terms(q, qd):
    """Spong's planar elbow in closed form: D(q), C(q, q̇) q̇, g(q)."""
    c2 = math.cos(q[1])
    d11 = M1 * LC1**2 + M2 * (L1**2 + LC2**2 + 2 * L1 * LC2 * c2) + I1 + I2
    d12 = M2 * (LC2**2 + L1 * LC2 * c2) + I2
    d22 = M2 * LC2**2 + I2
    D = np.array([[d11, d12], [d12, d22]])
    h = -M2 * L1 * LC2 * math.sin(q[1])
    cq = np.array([2 * h * qd[0] * qd[1] + h * qd[1]**2, -h * qd[0]**2])
    g2 = M2 * LC2 * G * math.cos(q[0] + q[1])
    g = np.array([(M1 * LC1 + M2 * L1) * G * math.cos(q[0]) + g2, g2])
    return D, cq, g


@pytest.fixture(scope='module')
def elbow():
    return rd.load_model('planar_2r')


@pytest.fixture(scope='module')
def panda():
    return erd_models.load_panda()


STATE = State(np.array([0.3, -0.7]), np.array([0.5, -1.2]))
SP = Setpoint(np.array([0.5, -0.2]), np.array([0.1, 0.4]), np.array([2.0, -1.0]))
KP, KD = np.array([60.0, 40.0]), np.array([9.0, 7.0])
E = SP.q - STATE.q
ED = SP.qd - STATE.qd
NOLIMIT = math.inf


def law(name, model, **kw):
    return make_law(name, model, kw.pop('kp', KP), kw.pop('kd', KD), kw.pop('effort_limits', NOLIMIT))


def test_gravity_law_is_g_of_q(elbow):
    cmd = law('gravity', elbow).compute(STATE, SP)
    _, _, g = elbow_terms(STATE.q, STATE.qd)
    np.testing.assert_allclose(cmd.effort, g, rtol=1e-12)
    np.testing.assert_allclose(cmd.term('gravity'), g, rtol=1e-12)
    assert not cmd.term('feedback').any()


def test_pd_has_no_gravity_term(elbow):
    cmd = law('pd', elbow).compute(STATE, SP)
    np.testing.assert_allclose(cmd.effort, KP * E + KD * ED, rtol=1e-14)
    assert not cmd.term('gravity').any()


def test_pd_gravity_hand_computed(elbow):
    cmd = law('pd_gravity', elbow).compute(STATE, SP)
    _, _, g = elbow_terms(STATE.q, STATE.qd)
    np.testing.assert_allclose(cmd.effort, KP * E + KD * ED + g, rtol=1e-12)
    np.testing.assert_allclose(cmd.term('feedback'), KP * E + KD * ED, rtol=1e-14)


def test_computed_torque_hand_computed(elbow):
    cmd = law('computed_torque', elbow).compute(STATE, SP)
    D, cq, g = elbow_terms(STATE.q, STATE.qd)
    v = KP * E + KD * ED
    np.testing.assert_allclose(cmd.effort, D @ (SP.qdd + v) + cq + g, rtol=1e-12)
    np.testing.assert_allclose(cmd.term('inertial'), D @ SP.qdd, rtol=1e-12)
    np.testing.assert_allclose(cmd.term('feedback'), D @ v, rtol=1e-12)
    np.testing.assert_allclose(cmd.term('coriolis'), cq, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(cmd.term('gravity'), g, rtol=1e-12)


@pytest.mark.parametrize('name', sorted(LAWS))
def test_terms_add_up_to_the_command_with_feedforward_wrench_and_saturation(elbow, name):
    sp = Setpoint(SP.q, SP.qd, SP.qdd, effort=np.array([1.5, -0.5]), wrench=np.array([3.0, -2.0, 0, 0, 0, 0.7]))
    limits = [25.0, 4.0]
    cmd = law(name, elbow, effort_limits=limits).compute(STATE, sp)
    assert cmd.terms.shape == (len(TERMS), 2)
    np.testing.assert_allclose(cmd.terms.sum(axis=0), cmd.effort, atol=1e-12)
    np.testing.assert_allclose(cmd.term('feedforward'), [1.5, -0.5])
    np.testing.assert_allclose(cmd.term('wrench'), elbow.static_torques(STATE.q, sp.wrench), rtol=1e-14)
    np.testing.assert_allclose(cmd.effort, np.clip(cmd.unsaturated, [-25, -4], [25, 4]))
    np.testing.assert_array_equal(cmd.saturated, np.abs(cmd.unsaturated) > limits)
    np.testing.assert_allclose(cmd.term('saturation'), cmd.effort - cmd.unsaturated)


def test_wrench_term_is_the_planar_jacobian_transpose(elbow):
    """τ = Jᵀ f for a force f at the tip of the planar elbow (J by hand)."""
    q = STATE.q
    s1, c1 = math.sin(q[0]), math.cos(q[0])
    s12, c12 = math.sin(q[0] + q[1]), math.cos(q[0] + q[1])
    J = np.array([[-L1 * s1 - L2 * s12, -L2 * s12], [L1 * c1 + L2 * c12, L2 * c12]])
    f = np.array([4.0, -3.0])
    sp = Setpoint(SP.q, SP.qd, SP.qdd, wrench=np.array([f[0], f[1], 0, 0, 0, 0]))
    cmd = law('gravity', elbow).compute(STATE, sp)
    np.testing.assert_allclose(cmd.term('wrench'), J.T @ f, rtol=1e-12)


def test_saturation_is_reported_not_hidden(elbow):
    cmd = law('pd', elbow, kp=1000.0, kd=0.0, effort_limits=None).compute(
        State(np.zeros(2), np.zeros(2)), Setpoint(np.array([1.0, -1.0]), np.zeros(2), np.zeros(2)))
    # planar_2r effort limits: 80, 40 N m
    np.testing.assert_allclose(cmd.effort, [80.0, -40.0])
    np.testing.assert_allclose(cmd.unsaturated, [1000.0, -1000.0])
    np.testing.assert_allclose(cmd.term('saturation'), [-920.0, 960.0])
    assert cmd.saturated.all()


def test_gains_broadcast_and_validation():
    g = Gains(5.0, [1.0, 2.0, 3.0], 3)
    np.testing.assert_array_equal(g.kp, [5.0, 5.0, 5.0])
    np.testing.assert_array_equal(Gains([7.0], 0.0, 2).kp, [7.0, 7.0])
    for bad, why in (([1.0, 2.0], '1 value'), (-1.0, '>= 0'), (math.nan, 'finite'), (math.inf, 'finite'),
                     ('x', 'number')):
        with pytest.raises(ControlConfigError, match=why):
            Gains(bad, 1.0, 3)
    with pytest.raises(ControlConfigError, match='kd'):
        Gains(1.0, [-1.0, 0.0, 0.0], 3)


def test_effort_limits_validation_and_model_default(elbow):
    np.testing.assert_array_equal(EffortLimits.from_model(elbow).limit, [80.0, 40.0])
    np.testing.assert_array_equal(EffortLimits.from_model(elbow, []).limit, [80.0, 40.0])
    np.testing.assert_array_equal(EffortLimits.from_model(elbow, [10.0]).limit, [10.0, 10.0])
    assert not EffortLimits(math.inf, 2).bounded
    for bad in (0.0, -1.0, math.nan, -math.inf, [1.0, 2.0, 3.0]):
        with pytest.raises(ControlConfigError, match='effort_limits'):
            EffortLimits(bad, 2)


def test_unknown_law_is_refused_with_the_choices(elbow):
    with pytest.raises(ControlConfigError, match='computed_torque'):
        make_law('pid', elbow)


def test_computed_torque_perfect_model_error_dynamics(panda):
    """Perfect model: q̈ = FD(q, q̇, τ) makes ë + K_d ė + K_p e = 0 exactly, at random states
    (Panda, with the URDF's joint damping compensated)."""
    rng = np.random.default_rng(7)
    kp = rng.uniform(10, 400, 7)
    kd = rng.uniform(2, 40, 7)
    ct = make_law('computed_torque', panda, kp, kd, math.inf)
    lo, hi = panda.limits.lower, panda.limits.upper
    for _ in range(20):
        state = State(rng.uniform(lo, hi), rng.uniform(-2, 2, 7))
        sp = Setpoint(rng.uniform(lo, hi), rng.uniform(-1, 1, 7), rng.uniform(-5, 5, 7))
        cmd = ct.compute(state, sp)
        qdd = panda.forward_dynamics(state.q, state.qd, cmd.effort)
        e, ed, edd = sp.q - state.q, sp.qd - state.qd, sp.qdd - qdd
        residual = edd + kd * ed + kp * e
        assert np.abs(residual).max() < 1e-8 * (1 + np.abs(kp * e).max())
        np.testing.assert_allclose(cmd.terms.sum(axis=0), cmd.effort, atol=1e-9)


def rk4(f, x, dt):
    k1 = f(x)
    k2 = f(x + 0.5 * dt * k1)
    k3 = f(x + 0.5 * dt * k2)
    k4 = f(x + dt * k3)
    return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def test_computed_torque_closed_loop_follows_the_second_order_error_solution(elbow):
    """From rest at q0 to a constant q_d, each joint's error is the critically damped solution
    e(t) = e0 (1 + ω t) exp(−ω t) for K_p = ω², K_d = 2ω (RK4 on the true dynamics)."""
    w = np.array([6.0, 9.0])
    ct = make_law('computed_torque', elbow, w**2, 2 * w, math.inf)
    q0, qd_goal = np.array([0.2, -0.4]), np.array([1.0, 0.6])
    sp = Setpoint(qd_goal, np.zeros(2), np.zeros(2))

    def f(x):
        q, v = x[:2], x[2:]
        tau = ct.compute(State(q, v), sp).effort
        return np.concatenate([v, elbow.forward_dynamics(q, v, tau)])

    x, dt = np.concatenate([q0, np.zeros(2)]), 1e-3
    for _ in range(800):
        x = rk4(f, x, dt)
    t = 0.8
    e_expected = (qd_goal - q0) * (1 + w * t) * np.exp(-w * t)
    np.testing.assert_allclose(qd_goal - x[:2], e_expected, atol=1e-9)


def single_link(armature, damping):
    """The lecture's geared single link: J = r² J_m + J_l about a horizontal axis, damping B."""
    return rd.load_model({
        'name': 'geared_link', 'convention': 'standard', 'gravity': [0.0, -9.81, 0.0],
        'links': [{'name': 'link1', 'joint': 'revolute', 'theta': 0.0, 'd': 0.0, 'a': 0.5, 'alpha': 0.0,
                   'mass': 1.5, 'com': [-0.25, 0.0, 0.0],
                   'inertia': {'ixx': 0.001, 'iyy': 0.03125, 'izz': 0.03125, 'ixy': 0.0, 'ixz': 0.0, 'iyz': 0.0},
                   'damping': damping, 'armature': armature}]})


def settle(model, law_obj, q_d, t_end=20.0, dt=2e-3):
    sp = Setpoint(np.array([q_d]), np.zeros(1), np.zeros(1))

    def f(x):
        tau = law_obj.compute(State(x[:1], x[1:]), sp).effort
        return np.concatenate([x[1:], model.forward_dynamics(x[:1], x[1:], tau)])

    x = np.zeros(2)
    for _ in range(int(t_end / dt)):
        x = rk4(f, x, dt)
    return x


def test_plain_pd_leaves_the_lecture_steady_state_error_and_pd_gravity_removes_it():
    """K_p (q_d − q_ss) = g(q_ss) with ``pd``; q_ss = q_d with ``pd_gravity``."""
    r, Jm, B = 20.0, 2e-5, 0.05
    model = single_link(r**2 * Jm, B)
    kp, kd, q_d = 15.0, 2.0, 0.4
    x = settle(model, make_law('pd', model, kp, kd, math.inf), q_d)
    q_ss = x[0]
    assert abs(x[1]) < 1e-8                                         # at rest
    g_ss = model.gravity_torque(x[:1])[0]
    assert q_d - q_ss > 0.05                                         # a real, visible error
    assert kp * (q_d - q_ss) == pytest.approx(g_ss, abs=1e-7)        # the lecture's equilibrium
    x = settle(model, make_law('pd_gravity', model, kp, kd, math.inf), q_d)
    assert x[0] == pytest.approx(q_d, abs=1e-8)


def test_law_classes_keep_their_gains_and_limits(elbow):
    ct = make_law('computed_torque', elbow, 4.0, 2.0, [50.0, 20.0])
    assert isinstance(ct, ComputedTorque)
    np.testing.assert_array_equal(ct.gains.kp, [4.0, 4.0])
    np.testing.assert_array_equal(ct.limits.limit, [50.0, 20.0])
    with pytest.raises(ControlConfigError, match='gains for 3 joints'):
        PDGravity(elbow, Gains(1.0, 1.0, 3))


def test_computed_torque_terms_without_reference_acceleration(panda):
    """q̈_d = 0 takes the shortcut feedback = τ − C q̇ − g − τ_f; it must still equal D(q) v."""
    rng = np.random.default_rng(11)
    ct = make_law('computed_torque', panda, 50.0, 10.0, math.inf)
    state = State(rng.uniform(-1, 1, 7), rng.uniform(-1, 1, 7))
    sp = Setpoint(state.q + 0.2, np.zeros(7), np.zeros(7))
    cmd = ct.compute(state, sp)
    v = 50.0 * (sp.q - state.q) + 10.0 * (sp.qd - state.qd)
    np.testing.assert_allclose(cmd.term('feedback'), panda.mass_matrix(state.q) @ v, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(cmd.term('friction'), panda.damping * state.qd, rtol=1e-14)
    assert not cmd.term('inertial').any()
    np.testing.assert_allclose(cmd.terms.sum(axis=0), cmd.effort, atol=1e-10)
