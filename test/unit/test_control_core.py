"""TorqueControllerCore without ROS: hold, tracking, clamping, timeouts, wrench frames, settings,
determinism, with explicit node-clock times (integer ns)."""
import math

import numpy as np
import pytest

import robot_dynamics as rd
from robot_dynamics.control import ControlConfigError, InputRejected, TorqueControllerCore, make_law
from robot_dynamics.control.controller import HOLDING, STOPPED, TRACKING, WAITING, counter_names
from robot_dynamics.control.laws import Setpoint, State
from robot_dynamics.control.reference import ReferenceAcceleration
from robot_dynamics.exceptions import JointMismatch
from robot_dynamics.loop_stats import Period, Window

S = 1_000_000_000   # ns per s
J = ['joint1', 'joint2']


@pytest.fixture
def model():
    return rd.load_model('planar_2r')


def core_for(model, **kw):
    kw.setdefault('effort_limits', [math.inf])
    return TorqueControllerCore(model, **kw)


def test_holds_the_first_measured_position_until_a_setpoint(model):
    core = core_for(model, control_law='pd_gravity', kp=[50.0], kd=[5.0])
    assert core.mode == WAITING
    q0, v0 = [0.3, -0.2], [0.1, 0.0]
    out = core.on_state(J, q0, v0, [], 0)
    assert core.mode == HOLDING and 'holding the first measured position' in out.event
    np.testing.assert_array_equal(out.q_d, q0)
    np.testing.assert_array_equal(out.qd_d, [0.0, 0.0])
    # the arm moved a little: the law pulls it back to q0, it does not follow it
    out = core.on_state(J, [0.35, -0.2], [0.0, 0.0], [], S // 100)
    expected = make_law('pd_gravity', model, 50.0, 5.0, math.inf).compute(
        State(np.array([0.35, -0.2]), np.zeros(2)), Setpoint(np.array(q0), np.zeros(2), np.zeros(2)))
    np.testing.assert_array_equal(out.effort, expected.effort)
    core.on_setpoint(J, [0.5, 0.5], [], [], 0, S // 50)
    assert core.mode == TRACKING
    out = core.on_state(J, [0.35, -0.2], [0.0, 0.0], [], S // 20)
    np.testing.assert_array_equal(out.q_d, [0.5, 0.5])


def test_setpoint_before_the_first_state_is_tracked_at_once(model):
    core = core_for(model)
    core.on_setpoint(J, [0.5, 0.5], [0.1, 0.2], [1.0, 2.0], 0, 0)
    out = core.on_state(J, [0.0, 0.0], [0.0, 0.0], [], 1)
    assert core.mode == TRACKING
    np.testing.assert_array_equal(out.q_d, [0.5, 0.5])
    np.testing.assert_array_equal(out.terms[5], [1.0, 2.0])   # feedforward row


@pytest.mark.parametrize('law', ['gravity', 'pd', 'pd_gravity', 'computed_torque'])
def test_output_order_follows_joints_and_equals_the_pure_law(model, law):
    core = core_for(model, joints=['joint2', 'joint1'], control_law=law, kp=[30.0, 40.0], kd=[3.0, 4.0])
    core.on_setpoint(['joint2', 'joint1'], [0.2, 0.9], [0.3, -0.1], [0.5, 0.25], 0, 0)
    out = core.on_state(['extra', 'joint1', 'joint2'], [7.0, 0.1, -0.4], [0.0, 0.5, 0.6], [], 1)
    ref = make_law(law, model, [40.0, 30.0], [4.0, 3.0], math.inf).compute(
        State(np.array([0.1, -0.4]), np.array([0.5, 0.6])),
        Setpoint(np.array([0.9, 0.2]), np.array([-0.1, 0.3]), np.zeros(2), effort=np.array([0.25, 0.5])))
    np.testing.assert_array_equal(out.effort, ref.effort[::-1])
    np.testing.assert_array_equal(out.terms, ref.terms[:, ::-1])
    np.testing.assert_array_equal(out.q_d, [0.2, 0.9])
    assert core.ignored_joints == ('extra',)


def test_per_joint_settings_are_in_joints_order(model):
    core = core_for(model, joints=['joint2', 'joint1'], kp=[40.0, 30.0], kd=[4.0, 3.0], effort_limits=[5.0, 7.0])
    np.testing.assert_array_equal(core.law.gains.kp, [30.0, 40.0])      # model order joint1, joint2
    np.testing.assert_array_equal(core.law.gains.kd, [3.0, 4.0])
    np.testing.assert_array_equal(core.law.limits.limit, [7.0, 5.0])


def test_joints_must_be_a_permutation_of_the_model(model):
    with pytest.raises(JointMismatch, match="unknown: \\['elbow'\\]"):
        TorqueControllerCore(model, joints=['joint1', 'elbow'])
    with pytest.raises(JointMismatch, match='duplicate'):
        TorqueControllerCore(model, joints=['joint1', 'joint1'])


def test_setpoint_outside_the_limits_is_clamped_and_counted(model):
    core = core_for(model, control_law='pd', kp=[10.0], kd=[1.0])
    # planar_2r: joint2 in [-2.8, 2.8]
    clamped = core.on_setpoint(J, [0.1, 3.5], [0.2, 0.7], [], 0, 0)
    assert clamped == ['joint2']
    assert core.counters['setpoint.clamped'] == 1
    out = core.on_state(J, [0.0, 0.0], [0.0, 0.0], [], 1)
    np.testing.assert_array_equal(out.q_d, [0.1, 2.8])
    np.testing.assert_array_equal(out.qd_d, [0.2, 0.0])    # a clamped joint's velocity is 0
    np.testing.assert_allclose(out.effort, [10 * 0.1 + 0.2, 10 * 2.8])


def test_setpoints_stamped_ahead_come_in_force_at_their_state(model):
    ms = S // 1000
    core = core_for(model, control_law='pd', kp=[10.0], kd=[1.0], reference_acceleration='differentiate')
    core.on_state(J, [0.0, 0.0], [0.0, 0.0], [], 0, stamp_ns=100 * ms)
    # the relay's order: the setpoints for the next two states arrive before those states
    core.on_setpoint(J, [0.2, 0.0], [0.1, 0.0], [], 102 * ms, 1)
    core.on_setpoint(J, [0.1, 0.0], [0.05, 0.0], [], 101 * ms, 2)      # out of order: sorted by stamp
    assert core.counters['setpoint.held_ahead'] == 2
    assert core.on_state(J, [0.0, 0.0], [0.0, 0.0], [], 3, stamp_ns=100 * ms).q_d.tolist() == [0.0, 0.0]
    out = core.on_state(J, [0.0, 0.0], [0.0, 0.0], [], 4, stamp_ns=101 * ms)
    assert out.q_d.tolist() == [0.1, 0.0] and core.mode == TRACKING
    out = core.on_state(J, [0.0, 0.0], [0.0, 0.0], [], 5, stamp_ns=102 * ms)
    assert out.q_d.tolist() == [0.2, 0.0]
    # q̈_d from the stamps, in stamp order: (0.1 - 0.05) / 1 ms
    np.testing.assert_allclose(core._setpoint.qdd, [50.0, 0.0])
    # beyond setpoint_hold_ahead (another clock, or far ahead), unstamped, or the option off: at once
    core.on_setpoint(J, [0.3, 0.0], [], [], 102 * ms + S, 6)
    assert core._setpoint.q.tolist() == [0.3, 0.0]
    core.on_setpoint(J, [0.4, 0.0], [], [], 0, 7)
    assert core._setpoint.q.tolist() == [0.4, 0.0]
    core.configure(setpoint_hold_ahead=0.0)
    core.on_setpoint(J, [0.5, 0.0], [], [], 103 * ms, 8)
    assert core._setpoint.q.tolist() == [0.5, 0.0] and core.counters['setpoint.held_ahead'] == 2
    assert 'setpoint_hold_ahead' in core.check(setpoint_hold_ahead=-1.0)


def test_stale_setpoint_holds_the_position_measured_then(model):
    core = core_for(model, setpoint_timeout=0.1)
    core.on_state(J, [0.0, 0.0], [0.0, 0.0], [], 0)
    core.on_setpoint(J, [1.0, 1.0], [], [], 0, S // 100)
    out = core.on_state(J, [0.2, 0.1], [0.0, 0.0], [], S // 10)          # 0.09 s old: fresh
    np.testing.assert_array_equal(out.q_d, [1.0, 1.0])
    out = core.on_state(J, [0.4, 0.3], [0.0, 0.0], [], S // 10 + S // 50)   # 0.11 s old: stale
    assert core.mode == HOLDING and 'setpoint older than setpoint_timeout' in out.event
    np.testing.assert_array_equal(out.q_d, [0.4, 0.3])
    out = core.on_state(J, [0.5, 0.3], [0.0, 0.0], [], S)
    np.testing.assert_array_equal(out.q_d, [0.4, 0.3])                  # held, not followed
    assert core.counters['events.setpoint_stale'] == 1
    core.on_setpoint(J, [0.9, 0.9], [], [], 0, 2 * S)
    assert core.on_state(J, [0.5, 0.3], [0.0, 0.0], [], 2 * S).q_d.tolist() == [0.9, 0.9]


def test_stale_state_stops_once_and_resumes_holding_where_the_arm_is(model):
    core = core_for(model, state_timeout=0.2)
    core.on_state(J, [0.0, 0.0], [0.0, 0.0], [], 0)
    assert not core.watchdog(S // 10)
    assert core.watchdog(S // 4)          # stale: once
    assert core.mode == STOPPED
    assert not core.watchdog(S // 2)      # ... not again
    assert core.recompute() is None       # timer mode commands nothing while stopped
    np.testing.assert_array_equal(core.zero_output().effort, [0.0, 0.0])
    out = core.on_state(J, [-0.3, 0.2], [0.0, 0.0], [], S)
    assert 'resumed' in out.event and core.mode == HOLDING
    np.testing.assert_array_equal(out.q_d, [-0.3, 0.2])
    assert core.counters['events.state_stale'] == 1 and core.counters['events.resumed'] == 1


def test_zero_timeouts_never_go_stale(model):
    core = core_for(model, state_timeout=0.0, setpoint_timeout=0.0)
    core.on_state(J, [0.0, 0.0], [0.0, 0.0], [], 0)
    core.on_setpoint(J, [1.0, 1.0], [], [], 0, 0)
    assert not core.watchdog(10**6 * S)
    assert core.on_state(J, [0.0, 0.0], [0.0, 0.0], [], 10**6 * S).q_d.tolist() == [1.0, 1.0]


def test_rejections_are_counted_per_cause_and_publish_nothing(model):
    core = core_for(model)
    bad_states = [
        (J, [math.nan, 0.0], [0.0, 0.0], 'non_finite'),
        (J, [0.0], [0.0, 0.0], 'length_mismatch'),
        (['joint1', 'joint1'], [0.0, 0.0], [0.0, 0.0], 'duplicate_joint'),
        (['joint1'], [0.0], [0.0], 'missing_joint'),
        (J, [0.0, 0.0], [], 'missing_velocity'),
    ]
    for names, pos, vel, cause in bad_states:
        with pytest.raises(InputRejected) as exc:
            core.on_state(names, pos, vel, [], 0)
        assert exc.value.cause == cause
        assert core.counters[f'joint_states.rejected.{cause}'] == 1
    assert core.counters['commands'] == 0 and core.mode == WAITING
    with pytest.raises(InputRejected) as exc:
        core.on_setpoint(['joint1', 'joint2', 'joint3'], [0.0] * 3, [], [], 0, 0)
    assert exc.value.cause == 'unknown_joint'
    assert core.counters['setpoint.rejected.unknown_joint'] == 1
    assert set(core.counters) == set(counter_names())


@pytest.mark.filterwarnings('ignore:overflow encountered')
def test_a_command_that_would_not_be_finite_is_refused(model):
    # inputs within their bounds, a gain so large that K_p e overflows: saturation would clip the
    # command to a finite number, the torque before it (and its feedback term) is infinite
    core = core_for(model, control_law='pd_gravity', kp=[1e303], effort_limits=[10.0])
    core.on_setpoint(J, [0.0, 0.0], [], [], 0, 0)
    with pytest.raises(InputRejected) as exc:
        core.on_state(J, [1e6, 0.0], [0.0, 0.0], [], 0)
    assert exc.value.cause == 'command_not_finite'
    assert core.counters['joint_states.rejected.command_not_finite'] == 1
    assert core.counters['joint_states.accepted'] == 0


def test_bit_identical_output_for_identical_inputs(model):
    rng = np.random.default_rng(3)
    seq = [(rng.uniform(-1, 1, 2).tolist(), rng.uniform(-1, 1, 2).tolist()) for _ in range(50)]
    runs = []
    for _ in range(2):
        core = core_for(model, control_law='computed_torque')
        outs = []
        for k, (q, v) in enumerate(seq):
            if k % 5 == 0:
                core.on_setpoint(J, [v[1], q[0]], q, [], k * S // 1000, k * S // 1000)
            outs.append(core.on_state(J, q, v, [], k * S // 1000).effort.tobytes())
        runs.append(outs)
    assert runs[0] == runs[1]


def test_wrench_in_base_axes_and_frames_fixed_to_the_base():
    urdf = """<robot name="two">
      <link name="base_link"/>
      <link name="sensor_mount"/>
      <link name="l1"><inertial><mass value="1"/><origin xyz="0.25 0 0"/>
        <inertia ixx="0.001" iyy="0.02" izz="0.02" ixy="0" ixz="0" iyz="0"/></inertial></link>
      <link name="l2"><inertial><mass value="1"/><origin xyz="0.25 0 0"/>
        <inertia ixx="0.001" iyy="0.02" izz="0.02" ixy="0" ixz="0" iyz="0"/></inertial></link>
      <joint name="mount" type="fixed"><parent link="base_link"/><child link="sensor_mount"/>
        <origin rpy="0 0 1.5707963267948966"/></joint>
      <joint name="j1" type="revolute"><parent link="base_link"/><child link="l1"/><axis xyz="0 0 1"/>
        <limit lower="-3" upper="3" effort="100" velocity="5"/></joint>
      <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0.5 0 0"/>
        <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="100" velocity="5"/></joint>
    </robot>"""
    model = rd.load_model(urdf)
    core = TorqueControllerCore(model, control_law='gravity')
    q = [0.3, 0.5]
    core.on_wrench('', [1.0, 2.0, 0.0, 0.0, 0.0, 0.1], 0)
    w_base = core.on_state(['j1', 'j2'], q, [0.0, 0.0], [], 0).terms[6].copy()
    np.testing.assert_allclose(w_base, model.static_torques(np.array(q), [1.0, 2.0, 0, 0, 0, 0.1]))
    # sensor_mount is rotated +90° about z: its x axis is the base's y axis
    core.on_wrench('sensor_mount', [2.0, -1.0, 0.0, 0.0, 0.0, 0.1], 0)
    w_mount = core.on_state(['j1', 'j2'], q, [0.0, 0.0], [], 0).terms[6]
    np.testing.assert_allclose(w_mount, w_base, atol=1e-12)
    with pytest.raises(InputRejected, match='not a frame fixed to the base') as exc:
        core.on_wrench('l2', [1.0, 0, 0, 0, 0, 0], 0)
    assert exc.value.cause == 'unknown_frame'
    with pytest.raises(InputRejected):
        core.on_wrench('', [math.nan, 0, 0, 0, 0, 0], 0)
    core.on_wrench('', [0.0] * 6, 0)
    assert core.wrench is None
    assert core.counters['wrench.accepted'] == 3 and core.counters['wrench.rejected.unknown_frame'] == 1


def test_wrench_timeout_drops_it(model):
    core = core_for(model, wrench_timeout=0.5)
    core.on_wrench('', [1.0, 0, 0, 0, 0, 0], 0)
    assert core.on_state(J, [0.1, 0.1], [0.0, 0.0], [], S // 10).terms[6].any()
    out = core.on_state(J, [0.1, 0.1], [0.0, 0.0], [], S)
    assert not out.terms[6].any() and 'wrench older' in out.event


def test_settings_are_applied_all_or_nothing(model):
    core = core_for(model, kp=[10.0], kd=[1.0])
    assert core.check(kp=[1.0, 2.0, 3.0]).startswith('kp')
    assert 'computed_torque' in core.check(control_law='pid')
    assert core.check(gravity=[0.0, 1.0]).startswith('gravity')
    assert core.check(state_timeout=-1.0).startswith('state_timeout')
    assert core.check(effort_limits=[0.0]).startswith('effort_limits')
    with pytest.raises(ControlConfigError):
        core.configure(kp=[5.0], kd=[-1.0])
    np.testing.assert_array_equal(core.law.gains.kp, [10.0, 10.0])          # nothing applied
    core.configure(control_law='pd', kp=[5.0, 6.0], gravity=[0.0, 0.0, -9.81])
    assert core.law.name == 'pd' and core.law.gains.kp.tolist() == [5.0, 6.0]
    np.testing.assert_array_equal(model.gravity, [0.0, 0.0, -9.81])
    core.configure(gravity=[])
    np.testing.assert_array_equal(model.gravity, [0.0, -9.81, 0.0])         # the model's again
    with pytest.raises(ControlConfigError, match='unknown controller setting'):
        core.configure(kq=[1.0])


def test_reference_acceleration_differentiates_velocity_setpoints():
    ref = ReferenceAcceleration(2, 'differentiate', max_gap=0.5)
    np.testing.assert_array_equal(ref.update(0, np.array([0.0, 1.0])), [0.0, 0.0])           # first
    np.testing.assert_allclose(ref.update(S // 100, np.array([0.1, 0.9])), [10.0, -10.0])     # 10 ms
    np.testing.assert_array_equal(ref.update(S // 100, np.array([0.2, 0.9])), [0.0, 0.0])     # same stamp
    np.testing.assert_array_equal(ref.update(2 * S, np.array([0.3, 0.9])), [0.0, 0.0])        # long gap
    np.testing.assert_allclose(ref.update(2 * S + S // 10, np.array([0.4, 0.9])), [1.0, 0.0])
    zero = ReferenceAcceleration(2, 'zero')
    zero.update(0, np.zeros(2))
    np.testing.assert_array_equal(zero.update(S, np.ones(2)), [0.0, 0.0])
    with pytest.raises(ControlConfigError):
        ReferenceAcceleration(2, 'spline')


def test_computed_torque_uses_the_differentiated_reference(model):
    core = core_for(model, control_law='computed_torque', kp=[0.0], kd=[0.0])
    core.on_setpoint(J, [0.0, 0.0], [0.0, 0.0], [], S, S)
    core.on_setpoint(J, [0.0, 0.0], [0.02, -0.01], [], S + S // 100, S + S // 100)    # qdd = [2, -1]
    q, v = np.array([0.0, 0.0]), np.array([0.02, -0.01])
    out = core.on_state(J, q, v, [], S + S // 50)
    np.testing.assert_allclose(out.effort, model.inverse_dynamics(q, v, np.array([2.0, -1.0])), rtol=1e-12)
    # zero-stamped setpoints use the receive time instead
    core.configure(reference_acceleration='zero')
    core.on_setpoint(J, [0.0, 0.0], [0.5, 0.5], [], 0, 2 * S)
    out = core.on_state(J, q, v, [], 2 * S)
    np.testing.assert_allclose(out.terms[3], [0.0, 0.0])      # inertial row


def test_stats_windows():
    w = Window(capacity=8)
    assert w.summary() is None
    for x in range(10):
        w.add(float(x))
    s = w.summary()
    assert s['count'] == 10 and s['max'] == 9.0   # the ring keeps the last 8 (2..9)
    assert w.summary() is None and w.total == 10
    p = Period()
    for t in (0, 10, 20, 31):
        p.tick(t * 1_000_000)
    s = p.summary()
    assert s['count'] == 3 and s['max'] == pytest.approx(0.011) and s['min'] == pytest.approx(0.010)


@pytest.mark.parametrize('k', [1, 2, 3, 100, 101, 4096])
def test_stats_window_quantiles_match_numpy(k):
    x = np.random.default_rng(k).exponential(50.0, k)
    w = Window(capacity=4096)
    for v in x:
        w.add(float(v))
    s = w.summary()
    assert s['median'] == pytest.approx(np.median(x), rel=1e-12)
    assert s['p99'] == pytest.approx(np.percentile(x, 99), rel=1e-12)
    assert s['mean'] == pytest.approx(x.mean(), rel=1e-12) and s['max'] == x.max()
