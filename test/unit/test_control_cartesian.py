"""The task-space impedance law (control_law: cartesian_impedance) without ROS: the law against its
formula (τ = g at rest on target, Jᵀ K_x e for a pure position error, the rotation vector of
R_d Rᵀ), the dynamically consistent null space on Panda (7 joints), the damping rule, finite
output at an exact singularity, and the controller core's pose/twist inputs."""
import math

import erd_models
import numpy as np
import pytest

import robot_dynamics as rd
from robot_dynamics.control import (
    ControlConfigError,
    InputRejected,
    TorqueControllerCore,
    make_law,
    orientation_error,
    pose_error,
)
from robot_dynamics.control.cartesian import (
    DEFAULT_STIFFNESS,
    damped_task_inertia,
    geometric_mean_damping,
)
from robot_dynamics.control.laws import Setpoint, State

UR_Q = np.array([0.0, -1.2, 1.5, -1.9, -1.57, 0.0])       # a regular configuration of the UR5e
K = np.array(DEFAULT_STIFFNESS)
Z6 = np.zeros(6)


@pytest.fixture(scope='module')
def ur5e():
    return rd.load_model('ur5e')


def rot(axis, angle):
    c, s = math.cos(angle), math.sin(angle)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    R = np.eye(3)
    R[i, i] = R[j, j] = c
    R[i, j], R[j, i] = -s, s
    return R


def law_for(model, **kw):
    return make_law('cartesian_impedance', model, effort_limits=math.inf, **kw)


def test_on_target_at_rest_the_torque_is_gravity(ur5e):
    law = law_for(ur5e)
    cmd = law.compute(State(UR_Q, Z6), Setpoint(UR_Q, Z6, Z6, pose=ur5e.link_pose(UR_Q)))
    np.testing.assert_allclose(cmd.effort, ur5e.gravity_torque(UR_Q), rtol=0, atol=1e-9)
    np.testing.assert_allclose(cmd.term('gravity'), ur5e.gravity_torque(UR_Q), rtol=1e-12)
    assert np.abs(cmd.term('feedback')).max() < 1e-9
    assert law.manipulability == pytest.approx(ur5e.manipulability(UR_Q), rel=1e-9)


def test_a_pure_position_error_gives_jt_k_e(ur5e):
    law = law_for(ur5e)
    T_d = ur5e.link_pose(UR_Q)
    T_d[:3, 3] += [0.02, -0.03, 0.05]
    cmd = law.compute(State(UR_Q, Z6), Setpoint(UR_Q, Z6, Z6, pose=T_d))
    e = np.array([0.02, -0.03, 0.05, 0.0, 0.0, 0.0])
    expected = ur5e.jacobian(UR_Q).T @ (K * e)
    np.testing.assert_allclose(cmd.term('feedback'), expected, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(cmd.effort, expected + ur5e.gravity_torque(UR_Q), rtol=1e-9, atol=1e-9)


def test_the_orientation_error_is_the_rotation_vector_of_rd_rt(ur5e):
    R = rot(0, 0.4) @ rot(1, -0.2)
    np.testing.assert_allclose(orientation_error(rot(2, 0.3) @ R, R), [0.0, 0.0, 0.3], atol=1e-12)
    np.testing.assert_allclose(orientation_error(rot(0, -0.7) @ R, R), [-0.7, 0.0, 0.0], atol=1e-12)
    # through the law: the target turned by 0.2 rad about base y, about the tool origin
    T_d = ur5e.link_pose(UR_Q)
    T_d[:3, :3] = rot(1, 0.2) @ T_d[:3, :3]
    np.testing.assert_allclose(pose_error(T_d, ur5e.link_pose(UR_Q)), [0, 0, 0, 0, 0.2, 0], atol=1e-12)
    cmd = law_for(ur5e).compute(State(UR_Q, Z6), Setpoint(UR_Q, Z6, Z6, pose=T_d))
    np.testing.assert_allclose(cmd.term('feedback'), ur5e.jacobian(UR_Q).T @ (K * [0, 0, 0, 0, 0.2, 0]),
                               rtol=1e-9, atol=1e-9)


def test_velocity_error_uses_the_twist_setpoint_and_the_damping_gives_ratio_zeta(ur5e):
    zeta = 0.7
    law = law_for(ur5e, damping_ratio=zeta)
    qd = np.array([0.1, -0.2, 0.3, 0.1, -0.1, 0.2])
    J, D = ur5e.jacobian(UR_Q), ur5e.mass_matrix(UR_Q)
    Lam = np.linalg.inv(J @ np.linalg.solve(D, J.T))            # regular: the exact inverse
    np.testing.assert_allclose(damped_task_inertia(J @ np.linalg.solve(D, J.T)), Lam, rtol=1e-8, atol=1e-12)
    Dx = geometric_mean_damping(Lam, K, zeta)
    np.testing.assert_allclose(Dx, Dx.T, atol=1e-9)
    np.testing.assert_allclose(Dx @ np.linalg.solve(Lam, Dx), 4 * zeta**2 * np.diag(K), rtol=1e-8, atol=1e-6)
    # one axis: the textbook 2ζ√(ΛK)
    assert geometric_mean_damping(np.diag([2.0] * 6), K, zeta)[0, 0] == pytest.approx(2 * zeta * math.sqrt(2000))
    twist = J @ qd                                             # following the twist: no damping force
    sp = Setpoint(UR_Q, Z6, Z6, pose=ur5e.link_pose(UR_Q), twist=twist)
    cmd = law.compute(State(UR_Q, qd), sp)
    tau_null = -2.0 * np.sqrt(10.0 * np.diag(D)) * qd
    N = np.eye(6) - J.T @ Lam @ J @ np.linalg.inv(D)
    np.testing.assert_allclose(cmd.term('feedback'), N @ tau_null, atol=1e-9)
    sp.twist = None                                            # ẋ_d = 0: the force is −D_x J q̇
    cmd = law.compute(State(UR_Q, qd), sp)
    np.testing.assert_allclose(cmd.term('feedback'), J.T @ (-Dx @ twist) + N @ tau_null, rtol=1e-8, atol=1e-9)


def test_the_null_space_torque_does_not_move_the_tool_on_panda():
    panda = erd_models.load_panda()
    law = law_for(panda, nullspace_stiffness=50.0)
    q = np.array([0.2, -0.4, 0.1, -2.0, 0.1, 1.6, 0.7])
    qd = np.array([0.1, 0.2, -0.1, 0.3, 0.0, -0.2, 0.1])
    posture = q + np.array([0.3, -0.2, 0.4, 0.2, -0.3, 0.1, 0.5])
    T_d = panda.link_pose(q)
    T_d[:3, 3] += [0.01, 0.0, -0.02]
    sp = Setpoint(q, np.zeros(7), np.zeros(7), pose=T_d)
    base = law.compute(State(q, qd), sp).effort
    sp.q = posture
    tau_ns = law.compute(State(q, qd), sp).effort - base      # N τ_null alone
    J, D = panda.jacobian(q), panda.mass_matrix(q)
    Lam = np.linalg.inv(J @ np.linalg.solve(D, J.T))
    Jbar_T = Lam @ J @ np.linalg.inv(D)                        # J̄ᵀ
    tau_null = 50.0 * (posture - q) - 2.0 * np.sqrt(50.0 * np.diag(D)) * qd
    assert np.linalg.norm(tau_ns) > 0.1 * np.linalg.norm(tau_null)     # the null space is not empty
    assert np.linalg.norm(Jbar_T @ tau_ns) < 1e-9 * np.linalg.norm(Jbar_T @ tau_null)
    assert np.linalg.norm(J @ np.linalg.solve(D, tau_ns)) < 1e-9 * np.linalg.norm(J @ np.linalg.solve(D, tau_null))


@pytest.mark.parametrize('q5', [0.0, 1e-9])
def test_finite_at_an_exact_wrist_singularity(ur5e, q5):
    q = np.array([0.3, -1.0, 1.2, -1.5, q5, 0.2])      # wrist 1 and wrist 3 axes aligned
    assert ur5e.is_singular(q)
    law = law_for(ur5e)
    T_d = ur5e.link_pose(q)
    T_d[:3, 3] += [0.05, 0.02, -0.03]
    T_d[:3, :3] = rot(0, 0.3) @ T_d[:3, :3]
    qd = np.array([0.2, -0.1, 0.3, 0.5, -0.4, 0.6])
    cmd = law.compute(State(q, qd), Setpoint(q + 0.1, np.zeros(6), np.zeros(6), pose=T_d))
    assert np.isfinite(cmd.effort).all() and np.isfinite(cmd.terms).all()
    assert law.manipulability < 1e-9
    assert np.abs(cmd.effort).max() < 1e3
    J, D = ur5e.jacobian(q), ur5e.mass_matrix(q)
    Lam = damped_task_inertia(J @ np.linalg.solve(D, J.T))
    assert np.isfinite(Lam).all() and np.linalg.eigvalsh(Lam).max() < 1e3


@pytest.mark.parametrize('kw, match', [({'stiffness': [1000.0] * 5}, 'cartesian_stiffness'),
                                       ({'stiffness': [1000.0, 0, 1, 1, 1, 1]}, 'cartesian_stiffness'),
                                       ({'stiffness': [math.nan] * 6}, 'cartesian_stiffness'),
                                       ({'damping_ratio': 0.0}, 'cartesian_damping_ratio'),
                                       ({'nullspace_stiffness': -1.0}, 'nullspace_stiffness'),
                                       ({'stiffnes': [1.0] * 6}, 'unknown option')])
def test_bad_settings_are_refused_with_the_name(ur5e, kw, match):
    with pytest.raises(ControlConfigError, match=match):
        law_for(ur5e, **kw)


# --- the controller core: pose and twist setpoints -------------------------------------------

def names(model):
    return list(model.joint_names)


def test_core_holds_the_first_pose_then_tracks_a_pose_setpoint(ur5e):
    core = TorqueControllerCore(ur5e, control_law='cartesian_impedance', effort_limits=[math.inf])
    q1 = UR_Q + 0.01
    out = core.on_state(names(ur5e), UR_Q, Z6, [], 0)
    np.testing.assert_allclose(out.effort, ur5e.gravity_torque(UR_Q), atol=1e-9)   # holds where it is
    np.testing.assert_array_equal(out.q_d, UR_Q)                 # controller_state: measured q
    out = core.on_state(names(ur5e), q1, Z6, [], 1)              # moved: pulled back to the first pose
    law = law_for(ur5e)
    ref = law.compute(State(q1, Z6), Setpoint(UR_Q, Z6, Z6, pose=ur5e.link_pose(UR_Q)))
    np.testing.assert_allclose(out.effort, ref.effort, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(out.q_d, q1)
    T = ur5e.link_pose(UR_Q)
    p = T[:3, 3] + [0.1, 0.0, 0.0]
    # quaternion (x, y, z, w) of the current orientation, slightly off unit norm: normalised
    from scipy.spatial.transform import Rotation
    quat = Rotation.from_matrix(T[:3, :3]).as_quat() * 1.01
    note = core.on_pose('base', p, quat, 2)
    assert 'normalised' in note and core.counters['pose_setpoint.normalised'] == 1
    np.testing.assert_allclose(core.pose_target[:3, 3], p)
    np.testing.assert_allclose(core.pose_target[:3, :3], T[:3, :3], atol=1e-12)
    out = core.on_state(names(ur5e), UR_Q, Z6, [], 3)
    e = np.array([0.1, 0, 0, 0, 0, 0])
    np.testing.assert_allclose(out.effort, ur5e.jacobian(UR_Q).T @ (K * e) + ur5e.gravity_torque(UR_Q),
                               rtol=1e-9, atol=1e-8)
    assert core.manipulability == pytest.approx(ur5e.manipulability(UR_Q))
    assert core.take_manipulability_min() == pytest.approx(ur5e.manipulability(UR_Q))
    assert core.take_manipulability_min() == math.inf


@pytest.mark.parametrize('frame, pos, quat, cause', [
    ('tool', [0.3, 0.1, 0.4], [0, 0, 0, 1], 'unknown_frame'),
    ('', [math.nan, 0.1, 0.4], [0, 0, 0, 1], 'non_finite'),
    ('', [0.3, 0.1, 0.4], [0, 0, 0, math.inf], 'non_finite'),
    ('', [1e7, 0.1, 0.4], [0, 0, 0, 1], 'out_of_range'),
    ('', [0.3, 0.1, 0.4], [0, 0, 0, 0], 'bad_quaternion'),
    ('', [0.3, 0.1, 0.4], [0, 0, 0, 2], 'bad_quaternion'),
])
def test_core_refuses_a_bad_pose_with_a_reason_and_counts_it(ur5e, frame, pos, quat, cause):
    core = TorqueControllerCore(ur5e, control_law='cartesian_impedance')
    with pytest.raises(InputRejected) as exc:
        core.on_pose(frame, pos, quat, 0)
    assert exc.value.cause == cause and str(exc.value)
    assert core.counters[f'pose_setpoint.rejected.{cause}'] == 1 and core.counters['pose_setpoint.accepted'] == 0
    assert core.pose_target is None


def test_core_twist_setpoint_in_base_axes_and_refusals(ur5e):
    core = TorqueControllerCore(ur5e, control_law='cartesian_impedance')
    core.on_twist('', [0.1, 0, 0, 0, 0, 0.2], 0)
    np.testing.assert_array_equal(core.twist_target, [0.1, 0, 0, 0, 0, 0.2])
    core.on_twist('base', Z6, 1)                                    # zeros clear it
    assert core.twist_target is None
    for frame, v, cause in (('tool', [0.1] * 6, 'unknown_frame'), ('', [math.nan] + [0] * 5, 'non_finite'),
                            ('', [1e7] * 6, 'out_of_range'), ('', [0.0] * 5, 'malformed')):
        with pytest.raises(InputRejected) as exc:
            core.on_twist(frame, v, 2)
        assert exc.value.cause == cause
        assert core.counters[f'twist_setpoint.rejected.{cause}'] == 1


def test_core_drops_a_stale_pose_and_twist_and_holds_the_tool_where_it_is(ur5e):
    # setpoint_timeout covers the pose and the twist setpoints as it covers joint setpoints: a
    # pose publisher that stopped is not tracked forever; the arm holds where it is then
    S = 1_000_000_000
    core = TorqueControllerCore(ur5e, control_law='cartesian_impedance', effort_limits=[math.inf],
                                setpoint_timeout=0.1)
    core.on_state(names(ur5e), UR_Q, Z6, [], 0)
    T = ur5e.link_pose(UR_Q)
    from scipy.spatial.transform import Rotation
    core.on_pose('', T[:3, 3] + [0.05, 0.0, 0.0], Rotation.from_matrix(T[:3, :3]).as_quat(), S // 100)
    core.on_twist('', [0.01, 0, 0, 0, 0, 0], S // 100)
    q1 = UR_Q + 0.02
    out = core.on_state(names(ur5e), q1, Z6, [], S // 10)            # 0.09 s old: both in force
    assert out.event is None and core.twist_target is not None
    np.testing.assert_allclose(core.pose_target[:3, 3], T[:3, 3] + [0.05, 0.0, 0.0])
    out = core.on_state(names(ur5e), q1, Z6, [], S // 10 + S // 50)    # 0.11 s old: stale
    assert 'pose_setpoint older than setpoint_timeout=0.1 s: dropped; the tool is held where it is' in out.event
    assert 'twist_setpoint older than setpoint_timeout=0.1 s: dropped (zero twist)' in out.event
    assert core.twist_target is None
    np.testing.assert_allclose(core.pose_target, ur5e.link_pose(q1), atol=1e-12)   # where the tool is
    np.testing.assert_allclose(out.effort, ur5e.gravity_torque(q1), atol=1e-9)    # at rest there: g(q)
    assert core.counters['events.pose_setpoint_stale'] == 1
    assert core.counters['events.twist_setpoint_stale'] == 1
    out = core.on_state(names(ur5e), q1, Z6, [], S)
    assert out.event is None and core.counters['events.pose_setpoint_stale'] == 1     # said once
    core.on_pose('', T[:3, 3], Rotation.from_matrix(T[:3, :3]).as_quat(), 2 * S)      # a fresh one
    core.on_state(names(ur5e), q1, Z6, [], 2 * S)
    np.testing.assert_allclose(core.pose_target[:3, 3], T[:3, 3])


def test_under_another_law_a_stale_pose_is_only_dropped(ur5e):
    S = 1_000_000_000
    core = TorqueControllerCore(ur5e, control_law='pd_gravity', setpoint_timeout=0.1)
    core.on_state(names(ur5e), UR_Q, Z6, [], 0)
    T = ur5e.link_pose(UR_Q)
    from scipy.spatial.transform import Rotation
    core.on_pose('', T[:3, 3], Rotation.from_matrix(T[:3, :3]).as_quat(), S // 100)
    out = core.on_state(names(ur5e), UR_Q, Z6, [], S // 10 + S // 50)
    assert out.event.endswith('pose_setpoint older than setpoint_timeout=0.1 s: dropped'), out.event
    assert core.counters['events.pose_setpoint_stale'] == 1


def test_core_refuses_bad_cartesian_settings_all_or_nothing(ur5e):
    core = TorqueControllerCore(ur5e, control_law='pd_gravity')
    reason = core.check(cartesian_stiffness=[100.0, -1.0, 1, 1, 1, 1])
    assert 'cartesian_stiffness' in reason
    with pytest.raises(ControlConfigError, match='cartesian_damping_ratio'):
        core.configure(control_law='cartesian_impedance', cartesian_damping_ratio=0.0)
    assert core.law.name == 'pd_gravity'
    core.configure(control_law='cartesian_impedance', cartesian_stiffness=[500.0] * 3 + [5.0] * 3)
    assert core.law.stiffness.tolist() == [500.0] * 3 + [5.0] * 3


def test_core_transforms_a_pose_and_twist_given_in_a_frame_fixed_to_the_base():
    """ur_description's `base` frame is turned by pi about z from the root link `base_link`."""
    ur5 = erd_models.load_ur5()
    core = TorqueControllerCore(ur5, control_law='cartesian_impedance')
    core.on_pose('base', [0.3, 0.1, 0.4], [0.0, 0.0, 0.0, 1.0], 0)
    np.testing.assert_allclose(core.pose_target[:3, 3], [-0.3, -0.1, 0.4], atol=1e-12)
    np.testing.assert_allclose(core.pose_target[:3, :3], rot(2, math.pi), atol=1e-12)
    core.on_pose('base_link', [0.3, 0.1, 0.4], [0.0, 0.0, 0.0, 1.0], 1)
    np.testing.assert_allclose(core.pose_target[:3, 3], [0.3, 0.1, 0.4], atol=1e-12)
    core.on_twist('base', [1.0, 0.0, 0.0, 0.0, 0.5, 1.0], 2)
    np.testing.assert_allclose(core.twist_target, [-1.0, 0.0, 0.0, 0.0, -0.5, 1.0], atol=1e-12)
