"""The lecture's Newton–Euler recursion (``model.newton_euler``) against Pinocchio.

On every textbook case, every bundled model, the test arms in test/data/symbolic (modified DH,
prismatic joint, full inertia tensors, friction) and example-robot-data's UR5 and Panda (URDF):

* τ (n_iᵀz_i or f_iᵀz_i) equals ``inverse_dynamics`` without its armature/damping/friction terms,
  and ``actuator_tau`` equals ``inverse_dynamics`` itself, to 1e-10 (relative to the largest |τ|,
  absolute below 1);
* f_i, n_i (and n̂_i about o_i) equal Pinocchio's ``data.f[i]`` after ``pin.rnea`` (the spatial
  force that joint i transmits, in the joint frame) re-expressed in link frame i, to 1e-10;
* ω_i, ω̇_i and the classical accelerations of the frame origin and of the COM equal the ones
  from ``data.v``/``data.a_gf`` (the spatial acceleration with the gravity field, as v̇_0 = −g);
plus hand-checked single-link and particle cases and the tool-wrench term Jᵀ W.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import robot_dynamics as rd
from robot_dynamics.model.loader import bundled_models
from robot_dynamics.model.newton_euler import format_joint_loads
from test.unit.erd_models import load_panda, load_ur5

REPO = Path(__file__).resolve().parents[2]
_CANDIDATES = [Path(p) for p in [os.environ.get('ROBOT_DYNAMICS_TEXTBOOK')] if p] + [
    REPO / 'test' / 'data' / 'textbook', REPO.parent / 'shared' / 'textbook']
_TEXTBOOK = next((p for p in _CANDIDATES if (p / 'cases.json').exists()), None)
TEXTBOOK_MODELS = sorted(p.name for p in (_TEXTBOOK / 'models').glob('*.yaml')) if _TEXTBOOK else []
BUNDLED = sorted(bundled_models())
TEST_ARMS = ['spatial_3r.yaml', 'modified_rpr.yaml']
TOL = 1e-10


def close(actual, expected, what):
    a, e = np.asarray(actual, float), np.asarray(expected, float)
    err = float(np.max(np.abs(a - e))) if e.size else 0.0
    bound = TOL * max(1.0, float(np.max(np.abs(e))) if e.size else 0.0)
    assert err <= bound, f'{what}: max error {err:.3e} > {bound:.3e}'


def link_frame_placements(model):
    """Pose of each link frame in its joint frame, from the model's BODY frames (the DH frame
    for DH models, the identity for URDF link frames)."""
    return [model.model.frames[model.frame_id(name)].placement for name in model.link_names]


def check_model(model, states=3, seed=7):
    rng = np.random.default_rng(seed)
    pm, data = model.model, model.model.createData()
    X = link_frame_placements(model)
    armature = np.array(pm.armature)
    for s in range(states):
        q, qd, qdd = rng.uniform(-2, 2, (3, model.dof))
        if s == 0:
            qd[:] = qdd[:] = 0.0                      # statics: gravity only
        loads = model.newton_euler(q, qd, qdd)
        what = f'{model.name} state {s}'
        expected = model.inverse_dynamics(q, qd, qdd)
        close(loads.actuator_tau, expected, f'{what}: actuator tau')
        rigid = expected - armature * qdd - model.joint_friction_torque(qd)
        close(loads.tau, rigid, f'{what}: tau')
        pin.rnea(pm, data, q, qd, qdd)
        scale = max(1.0, float(np.max(np.abs(loads.force))), float(np.max(np.abs(loads.moment))))
        for i in range(model.dof):
            f = X[i].actInv(data.f[i + 1])            # link frame i, moment about o_i
            close(loads.force[i] / scale, f.linear / scale, f'{what}: f_{i + 1}')
            close(loads.moment_about_origin[i] / scale, f.angular / scale, f'{what}: n^_{i + 1}')
            about_point = f.angular - np.cross(loads.moment_point[i], f.linear)
            close(loads.moment[i] / scale, about_point / scale, f'{what}: n_{i + 1}')
            v, a = X[i].actInv(data.v[i + 1]), X[i].actInv(data.a_gf[i + 1])
            close(loads.omega[i], v.angular, f'{what}: omega_{i + 1}')
            close(loads.omega_dot[i], a.angular, f'{what}: omega_dot_{i + 1}')
            close(loads.accel[i], a.linear + np.cross(v.angular, v.linear), f'{what}: vdot_{i + 1}')
            com = pm.inertias[i + 1].lever                 # COM in the joint frame
            Xc = pin.SE3(np.eye(3), com)
            vc, ac = Xc.actInv(data.v[i + 1]), Xc.actInv(data.a_gf[i + 1])
            Rl = X[i].rotation
            close(loads.com_accel[i], Rl.T @ (ac.linear + np.cross(vc.angular, vc.linear)),
                  f'{what}: vdot_c{i + 1}')


@pytest.mark.parametrize('name', TEXTBOOK_MODELS)
def test_textbook_case(textbook_dir, name):
    check_model(rd.load_model(textbook_dir / 'models' / name))


@pytest.mark.parametrize('name', BUNDLED)
def test_bundled_model(name):
    check_model(rd.load_model(name))


@pytest.mark.parametrize('name', TEST_ARMS)
def test_test_arm(name):
    check_model(rd.load_model(REPO / 'test' / 'data' / 'symbolic' / name))


def test_urdf_ur5():
    check_model(load_ur5())


def test_urdf_panda():
    check_model(load_panda())


def test_scaled_model_uses_its_own_inertias():
    model = rd.load_model('puma560').scaled(1.3, payload_mass=2.0, payload_com=(0.0, 0.0, 0.05))
    check_model(model, states=2)


def test_tool_wrench_adds_jacobian_transpose_w():
    model = rd.load_model(REPO / 'test' / 'data' / 'symbolic' / 'modified_rpr.yaml')
    rng = np.random.default_rng(3)
    q, qd, qdd = rng.uniform(-1, 1, (3, model.dof))
    W = np.array([3.0, -2.0, 5.0, 0.4, -0.3, 0.2])
    loads = model.newton_euler(q, qd, qdd, tool_wrench=W)
    close(loads.actuator_tau,
          model.inverse_dynamics(q, qd, qdd) + model.static_torques(q, W, link=model.dof), 'J^T W')


# --- by hand ------------------------------------------------------------------------------------

def test_single_link_at_rest_by_hand():
    """Horizontal link at rest: the joint carries the weight m g0 (radial) and the moment
    m g0 l_c about its axis; the joint frame-0 origin is where Spong takes moments."""
    model = rd.load_model('single_link')
    p = model.dh.parameters
    m, lc, g0 = p['m'], p['l_c'], p['g0']
    loads = model.newton_euler(np.zeros(1), np.zeros(1), np.zeros(1))
    np.testing.assert_allclose(loads.force[0], [0.0, m * g0, 0.0], atol=1e-12)
    np.testing.assert_allclose(loads.moment[0], [0.0, 0.0, m * g0 * lc], atol=1e-12)
    np.testing.assert_allclose(loads.moment_point[0], [-p['l'], 0.0, 0.0], atol=1e-15)
    assert loads.tau[0] == pytest.approx(m * g0 * lc, rel=1e-14)
    text = format_joint_loads(loads)
    row = next(line for line in text.splitlines() if line.startswith('joint1'))
    axial, radial, about_axis, bend = (float(x) for x in row.split()[2:6])
    assert axial == 0.0 and bend == 0.0
    assert radial == pytest.approx(m * g0, rel=1e-3) and about_axis == pytest.approx(m * g0 * lc, rel=1e-3)


def test_single_link_spinning_without_gravity_by_hand():
    """Constant speed ω, no gravity: f = −m ω² l_c x̂ (centripetal, toward the joint), τ = 0;
    with q̈ only: τ = (J_l + r²J_m) q̈, the lecture's J."""
    model = rd.load_model('single_link', gravity=[0.0, 0.0, 0.0])
    p = model.dh.parameters
    m, lc, l = p['m'], p['l_c'], p['l']
    w = 3.0
    loads = model.newton_euler(np.array([0.7]), np.array([w]), np.zeros(1))
    np.testing.assert_allclose(loads.force[0], [-m * w**2 * lc, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(loads.omega[0], [0.0, 0.0, w], atol=1e-15)
    assert abs(loads.tau[0]) < 1e-12
    loads = model.newton_euler(np.array([0.7]), np.zeros(1), np.array([2.0]))
    J_l = m * lc**2 + m * l**2 / 12
    J = J_l + p['r'] ** 2 * p['J_m']
    assert loads.tau[0] == pytest.approx(J_l * 2.0, rel=1e-14)
    assert loads.actuator_tau[0] == pytest.approx(J * 2.0, rel=1e-14)


def test_prismatic_particle_by_hand(textbook_dir):
    """particle_vertical: f = m ÿ + m g along the joint axis."""
    model = rd.load_model(textbook_dir / 'models' / 'particle_vertical.yaml')
    m = model.dh.links[0].mass
    g = -model.gravity[2]
    loads = model.newton_euler(np.array([0.3]), np.array([1.5]), np.array([-2.0]))
    assert not loads.revolute[0]
    assert loads.tau[0] == pytest.approx(m * (-2.0) + m * g, rel=1e-14)


def test_report_names_every_link_and_the_moment_point():
    model = rd.load_model(REPO / 'test' / 'data' / 'symbolic' / 'modified_rpr.yaml')
    loads = model.newton_euler(np.array([0.1, 0.2, 0.3]), np.zeros(3), np.zeros(3))
    text = format_joint_loads(loads, title='modified_rpr at rest')
    assert text.startswith('modified_rpr at rest\n')
    assert "Craig" in text and 'prismatic' in text
    for name in model.link_names + model.joint_names:
        assert name in text
    per = loads.per_link()
    assert [d['link'] for d in per] == list(model.link_names)
    assert per[1]['type'] == 'prismatic' and len(per[0]['force']) == 3


def test_bad_input_is_refused_with_the_argument_name():
    model = rd.load_model('planar_2r')
    with pytest.raises(ValueError, match='qd'):
        model.newton_euler(np.zeros(2), np.array([np.nan, 0.0]), np.zeros(2))
    with pytest.raises(ValueError, match='qdd'):
        model.newton_euler(np.zeros(2), np.zeros(2), np.zeros(3))
    with pytest.raises(ValueError, match='tool_wrench'):
        model.newton_euler(np.zeros(2), np.zeros(2), np.zeros(2), tool_wrench=[1.0, 2.0])
