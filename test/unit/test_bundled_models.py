r"""The bundled models (config/robots): every one loads and is physical; Puma 560 against an
independent source; UR5e against UR's published geometry and hand-computed statics.

Puma 560 reference: the expectations of Peter Corke's Robotics Toolbox for Python,
``tests/test_DHRobot.py`` (petercorke/robotics-toolbox-python: test_gravload, test_inertia,
test_itorque, test_coriolis, test_rne, test_accel, test_yoshi), computed by RTB on its own
``models.DH.Puma560`` and published to 4 decimals, compared there with
``numpy.testing.assert_array_almost_equal(..., decimal=4)``, i.e. ``|actual - desired| < 1.5e-4``;
the same tolerance is used here. At RTB's nominal pose ``qn = [0, pi/4, pi, 0, pi/4, 0]``.

What the RTB references include:

* ``inertia`` and ``itorque``: **armature included** (RTB adds Jm G^2 to the diagonal; our file
  stores armature = Jm G^2, so our D matches them as it is);
* ``gravload``, ``rne(qn, 0, qdd)``: no friction (q̇ = 0, and RTB's Coulomb friction is zero at
  zero velocity);
* ``coriolis``: friction removed by RTB (``nofriction(True, True)``), Christoffel-symmetric
  splitting of the velocity products, so it is compared with our C matrix entry by entry;
* ``rne(qn, 1, qdd)`` and ``accel``: **RTB's friction included** (viscous B G^2 q̇ plus the
  direction-dependent Coulomb |G| Tc, at the joint). Our file has no friction (RTB's is
  asymmetric), so those are compared with our τ plus RTB's link-side friction computed here from
  RTB's published B, G, Tc: this pins the mapping written in the file's comments.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import robot_dynamics as rd
from robot_dynamics.model.lagrange import TextbookDynamics

BUNDLED = sorted(rd.bundled_models())
RTB_TOL = 1.5e-4          # numpy assert_array_almost_equal(decimal=4)

QN = np.array([0.0, math.pi / 4, math.pi, 0.0, math.pi / 4, 0.0])
Z6, O6 = np.zeros(6), np.ones(6)

# RTB's motor-side drive parameters of the Puma 560 (roboticstoolbox/models/DH/Puma560.py)
RTB_JM = np.array([200e-6, 200e-6, 200e-6, 33e-6, 33e-6, 33e-6])
RTB_G = np.array([-62.6111, 107.815, -53.7063, 76.0364, 71.923, 76.686])
RTB_B = np.array([1.48e-3, 0.817e-3, 1.38e-3, 71.2e-6, 82.6e-6, 36.7e-6])
RTB_TC = np.array([[0.395, -0.435], [0.126, -0.071], [0.132, -0.105],
                   [11.2e-3, -16.9e-3], [9.26e-3, -14.5e-3], [3.96e-3, -10.5e-3]])


def rtb_friction_opposing(qd):
    """The joint torque RTB's rne adds to overcome friction (its Link.friction, negated):
    |G| (B |G| q̇ + Tc[0]) for q̇ > 0, |G| (B |G| q̇ + Tc[1]) for q̇ < 0, 0 at rest."""
    qd = np.asarray(qd, dtype=float)
    tc = np.where(qd > 0, RTB_TC[:, 0], np.where(qd < 0, RTB_TC[:, 1], 0.0))
    return np.abs(RTB_G) * (RTB_B * np.abs(RTB_G) * qd + tc)


@pytest.fixture(scope='module')
def puma():
    return rd.load_model('puma560')


@pytest.fixture(scope='module')
def ur5e():
    return rd.load_model('ur5e')


# --- every bundled model ---------------------------------------------------------------------

def test_the_issue_models_are_bundled():
    assert {'planar_2r', 'puma560', 'ur5e'} <= set(BUNDLED)


@pytest.mark.parametrize('name', BUNDLED)
def test_bundled_model_loads_and_is_physical(name):
    m = rd.load_model(name)
    assert m.dh is not None and m.dh.description, 'a bundled model needs a one-line description'
    rng = np.random.default_rng(7)
    lo = np.clip(m.limits.lower, -math.pi, math.pi)
    hi = np.clip(m.limits.upper, -math.pi, math.pi)
    for _ in range(5):
        q = rng.uniform(lo, hi)
        D = m.mass_matrix(q)
        np.testing.assert_allclose(D, D.T, rtol=0, atol=1e-12 * np.abs(D).max())
        assert np.linalg.eigvalsh(D).min() > 0.0
        np.testing.assert_allclose(m.textbook.mass_matrix(q), D, rtol=0, atol=1e-12 * np.abs(D).max())
        np.testing.assert_allclose(m.textbook.gravity_torque(q), m.gravity_torque(q), rtol=0,
                                   atol=1e-11 * (1 + np.abs(m.gravity_torque(q)).max()))


# --- Puma 560 against RTB's published expectations ---------------------------------------------

def test_puma_armature_is_rtb_jm_g_squared(puma):
    np.testing.assert_allclose(puma.armature, RTB_JM * RTB_G ** 2, rtol=1e-15)
    assert not puma.damping.any() and not puma.friction.any(), 'friction is documented as not included'


def test_puma_gravload_qn(puma):
    # RTB test_gravload: taur = [-0.0000, 31.6399, 6.0351, 0.0000, 0.0283, 0]
    np.testing.assert_allclose(puma.gravity_torque(QN), [0.0, 31.6399, 6.0351, 0.0, 0.0283, 0.0],
                               rtol=0, atol=RTB_TOL)


def test_puma_inertia_qn_armature_included(puma):
    # RTB test_inertia (RTB's inertia() includes the motor inertia Jm G^2 on the diagonal)
    Ir = [[3.6594, -0.4044, 0.1006, -0.0025, 0.0000, -0.0000],
          [-0.4044, 4.4137, 0.3509, 0.0000, 0.0024, 0.0000],
          [0.1006, 0.3509, 0.9378, 0.0000, 0.0015, 0.0000],
          [-0.0025, 0.0000, 0.0000, 0.1925, 0.0000, 0.0000],
          [0.0000, 0.0024, 0.0015, 0.0000, 0.1713, 0.0000],
          [-0.0000, 0.0000, 0.0000, 0.0000, 0.0000, 0.1941]]
    np.testing.assert_allclose(puma.mass_matrix(QN), Ir, rtol=0, atol=RTB_TOL)
    # and without the armature it would not match (the reference does include it)
    assert abs(puma.mass_matrix(QN)[1, 1] - puma.armature[1] - Ir[1][1]) > 1.0


def test_puma_itorque_qn(puma):
    # RTB test_itorque: D(qn) qdd with qdd = [1, 2, 3, 1, 2, 3], armature included
    qdd = np.array([1.0, 2, 3, 1, 2, 3])
    np.testing.assert_allclose(puma.mass_matrix(QN) @ qdd, [3.1500, 9.4805, 3.6189, 0.1901, 0.3519, 0.5823],
                               rtol=0, atol=RTB_TOL)
    np.testing.assert_allclose(puma.inverse_dynamics(QN, Z6, qdd) - puma.gravity_torque(QN),
                               [3.1500, 9.4805, 3.6189, 0.1901, 0.3519, 0.5823], rtol=0, atol=RTB_TOL)


def test_puma_coriolis_matrix_qn(puma):
    # RTB test_coriolis, qd = [1, 2, 3, 1, 2, 3] (friction removed by RTB)
    Cr = [[-0.1735, -2.0494, -0.1178, -0.0002, -0.0045, 0.0001],
          [0.6274, 1.1572, 1.9287, -0.0015, -0.0003, -0.0000],
          [-0.3608, -0.7734, -0.0018, -0.0009, -0.0064, -0.0000],
          [0.0011, 0.0005, -0.0001, 0.0002, 0.0002, -0.0001],
          [-0.0002, 0.0028, 0.0046, -0.0002, -0.0000, -0.0000],
          [0.0001, 0.0000, 0.0000, 0.0000, 0.0000, 0]]
    qd = np.array([1.0, 2, 3, 1, 2, 3])
    np.testing.assert_allclose(puma.coriolis_matrix(QN, qd), Cr, rtol=0, atol=RTB_TOL)


def test_puma_rne_at_rest_qn(puma):
    # RTB test_rne: rne(qn, 0, 0) = tr0, rne(qn, 0, 1) = tr1 (no velocity, so no friction)
    np.testing.assert_allclose(puma.inverse_dynamics(QN, Z6, Z6), [0.0, 31.6399, 6.0351, 0.0, 0.0283, 0.0],
                               rtol=0, atol=RTB_TOL)
    np.testing.assert_allclose(puma.inverse_dynamics(QN, Z6, O6),
                               [3.35311, 36.0025, 7.42596, 0.190043, 0.203441, 0.194133], rtol=0, atol=RTB_TOL)


def test_puma_rne_moving_matches_with_rtb_friction_added(puma):
    # RTB test_rne: tr2 = rne(qn, 1, 1), tr3 = rne(qn, 1, 0), tr4 = rne(qn, 1, 1, gravity 0),
    # all with RTB's friction; ours has none, so add RTB's link-side friction (header of the file)
    f = rtb_friction_opposing(O6)
    np.testing.assert_allclose(puma.inverse_dynamics(QN, O6, O6) + f,
                               [32.4952, 60.867, 17.7436, 1.45452, 1.29911, 0.713781], rtol=0, atol=RTB_TOL)
    np.testing.assert_allclose(puma.inverse_dynamics(QN, O6, Z6) + f,
                               [29.1421, 56.5044, 16.3528, 1.26448, 1.12392, 0.519648], rtol=0, atol=RTB_TOL)
    weightless = puma.copy()
    weightless.gravity = [0.0, 0.0, 0.0]
    np.testing.assert_allclose(weightless.inverse_dynamics(QN, O6, O6) + f,
                               [32.4952, 29.2271, 11.7085, 1.45452, 1.27086, 0.713781], rtol=0, atol=RTB_TOL)


def test_puma_accel_qn_with_rtb_friction(puma):
    # RTB test_accel: qdd = M^-1 (torque - rne(q, qd, 0)), RTB's friction included in rne
    qd = np.array([0.1, 0.2, 0.8, 0.2, 0.5, 1.0])
    torque = np.array([1.0, 3.2, 1.8, 0.1, 0.7, 4.6])
    qdd = puma.forward_dynamics(QN, qd, torque - rtb_friction_opposing(qd))
    np.testing.assert_allclose(qdd, [-7.4102, -9.8432, -10.9694, -4.4314, -0.9881, 21.0228], rtol=0, atol=RTB_TOL)


def test_puma_manipulability_qn(puma):
    # RTB test_yoshi: Yoshikawa's measure of the base-frame Jacobian (all, translational, rotational rows)
    assert puma.manipulability(QN) == pytest.approx(0.0786, abs=RTB_TOL)
    assert puma.manipulability(QN, rows=[0, 1, 2]) == pytest.approx(0.111181, abs=RTB_TOL)
    assert puma.manipulability(QN, rows=[3, 4, 5]) == pytest.approx(2.44949, abs=RTB_TOL)


def _with_links(dh, **changes):
    """A DHModel with some links' fields replaced, bypassing the schema checks on purpose."""
    links = list(dh.links)
    for index, fields in changes.items():
        i = int(index[1:]) - 1
        links[i] = dataclasses.replace(links[i], **fields)
    return dataclasses.replace(dh, links=tuple(links))


def test_puma_physical_fixes_do_not_change_the_dynamics(puma):
    """The file's link-1 mass/inertia and the link-2 -> link-3 inertia transfer (its header)
    against RTB's original, non-physical values, through the textbook route, to round-off."""
    original = _with_links(
        puma.dh,
        l1=dict(mass=0.0, com=np.zeros(3), inertia=np.diag([0.0, 0.35, 0.0])),
        l2=dict(inertia=np.diag([0.13, 0.524, 0.539])),
        l3=dict(inertia=np.diag([0.066, 0.086, 0.0125])))
    rtb = TextbookDynamics.from_dh(original)
    rng = np.random.default_rng(3)
    for _ in range(4):
        q, qd, qdd = rng.uniform(-2, 2, (3, 6))
        np.testing.assert_allclose(puma.mass_matrix(q), rtb.mass_matrix(q), rtol=0, atol=1e-13)
        np.testing.assert_allclose(puma.gravity_torque(q), rtb.gravity_torque(q), rtol=0, atol=1e-12)
        np.testing.assert_allclose(puma.inverse_dynamics(q, qd, qdd), rtb.inverse_dynamics(q, qd, qdd),
                                   rtol=0, atol=1e-11)
    # the potential energy too: the link-1 mass sits at the base origin
    q = rng.uniform(-2, 2, 6)
    assert puma.potential_energy(q) == pytest.approx(rtb.potential_energy(q), abs=1e-12)


def test_puma_zero_pose_geometry(puma):
    # qz, RTB's 'L' shape: d1 up; alpha1 = pi/2 turns z1 = z2 to -y0, so d3 goes along -y0;
    # a2 and a3 along x0; alpha3 = -pi/2 turns z3 back up, so d4 (the forearm) goes up
    T = puma.link_pose(Z6)
    np.testing.assert_allclose(T[:3, 3], [0.4318 + 0.0203, -0.15005, 0.67183 + 0.4318], atol=1e-12)


# --- UR5e against UR's published data --------------------------------------------------------

UR = dict(d1=0.1625, a2=-0.425, a3=-0.3922, d4=0.1333, d5=0.0997, d6=0.0996)
UR_MASS = [3.761, 8.058, 2.846, 1.37, 1.3, 0.365]


def test_ur5e_dh_and_masses_are_urs(ur5e):
    dh = ur5e.dh
    assert [lk.d for lk in dh.links] == [UR['d1'], 0.0, 0.0, UR['d4'], UR['d5'], UR['d6']]
    assert [lk.a for lk in dh.links] == [0.0, UR['a2'], UR['a3'], 0.0, 0.0, 0.0]
    np.testing.assert_allclose([lk.alpha for lk in dh.links], [math.pi / 2, 0, 0, math.pi / 2, -math.pi / 2, 0],
                               rtol=0, atol=1e-15)
    assert [lk.mass for lk in dh.links] == UR_MASS
    assert ur5e.joint_names == ('shoulder_pan_joint', 'shoulder_lift_joint', 'elbow_joint',
                                'wrist_1_joint', 'wrist_2_joint', 'wrist_3_joint')
    np.testing.assert_array_equal(ur5e.limits.effort, [150, 150, 150, 28, 28, 28])
    np.testing.assert_allclose(ur5e.limits.velocity, math.pi)
    np.testing.assert_allclose(ur5e.limits.upper, 2 * math.pi)
    np.testing.assert_array_equal(ur5e.gravity, [0.0, 0.0, -9.81])


def test_ur5e_zero_pose_flange(ur5e):
    # UR's zero pose: arm stretched along -x0; flange at (a2 + a3, -(d4 + d6), d1 - d5), z6 = -y0
    T = ur5e.link_pose(Z6)
    np.testing.assert_allclose(T[:3, 3], [UR['a2'] + UR['a3'], -(UR['d4'] + UR['d6']), UR['d1'] - UR['d5']],
                               atol=1e-12)
    np.testing.assert_allclose(T[:3, 3], [-0.8172, -0.2329, 0.0628], atol=1e-12)
    np.testing.assert_allclose(T[:3, 2], [0.0, -1.0, 0.0], atol=1e-12)
    assert ur5e.tool_frame == 'tool'
    np.testing.assert_allclose(ur5e.link_pose(Z6, 'wrist_3_link'), T, atol=1e-15)   # tool = flange


def test_ur5e_upright_pose_flange(ur5e):
    # q = [0, -pi/2, 0, -pi/2, 0, 0]: upper arm and forearm straight up, the wrist over them
    T = ur5e.link_pose(np.array([0.0, -math.pi / 2, 0.0, -math.pi / 2, 0.0, 0.0]))
    np.testing.assert_allclose(T[:3, 3], [0.0, -(UR['d4'] + UR['d6']), UR['d1'] - UR['a2'] - UR['a3'] + UR['d5']],
                               atol=1e-12)


def test_ur5e_gravity_at_zero_pose_by_hand(ur5e):
    # Arm horizontal along -x0, joint 2 and 3 axes along -y0: g_k = sum_i m_i 9.81 (x_ci - x_axis_k)
    # with the COM x positions from UR's COMs (all wrist COM offsets are off the x axis).
    x_c = [0.0, UR['a2'] + 0.2125, UR['a2'] + UR['a3'] + 0.15] + [UR['a2'] + UR['a3']] * 3
    g2 = 9.81 * sum(m * x for m, x in zip(UR_MASS[1:], x_c[1:]))
    g3 = 9.81 * sum(m * (x - UR['a2']) for m, x in zip(UR_MASS[2:], x_c[2:]))
    g = ur5e.gravity_torque(Z6)
    np.testing.assert_allclose(g, [0.0, g2, g3, 0.0, 0.0, 0.0], rtol=0, atol=1e-12)
    assert -70 < g[1] < -50 and abs(g[1]) < ur5e.limits.effort[1] / 2    # plausible: ~60 N m of 150


def test_ur5e_inertias_are_physical_and_small(ur5e):
    for lk in ur5e.dh.links:
        lam = np.linalg.eigvalsh(lk.inertia)
        assert lam.min() > 0 and lam[0] + lam[1] >= lam[2]
    # the link inertias (about the COMs) are a small part of D: the masses dominate
    D = ur5e.mass_matrix(Z6)
    assert 1.0 < D[1, 1] < 10.0
