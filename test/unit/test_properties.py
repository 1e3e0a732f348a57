r"""Property tests (hypothesis) of the dynamics on random states, for every bundled model
(``robot_dynamics.bundled_models()``, read when the tests are collected) and for Panda (7 arm
joints, fingers locked) and UR5 from example-robot-data.

Laws checked, for q within the joint limits (clipped to ±π), |q̇| ≤ 2, |q̈| ≤ 5:

* D(q) symmetric positive definite; D = textbook D; C = textbook C (Christoffel form);
* Ḋ − 2C skew-symmetric, Ḋ by central finite differences along q̇;
* forward_dynamics(inverse_dynamics(q̈)) = q̈ and inverse_dynamics(forward_dynamics(τ)) = τ;
* gravity_torque(q) = inverse_dynamics(q, 0, 0) (sign(0) = 0, so Coulomb friction is absent);
* g = ∂P/∂q (finite differences of potential_energy);
* nonlinear_effects = C q̇ + g, coriolis_torque = C q̇;
* K = ½ q̇ᵀ D q̇ = Σ_i ½ m_i |v_ci|² + ½ ω_iᵀ R_i I_i R_iᵀ ω_i (+ ½ armature q̇²);
* dE/dt = q̇ᵀ (τ − damping q̇ − friction sign q̇): RK4 of forward_dynamics under a smooth τ(t),
  E(T) − E(0) against the work integral integrated alongside;
* the Jacobian of a point against finite differences of point_position / link_pose;
* static_torques(q, W) = Jᵀ W against the virtual-work derivative ∂(fᵀ p + mᵀ θ)/∂q.

Reproducible and bounded: ``derandomize=True``, no example database, small ``max_examples``.
"""
from __future__ import annotations

import functools
import math
from pathlib import Path

import erd_models
import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import robot_dynamics as rd

PROPS = settings(derandomize=True, database=None, deadline=None, max_examples=25,
                 suppress_health_check=[HealthCheck.too_slow])
SLOW = settings(PROPS, max_examples=6)   # the integration and the textbook C (complex step)

EXTERNAL = {'panda': erd_models.load_panda, 'ur5': erd_models.load_ur5}
# planar_2r with viscous damping, Coulomb friction and armature on both joints: the bundled and
# example-robot-data arms have little or none of these, and every law must hold with them
LOSSY = 'planar_2r_lossy'
MODEL_IDS = sorted(rd.bundled_models()) + sorted(EXTERNAL) + [LOSSY]


def lossy_planar():
    raw = yaml.safe_load(Path(rd.bundled_models()['planar_2r']).read_text())
    for link, (damping, friction, armature) in zip(raw['links'], [(0.3, 0.2, 0.05), (0.1, 0.4, 0.02)]):
        link.update(damping=damping, friction=friction, armature=armature)
    return rd.load_model(raw)


@functools.lru_cache(maxsize=None)
def get_model(name):
    if name == LOSSY:
        return lossy_planar()
    if name in EXTERNAL:
        return EXTERNAL[name]()
    return rd.load_model(name)


def test_model_set():
    """The property tests cover every bundled model and the two example-robot-data arms."""
    assert 'planar_2r' in MODEL_IDS
    assert set(rd.bundled_models()) <= set(MODEL_IDS)
    assert erd_models.robots_dir() is not None, 'example-robot-data is missing: it is pinned in requirements.txt'
    assert get_model('panda').dof == 7
    assert get_model('ur5').dof == 6
    lossy = get_model(LOSSY)
    assert np.all(lossy.damping > 0) and np.all(lossy.friction > 0) and np.all(lossy.armature > 0)


# --- strategies ---------------------------------------------------------------------------------

def unit_floats(bound):
    return st.floats(-bound, bound, allow_nan=False, allow_infinity=False)


@st.composite
def states(draw, model):
    """(q, q̇, q̈) with q inside the limits (clipped to ±π; ±1 m for unbounded prismatic)."""
    n = model.dof
    lo = np.maximum(model.limits.lower, -math.pi)
    hi = np.minimum(model.limits.upper, math.pi)
    q = np.array([draw(st.floats(float(a), float(b))) for a, b in zip(lo, hi)])
    qd = np.array(draw(st.lists(unit_floats(2.0), min_size=n, max_size=n)))
    qdd = np.array(draw(st.lists(unit_floats(5.0), min_size=n, max_size=n)))
    return q, qd, qdd


def close(actual, expected, rtol, atol=0.0, what=''):
    a, e = np.asarray(actual, float), np.asarray(expected, float)
    err = float(np.max(np.abs(a - e)))
    bound = atol + rtol * max(float(np.max(np.abs(e))), 1.0)
    assert err <= bound, f'{what}: max error {err:.3e} > {bound:.3e}\nactual={a}\nexpected={e}'


def vee_log(R):
    """Rotation vector θ of R = exp([θ]×) (|θ| < π)."""
    c = np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)
    angle = math.acos(c)
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]]) / 2.0
    return w if angle < 1e-8 else w * angle / math.sin(angle)


models = pytest.mark.parametrize('name', MODEL_IDS)


# --- the mass matrix -----------------------------------------------------------------------------

@models
@PROPS
@given(data=st.data())
def test_mass_matrix_symmetric_positive_definite(name, data):
    m = get_model(name)
    q, _, _ = data.draw(states(m))
    D = m.mass_matrix(q)
    assert D.shape == (m.dof, m.dof)
    close(D, D.T, rtol=1e-14, what='D - D^T')
    lam = np.linalg.eigvalsh(D)
    assert lam[0] > 1e-12 * lam[-1], f'D not positive definite at q={q}: eigenvalues {lam}'
    np.linalg.cholesky(D)


@models
@PROPS
@given(data=st.data())
def test_mass_matrix_equals_textbook(name, data):
    m = get_model(name)
    q, _, _ = data.draw(states(m))
    close(m.mass_matrix(q), m.textbook.mass_matrix(q), rtol=1e-12, what='D vs textbook D')


# --- Coriolis ----------------------------------------------------------------------------------

@models
@SLOW
@given(data=st.data())
def test_coriolis_matrix_equals_textbook(name, data):
    m = get_model(name)
    q, qd, _ = data.draw(states(m))
    C = m.coriolis_matrix(q, qd)
    scale = float(np.max(np.abs(m.mass_matrix(q)))) * max(float(np.max(np.abs(qd))), 1e-3)
    close(C, m.textbook.coriolis_matrix(q, qd), rtol=0.0, atol=1e-11 * scale, what='C vs textbook C')


@models
@PROPS
@given(data=st.data())
def test_ddot_minus_2c_is_skew_symmetric(name, data):
    """N = Ḋ − 2C, Ḋ = (D(q + h q̇) − D(q − h q̇)) / 2h.

    Finite-difference error: truncation h²|q̇|³ max|∂³D|/6 plus rounding ≈ eps·max|D|/h. With
    h|q̇| = 1e-5 the two are about 1e-10 and 1e-11 relative to the scale max|D|·|q̇| (D and its
    derivatives are of one magnitude for these arms, lengths ≈ 1 m), so N + Nᵀ is bounded by
    1e-7 of that scale: three orders of margin, while a wrong C (e.g. C q̇ right but C not the
    Christoffel form) makes N + Nᵀ of the order of the scale itself.
    """
    m = get_model(name)
    q, qd, _ = data.draw(states(m))
    speed = float(np.max(np.abs(qd)))
    if speed == 0.0:
        np.testing.assert_array_equal(m.coriolis_matrix(q, qd), np.zeros((m.dof, m.dof)))
        return
    h = 1e-5 / speed
    Ddot = (m.mass_matrix(q + h * qd) - m.mass_matrix(q - h * qd)) / (2 * h)
    N = Ddot - 2.0 * m.coriolis_matrix(q, qd)
    scale = float(np.max(np.abs(m.mass_matrix(q)))) * speed
    close(N + N.T, np.zeros_like(N), rtol=0.0, atol=1e-7 * scale, what='N + N^T')


@models
@PROPS
@given(data=st.data())
def test_nonlinear_effects_is_c_qd_plus_g(name, data):
    m = get_model(name)
    q, qd, _ = data.draw(states(m))
    C = m.coriolis_matrix(q, qd)
    g = m.gravity_torque(q)
    h = m.nonlinear_effects(q, qd)
    scale = float(np.max(np.abs(h)))
    close(h, C @ qd + g, rtol=1e-12, atol=1e-12 * scale, what='nle vs C qd + g')
    close(m.coriolis_torque(q, qd), C @ qd, rtol=1e-12, atol=1e-12 * scale, what='C qd')


# --- inverse / forward dynamics ------------------------------------------------------------------

@models
@PROPS
@given(data=st.data())
def test_forward_dynamics_inverts_inverse_dynamics(name, data):
    """Round-off bound: ABA solves D q̈ = τ − h, so the error is about cond(D)·eps·(|q̈| + |h|/λ_min)."""
    m = get_model(name)
    q, qd, qdd = data.draw(states(m))
    tau = m.inverse_dynamics(q, qd, qdd)
    D = m.mass_matrix(q)
    lam = np.linalg.eigvalsh(D)
    bound = 1e3 * (lam[-1] / lam[0]) * np.finfo(float).eps * (
        1.0 + np.max(np.abs(qdd)) + np.max(np.abs(tau)) / lam[0])
    close(m.forward_dynamics(q, qd, tau), qdd, rtol=0.0, atol=bound, what='aba(rnea(qdd))')
    # and the other way round, τ = ID(FD(τ))
    tau2 = np.asarray(tau) + 0.5 * np.sin(np.arange(m.dof) + 1.0)
    acc = m.forward_dynamics(q, qd, tau2)
    close(m.inverse_dynamics(q, qd, acc), tau2, rtol=1e-9, what='rnea(aba(tau))')


@models
@PROPS
@given(data=st.data())
def test_inverse_dynamics_terms(name, data):
    """τ = D q̈ + C q̇ + g + damping q̇ + friction sign(q̇), term by term."""
    m = get_model(name)
    q, qd, qdd = data.draw(states(m))
    expected = (m.mass_matrix(q) @ qdd + m.coriolis_matrix(q, qd) @ qd + m.gravity_torque(q)
                + m.damping * qd + m.friction * np.sign(qd))
    close(m.inverse_dynamics(q, qd, qdd), expected, rtol=1e-11, what='rnea vs D qdd + C qd + g + f')
    close(m.joint_friction_torque(qd), m.damping * qd + m.friction * np.sign(qd), rtol=1e-15)


@models
@PROPS
@given(data=st.data())
def test_gravity_torque_is_inverse_dynamics_at_rest(name, data):
    """g(q) = τ(q, 0, 0): at rest damping · 0 = 0 and friction · sign(0) = 0."""
    m = get_model(name)
    q, _, _ = data.draw(states(m))
    z = np.zeros(m.dof)
    close(m.gravity_torque(q), m.inverse_dynamics(q, z, z), rtol=1e-12, what='g vs rnea(q, 0, 0)')
    close(m.nonlinear_effects(q, z), m.gravity_torque(q), rtol=1e-12, what='nle(q, 0) vs g')


@models
@PROPS
@given(data=st.data())
def test_gravity_torque_is_potential_gradient(name, data):
    """g_k = ∂P/∂q_k, central differences with h = 1e-6 (error ≈ h²|P'''| + eps|P|/h ≈ 1e-10 |P|)."""
    m = get_model(name)
    q, _, _ = data.draw(states(m))
    h = 1e-6
    grad = np.array([(m.potential_energy(q + h * e) - m.potential_energy(q - h * e)) / (2 * h)
                     for e in np.eye(m.dof)])
    scale = max(abs(m.potential_energy(q)), float(np.max(np.abs(m.gravity_torque(q)))), 1.0)
    close(m.gravity_torque(q), grad, rtol=0.0, atol=1e-7 * scale, what='g vs dP/dq')
    close(m.gravity_torque(q), m.textbook.gravity_torque(q), rtol=1e-11, what='g vs textbook g')


# --- energy ------------------------------------------------------------------------------------

@models
@PROPS
@given(data=st.data())
def test_kinetic_energy(name, data):
    """K = ½ q̇ᵀ D q̇, and body by body: Σ ½ m |v_c|² + ½ ωᵀ R I Rᵀ ω, plus ½ armature q̇²."""
    m = get_model(name)
    q, qd, _ = data.draw(states(m))
    K = m.kinetic_energy(q, qd)
    close(K, 0.5 * qd @ m.mass_matrix(q) @ qd, rtol=1e-13, what='K vs 1/2 qd D qd')
    tb = m.textbook
    bodies = 0.5 * float(m.armature @ qd**2)
    for (Jv, Jw), (T, _, _), link in zip(tb.com_jacobians(q), tb.link_frames(q), tb.links):
        v, w = Jv @ qd, Jw @ qd
        R = T[:3, :3]
        bodies += 0.5 * link.mass * float(v @ v) + 0.5 * float(w @ (R @ link.inertia @ R.T) @ w)
    close(K, bodies, rtol=1e-12, what='K vs sum over bodies')
    assert K >= 0.0
    close(m.total_energy(q, qd), K + m.potential_energy(q), rtol=1e-14)


def rk4_energy_balance(m, q0, qd0, amplitude, omega, phase, T=0.2, h=1e-3):
    """Integrate q̈ = FD(q, q̇, τ(t)), τ(t) = g(q0) + diag D(q0) · a sin(ωt + φ), together with
    W = ∫ q̇ᵀ (τ − damping q̇ − friction sign q̇) dt. Returns (E(T) − E(0), W(T), crossings):
    crossings counts the sign changes of the velocity of a joint with Coulomb friction (at a
    step's end or at one of its RK4 stages)."""
    n = m.dof
    d0 = np.diag(m.mass_matrix(q0)).copy()
    g0 = m.gravity_torque(q0).copy()

    def f(t, x):
        q, qd = x[:n], x[n:2 * n]
        tau = g0 + d0 * amplitude * np.sin(omega * t + phase)
        lost = m.damping * qd + m.friction * np.sign(qd)
        return np.concatenate([qd, m.forward_dynamics(q, qd, tau), [qd @ (tau - lost)]])

    x = np.concatenate([q0, qd0, [0.0]])
    t = 0.0
    crossings = 0
    rubbing = m.friction != 0.0
    for _ in range(int(round(T / h))):
        k1 = f(t, x)
        k2 = f(t + h / 2, x + h / 2 * k1)
        k3 = f(t + h / 2, x + h / 2 * k2)
        k4 = f(t + h, x + h * k3)
        new = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        # a sign change at the step's end or at any RK4 stage (velocities sticking near zero
        # chatter inside a step without changing sign at its end)
        start = np.sign(x[n:2 * n])
        for stage in (x + h / 2 * k1, x + h / 2 * k2, x + h * k3, new):
            crossings += int(np.sum(rubbing & (np.sign(stage[n:2 * n]) != start)))
        x = new
        t += h
    return m.total_energy(x[:n], x[n:2 * n]) - m.total_energy(q0, qd0), float(x[-1]), crossings


@models
@SLOW
@given(data=st.data())
def test_energy_balance_along_integration(name, data):
    """dE/dt = q̇ᵀ τ_net along 0.2 s of RK4 (h = 1 ms): E(T) − E(0) = ∫ q̇ᵀ (τ − τ_friction) dt.

    The work integral is a fourth state integrated by the same RK4, so both sides carry the
    method's O(h⁴) global error (measured ≤ 1e-9 of the energy scale on Panda); the bound 1e-6
    of that scale leaves margin while a missing damping term (Panda: 0.003 N m s/rad, about
    1e-3 J over 0.2 s at 1 rad/s) or a wrong sign of g breaks it by orders of magnitude.

    The O(h⁴) bound needs a smooth right-hand side: Coulomb friction's sign(q̇) jumps where a
    joint's velocity crosses zero (an O(h²) local error at that step), so for models with
    friction such trajectories are rejected (hypothesis ``assume``); frictionless models reject
    nothing.
    """
    m = get_model(name)
    q0, qd0, _ = data.draw(states(m))
    qd0 = 0.5 * qd0
    amplitude = np.array(data.draw(st.lists(unit_floats(3.0), min_size=m.dof, max_size=m.dof)))
    omega = data.draw(st.floats(1.0, 10.0))
    phase = data.draw(st.floats(0.0, 2 * math.pi))
    dE, W, crossings = rk4_energy_balance(m, q0, qd0, amplitude, omega, phase)
    assume(crossings == 0)
    scale = abs(W) + abs(dE) + m.kinetic_energy(q0, qd0) + 1e-3
    assert abs(dE - W) <= 1e-6 * scale, f'E(T)-E(0) = {dE!r}, work = {W!r}, diff {dE - W:.3e}'


# --- kinematics --------------------------------------------------------------------------------

@st.composite
def link_and_point(draw, model):
    link = draw(st.integers(1, model.dof))
    point = np.array(draw(st.lists(unit_floats(0.3), min_size=3, max_size=3)))
    return link, point


@models
@PROPS
@given(data=st.data())
def test_jacobian_against_finite_differences(name, data):
    """[v; ω] = J q̇: v from central differences of point_position along q̇, ω from
    log(R(q + h q̇) R(q − h q̇)ᵀ) / 2h (h = 1e-6: error ≈ 1e-12 + eps/h ≈ 1e-10 m/rad)."""
    m = get_model(name)
    q, qd, _ = data.draw(states(m))
    link, point = data.draw(link_and_point(m))
    J = m.jacobian(q, link, point)
    assert J.shape == (6, m.dof)
    np.testing.assert_array_equal(J[:, link:], 0.0)   # joints beyond the link do not move it
    h = 1e-6
    v = (m.point_position(q + h * qd, link, point) - m.point_position(q - h * qd, link, point)) / (2 * h)
    Rp, Rm = m.link_pose(q + h * qd, link)[:3, :3], m.link_pose(q - h * qd, link)[:3, :3]
    w = vee_log(Rp @ Rm.T) / (2 * h)
    close(J[:3] @ qd, v, rtol=0.0, atol=1e-7, what='J_v qd vs FD')
    close(J[3:] @ qd, w, rtol=0.0, atol=1e-7, what='J_w qd vs FD')
    # the tool frame (link=None) is a point on the last link
    T_tool, T_last = m.link_pose(q), m.link_pose(q, m.dof)
    p_tool_in_last = T_last[:3, :3].T @ (T_tool[:3, 3] - T_last[:3, 3])
    close(m.jacobian(q), m.jacobian(q, m.dof, p_tool_in_last), rtol=1e-12, atol=1e-12,
          what='tool Jacobian vs point on last link')


@models
@PROPS
@given(data=st.data())
def test_static_torques_virtual_work(name, data):
    """τ = Jᵀ W = ∂/∂q (fᵀ p(q)) + mᵀ ∂θ/∂q: the work the tool does on the environment in a
    virtual displacement δq (f at the origin p of the link frame, m the moment about it)."""
    m = get_model(name)
    q, _, _ = data.draw(states(m))
    link = data.draw(st.integers(1, m.dof))
    W = np.array(data.draw(st.lists(unit_floats(10.0), min_size=6, max_size=6)))
    f, mom = W[:3], W[3:]
    h = 1e-6
    tau_fd = np.zeros(m.dof)
    for k, e in enumerate(np.eye(m.dof)):
        Tp, Tm = m.link_pose(q + h * e, link), m.link_pose(q - h * e, link)
        tau_fd[k] = (f @ (Tp[:3, 3] - Tm[:3, 3]) + mom @ vee_log(Tp[:3, :3] @ Tm[:3, :3].T)) / (2 * h)
    tau = m.static_torques(q, W, link)
    close(tau, tau_fd, rtol=0.0, atol=1e-6 * max(1.0, float(np.max(np.abs(W)))), what='J^T W vs virtual work')
    close(tau, m.jacobian(q, link).T @ W, rtol=1e-14, atol=1e-14)
