"""URDF sources (issues 14 and 16): example-robot-data in one line, a pinocchio.Model, the warning
about gripper joints, and the DH path's physical checks applied to URDF files."""
from __future__ import annotations

import warnings

import erd_models
import numpy as np
import pinocchio as pin
import pytest

import robot_dynamics as rd
from robot_dynamics.exceptions import GripperJointsWarning, ModelLoadError

INERTIAL = ('<inertial><origin xyz="{com}" rpy="0 0 0"/><mass value="{mass}"/>'
            '<inertia ixx="{ixx}" iyy="{iyy}" izz="{izz}" ixy="{ixy}" ixz="0" iyz="0"/></inertial>')
GOOD = dict(com='0.2 0 0', mass='1.5', ixx='0.01', iyy='0.02', izz='0.02', ixy='0')


def two_link_urdf(link2=None, link2_inertial=True, origin2='0.4 0 0', axis2='0 0 1'):
    """A planar two-link arm; ``link2`` overrides fields of the last link's <inertial>."""
    inertial1 = INERTIAL.format(**GOOD)
    inertial2 = INERTIAL.format(**{**GOOD, **(link2 or {})}) if link2_inertial else ''
    return f"""<?xml version="1.0"?>
<robot name="two_link">
  <link name="base"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="upper"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="10" velocity="2"/></joint>
  <link name="upper">{inertial1}</link>
  <joint name="j2" type="revolute"><parent link="upper"/><child link="fore"/>
    <origin xyz="{origin2}" rpy="0 0 0"/><axis xyz="{axis2}"/>
    <limit lower="-3" upper="3" effort="10" velocity="2"/></joint>
  <link name="fore">{inertial2}</link>
</robot>
"""


# --- physical checks of URDF files (issue 16, item 7) ----------------------------------------

def test_a_good_urdf_loads():
    m = rd.load_model(two_link_urdf())
    assert m.dof == 2 and np.all(np.linalg.eigvalsh(m.mass_matrix([0.3, 0.2])) > 0)


@pytest.mark.parametrize('kwargs, link, field, message', [
    ({'link2': {'mass': '-1.0'}}, 'fore', 'inertial/mass', 'mass must be >= 0 kg, got -1.0'),
    ({'link2': {'mass': 'nan'}}, 'fore', 'inertial/mass', "value='nan': expected 1 finite number"),
    ({'link2': {'mass': 'inf'}}, 'fore', 'inertial/mass', 'expected 1 finite number'),
    ({'link2': {'mass': 'heavy'}}, 'fore', 'inertial/mass', 'expected 1 finite number'),
    ({'link2': {'mass': '0', 'ixx': '0.01'}}, 'fore', 'inertial/mass', 'mass 0 with a non-zero inertia'),
    ({'link2': {'izz': '-0.02'}}, 'fore', 'inertial/inertia', 'not positive semi-definite'),
    ({'link2': {'ixx': '0.01', 'iyy': '0.01', 'izz': '0.5'}}, 'fore', 'inertial/inertia',
     'violate the triangle inequality'),
    ({'link2': {'ixy': 'nan'}}, 'fore', 'inertial/inertia/ixy', 'expected 1 finite number'),
    ({'link2': {'com': '0.2 nan 0'}}, 'fore', 'inertial/origin', 'expected 3 finite numbers'),
    ({'link2': {'com': '0.2 0'}}, 'fore', 'inertial/origin', 'expected 3 finite numbers'),
])
def test_a_non_physical_inertial_is_refused_naming_file_link_and_field(tmp_path, kwargs, link, field,
                                                                       message):
    path = tmp_path / 'arm.urdf'
    path.write_text(two_link_urdf(**kwargs))
    with pytest.raises(ModelLoadError) as info:
        rd.load_model(path)
    text = str(info.value)
    assert text.startswith(f"{path}: link {link!r}: field {field!r}: "), text
    assert message in text


def test_a_last_link_without_inertial_is_refused_naming_the_joint(tmp_path):
    path = tmp_path / 'arm.urdf'
    path.write_text(two_link_urdf(link2_inertial=False))
    with pytest.raises(ModelLoadError, match=r"arm.urdf: joint 'j2': moves no inertia: the links "
                                             r'it moves have no <inertial> \(or zero mass\): fore'):
        rd.load_model(path)
    # locking the joint is the fix the message gives: the arm then loads
    assert rd.load_model(path, joints=['j1']).dof == 1


def test_a_point_mass_on_the_last_axis_is_refused():
    urdf = two_link_urdf(link2={'com': '0 0 0.1', 'ixx': '0', 'iyy': '0', 'izz': '0'})
    with pytest.raises(ModelLoadError, match=r"joint 'j2': moves no inertia: the links it moves "
                                             r'\(1.5 kg\) have no inertia about its axis'):
        rd.load_model(urdf)


@pytest.mark.parametrize('kwargs, field', [({'origin2': '0.4 nan 0'}, 'origin/xyz'),
                                           ({'axis2': '0 0 0'}, 'axis/xyz'), ({'axis2': '0 1'}, 'axis/xyz')])
def test_non_finite_joint_geometry_is_refused(kwargs, field):
    with pytest.raises(ModelLoadError, match=f"^<URDF string>: joint 'j2': field '{field}': "):
        rd.load_model(two_link_urdf(**kwargs))


def test_massless_links_with_zero_mass_are_accepted():
    """Panda's panda_link8 and panda_hand_tcp carry <mass value="0"/> and a zero tensor."""
    urdf = two_link_urdf().replace('<link name="base"/>', '<link name="base">' + INERTIAL.format(
        com='0 0 0', mass='0', ixx='0', iyy='0', izz='0', ixy='0') + '</link>')
    assert rd.load_model(urdf).dof == 2


def test_every_example_robot_data_arm_passes_the_checks():
    erd_models.require_robots_dir()
    for name in ('panda', 'ur3', 'ur5', 'ur10', 'xarm7', 'double_pendulum'):
        m = rd.load_model(f'example-robot-data:{name}')
        q = np.clip(np.zeros(m.dof), m.limits.lower, m.limits.upper)
        assert np.all(np.linalg.eigvalsh(m.mass_matrix(q)) > 0), name


# --- example-robot-data, pinocchio.Model, gripper joints (issue 14) --------------------------

def test_panda_in_one_line_is_the_arm_with_its_hand_as_tool():
    erd_models.require_robots_dir()
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        panda = rd.load_model('example-robot-data:panda')
    assert panda.joint_names == tuple(erd_models.PANDA_JOINTS)
    assert panda.tool_frame == 'panda_hand_tcp' and panda.name == 'panda'
    explicit = erd_models.load_panda()
    q = np.linspace(-0.5, 0.5, 7)
    np.testing.assert_allclose(panda.mass_matrix(q), explicit.mass_matrix(q), atol=1e-12)
    np.testing.assert_allclose(panda.link_pose(q), explicit.link_pose(q), atol=1e-12)


def test_ur5_in_one_line():
    erd_models.require_robots_dir()
    ur5 = rd.load_model('example-robot-data:ur5')
    assert ur5.dof == 6 and ur5.tool_frame == 'tool0'
    np.testing.assert_allclose(ur5.gravity_torque(np.full(6, 0.2)), erd_models.load_ur5().gravity_torque(
        np.full(6, 0.2)), atol=1e-12)


def test_unknown_example_robot_and_missing_package(monkeypatch):
    with pytest.raises(ModelLoadError,
                       match=r"example-robot-data:kuka: unknown robot 'kuka'; known: panda, ur3"):
        rd.load_model('example-robot-data:kuka')
    from robot_dynamics.model import loader
    monkeypatch.setattr(loader, 'example_robot_data_dir', lambda: None)
    with pytest.raises(ModelLoadError, match=r'example-robot-data is not installed \(pip install'):
        rd.load_model('example-robot-data:panda')


def test_a_urdf_with_finger_joints_warns_naming_them_and_the_fix():
    robots = erd_models.require_robots_dir()
    with pytest.warns(GripperJointsWarning) as record:
        full = rd.load_model(robots / erd_models.PANDA_URDF)
    assert full.dof == 9 and full.tool_frame == 'panda_rightfinger'
    text = str(record[0].message)
    assert 'panda_finger_joint1, panda_finger_joint2 look like gripper/finger joints' in text
    assert f'joints={erd_models.PANDA_JOINTS!r}' in text and "tool frame 'panda_rightfinger'" in text
    assert record[0].filename == __file__            # points at the caller's line
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        erd_models.load_panda()                      # with joints=: no warning
        rd.load_model('ur5e')


def test_a_pinocchio_model_loads_and_joints_lock():
    robots = erd_models.require_robots_dir()
    pm = pin.buildModelFromUrdf(str(robots / erd_models.PANDA_URDF))
    m = rd.load_model(pm, joints=erd_models.PANDA_JOINTS)
    ref = erd_models.load_panda()
    assert m.joint_names == ref.joint_names and m.tool_frame == ref.tool_frame
    q, qd = np.linspace(-0.4, 0.6, 7), np.linspace(0.3, -0.3, 7)
    np.testing.assert_allclose(m.inverse_dynamics(q, qd, qd), ref.inverse_dynamics(q, qd, qd), atol=1e-12)
    np.testing.assert_allclose(m.limits.effort, ref.limits.effort)
    assert m.model is not pm and pm.nq == 9          # a copy: the caller's model is untouched
    assert m.source == "<pinocchio.Model 'panda'>"
    assert rd.load_model(pm.copy()).dof == 9


def test_a_pinocchio_model_is_checked():
    pm = pin.buildModelFromXML(two_link_urdf())
    bad = pm.copy()
    bad.inertias[2] = pin.Inertia(-1.0, np.zeros(3), np.eye(3) * 0.01)
    with pytest.raises(ModelLoadError, match=r"body of joint 'j2': mass -1.0"):
        rd.load_model(bad)
    free = pin.Model()
    free.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), 'float')
    with pytest.raises(ModelLoadError, match=r"joint 'float' .* has nq = 7, nv = 6"):
        rd.load_model(free)
