r"""DH model -> URDF (robot_dynamics.model.urdf_export) -> load_model: the same dynamics.

For every bundled DH model, every textbook model and synthetic models covering what the bundled
ones do not (modified DH, prismatic joints with a twist, theta/d offsets, damping and Coulomb
friction, a rotated tool, unbounded limits), the reloaded URDF model must give, at random states:

* D(q) + diag(armature) = the DH model's D(q) (armature has no URDF field: the one documented loss),
* C(q, q̇), g(q), C q̇, and τ + armature · q̈ = the DH model's τ,
* the pose and the Jacobian of every DH link frame (by name: the URDF link frames are the DH
  frames) and of the tool frame,
* joint names and order, limits, damping and friction,

to 1e-12 relative to the size of the quantity. Gravity is not a URDF property, so the URDF model is
loaded with ``gravity=`` the DH model's (also documented).
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

import robot_dynamics as rd
from robot_dynamics.model import dh as dhmod
from robot_dynamics.model.urdf_export import dh_to_urdf, model_to_urdf, rotation_to_rpy

BUNDLED_DH = sorted(n for n, p in rd.bundled_models().items() if p.suffix in ('.yaml', '.yml'))
TOL = 1e-12


def _inertial(mass, com, diag):
    return dict(mass=mass, com=list(com),
                inertia={'ixx': diag[0], 'iyy': diag[1], 'izz': diag[2], 'ixy': 0.0, 'ixz': 0.0, 'iyz': 0.0})


def synthetic_models():
    """DH mappings that exercise every export path."""
    modified = {
        'name': 'modified_rrpr', 'convention': 'modified', 'gravity': [0.0, 0.0, -9.81],
        'tool': {'position': [0.01, -0.02, 0.15], 'rpy': [0.3, -0.2, 1.1]},
        'links': [
            dict(name='l1', joint='revolute', theta=0.2, d=0.3, a=0.0, alpha=0.0, damping=0.5, friction=0.1,
                 armature=0.05, **_inertial(2.0, [0.01, 0.02, -0.1], [0.03, 0.04, 0.02])),
            dict(name='l2', joint='revolute', theta=-0.4, d=0.05, a=0.1, alpha=-math.pi / 2, armature=0.02,
                 limits={'lower': -2.0, 'upper': 2.5, 'velocity': 3.0, 'effort': 40.0},
                 **_inertial(1.5, [0.2, 0.0, 0.01], [0.01, 0.05, 0.05])),
            dict(name='l3', joint='prismatic', theta=0.7, d=0.1, a=0.4, alpha=math.pi / 3, damping=2.0,
                 limits={'lower': -0.2, 'upper': 0.3},
                 **_inertial(0.8, [0.0, 0.03, -0.05], [0.004, 0.004, 0.001])),
            dict(name='l4', joint='revolute', theta=0.0, d=0.2, a=0.05, alpha=0.9, friction=0.3,
                 **_inertial(0.3, [0.0, 0.0, 0.02], [0.0005, 0.0005, 0.0002])),
        ]}
    standard = {
        'name': 'standard_mixed', 'convention': 'standard', 'gravity': [1.0, -2.0, -9.0],
        'tool': {'position': [0.0, 0.05, 0.1], 'rpy': [0.0, math.pi / 2, 0.4]},   # gimbal-lock rpy
        'links': [
            dict(name='base_rot', joint='revolute', theta=0.1, d=0.4, a=0.0, alpha=math.pi / 2, damping=0.2,
                 **_inertial(3.0, [0.0, -0.1, 0.0], [0.05, 0.06, 0.05])),
            dict(name='slider', joint='prismatic', theta=-math.pi / 2, d=0.2, a=0.15, alpha=-math.pi / 2,
                 friction=1.5, armature=0.3, **_inertial(2.0, [0.0, 0.0, -0.2], [0.02, 0.02, 0.005])),
            dict(name='elbow', joint='revolute', theta=0.3, d=0.05, a=0.35, alpha=0.4, armature=0.1,
                 **_inertial(1.2, [-0.17, 0.0, 0.01], [0.002, 0.012, 0.012])),
        ]}
    return {'modified_rrpr': modified, 'standard_mixed': standard}


def _roundtrip(model):
    text = dh_to_urdf(model.dh)
    return text, rd.load_model(text)


def _close(a, b, what):
    a, b = np.asarray(a), np.asarray(b)
    scale = 1.0 + float(np.max(np.abs(b))) if b.size else 1.0
    err = float(np.max(np.abs(a - b))) if b.size else 0.0
    assert err <= TOL * scale, f'{what}: max |difference| {err:.3g} > {TOL * scale:.3g}'


def check_same_dynamics(model, reloaded, states=4, seed=11):
    assert reloaded.joint_names == model.joint_names
    np.testing.assert_array_equal(reloaded.armature, model.armature)   # via <robot_dynamics>
    np.testing.assert_array_equal(reloaded.gravity, model.gravity)
    assert reloaded.link_names == model.link_names
    np.testing.assert_allclose(reloaded.damping, model.damping, rtol=0, atol=0)
    np.testing.assert_allclose(reloaded.friction, model.friction, rtol=0, atol=0)
    for field in ('lower', 'upper', 'velocity', 'effort'):
        np.testing.assert_array_equal(getattr(reloaded.limits, field), getattr(model.limits, field), err_msg=field)
    rng = np.random.default_rng(seed)
    lo = np.clip(model.limits.lower, -2.0, 2.0)
    hi = np.clip(model.limits.upper, -2.0, 2.0)
    frames = list(model.link_names) + [None]
    for _ in range(states):
        q = rng.uniform(lo, hi)
        qd, qdd = rng.uniform(-2, 2, (2, model.dof))
        _close(reloaded.mass_matrix(q), model.mass_matrix(q), 'D')
        _close(reloaded.coriolis_matrix(q, qd), model.coriolis_matrix(q, qd), 'C')
        _close(reloaded.coriolis_torque(q, qd), model.coriolis_torque(q, qd), 'C qd')
        _close(reloaded.gravity_torque(q), model.gravity_torque(q), 'g')
        _close(reloaded.inverse_dynamics(q, qd, qdd), model.inverse_dynamics(q, qd, qdd), 'tau')
        for link in frames:
            _close(reloaded.link_pose(q, link), model.link_pose(q, link), f'pose of {link}')
            _close(reloaded.jacobian(q, link), model.jacobian(q, link), f'Jacobian of {link}')
        lk = model.link_names[-1]
        _close(reloaded.jacobian(q, lk, point=[0.1, -0.2, 0.3]), model.jacobian(q, lk, point=[0.1, -0.2, 0.3]),
               'Jacobian of a point')


@pytest.mark.parametrize('name', BUNDLED_DH)
def test_bundled_dh_models_roundtrip(name):
    model = rd.load_model(name)
    _, reloaded = _roundtrip(model)
    check_same_dynamics(model, reloaded)


def test_textbook_models_roundtrip(textbook_dir):
    files = sorted((Path(textbook_dir) / 'models').glob('*.yaml'))
    assert files, f'no textbook models under {textbook_dir}'
    for path in files:
        model = rd.load_model(path)
        _, reloaded = _roundtrip(model)
        check_same_dynamics(model, reloaded, states=2)


@pytest.mark.parametrize('name', sorted(synthetic_models()))
def test_synthetic_models_roundtrip(name):
    model = rd.load_model(synthetic_models()[name])
    text, reloaded = _roundtrip(model)
    check_same_dynamics(model, reloaded, states=6)


def test_extension_element_carries_gravity_and_armature_other_urdfs_get_the_default():
    import re
    model = rd.load_model('planar_2r')       # gravity along -y0
    text = dh_to_urdf(model.dh)
    np.testing.assert_array_equal(rd.load_model(text).gravity, [0.0, -9.81, 0.0])
    np.testing.assert_array_equal(rd.load_model(text, gravity=[0, 0, -1.0]).gravity, [0.0, 0.0, -1.0])
    plain = re.sub(r'<robot_dynamics convention.*?</robot_dynamics>', '', text, flags=re.S)
    assert '<robot_dynamics convention' not in plain
    bare = rd.load_model(plain)              # what another tool's URDF gives: URDF defaults
    np.testing.assert_array_equal(bare.gravity, [0.0, 0.0, -9.81])
    np.testing.assert_array_equal(bare.armature, 0.0)


def test_urdf_structure_puma():
    model = rd.load_model('puma560')
    text = model_to_urdf(model)
    root = ET.fromstring(text)
    links = {lk.get('name'): lk for lk in root.findall('link')}
    # every DH link is a URDF link carrying its DH inertial data unchanged
    for lk in model.dh.links:
        inertial = links[lk.name].find('inertial')
        assert float(inertial.find('mass').get('value')) == lk.mass
        np.testing.assert_array_equal([float(x) for x in inertial.find('origin').get('xyz').split()], lk.com)
        assert inertial.find('origin').get('rpy') == '0 0 0'
        I = inertial.find('inertia')
        assert [float(I.get(k)) for k in ('ixx', 'iyy', 'izz')] == list(np.diag(lk.inertia))
    # revolute rows with a != 0 get a massless joint-frame link; the others do not
    assert {n for n in links if n.endswith('_axis')} == {'link2_axis', 'link3_axis'}
    assert links['link2_axis'].find('inertial') is None
    assert 'tool' in links and 'base' in links
    joints = {j.get('name'): j for j in root.findall('joint')}
    assert [joints[n].get('type') for n in model.joint_names] == ['revolute'] * 6
    # armature: not in any URDF field, but recorded in the extension element and a comment
    ext = root.find('robot_dynamics')
    assert [float(j.get('armature')) for j in ext.findall('joint')] == list(model.armature)
    assert 'armature' in text.split('<robot ')[0]


def test_unbounded_revolute_is_continuous_and_prismatic_gets_big_limits():
    raw = {'name': 'free', 'convention': 'standard', 'gravity': [0, 0, -9.81], 'links': [
        dict(name='r', joint='revolute', theta=0, d=0, a=0.5, alpha=0, **_inertial(1.0, [-0.25, 0, 0], [0.01, 0.02, 0.02])),
        dict(name='p', joint='prismatic', theta=0, d=0, a=0, alpha=0, **_inertial(1.0, [0, 0, 0], [0.01, 0.01, 0.01]))]}
    model = rd.load_model(raw)
    root = ET.fromstring(dh_to_urdf(model.dh))
    joints = {j.get('name'): j for j in root.findall('joint')}
    assert joints['r_joint'].get('type') == 'continuous'
    assert joints['r_joint'].find('limit').get('lower') is None
    assert float(joints['p_joint'].find('limit').get('upper')) >= 1e9
    reloaded = rd.load_model(dh_to_urdf(model.dh))
    assert np.all(np.isinf(reloaded.limits.lower)) and np.all(np.isinf(reloaded.limits.effort))
    check_same_dynamics(model, reloaded)


@pytest.mark.parametrize('rpy', [(0.3, -0.2, 1.1), (-3.0, 1.2, 2.9), (0.0, math.pi / 2, 0.4),
                                 (0.5, -math.pi / 2, -0.7), (math.pi, 0.0, 0.0)])
def test_rotation_to_rpy_roundtrip(rpy):
    R = dhmod.rpy_matrix(rpy)
    back = rotation_to_rpy(R)
    np.testing.assert_allclose(dhmod.rpy_matrix(back), R, rtol=0, atol=1e-15)


def test_model_to_urdf_of_a_urdf_model_is_its_text():
    urdf = rd.load_model(dh_to_urdf(rd.load_model('planar_2r').dh))
    assert model_to_urdf(urdf) == urdf.urdf_xml


def test_dh_to_urdf_refuses_a_link_named_base():
    raw = {'name': 'b', 'convention': 'standard', 'gravity': [0, 0, -9.81], 'links': [
        dict(name='base', joint='revolute', theta=0, d=0, a=0, alpha=0, **_inertial(1.0, [0, 0, 0], [0.01, 0.01, 0.01]))]}
    with pytest.raises(rd.ModelLoadError, match="'base'"):
        dh_to_urdf(rd.load_model(raw).dh)


# --- fit for other tools: limits and visuals (issue 14) ----------------------------------------

def _export_models():
    return ([rd.load_model(n) for n in BUNDLED_DH]
            + [rd.load_model(raw) for raw in synthetic_models().values()])


@pytest.mark.parametrize('model', _export_models(), ids=lambda m: m.name)
def test_limits_are_the_models_or_marked_unbounded_never_zero(model):
    import pinocchio as pin

    text = dh_to_urdf(model.dh)
    assert 'effort="0"' not in text and 'velocity="0"' not in text
    root = ET.fromstring(text)
    pm = pin.buildModelFromXML(text)            # what Pinocchio alone (and every URDF tool) reads
    for i, name in enumerate(model.joint_names):
        k = pm.joints[pm.getJointId(name)].idx_v
        for field, limit in (('effort', pm.effortLimit), ('velocity', pm.velocityLimit)):
            want = getattr(model.limits, field)[i]
            assert limit[k] == (want if math.isfinite(want) else 1e10), (name, field)
        limit_el = [j for j in root.findall('joint') if j.get('name') == name][0].find('limit')
        assert float(limit_el.get('effort')) > 0 and float(limit_el.get('velocity')) > 0
    unbounded = [n for i, n in enumerate(model.joint_names)
                 if not (math.isfinite(model.limits.effort[i]) and math.isfinite(model.limits.velocity[i]))]
    for name in unbounded:                      # each marked by a comment on the joint
        assert f'<!-- {name}: no ' in text and 'written as 10000000000.0 (= none' in text
    reloaded = rd.load_model(text)
    np.testing.assert_array_equal(reloaded.limits.effort, model.limits.effort)
    np.testing.assert_array_equal(reloaded.limits.velocity, model.limits.velocity)


def _segments(model, q):
    """The DH offsets as world segments (unordered end-point pairs) and the joint positions."""
    origins = [np.zeros(3)] + [model.link_pose(q, i)[:3, 3] for i in range(1, model.dof + 1)]
    axes = [np.eye(3)] + [model.link_pose(q, i)[:3, :3] for i in range(1, model.dof + 1)]
    segments, joints = [], []
    for i, lk in enumerate(model.dh.links):
        if model.dh.convention == 'standard':
            mid = origins[i] + lk.d * axes[i][:, 2]
            joints.append(origins[i])
        else:
            mid = origins[i] + lk.a * axes[i][:, 0]
            joints.append(origins[i + 1])
        segments += [(origins[i], mid), (mid, origins[i + 1])]
    return [s for s in segments if np.linalg.norm(s[1] - s[0]) > 1e-9], joints


@pytest.mark.parametrize('model', _export_models(), ids=lambda m: m.name)
def test_visuals_draw_a_and_d_as_cylinders_and_the_joints_as_spheres(model):
    """Pinocchio reads the <visual> geometry (as RViz does): at a random posture (prismatic joints
    at 0, where the drawn sliding length is exact) every cylinder is one DH a or d offset between
    consecutive DH frames, each offset drawn once, and a sphere sits on every joint axis."""
    import pinocchio as pin

    text = dh_to_urdf(model.dh)
    reloaded = rd.load_model(text, gravity=model.gravity)
    geom = pin.buildGeomFromUrdfString(reloaded.model, reloaded.urdf_xml, pin.GeometryType.VISUAL)
    rng = np.random.default_rng(5)
    q = rng.uniform(-1.0, 1.0, model.dof) * np.array([lk.joint == 'revolute' for lk in model.dh.links])
    gdata = geom.createData()
    pin.updateGeometryPlacements(reloaded.model, reloaded.data, geom, gdata, q)
    cylinders, spheres = [], []
    for obj, placement in zip(geom.geometryObjects, gdata.oMg):
        shape = type(obj.geometry).__name__
        if shape == 'Cylinder':
            half = obj.geometry.halfLength * placement.rotation[:, 2]
            cylinders.append((placement.translation - half, placement.translation + half))
        else:
            assert shape == 'Sphere', shape
            spheres.append(placement.translation.copy())
    want, joints = _segments(model, q)
    assert len(cylinders) == len(want)
    for a, b in want:
        hits = [c for c in cylinders if (np.allclose(c[0], a, atol=1e-9) and np.allclose(c[1], b, atol=1e-9))
                or (np.allclose(c[0], b, atol=1e-9) and np.allclose(c[1], a, atol=1e-9))]
        assert len(hits) == 1, (a, b)
    assert len(spheres) == model.dof
    for p in joints:
        assert min(np.linalg.norm(s - p) for s in spheres) < 1e-9


def test_export_urdf_cli_notes_the_unbounded_limits(tmp_path, capsys):
    from robot_dynamics.cli.model_cli import export_urdf_main

    out = tmp_path / 'puma.urdf'
    assert export_urdf_main(['puma560', '-o', str(out)]) == 0
    err = capsys.readouterr().err
    assert 'note: no effort/velocity limit in the DH model for joint1 (effort, velocity)' in err
    assert 'written as 1e+10 (= none)' in err
    assert export_urdf_main(['ur5e', '-o', str(tmp_path / 'ur5e.urdf')]) == 0
    assert 'effort/velocity limit' not in capsys.readouterr().err      # ur5e gives its limits
