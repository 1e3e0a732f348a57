"""The setpoint_generator node as its own process: what it publishes on `setpoint` and
`trajectory`, on the system clock and on /clock, and how it refuses a bad plan."""
import subprocess

import numpy as np
import pytest
import yaml
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from robot_dynamics.nodes.setpoint_generator import PLAN_QOS, load_plan
from robot_dynamics.testing import executable

UR5E_HOME = [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]
FLAT = {'model': 'ur5e', 'trajectory_type': 'quintic', 'start': UR5E_HOME,
        'waypoints': [0.5, -1.2, 1.2, -1.5, -1.57, 0.0, 0.0, -1.57, 1.57, -1.57, -1.57, 0.0],
        'times': [1.0, 2.0], 'rate_hz': 200.0, 'loop': True}


def _t(stamp):
    return stamp.sec + stamp.nanosec * 1e-9


def _ns(stamp):
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def _defaults(params):
    values = {'model': '', 'robot_description': '', 'joints': [], 'trajectory_file': '', 'loop': False,
              'trajectory_type': 'hold', 'duration': 0.0}
    values.update(params)
    return values


def test_setpoints_and_plan_follow_the_trajectory(launch, probe):
    node = launch('setpoint_generator', params=FLAT)
    setpoints = probe.collect(JointState, 'setpoint')
    plans = probe.collect(JointTrajectory, 'trajectory', PLAN_QOS)
    assert probe.wait_until(lambda: len(setpoints) >= 300 and plans, 30), node.output()
    traj = load_plan(_defaults(FLAT))
    plan = plans[0]
    assert list(plan.joint_names) == list(traj.joint_names)
    # the plan: every point is the trajectory sampled at its time_from_start; waypoints included
    times = np.array([p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 for p in plan.points])
    q, qd, qdd = traj.sample_many(times)
    np.testing.assert_allclose([p.positions for p in plan.points], q, atol=1e-9)
    np.testing.assert_allclose([p.velocities for p in plan.points], qd, atol=1e-9)
    np.testing.assert_allclose([p.accelerations for p in plan.points], qdd, atol=1e-9)
    for w in traj.waypoints:
        assert np.min(np.abs(times - w.time)) < 1e-9
    assert times[-1] == pytest.approx(traj.duration)
    # the setpoints: the trajectory at (stamp - plan stamp), looping every 2 s
    origin = _ns(plan.header.stamp)
    for msg in setpoints:
        assert list(msg.name) == list(traj.joint_names)
        t = ((_ns(msg.header.stamp) - origin) * 1e-9) % traj.duration
        q, qd, _ = traj.sample(t)
        np.testing.assert_allclose(msg.position, q, atol=1e-7)
        np.testing.assert_allclose(msg.velocity, qd, atol=1e-6)
    # at the commanded rate: 200 Hz gives a 5 ms median stamp spacing
    spacing = np.diff([_t(m.header.stamp) for m in setpoints])
    assert np.median(spacing) == pytest.approx(0.005, rel=0.2)
    # and it went through the waypoint (a full period of the loop was covered)
    positions = np.array([m.position for m in setpoints])
    assert np.max(positions[:, 0]) == pytest.approx(0.5, abs=1e-3)


def test_a_late_subscriber_still_gets_the_plan(launch, probe):
    node = launch('setpoint_generator', params=FLAT)
    setpoints = probe.collect(JointState, 'setpoint')
    assert probe.wait_until(lambda: len(setpoints) >= 20, 30), node.output()
    plans = probe.collect(JointTrajectory, 'trajectory', PLAN_QOS)   # joins after it was published
    assert probe.wait_until(lambda: plans, 15), 'the transient-local plan did not reach a late subscriber'
    assert len(plans[0].points) > 100


def test_a_trajectory_file_on_the_sim_clock(launch, probe, tmp_path):
    path = tmp_path / 'plan.yaml'
    path.write_text(yaml.safe_dump({
        'start': [0.0, 0.0], 'max_velocity': 1.0, 'max_acceleration': 2.0,
        'segments': [{'type': 'trapezoid', 'to': [1.0, -0.5]},
                     {'type': 'sine', 'amplitude': [0.1, 0.0], 'frequency': 1.0, 'duration': 1.0},
                     {'type': 'step', 'to': [0.0, 0.0], 'duration': 0.5}]}))
    params = {'model': 'planar_2r', 'trajectory_file': str(path), 'rate_hz': 100.0, 'use_sim_time': True}
    node = launch('setpoint_generator', params=params)
    setpoints = probe.collect(JointState, 'setpoint')
    plans = probe.collect(JointTrajectory, 'trajectory', PLAN_QOS)
    clock_pub = probe.publisher(Clock, '/clock')
    assert probe.wait_for_subscribers(clock_pub, 1, 30), node.output()
    assert probe.wait_for_publishers('setpoint', 1, 30), node.output()
    probe.spin_for(0.3)
    assert not setpoints, 'published before /clock started'
    # drive the sim clock from 100 s in 10 ms steps, faster than real time
    published = []
    t_ns = 100 * 1_000_000_000
    for _ in range(600):
        t_ns += 10_000_000
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(t_ns, 1_000_000_000)
        clock_pub.publish(msg)
        published.append(t_ns)
        probe.executor.spin_once(timeout_sec=0.002)
    assert probe.wait_until(lambda: plans and len(setpoints) >= 50, 15), node.output()
    traj = load_plan(_defaults(params))
    origin = _ns(plans[0].header.stamp)
    assert origin in published                     # t = 0 is a tick of the sim clock
    clock_times = set(published)
    for msg in setpoints:
        stamp = _ns(msg.header.stamp)
        assert stamp in clock_times                # stamped in sim time, never system time
        q, qd, _ = traj.sample((stamp - origin) * 1e-9)
        np.testing.assert_allclose(msg.position, q, atol=1e-7)
        np.testing.assert_allclose(msg.velocity, qd, atol=1e-6)
    span = (_ns(setpoints[-1].header.stamp) - _ns(setpoints[0].header.stamp)) * 1e-9
    assert span > 1.0                              # several seconds of sim time went through


def test_a_waypoint_outside_the_joint_limits_stops_the_node(launch):
    # UR5e joints are limited to +-2 pi
    params = dict(FLAT, waypoints=[0.5, -1.2, 1.2, -1.5, -1.57, 0.0, 0.0, -1.57, 1.57, -1.57, -1.57, -6.5],
                  times=[1.0, 9.0])
    node = launch('setpoint_generator', params=params)
    node.proc.wait(60)
    out = node.output()
    assert node.returncode == 1, out
    assert "waypoint 2" in out and "'wrist_3_joint' = -6.5 is below its lower limit -6.28319" in out


def test_a_bad_parameter_is_refused_at_start(launch):
    node = launch('setpoint_generator', params={'joints': ['a'], 'rate_hz': -5.0})
    node.proc.wait(60)
    assert node.returncode == 1 and "'rate_hz' must be a finite number > 0" in node.output()


def test_help():
    out = subprocess.run([executable('setpoint_generator'), '--help'], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0
    for word in ('trajectory_file', 'trajectory_type', 'rate_hz', 'use_sim_time', 'transient'):
        assert word in out.stdout


def test_relay_mode_republishes_each_state_then_the_next_states_setpoint(launch, probe):
    params = {'joints': ['a', 'b'], 'trajectory_type': 'quintic', 'start': [0.0, 0.0],
              'waypoints': [0.5, -0.5], 'times': [0.05], 'relay_states_from': 'plant_states',
              'relay_step': 0.002}
    node = launch('setpoint_generator', params=params)
    relayed = probe.collect(JointState, 'joint_states')
    setpoints = probe.collect(JointState, 'setpoint')
    plans = probe.collect(JointTrajectory, 'trajectory', PLAN_QOS)
    pub = probe.publisher(JointState, 'plant_states')
    assert probe.wait_for_subscribers(pub, 1, 30), node.output()
    assert probe.wait_for_publishers('joint_states', 1, 30) and probe.wait_for_publishers('setpoint', 1, 30)
    probe.spin_for(0.5)
    t0 = 7 * 1_000_000_000 + 123
    sent = []
    for k in range(40):
        msg = JointState()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t0 + k * 2_000_000, 1_000_000_000)
        msg.name = ['b', 'a']
        msg.position = [0.01 * k, -0.02 * k]
        msg.velocity = [0.1, 0.2]
        msg.effort = [1.0, 2.0]
        pub.publish(msg)
        sent.append(msg)
        assert probe.wait_until(lambda: len(relayed) > k, 15), node.output()
    assert probe.wait_until(lambda: len(setpoints) >= 41 and plans, 15)
    # every state comes out unchanged, in order
    assert relayed == sent
    # t = 0 is the first state's stamp; one setpoint for it, then one for t_k + relay_step per state
    assert _ns(plans[0].header.stamp) == t0
    stamps = [_ns(m.header.stamp) for m in setpoints]
    assert stamps == [t0] + [t0 + (k + 1) * 2_000_000 for k in range(40)]
    traj = load_plan(_defaults(params))
    for m in setpoints:
        q, qd, _ = traj.sample((_ns(m.header.stamp) - t0) * 1e-9)
        np.testing.assert_allclose(m.position, q, atol=1e-12)
        np.testing.assert_allclose(m.velocity, qd, atol=1e-12)
