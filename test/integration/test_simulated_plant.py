"""The simulated_plant node as its own process, driven by a test-side controller (the probe).

Lock-step exchanges are checked message by message: the effort of state k+1 is the torque applied
over step k, so a probe that answers state k with a command that encodes k can tell whether every
state was stepped with its own answer.
"""
import math

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, MultiArrayLayout
from std_srvs.srv import Trigger

import robot_dynamics as rd
from robot_dynamics.status_names import is_status_of

PLANT = 'simulated_plant'


def stamp_ns(stamp):
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def latest_diagnostics(messages, node=PLANT):
    """The key/values of the last /diagnostics status of ``node``, as a dict of strings."""
    for msg in reversed(messages):
        for status in msg.status:
            if is_status_of(status.name, node):
                return {kv.key: kv.value for kv in status.values} | {'_level': status.level,
                                                                    '_message': status.message}
    return None


class Answerer:
    """The probe as a controller: answers each joint_states message with ``law(msg)`` (a list,
    or None for no answer) and keeps (stamp ns, position, velocity, effort) of every state."""

    def __init__(self, probe, law, topic='joint_states'):
        self.law = law
        self.states = []
        self.probe = probe
        self.pub = probe.publisher(Float64MultiArray, 'effort_commands')
        self.sub = probe.node.create_subscription(JointState, topic, self._on_state, 10)

    def close(self):
        """Stop answering (a second answerer would make two answers per state)."""
        self.probe.node.destroy_subscription(self.sub)
        self.probe.node.destroy_publisher(self.pub)

    def _on_state(self, msg):
        self.states.append((stamp_ns(msg.header.stamp), tuple(msg.position), tuple(msg.velocity),
                            tuple(msg.effort), tuple(msg.name)))
        answer = self.law(msg)
        if answer is not None:
            self.pub.publish(Float64MultiArray(data=list(answer)))


def wait(probe, node, predicate, timeout):
    """probe.wait_until, failing at once (with the node's output) if the node process exits."""
    ok = probe.wait_until(lambda: predicate() or node.returncode is not None, timeout)
    assert ok and node.returncode is None, node.output()
    return True


def call_reset(probe, node=PLANT, timeout=15.0):
    client = probe.node.create_client(Trigger, f'/{node}/reset')
    assert probe.wait_until(client.service_is_ready, timeout), 'reset service not available'
    future = client.call_async(Trigger.Request())
    assert probe.wait_until(future.done, timeout)
    return future.result()


def test_lockstep_steps_each_state_with_its_own_answer(launch, probe):
    """Joints listed in reverse order; the probe answers state k with a torque that encodes k.
    Every state after the first carries, as its effort, the answer to the state before it
    (reordered correctly), stamps advance by exactly dt, /clock matches, and a torque above
    the effort limit shows saturated."""
    plant = launch(PLANT, params={'mode': 'lockstep', 'model': 'planar_2r', 'joints': ['joint2', 'joint1'],
                                  'initial_positions': [-0.4, 0.3], 'dt': 0.002})
    model = rd.load_model('planar_2r')
    clocks = probe.collect(Clock, '/clock')

    def law(msg):                             # joints order: [joint2, joint1]
        k = stamp_ns(msg.header.stamp) // 2_000_000
        g = model.gravity_torque(np.array([msg.position[1], msg.position[0]]))
        return [g[1] + 1e-3 * k, g[0] + (500.0 if k == 50 else 0.0)]

    ctl = Answerer(probe, law)
    wait(probe, plant, lambda: len(ctl.states) >= 200, 60)
    stamps = [s[0] for s in ctl.states[:200]]
    assert stamps == [2_000_000 * k for k in range(200)], 'one state per step, no repeats, exact stamps'
    assert ctl.states[0][4] == ('joint2', 'joint1')
    assert ctl.states[0][1] == (-0.4, 0.3)
    for k in range(1, 200):
        prev, state = ctl.states[k - 1], ctl.states[k]
        g = model.gravity_torque(np.array([prev[1][1], prev[1][0]]))
        expected_j1 = min(g[0] + (500.0 if k - 1 == 50 else 0.0), 80.0)
        assert state[3][0] == pytest.approx(g[1] + 1e-3 * (k - 1), abs=1e-12)
        assert state[3][1] == pytest.approx(expected_j1, abs=1e-12)
    assert ctl.states[51][3][1] == 80.0        # saturated at joint1's effort limit
    assert probe.wait_until(lambda: len(clocks) >= 100, 10)
    assert {stamp_ns(c.clock) for c in clocks} <= set(s[0] for s in ctl.states)


def lockstep_run(launch, probe, steps=300):
    """A lock-step run of UR5e under a PD law computed by the probe (deterministic, no setpoint
    race): returns the first ``steps`` states."""
    model = rd.load_model('ur5e')
    q_goal = np.array([0.5, -1.0, 1.2, -1.0, 0.3, 0.2])

    def law(msg):                             # a critically damped 20 rad/s response on every joint
        q, qd = np.array(msg.position), np.array(msg.velocity)
        return (model.gravity_torque(q) + model.mass_matrix(q) @ (400.0 * (q_goal - q) - 40.0 * qd)).tolist()

    plant = launch(PLANT, params={'mode': 'lockstep', 'model': 'ur5e', 'integrator': 'rk4',
                                  'initial_positions': [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]})
    ctl = Answerer(probe, law)
    wait(probe, plant, lambda: len(ctl.states) >= steps, 60)
    plant.stop()
    ctl.close()
    return ctl.states[:steps]


def test_lockstep_runs_repeat_bit_for_bit(launch, probe):
    first = lockstep_run(launch, probe)
    second = lockstep_run(launch, probe)
    assert first == second
    assert first[-1][1] != first[0][1]         # it did move


def test_a_state_left_unanswered_is_published_again_and_a_duplicate_answer_is_drained(launch, probe):
    """The probe ignores the first copy of state 20 and then answers both copies: the plant
    publishes state 20 again after lockstep_timeout, steps once on the first answer, discards
    the duplicate, and every later state is still stepped with its own answer."""
    plant = launch(PLANT, params={'mode': 'lockstep', 'model': 'planar_2r', 'lockstep_timeout': 0.3,
                                  'initial_positions': [0.3, -0.4]})
    model = rd.load_model('planar_2r')
    held = []
    diags = probe.collect(DiagnosticArray, '/diagnostics')

    def law(msg):
        k = stamp_ns(msg.header.stamp) // 1_000_000
        tau = (model.gravity_torque(np.array(msg.position)) + np.array([1e-3 * k, 0.0])).tolist()
        if k == 20 and not held:
            held.append(tau)                   # first copy: no answer now
            return None
        if k == 20:
            ctl.pub.publish(Float64MultiArray(data=held[0]))   # the late answer to copy 1 ...
        return tau                             # ... and the answer to copy 2

    ctl = Answerer(probe, law)
    wait(probe, plant, lambda: len(ctl.states) >= 100, 60)
    stamps = [s[0] for s in ctl.states[:100]]
    assert stamps.count(20_000_000) == 2 and len(set(stamps)) == 99
    unique = [s for i, s in enumerate(ctl.states[:100]) if i == 0 or s[0] != ctl.states[i - 1][0]]
    for k in range(1, len(unique)):
        assert unique[k][3][0] == pytest.approx(model.gravity_torque(np.array(unique[k - 1][1]))[0]
                                                + 1e-3 * (k - 1), abs=1e-12)
    assert probe.wait_until(lambda: (d := latest_diagnostics(diags)) and
                            int(d['lockstep_duplicates_discarded']) >= 1, 10)
    d = latest_diagnostics(diags)
    assert int(d['lockstep_republished']) >= 1 and int(d['lockstep_lost_copies']) == 0


def test_realtime_holds_still_until_the_first_command_then_runs(launch, probe):
    """Realtime at 100 Hz publishing: state stamps stay at 0 while no command came; after
    the first command they advance 10 ms per message."""
    plant = launch(PLANT, params={'model': 'planar_2r', 'publish_rate': 100.0,
                                  'initial_positions': [0.3, -0.4]})
    states = probe.collect(JointState, 'joint_states')
    assert probe.wait_until(lambda: len(states) >= 5, 30), plant.output()
    assert all(stamp_ns(s.header.stamp) == 0 for s in states[:5])
    assert all(tuple(s.position) == (0.3, -0.4) for s in states[:5])
    model = rd.load_model('planar_2r')
    pub = probe.publisher(Float64MultiArray, 'effort_commands')
    sent = [0]

    def running():
        if sent[0] < len(states):
            pub.publish(Float64MultiArray(data=model.gravity_torque(np.array(states[-1].position)).tolist()))
            sent[0] = len(states)
        return any(stamp_ns(s.header.stamp) > 300_000_000 for s in states)

    assert probe.wait_until(running, 30), plant.output()
    moving = [stamp_ns(s.header.stamp) for s in states if stamp_ns(s.header.stamp) > 0]
    assert all(t % 10_000_000 == 0 for t in moving)
    assert 'first command: the plant is running' in plant.output()


def test_the_diagnostics_status_names_the_plant_by_its_fully_qualified_name(launch, probe):
    # two plants in two namespaces (two arms) must not report under one status name, as the
    # controller's statuses do not (diagnostic_aggregator keys on the name)
    diags = probe.collect(DiagnosticArray, '/diagnostics')
    launch(PLANT, params={'model': 'planar_2r', 'diagnostics_period': 0.1}, remaps={'__ns': '/left_arm'})
    names = lambda: {st.name for m in diags for st in m.status}
    assert probe.wait_until(lambda: names(), 30)
    assert names() == {'/left_arm/simulated_plant: simulated plant'}, names()


@pytest.mark.parametrize('decoder', ['layout', 'rclpy'])
def test_bad_commands_are_rejected_counted_and_the_last_good_one_times_out(launch, probe, decoder):
    plant = launch(PLANT, params={'model': 'planar_2r', 'publish_rate': 100.0, 'command_timeout': 0.3,
                                  'initial_positions': [0.3, -0.4], 'on_command_timeout': 'zero_torque',
                                  'command_decoder': decoder})
    states = probe.collect(JointState, 'joint_states')
    diags = probe.collect(DiagnosticArray, '/diagnostics')
    pub = probe.publisher(Float64MultiArray, 'effort_commands')
    assert probe.wait_for_subscribers(pub, timeout=30) and probe.wait_until(lambda: states, 30)
    # a layout with a dimension label: read like any other (the plant reads commands by byte layout)
    pub.publish(Float64MultiArray(layout=MultiArrayLayout(dim=[MultiArrayDimension(label='joints', size=2, stride=2)]),
                                  data=[0.5, 0.25]))
    assert probe.wait_until(lambda: states[-1].effort and tuple(states[-1].effort) == (0.5, 0.25), 10)
    pub.publish(Float64MultiArray(data=[1.0, 2.0]))
    assert probe.wait_until(lambda: states[-1].effort and tuple(states[-1].effort) == (1.0, 2.0), 10)
    for bad in ([1.0], [1.0, 2.0, 3.0], [math.nan, 0.0], [0.0, math.inf]):
        pub.publish(Float64MultiArray(data=bad))
    pub.publish(b'\x00\x01\x00\x00\x00\x00\x00\x00\x07')    # not a whole Float64MultiArray
    n = len(states)
    assert probe.wait_until(lambda: len(states) > n + 3, 10)
    assert all(tuple(s.effort) in ((1.0, 2.0), (0.0, 0.0)) for s in states[n:])
    # no good command since: zero torque after 0.3 s, said once
    assert probe.wait_until(lambda: tuple(states[-1].effort) == (0.0, 0.0), 10)
    wait(probe, plant, lambda: 'command_timeout 0.3): zero torque' in plant.output(), 10)
    assert probe.wait_until(lambda: (d := latest_diagnostics(diags)) and d['timeout_engaged'] == 'zero_torque', 10)
    d = latest_diagnostics(diags)
    assert int(d['commands_non_finite']) == 2 and d['_message'] == 'no command: zero torque'
    assert int(d['commands_wrong_length']) == 2 and int(d['commands_accepted']) == 2
    assert int(d['commands_malformed']) == 1
    assert 'effort_commands rejected: wrong length' in plant.output()
    assert plant.output().count('command_timeout 0.3): zero torque') == 1


def test_without_commands_the_brakes_hold_the_arm_then_release_on_the_next_command(launch, probe):
    """The default on_command_timeout (brake), in real time: a few commands that move the arm,
    then none. After command_timeout the joints stop and stay exactly where they are, the
    effort is the holding torque g(q), /diagnostics say so (counted); the mode can be changed
    at run time (a bad one refused); the next good command releases the brakes."""
    plant = launch(PLANT, params={'model': 'planar_2r', 'publish_rate': 100.0, 'command_timeout': 0.2,
                                  'initial_positions': [0.3, -0.4], 'diagnostics_period': 0.1})
    model = rd.load_model('planar_2r')
    states = probe.collect(JointState, 'joint_states')
    diags = probe.collect(DiagnosticArray, '/diagnostics')
    pub = probe.publisher(Float64MultiArray, 'effort_commands')
    assert probe.wait_for_subscribers(pub, timeout=30) and probe.wait_until(lambda: states, 30)
    push = (model.gravity_torque(np.array([0.3, -0.4])) + np.array([2.0, -1.0])).tolist()
    for _ in range(3):
        pub.publish(Float64MultiArray(data=push))
        probe.spin_for(0.02)
    wait(probe, plant, lambda: (d := latest_diagnostics(diags)) and d['timeout_engaged'] == 'brake', 15)
    n = len(states)
    wait(probe, plant, lambda: len(states) > n + 20, 15)
    d = latest_diagnostics(diags)
    assert d['_message'] == 'no command: brakes engaged, joints held' and d['on_command_timeout'] == 'brake'
    assert d['timeouts_brake'] == '1' and d['commands_timeouts'] == '1' and int(d['brake_steps']) > 0
    assert d['_level'] in (b'\x01', 1) and d['fault'] == ''
    moving = [s for s in states if stamp_ns(s.header.stamp) > 0 and any(s.velocity)]
    held = [s for s in states if stamp_ns(s.header.stamp) > 0 and not any(s.velocity)]
    assert len(moving) >= 10 and len(held) >= 20, (len(moving), len(held))
    assert stamp_ns(held[0].header.stamp) > stamp_ns(moving[-1].header.stamp)    # held, for good
    q = held[0].position
    assert tuple(q) != (0.3, -0.4)
    assert all(tuple(s.position) == tuple(q) for s in held)
    for s in held:
        np.testing.assert_allclose(s.effort, model.gravity_torque(np.array(q)), rtol=1e-12, atol=1e-12)
    assert plant.output().count('brakes engaged, joints held') == 1
    # run-time choice: a bad one refused with the reason, a good one applied (the arm goes limp)
    [bad] = probe.set_parameters(PLANT, {'on_command_timeout': 'coast'})
    assert not bad.successful and 'must be one of brake, zero_torque, hold_last' in bad.reason
    [ok] = probe.set_parameters(PLANT, {'on_command_timeout': 'zero_torque'})
    assert ok.successful, ok.reason
    wait(probe, plant, lambda: states[-1].effort and tuple(states[-1].effort) == (0.0, 0.0)
         and any(states[-1].velocity), 10)
    # a good command: resumed, applied
    wait(probe, plant, lambda: pub.publish(Float64MultiArray(data=[0.5, 0.25])) or
         tuple(states[-1].effort) == (0.5, 0.25), 10)
    wait(probe, plant, lambda: 'effort commands resumed' in plant.output(), 10)


def test_reset_puts_the_plant_back_and_time_runs_on(launch, probe):
    plant = launch(PLANT, params={'mode': 'lockstep', 'model': 'planar_2r', 'initial_positions': [0.3, -0.4]})
    ctl = Answerer(probe, lambda msg: [5.0, -3.0])
    wait(probe, plant, lambda: len(ctl.states) >= 300, 60)
    assert ctl.states[-1][1] != (0.3, -0.4)
    n = len(ctl.states)                        # before the call: the probe spins while it waits
    result = call_reset(probe)
    assert result.success, result.message
    assert probe.wait_until(lambda: any(s[1] == (0.3, -0.4) for s in ctl.states[n:]), 15)
    back = next(s for s in ctl.states[n:] if s[1] == (0.3, -0.4))
    assert back[0] > ctl.states[n - 1][0] and back[2] == (0.0, 0.0)
    # initial positions can be changed at run time and apply at the next reset; bad ones are refused
    ok = probe.set_parameters(PLANT, {'initial_positions': [0.1, 0.2]})
    assert ok[0].successful
    refused = probe.set_parameters(PLANT, {'initial_positions': [0.1, 9.0]})
    assert not refused[0].successful and 'outside the joint limits' in refused[0].reason
    refused = probe.set_parameters(PLANT, {'dt': 0.01})
    assert not refused[0].successful and 'read-only' in refused[0].reason
    n = len(ctl.states)
    assert call_reset(probe).success
    assert probe.wait_until(lambda: any(s[1] == (0.1, 0.2) for s in ctl.states[n:]), 15)


def test_a_fault_stops_the_plant_and_says_why(launch, probe):
    """A velocity bound of 0.5 rad/s and a torque that breaks it: integration stops, the
    diagnostics say why at level ERROR, and a reset starts it again (held by gravity torque)."""
    plant = launch(PLANT, params={'mode': 'lockstep', 'model': 'planar_2r', 'velocity_bound': [0.5]})
    diags = probe.collect(DiagnosticArray, '/diagnostics')
    model = rd.load_model('planar_2r')
    push = [True]
    ctl = Answerer(probe, lambda msg: [0.0, 40.0] if push[0] else model.gravity_torque(np.array(msg.position)))
    wait(probe, plant, lambda: 'plant fault' in plant.output(), 60)
    assert 'velocity_bound' in plant.output() and 'joint2' in plant.output()
    assert probe.wait_until(lambda: (d := latest_diagnostics(diags)) and 'velocity_bound' in d['fault'], 10)
    assert latest_diagnostics(diags)['_level'] in (b'\x02', 2)
    n = len(ctl.states)
    probe.spin_for(0.3)
    assert len(ctl.states) <= n + 1            # halted (at most the answer to its last state)
    assert abs(ctl.states[-1][2][1]) <= 0.5
    push[0] = False                            # hold it from now on
    assert call_reset(probe).success
    assert probe.wait_until(lambda: len(ctl.states) > n + 5, 15)


@pytest.mark.parametrize('params, message', [
    ({'joints': ['joint1', 'joint1']}, 'duplicated: joint1'),
    ({'joints': ['joint1', 'elbow']}, 'not in the model: elbow'),
    ({'initial_positions': [0.0, 3.0]}, 'initial positions outside the joint limits'),
    ({'initial_positions': [0.0]}, 'expected 2 values'),
    ({'mode': 'fast'}, 'must be one of realtime, lockstep'),
    ({'dt': 0.5}, 'must be a step in seconds'),
    ({'publish_rate': 5000.0}, 'above 1/dt'),
    ({'model': 'no_such_robot'}, 'no_such_robot'),
    ({'mode': 'lockstep', 'qos_reliability': 'best_effort'}, 'needs qos_reliability reliable'),
    ({'on_command_timeout': 'coast'}, 'must be one of brake, zero_torque, hold_last'),
])
def test_bad_configuration_exits_with_a_message(launch, params, message):
    plant = launch(PLANT, params={'model': 'planar_2r', **params})
    assert plant.proc.wait(60) == 1
    assert message in plant.output()


BAD_URDF = """<robot name="bad"><link name="base"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="arm"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="10" velocity="2"/></joint>
  <link name="arm"><inertial><mass value="{mass}"/><origin xyz="0.3 0 0"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j2" type="revolute"><parent link="arm"/><child link="hand"/><origin xyz="0.5 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="10" velocity="2"/></joint>
  <link name="hand"/>
</robot>"""


@pytest.mark.parametrize('mass, message', [
    ('-1.0', "link 'arm': field 'inertial/mass': mass must be >= 0 kg, got -1.0"),
    ('nan', "link 'arm': field 'inertial/mass': value='nan': expected 1 finite number"),
    ('2.0', "joint 'j2': moves no inertia: the links it moves have no <inertial> (or zero mass): hand"),
])
def test_a_non_physical_urdf_stops_the_plant_with_one_line(launch, tmp_path, mass, message):
    path = tmp_path / 'bad.urdf'
    path.write_text(BAD_URDF.format(mass=mass))
    plant = launch(PLANT, params={'model': str(path)})
    assert plant.proc.wait(60) == 1
    lines = [ln for ln in plant.output().splitlines() if ln.strip()]
    assert len(lines) == 1, lines
    assert lines[0].startswith(f'simulated_plant: error: {path}: {message}'), lines
    assert lines[0].endswith('(parameter model)')


def test_a_costly_expression_in_the_model_file_exits_quickly_naming_the_field(launch, tmp_path):
    """Issue 16: such a mass used to cost minutes of CPU (the plant needed SIGKILL)."""
    import yaml

    from robot_dynamics.paths import robots_dir
    raw = yaml.safe_load((robots_dir() / 'planar_2r.yaml').read_text())
    raw['links'][1]['mass'] = '(((9**64)**64)**64)**64'
    path = tmp_path / 'hostile.yaml'
    path.write_text(yaml.safe_dump(raw))
    plant = launch(PLANT, params={'model': str(path)})
    assert plant.proc.wait(60) == 1
    assert "field 'mass'" in plant.output() and 'exceeds 1e300' in plant.output()


def test_the_example_parameters_file_runs_and_help_lists_every_parameter(launch, probe):
    import subprocess

    import yaml

    from robot_dynamics.nodes.simulated_plant import SPECS
    from robot_dynamics.paths import config_path
    from robot_dynamics.testing import executable

    params = yaml.safe_load(config_path('simulated_plant.yaml').read_text())[PLANT]['ros__parameters']
    assert {s.name for s in SPECS} - set(params) <= {'robot_description', 'joints', 'gravity'}
    plant = launch(PLANT, params=params)
    states = probe.collect(JointState, 'joint_states')
    wait(probe, plant, lambda: len(states) >= 3, 30)
    assert tuple(states[-1].position) == tuple(params['initial_positions'])
    out = subprocess.run([executable(PLANT), '--help'], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0
    for spec in SPECS:
        assert f'  {spec.name} (' in out.stdout
