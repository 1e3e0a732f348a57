"""Issue 16, hostile input at the topic level, one regression test per defect found: running
torque_controller (pd_gravity, computed_torque) and simulated_plant processes, fed the
messages that broke them, must stay alive, count each refusal in /diagnostics under a name a
user can read, log a short line, and never publish a non-finite number.

The pure checks behind them are unit-tested in test/unit/test_input_bounds.py; the generated
(hypothesis) messages are in test_fuzz_topics.py."""
import math

import numpy as np
import pytest

from test.integration.hostile_rig import LIMITS, PLANAR, Rig, all_finite, js, jt, wrench_stamped


@pytest.fixture(scope='module')
def rig(tmp_path_factory):
    r = Rig(tmp_path_factory.mktemp('hostile'))
    try:
        r.ready()
        yield r
    finally:
        codes = r.close()
    assert all(c == 0 for c in codes.values()), codes


def answered(ctl, stamp_sec):
    return any(m.header.stamp.sec == stamp_sec for m in ctl.out['controller_state'])


def good_state(ctl, sec):
    """A valid state with a unique stamp; waits for its answer (everything before it on
    joint_states has been handled then)."""
    ctl.publish('joint_states', js(PLANAR, [0.1, 0.2], [0.0, 0.0], sec=sec))
    assert ctl.rig.probe.wait_until(lambda: answered(ctl, sec) or not ctl.alive(), 30.0)
    assert ctl.alive(), ctl.proc.output()[-3000:]


def assert_outputs_finite(ctl):
    assert all_finite(ctl.out['effort_commands'], ['data'])
    assert all(abs(x) <= lim for m in ctl.out['effort_commands'] for x, lim in zip(m.data, LIMITS))
    assert all_finite(ctl.out['controller_state'], ['position', 'velocity', 'effort'])
    assert all_finite(ctl.out['controller_terms'], ['effort'])


@pytest.mark.parametrize('key', ['pd', 'ct'])
def test_issue16_item1_positions_1e308_do_not_kill_the_controller(rig, key):
    """One finite joint_states with positions [1e308, ...] passed the input check, then the
    /diagnostics timer raised ValueError and the node exited 1 within a second."""
    ctl = rig.ctl[key]
    base = rig.base(ctl)
    for sec, q in ((101, [1e308, 0.0]), (102, [1e308, 1e308]), (103, [-1e308, 0.5])):
        ctl.publish('joint_states', js(PLANAR, q, [0.0, 0.0], sec=sec))
    c = rig.settle(ctl)
    c = rig.settle(ctl)   # at least one more report: still alive
    assert c['joint_states.rejected.out_of_range'] - base[0]['joint_states.rejected.out_of_range'] == 3
    assert not any(answered(ctl, s) for s in (101, 102, 103))
    good_state(ctl, 104)
    assert_outputs_finite(ctl)
    assert "joint_states: value(s) out of range: position[joint1]=1e+308" in ctl.proc.output()


@pytest.mark.parametrize('key', ['pd', 'ct'])
def test_issue16_item3_no_output_carries_inf(rig, key):
    """controller_terms carried ±Inf for a setpoint velocity of 1e307 or a state with
    q̇ = 1e307 / q = 1e308 (the command was clipped, the feedback and saturation terms were not)."""
    ctl = rig.ctl[key]
    base = rig.base(ctl)
    ctl.publish('setpoint', js(PLANAR, [0.3, 0.3], [1e307, 0.0], sec=200))
    good_state(ctl, 201)
    for sec, q, qd in ((202, [0.0, 0.0], [1e307, 0.0]), (203, [1e308, 0.0], [0.0, 0.0])):
        ctl.publish('joint_states', js(PLANAR, q, qd, sec=sec))
    good_state(ctl, 204)
    c = rig.settle(ctl)
    delta = {k: c[k] - base[0][k]
             for k in ('setpoint.rejected.out_of_range', 'joint_states.rejected.out_of_range')}
    assert delta == {'setpoint.rejected.out_of_range': 1, 'joint_states.rejected.out_of_range': 2}
    assert not answered(ctl, 202) and not answered(ctl, 203)
    assert_outputs_finite(ctl)


def test_issue16_item4_the_documented_qd_1e200_is_dropped_by_pd_gravity(rig):
    """q̇ = 1e200 was answered by pd_gravity with full saturation on every joint (only
    computed_torque dropped it, as 'command_not_finite')."""
    for key in ('pd', 'ct'):
        ctl = rig.ctl[key]
        base = rig.base(ctl)
        ctl.publish('joint_states', js(PLANAR, [0.0, 0.0], [1e200, 1e200], sec=300))
        good_state(ctl, 301)
        c = rig.settle(ctl)
        assert not answered(ctl, 300), key
        assert c['joint_states.rejected.out_of_range'] - base[0]['joint_states.rejected.out_of_range'] == 1, key
        assert c['joint_states.rejected.command_not_finite'] == base[0]['joint_states.rejected.command_not_finite']


def test_issue16_item10_short_log_lines_malformed_setpoint_and_wrench_counted_huge_is_not_non_finite(rig):
    """A 100 000-name message gave a 1 MB log line; malformed bytes on setpoint and wrench were
    dropped with no log and no counter; finite-but-huge values were reported as "non-finite"."""
    ctl = rig.ctl['pd']
    base = rig.base(ctl)
    n = 100_000
    before = len(ctl.proc.output())
    ctl.publish('joint_states', js([f'j{k}' for k in range(n)], [0.0] * n, [0.0] * n, sec=400))
    garbage = b'\x00\x01\x00\x00' + b'\xff' * 12
    # the rig's start-up message on each input was malformed too, and a cause is logged once a
    # second: send until the line appears (bounded), and count what was sent
    sent = {'setpoint': 0, 'wrench': 0}
    for topic, text in (('setpoint', 'setpoint: not a readable JointState'),
                        ('wrench', 'wrench: not a readable WrenchStamped')):
        for _ in range(30):
            ctl.publish(topic, garbage)
            sent[topic] += 1
            if rig.probe.wait_until(lambda: text in ctl.proc.output()[before:], 0.2):
                break
    ctl.publish('wrench', b'\x07')
    from geometry_msgs.msg import WrenchStamped
    w = WrenchStamped()
    w.wrench.force.x = w.wrench.force.y = 1e308                         # the sum overflows: still finite
    ctl.publish('wrench', w)
    good_state(ctl, 402)
    c = rig.settle(ctl)
    d = {k: c[k] - base[0][k] for k in c if isinstance(c[k], float) and '.rejected.' in k and c[k] != base[0][k]}
    assert d == {'joint_states.rejected.missing_joint': 1, 'setpoint.rejected.malformed': sent['setpoint'],
                 'wrench.rejected.malformed': sent['wrench'] + 1, 'wrench.rejected.out_of_range': 1}
    assert rig.probe.wait_until(lambda: 'wrench: wrench value(s) out of range' in ctl.proc.output(), 10.0)
    log = ctl.proc.output()[before:]
    assert max(len(line) for line in log.splitlines()) < 1200
    assert "joint_states: joint(s) ['joint1', 'joint2'] missing from ['j0', 'j1'" in log
    assert 'setpoint: not a readable JointState' in log and 'wrench: not a readable WrenchStamped' in log
    assert 'wrench: wrench value(s) out of range: wrench[fx]=1e+308, wrench[fy]=1e+308 (bounds: |wrench|' in log
    assert 'non-finite' not in log


def test_issue16_fuzz_malformed_joint_trajectory_bytes_are_counted(rig):
    """Found by test_fuzz_topics::test_fuzz_joint_trajectory: bytes on ~/joint_trajectory that are
    no JointTrajectory were dropped by rclpy without a log or a counter (the topic was not read
    serialized like the others), so nobody could tell they had been sent."""
    ctl = rig.ctl['ct']
    base = rig.base(ctl)
    before = len(ctl.proc.output())
    text = 'joint_trajectory: not a readable JointTrajectory'
    sent = 0
    for _ in range(30):      # the rig's start-up byte was logged too, a cause once a second: until the line
        ctl.publish('joint_trajectory', b'\x00\x01\x00\x00' + b'\xff' * 12)
        sent += 1
        if rig.probe.wait_until(lambda: text in ctl.proc.output()[before:], 0.2):
            break
    ctl.publish('joint_trajectory', b'\x07')
    c = rig.settle(ctl)
    assert c['joint_trajectory.rejected.malformed'] - base[0]['joint_trajectory.rejected.malformed'] == sent + 1
    assert c['joint_trajectory.accepted'] == base[0]['joint_trajectory.accepted']
    assert text in ctl.proc.output()[before:]


@pytest.mark.parametrize('key', ['pd', 'ct'])
def test_issue16_fuzz_a_joint_trajectory_of_absurd_finite_values_is_refused(rig, key):
    """Found by test_fuzz_topics::test_fuzz_joint_trajectory: a trajectory with a position of
    1e308 (or an acceleration of 1e300) passed the check (finite), and then every joint_states
    was refused as 'command_not_finite': the controller stopped commanding while the trajectory
    lasted. Out-of-range values are refused like NaN, counted as out_of_range."""
    ctl = rig.ctl[key]
    base = rig.base(ctl)
    before = len(ctl.proc.output())
    for points in ([([1e308, 0.0], [], [], (1, 0))],
                   [([0.3, -0.2], [0.0, 0.0], [1e300, 0.0], (0, 1))],
                   [([0.3, -0.2], [2e6, 0.0], [], (1, 0))]):
        ctl.publish('joint_trajectory', jt(PLANAR, points))
    good_state(ctl, 501)
    good_state(ctl, 502)
    c = rig.settle(ctl)
    d = lambda k: c[k] - base[0][k]
    assert d('joint_trajectory.rejected.out_of_range') == 3
    assert d('joint_trajectory.accepted') == 0
    assert d('joint_states.rejected.command_not_finite') == 0 and d('joint_states.accepted') == 2
    assert_outputs_finite(ctl)
    assert rig.probe.wait_until(lambda: 'points[0] has position[joint1]=1e+308 (bounds: |position| <= 1e+06'
                                in ctl.proc.output()[before:], 10.0)


def test_issue16_refused_joint_trajectories_are_logged_throttled(rig):
    """A refused joint_trajectory was logged on every message (the other inputs: one line per
    cause a second): a burst of bad trajectories flooded the log."""
    ctl = rig.ctl['pd']
    base = rig.base(ctl)
    before = len(ctl.proc.output())
    for _ in range(6):
        ctl.publish('joint_trajectory', jt(['joint1', 'joint1'], [([0.0, 0.0], [], [], (1, 0))]))
    c = rig.settle(ctl)
    assert c['joint_trajectory.rejected.duplicate_joint'] - base[0]['joint_trajectory.rejected.duplicate_joint'] == 6
    assert ctl.proc.output()[before:].count('joint_trajectory: trajectory refused') <= 1


def test_issue16_the_plant_never_integrates_an_absurd_command(rig):
    """effort_commands of absurd magnitude (finite, beyond 1e9 N m) were integrated (saturated
    to the effort limits); every joint_states value the plant publishes is finite."""
    from std_msgs.msg import Float64MultiArray
    plant = rig.plant
    base = rig.base(plant)
    assert base[0]['steps'] == 0          # realtime, start_on_first_command: holding still
    text = 'effort_commands rejected: value(s) out of range: data[#0]=1e+300 (bounds: |data| <= 1e+09'
    huge = 0       # one line a second (throttled, the rig's start-up message too): send until it appears
    for _ in range(30):
        plant.publish('effort_commands', Float64MultiArray(data=[1e300, 0.0]))
        huge += 1
        if rig.probe.wait_until(lambda: text in plant.proc.output(), 0.2):
            break
    for data in ([1e308, 1e308], [-1e10, 1.0], [math.nan, 0.0]):
        plant.publish('effort_commands', Float64MultiArray(data=data))
    plant.publish('effort_commands', b'\x00\x01\x00\x00\x05')
    c = rig.settle(plant)
    d = {k: c[k] - base[0][k] for k in ('commands_out_of_range', 'commands_non_finite', 'commands_malformed',
                                        'commands_accepted')}
    assert d == {'commands_out_of_range': huge + 2, 'commands_non_finite': 1, 'commands_malformed': 1,
                 'commands_accepted': 0}
    assert c['steps'] == 0                # nothing was integrated: the plant never started
    states = plant.out['joint_states']
    assert rig.probe.wait_until(lambda: len(states) > 0, 10.0)
    assert all_finite(states, ['position', 'velocity', 'effort'])
    np.testing.assert_array_equal(states[-1].effort, [0.0, 0.0])
    assert text in plant.proc.output()


def test_issue16_fuzz_the_brakes_hold_against_an_external_wrench_sent_while_they_hold(rig):
    """Found while fuzzing external_wrench (test_fuzz_topics::test_fuzz_external_wrench): the
    brakes' torque, joint_states.effort while they hold (doc/simulated_plant.md: g(q) − Jᵀ W_ext),
    was computed when they engaged, so a wrench set or cleared while they held left the published
    effort at the old wrench's."""
    from std_msgs.msg import Float64MultiArray

    import robot_dynamics as rd
    plant = rig.plant
    model = rd.load_model('planar_2r')
    base = rig.base(plant)
    plant.publish('effort_commands', Float64MultiArray(data=[0.0, 0.0]))
    start = len(rig.diag)           # command_timeout 0.05 s later the brakes engage
    assert rig.probe.wait_until(lambda: (d := plant.counters(newer_than=start)) is not None
                                and d['timeouts_brake'] > base[0]['timeouts_brake']
                                and d['timeout_engaged'] == 'brake', 30.0)

    def braked_effort(wrench):
        plant.publish('external_wrench', wrench_stamped('', wrench))
        rig.settle(plant)
        n = len(plant.out['joint_states'])
        assert rig.probe.wait_until(lambda: len(plant.out['joint_states']) > n, 30.0)
        m = plant.out['joint_states'][-1]
        assert list(m.velocity) == [0.0, 0.0]          # still braked
        q = np.array(m.position)
        return np.array(m.effort), model.gravity_torque(q) - model.jacobian(q).T @ np.array(wrench, dtype=float)
    for wrench in ([0.0, 20.0, 0.0, 0.0, 0.0, 0.0], [5.0, -3.0, 0.0, 0.0, 0.0, 1.0], [0.0] * 6):
        effort, expected = braked_effort(wrench)
        np.testing.assert_allclose(effort, expected, rtol=0, atol=1e-9, err_msg=str(wrench))
    assert rig.settle(plant)['timeout_engaged'] == 'brake'


def test_issue16_fuzz_an_empty_parameter_name_is_refused(rig):
    """Found by test_fuzz_topics::test_fuzz_set_parameters: set_parameters with the name ''
    succeeded (rclpy's undeclared-parameter check lets '' through) and left a parameter '' on
    the node."""
    from rcl_interfaces.msg import Parameter, ParameterValue
    from rcl_interfaces.srv import ListParameters, SetParameters
    node, ctl = rig.probe.node, rig.ctl['pd']
    setter = node.create_client(SetParameters, f'{ctl.fq}/set_parameters')
    lister = node.create_client(ListParameters, f'{ctl.fq}/list_parameters')
    assert rig.probe.wait_until(lambda: setter.service_is_ready() and lister.service_is_ready(), 30.0)
    future = setter.call_async(SetParameters.Request(parameters=[Parameter(name='', value=ParameterValue(
        type=1, bool_value=True))]))
    assert rig.probe.wait_until(future.done, 30.0)
    result, = future.result().results
    assert not result.successful and 'name must not be empty' in result.reason
    future = lister.call_async(ListParameters.Request())
    assert rig.probe.wait_until(future.done, 30.0)
    assert '' not in future.result().result.names and 'kp' in future.result().result.names


def test_issue16_the_setpoint_relay_survives_garbage_and_stamps_at_the_end_of_time(launch, probe):
    """The setpoint generator's relay input (``relay_states_from``): a state stamped at the last
    second an int32 can hold was relayed, and the setpoint for t + relay_step went out with its
    seconds wrapped around to -2^31 (1901); bytes that are no JointState were relayed to the
    controller, silently. Both are now dropped with a log line; good states around them are
    relayed."""
    from sensor_msgs.msg import JointState
    params = {'joints': ['a', 'b'], 'trajectory_type': 'hold', 'start': [0.1, 0.2],
              'relay_states_from': 'plant_states', 'relay_step': 0.002}
    node = launch('setpoint_generator', params=params)
    relayed = probe.collect(JointState, 'joint_states')
    setpoints = probe.collect(JointState, 'setpoint')
    pub = probe.publisher(JointState, 'plant_states')
    assert probe.wait_for_subscribers(pub, 1, 30), node.output()
    assert probe.wait_for_publishers('joint_states', 1, 30) and probe.wait_for_publishers('setpoint', 1, 30)

    def state(sec, nanosec=0):
        return js(['a', 'b'], [0.1, 0.2], [0.0, 0.0], sec=sec, nanosec=nanosec)
    # the first good state, sent again until the relay is heard: matched on the probe's side does
    # not mean the generator's writer has matched the probe's reader yet (seen once in CI)
    assert probe.send_until(lambda: pub.publish(state(5)), lambda: relayed or node.returncode is not None, 30), \
        node.output()
    assert relayed, node.output()
    for bad in (state(2**31 - 1, 999_999_999), state(-5), b'\x07\x07', b'\x00\x01\x00\x00\xff\xff'):
        pub.publish(bad)
    pub.publish(state(6))
    assert probe.wait_until(lambda: relayed[-1].header.stamp.sec == 6 or node.returncode is not None, 30), \
        node.output()
    assert node.returncode is None, node.output()
    secs = [m.header.stamp.sec for m in relayed]
    assert set(secs[:-1]) == {5} and secs[-1] == 6, secs       # the bad ones between: none relayed
    assert probe.wait_until(lambda: len(setpoints) >= 3, 10)
    assert all(0 <= m.header.stamp.sec < 2**31 - 1 for m in setpoints)
    out = node.output()
    assert 'plant_states: stamp' in out and 'not relayed' in out
