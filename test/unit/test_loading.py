"""load_model: every source kind, continuous joints, joint locking, tool frame, gravity override,
and the errors for sources it cannot use."""
from __future__ import annotations

import shutil
from pathlib import Path

import erd_models
import numpy as np
import pytest
import yaml

import robot_dynamics as rd
from robot_dynamics import ModelLoadError
from robot_dynamics.exceptions import GripperJointsWarning

PANDA_ARM = erd_models.PANDA_JOINTS
Q7 = np.array([0.1, -0.5, 0.3, -2.0, 0.2, 1.4, -0.6])
erd = erd_models.require_robots_dir


@pytest.fixture(scope='module')
def panda_urdf():
    return erd() / erd_models.PANDA_URDF


def same_dynamics(a, b, q, qd, qdd, tol=1e-12):
    np.testing.assert_allclose(a.mass_matrix(q), b.mass_matrix(q), rtol=tol, atol=tol)
    np.testing.assert_allclose(a.gravity_torque(q), b.gravity_torque(q), rtol=tol, atol=tol)
    np.testing.assert_allclose(a.inverse_dynamics(q, qd, qdd), b.inverse_dynamics(q, qd, qdd),
                               rtol=tol, atol=tol)


# --- every source kind -----------------------------------------------------------------------------

def test_every_source_kind_gives_the_same_model(tmp_path):
    """Bundled name, DH path (str and Path), DH dict and a RobotModel give one and the same arm."""
    path = rd.bundled_models()['planar_2r']
    raw = yaml.safe_load(Path(path).read_text())
    by_name = rd.load_model('planar_2r')
    copy_path = tmp_path / 'my_arm.yaml'
    shutil.copy(path, copy_path)
    yml_path = tmp_path / 'my_arm.yml'
    shutil.copy(path, yml_path)
    models = [rd.load_model(str(copy_path)), rd.load_model(copy_path), rd.load_model(yml_path),
              rd.load_model(raw)]
    assert rd.load_model(by_name) is by_name
    q, qd, qdd = np.array([0.3, -0.7]), np.array([1.0, 0.5]), np.array([-0.2, 0.4])
    for m in models:
        assert m.joint_names == by_name.joint_names and m.link_names == by_name.link_names
        assert m.dh is not None and m.urdf_xml is None
        same_dynamics(m, by_name, q, qd, qdd, tol=0.0)
    assert models[0].source == str(copy_path)


def test_urdf_path_and_string(panda_urdf, tmp_path):
    from_path = rd.load_model(panda_urdf, joints=PANDA_ARM)
    text = panda_urdf.read_text()
    from_string = rd.load_model(text, joints=PANDA_ARM)
    from_str_path = rd.load_model(str(panda_urdf), joints=PANDA_ARM)
    # a file whose suffix is neither .urdf nor .xml but whose content is URDF
    odd = tmp_path / 'panda.description'
    odd.write_text(text)
    from_odd = rd.load_model(odd, joints=PANDA_ARM)
    xml = tmp_path / 'panda.xml'
    xml.write_text(text)
    from_xml = rd.load_model(xml, joints=PANDA_ARM)
    qd, qdd = np.linspace(-1, 1, 7), np.linspace(0.5, -0.5, 7)
    for m in (from_string, from_str_path, from_odd, from_xml):
        assert m.joint_names == tuple(PANDA_ARM)
        assert m.urdf_xml is not None and m.dh is None
        same_dynamics(m, from_path, Q7, qd, qdd, tol=0.0)
    assert from_path.source == str(panda_urdf)
    assert from_string.source == '<URDF string>'


def test_bundled_models_listed_and_loadable():
    bundled = rd.bundled_models()
    assert 'planar_2r' in bundled
    for name, path in bundled.items():
        assert Path(path).is_file()
        m = rd.load_model(name)
        assert m.dof == len(m.joint_names) == len(m.link_names) >= 1
        assert m.name == name or name in str(m.source)


def test_unknown_name_lists_bundled_models():
    with pytest.raises(ModelLoadError) as info:
        rd.load_model('no_such_robot')
    msg = str(info.value)
    assert 'no_such_robot' in msg
    for name in rd.bundled_models():
        assert name in msg, f'{name} missing from: {msg}'
    with pytest.raises(ModelLoadError, match='bundled models'):
        rd.load_model('/nonexistent/dir/arm.yaml')


@pytest.mark.parametrize('source', [42, 3.5, None, b'<robot/>', ['planar_2r']])
def test_unusable_source_types(source):
    with pytest.raises(ModelLoadError, match='expected a path'):
        rd.load_model(source)


def test_bad_urdf_sources(tmp_path):
    with pytest.raises(ModelLoadError, match='not valid URDF XML'):
        rd.load_model('<robot name="x"><link name="a"></robot>')
    floating = """<robot name="f"><link name="a"/><link name="b"><inertial><mass value="1"/>
      <inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
      <joint name="free" type="floating"><parent link="a"/><child link="b"/></joint></robot>"""
    with pytest.raises(ModelLoadError, match=r"joint 'free' has type 'floating'"):
        rd.load_model(floating)
    nothing = '<robot name="n"><link name="a"/></robot>'
    with pytest.raises(ModelLoadError, match='no movable joint'):
        rd.load_model(nothing)
    odd = tmp_path / 'notes.txt'
    odd.write_text('just some text\n')
    with pytest.raises(ModelLoadError, match='unknown model file type') as info:
        rd.load_model(odd)
    assert str(odd) in str(info.value)


# --- continuous joints ------------------------------------------------------------------------------

CONTINUOUS = """<?xml version="1.0"?>
<robot name="wheel_arm">
  <link name="base"/>
  <link name="l1"><inertial><origin xyz="0.2 0 0"/><mass value="1.0"/>
    <inertia ixx="0.001" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l2"><inertial><origin xyz="0.1 0 0"/><mass value="0.5"/>
    <inertia ixx="0.0005" iyy="0.004" izz="0.004" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j1" type="{t1}"><parent link="base"/><child link="l1"/>
    <axis xyz="0 1 0"/>{limit}</joint>
  <joint name="j2" type="{t2}"><parent link="l1"/><child link="l2"/>
    <origin xyz="0.4 0 0"/><axis xyz="0 1 0"/>{limit}</joint>
</robot>"""
LIMIT = '<limit lower="-10" upper="10" effort="5" velocity="3"/>'


def test_continuous_joints_are_revolute():
    """A continuous joint has one coordinate (an angle), no position limit, and the same dynamics
    as a revolute joint."""
    cont = rd.load_model(CONTINUOUS.format(t1='continuous', t2='continuous', limit=''))
    rev = rd.load_model(CONTINUOUS.format(t1='revolute', t2='revolute', limit=LIMIT))
    mixed = rd.load_model(CONTINUOUS.format(t1='continuous', t2='revolute', limit=LIMIT))
    assert cont.dof == cont.model.nq == cont.model.nv == 2
    assert np.all(np.isinf(cont.limits.lower)) and np.all(np.isinf(cont.limits.upper))
    assert mixed.limits.lower[1] == -10.0 and np.isinf(mixed.limits.lower[0])
    assert mixed.limits.effort[0] == 5.0   # the continuous joint keeps its effort limit
    q, qd, qdd = np.array([7.0, -8.5]), np.array([1.2, -0.3]), np.array([0.4, 2.0])  # beyond 2π
    same_dynamics(cont, rev, q, qd, qdd)
    same_dynamics(mixed, rev, q, qd, qdd)
    # a full turn changes nothing
    same_dynamics(cont, cont, q, qd, qdd)
    np.testing.assert_allclose(cont.mass_matrix(q + 2 * np.pi), cont.mass_matrix(q), atol=1e-12)


def test_example_robot_data_continuous_pendulum():
    base = erd() / 'double_pendulum_description' / 'urdf'
    if not (base / 'double_pendulum_continuous.urdf').exists():
        pytest.skip('double_pendulum_continuous.urdf is not in this example-robot-data version')
    cont = rd.load_model(base / 'double_pendulum_continuous.urdf')
    rev = rd.load_model(base / 'double_pendulum.urdf')
    assert cont.dof == cont.model.nq == 2
    same_dynamics(cont, rev, np.array([0.4, -1.1]), np.array([0.3, 0.2]), np.array([-1.0, 0.5]))


# --- joint locking ---------------------------------------------------------------------------------

def test_panda_fingers_locked(panda_urdf):
    """joints=[7 arm joints]: the fingers are locked at 0 (inside their limits [0, 0.04]), rigidly
    carried by the hand, so the arm block of the full model's dynamics at fingers = 0 is the
    locked model's."""
    arm = rd.load_model(panda_urdf, joints=PANDA_ARM)
    with pytest.warns(GripperJointsWarning):      # the fingers stay movable: said so
        full = rd.load_model(panda_urdf)
    assert full.dof == 9 and arm.dof == 7
    assert arm.joint_names == tuple(PANDA_ARM)
    assert arm.link_names[-1] == 'panda_link7'
    qd, qdd = np.linspace(-1, 1, 7), np.linspace(0.5, -0.5, 7)
    qf, qdf, qddf = (np.r_[v, 0.0, 0.0] for v in (Q7, qd, qdd))
    np.testing.assert_allclose(arm.mass_matrix(Q7), full.mass_matrix(qf)[:7, :7], atol=1e-12)
    np.testing.assert_allclose(arm.gravity_torque(Q7), full.gravity_torque(qf)[:7], atol=1e-12)
    np.testing.assert_allclose(arm.inverse_dynamics(Q7, qd, qdd),
                               full.inverse_dynamics(qf, qdf, qddf)[:7], atol=1e-12)
    np.testing.assert_allclose(arm.link_pose(Q7, 'panda_hand_tcp'), full.link_pose(qf, 'panda_hand_tcp'),
                               atol=1e-12)
    np.testing.assert_array_equal(arm.damping, full.damping[:7])
    # locking is by name: the order of `joints` does not reorder the model
    assert rd.load_model(panda_urdf, joints=list(reversed(PANDA_ARM))).joint_names == tuple(PANDA_ARM)


def test_joint_list_errors(panda_urdf):
    with pytest.raises(ModelLoadError, match=r'unknown joint\(s\) panda_joint9') as info:
        rd.load_model(panda_urdf, joints=PANDA_ARM + ['panda_joint9'])
    assert 'panda_finger_joint1' in str(info.value)   # lists the URDF's joints
    with pytest.raises(ModelLoadError, match='joint locking is for URDF models'):
        rd.load_model('planar_2r', joints=['joint1'])
    # the DH model's own joints, in order, are accepted
    assert rd.load_model('planar_2r', joints=['joint1', 'joint2']).dof == 2


# --- tool frame and gravity -----------------------------------------------------------------------

def test_tool_frame_choice_and_override(panda_urdf):
    arm = rd.load_model(panda_urdf, joints=PANDA_ARM)
    assert arm.tool_frame == 'panda_hand_tcp'
    ur5 = erd_models.load_ur5()
    assert ur5.tool_frame == 'tool0'
    p2 = rd.load_model('planar_2r')
    assert p2.tool_frame == 'tool'
    # no conventional name: the last link
    cont = rd.load_model(CONTINUOUS.format(t1='revolute', t2='revolute', limit=LIMIT))
    assert cont.tool_frame == 'l2'
    # override: link_pose/jacobian/static_torques without a link use it
    flange = rd.load_model(panda_urdf, joints=PANDA_ARM, tool_frame='panda_link8')
    assert flange.tool_frame == 'panda_link8'
    np.testing.assert_array_equal(flange.link_pose(Q7), flange.link_pose(Q7, 'panda_link8'))
    np.testing.assert_array_equal(flange.jacobian(Q7), flange.jacobian(Q7, 'panda_link8'))
    assert 'panda_link8' in flange.forward_kinematics(Q7)
    assert not np.allclose(flange.link_pose(Q7), arm.link_pose(Q7))
    with pytest.raises(ModelLoadError, match=r"unknown tool frame 'gripper'.*panda_hand_tcp"):
        rd.load_model(panda_urdf, joints=PANDA_ARM, tool_frame='gripper')


def test_dh_tool_offset(tmp_path):
    raw = yaml.safe_load(Path(rd.bundled_models()['planar_2r']).read_text())
    raw['tool'] = {'position': [0.1, 0.0, 0.0], 'rpy': [0.0, 0.0, 0.5]}
    m = rd.load_model(raw)
    q = [0.3, 0.4]
    T = m.link_pose(q)
    T2 = m.link_pose(q, 2)
    np.testing.assert_allclose(T[:3, 3], T2[:3, 3] + T2[:3, :3] @ [0.1, 0.0, 0.0], atol=1e-14)
    np.testing.assert_allclose(np.arctan2(T[1, 0], T[0, 0]), 0.7 + 0.5, atol=1e-14)


def test_gravity_override(panda_urdf):
    arm = rd.load_model(panda_urdf, joints=PANDA_ARM)
    np.testing.assert_array_equal(arm.gravity, [0.0, 0.0, -9.81])
    space = rd.load_model(panda_urdf, joints=PANDA_ARM, gravity=[0.0, 0.0, 0.0])
    np.testing.assert_array_equal(space.gravity_torque(Q7), np.zeros(7))
    moon = rd.load_model(panda_urdf, joints=PANDA_ARM, gravity=[0.0, 0.0, -1.62])
    np.testing.assert_allclose(moon.gravity_torque(Q7), arm.gravity_torque(Q7) * 1.62 / 9.81, atol=1e-12)
    p2 = rd.load_model('planar_2r', gravity=[9.81, 0.0, 0.0])
    np.testing.assert_array_equal(p2.gravity, [9.81, 0.0, 0.0])
    # the file's gravity for the next load is untouched
    np.testing.assert_array_equal(rd.load_model('planar_2r').gravity, [0.0, -9.81, 0.0])
    with pytest.raises(ValueError, match='gravity'):
        rd.load_model('planar_2r', gravity=[0.0, 1.0])


def test_copies_are_independent(panda_urdf):
    arm = rd.load_model(panda_urdf, joints=PANDA_ARM)
    twin = arm.copy()
    twin.gravity = [0.0, 0.0, 0.0]
    assert np.any(arm.gravity_torque(Q7) != 0.0)
    np.testing.assert_array_equal(twin.gravity_torque(Q7), np.zeros(7))
    heavy = arm.scaled(mass_scale=2.0)
    np.testing.assert_allclose(heavy.mass_matrix(Q7), 2.0 * arm.mass_matrix(Q7), rtol=1e-12)
    np.testing.assert_allclose(heavy.gravity_torque(Q7), 2.0 * arm.gravity_torque(Q7), rtol=1e-12)


def test_example_robot_urdf_finds_panda_and_names_the_fix_for_a_missing_file():
    from robot_dynamics.paths import example_robot_urdf
    assert example_robot_urdf() == erd() / erd_models.PANDA_URDF
    with pytest.raises(FileNotFoundError, match='no_such_robot.urdf is not installed.*requirements.txt'):
        example_robot_urdf('no_such_robot.urdf')
