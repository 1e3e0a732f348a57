"""torque_controller's ~/joint_trajectory input and robot_description from the topic, as processes.

* A quintic trajectory (positions, velocities, accelerations) stamped 0.1 s ahead in sim time,
  followed under computed torque on ur5e in lock-step: it starts on time (q_d is the start
  position before, the spline after), tracking RMS < 1e-4 rad, no worse than the same move
  streamed in time by setpoint_generator's relay; the generator's plan sent once (trajectory_to)
  tracks the same.
* Refused trajectories: each gets a counted cause and a logged reason; the motion goes on.
* No model parameter: controller and plant wait for a transient-local robot_description.
"""
import math

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from test.integration.test_closed_loop import CONTROLLER, DEEP, UR5E_START, controller_counter
from test.integration.test_simulated_plant import PLANT, stamp_ns, wait

UR5E = ['shoulder_pan_joint', 'shoulder_lift_joint', 'elbow_joint', 'wrist_1_joint', 'wrist_2_joint',
        'wrist_3_joint']
S = 1_000_000_000
T0 = S // 10                    # the trajectory's header stamp: 0.1 s of sim time
AMP = np.array([0.3, -0.25, 0.3, 0.2, -0.2, 0.3])
T_MOVE = 1.5                    # s
INTEGRATOR = 'rk4'


def motion(t):
    """A minimum-jerk move by AMP over T_MOVE from rest to rest (q, q̇, q̈ closed form)."""
    s, T = t / T_MOVE, T_MOVE
    return (np.array(UR5E_START) + AMP * (10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5),
            AMP * (30 * s ** 2 - 60 * s ** 3 + 30 * s ** 4) / T,
            AMP * (60 * s - 180 * s ** 2 + 120 * s ** 3) / T ** 2)


def quintic_trajectory(stamp_ns_=T0, knots=5):
    msg = JointTrajectory()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns_, S)
    msg.joint_names = list(reversed(UR5E))                       # any order: matched by name
    for k in range(knots):
        t = T_MOVE * k / (knots - 1)
        q, qd, qdd = motion(t)
        p = JointTrajectoryPoint(positions=q[::-1].tolist(), velocities=qd[::-1].tolist(),
                                 accelerations=qdd[::-1].tolist())
        p.time_from_start.sec, p.time_from_start.nanosec = divmod(int(round(t * S)), S)
        msg.points.append(p)
    return msg


def _reference(t_ns, origin_ns):
    return motion(min(max((t_ns - origin_ns) * 1e-9, 0.0), T_MOVE))[0]


def _lockstep_run(launch, probe, how, steps):
    """One lock-step run (rk4 plant); returns (tracking RMS over the move, controller_state answers
    (stamp, q_d), the controller process). ``how``: 'trajectory' = the JointTrajectory of
    quintic_trajectory() from this process; 'streamed' = the same move as setpoints from
    setpoint_generator in its lock-step relay mode (its quintic is this minimum-jerk move): every
    setpoint in time for its own state, the best a stream does, q̈_d differentiated; 'planner' = setpoint_generator publishing its plan of the move once
    on the controller's ~/joint_trajectory (trajectory_to); 'timer' = the same move streamed by
    setpoint_generator as it streams by default: setpoints at its default 100 Hz on the /clock,
    no relay (the controller holds each until the next, q̈_d differentiated)."""
    diags = probe.collect(DiagnosticArray, '/diagnostics')
    ctl = launch(CONTROLLER, params={'model': 'ur5e', 'use_sim_time': True, 'publish_terms': False,
                                     'control_law': 'computed_torque', 'kp': [400.0], 'kd': [40.0],
                                     'diagnostics_period': 0.2, 'output_qos_depth': DEEP})
    states, answers, origin = [], [], []
    subs = [probe.node.create_subscription(
        JointState, 'controller_state', lambda m: answers.append((stamp_ns(m.header.stamp), np.array(m.position))),
        DEEP)]
    if how != 'trajectory':
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        subs.append(probe.node.create_subscription(
            JointTrajectory, 'trajectory', lambda m: origin.append(stamp_ns(m.header.stamp)), latched))
        goal = (np.array(UR5E_START) + AMP).tolist()
        planner = how == 'planner'
        gen = launch('setpoint_generator', params={
            'model': 'ur5e', 'use_sim_time': True, 'trajectory_type': 'quintic', 'start': UR5E_START,
            'waypoints': goal, 'times': [T_MOVE], 'duration': 1.0,
            'rate_hz': 100.0 if how == 'timer' else 1000.0,      # 100 Hz: the generator's default
            # sim time for the plan to arrive before its start: in lock-step the sim clock runs as fast
            # as the loop (0.5 s was too little once under CI load)
            'start_delay': 2.0 if planner else 0.0,
            'trajectory_to': f'/{CONTROLLER}/joint_trajectory' if planner else '',
            'relay_states_from': 'plant_states' if how == 'streamed' else ''})
        if planner:    # up, and publishing on the controller's topic (the plan waits for its subscriber)
            wait(probe, gen, lambda: probe.node.count_publishers(f'/{CONTROLLER}/joint_trajectory') >= 1, 60)
    else:
        pub = probe.publisher(JointTrajectory, f'/{CONTROLLER}/joint_trajectory')
        wait(probe, ctl, lambda: pub.get_subscription_count() >= 1, 60)
        accepted = lambda: (controller_counter(diags, 'joint_trajectory.accepted') or 0) >= 1
        # stamped in sim time before the clock runs: a second copy would be the same motion
        assert probe.send_until(lambda: pub.publish(quintic_trajectory()), accepted, 30, every=2.0), ctl.output()
        origin.append(T0)
    subs.append(probe.node.create_subscription(
        JointState, 'joint_states', lambda m: states.append((stamp_ns(m.header.stamp), np.array(m.position))),
        DEEP))
    wait(probe, ctl, lambda: probe.node.count_publishers('effort_commands') >= 1, 60)   # the controller is up
    relay = how == 'streamed'
    if relay:      # the generator sits on the state wire: plant_states -> joint_states
        wait(probe, gen, lambda: probe.node.count_subscribers('plant_states') >= 1, 60)
    plant = launch(PLANT, params={'mode': 'lockstep', 'model': 'ur5e', 'initial_positions': UR5E_START,
                                  'integrator': INTEGRATOR, 'qos_depth': DEEP,
                                  'lockstep_subscribers': 1 if relay else 2},     # the relay; controller + recorder
                   remaps={'joint_states': 'plant_states'} if relay else {})
    wait(probe, plant, lambda: origin and states and states[-1][0] >= origin[0] + steps * 1_000_000
         and len(answers) >= len(states) - 5, 120)
    for proc in (plant, ctl) + ((gen,) if how != 'trajectory' else ()):
        proc.stop()
    for sub in subs:
        probe.node.destroy_subscription(sub)
    o = origin[0]
    err = np.array([q - _reference(t, o) for t, q in states if o <= t <= o + steps * 1_000_000])
    return math.sqrt(float(np.mean(err ** 2))), answers, ctl


def test_quintic_trajectory_starts_on_time_and_tracks_as_well_as_the_best_stream(launch, probe):
    """The 10x over streaming the issue asked for holds against the stream setpoint_generator sends
    by default (100 Hz on the /clock, held between setpoints, q̈_d differentiated); against the
    relay, whose every setpoint is in time for its own state, both are at the floor of the 1 ms
    torque hold (1.87e-05 vs 1.86e-05 rad): there the analytic q̈_d gains nothing measurable."""
    steps = int((T_MOVE + 0.1) / 1e-3)             # the move and 0.1 s after it
    rms, answers, ctl = _lockstep_run(launch, probe, 'trajectory', steps)
    # on time: the start position held before the stamp, the spline from it on
    before = [q for t, q in answers if t < T0]
    after = [(t, q) for t, q in answers if T0 <= t <= T0 + 3 * S // 10]
    assert before and after
    np.testing.assert_allclose(np.array(before), np.tile(UR5E_START, (len(before), 1)), atol=1e-12)
    for t, q in after:
        np.testing.assert_allclose(q, _reference(t, T0), atol=1e-9)   # the spline reproduces the move
    assert np.abs(np.array([q for _, q in after]) - UR5E_START).max() > 1e-3     # it was moving
    assert 'joint_trajectory started at t = 0.1 s' in ctl.output()      # on its stamp, in sim time
    streamed_rms, *_ = _lockstep_run(launch, probe, 'streamed', steps)
    planner_rms, _, planner_ctl = _lockstep_run(launch, probe, 'planner', steps)
    assert 'accepted, starting in ' in planner_ctl.output(), planner_ctl.output()   # before its stamp
    timer_rms, *_ = _lockstep_run(launch, probe, 'timer', steps)
    print(f'tracking RMS: joint_trajectory {rms:.3g} rad, streamed setpoints {streamed_rms:.3g} rad, '
          f'setpoint_generator trajectory_to {planner_rms:.3g} rad, streamed at its default 100 Hz '
          f'{timer_rms:.3g} rad ({timer_rms / rms:.0f}x)')
    assert timer_rms >= 10 * rms, (timer_rms, rms)      # the 10x, against the default stream
    assert rms < 1e-4, rms
    assert planner_rms < 1e-4, planner_rms        # the generator as a planner: its plan once
    assert rms < 1.5 * streamed_rms, (rms, streamed_rms)      # no worse than the best stream


def _state(t_ns, q):
    m = JointState(name=['joint1', 'joint2'], position=list(q), velocity=[0.0, 0.0])
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(t_ns, S)
    return m


def _traj(names, points, stamp=0):
    msg = JointTrajectory(joint_names=names)
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp, S)
    for pos, tfs in points:
        p = JointTrajectoryPoint(positions=pos)
        p.time_from_start.sec, p.time_from_start.nanosec = divmod(tfs, S)
        msg.points.append(p)
    return msg


def test_refused_trajectories_get_a_reason_and_leave_the_motion_alone(launch, probe):
    diags = probe.collect(DiagnosticArray, '/diagnostics')
    ctl = launch(CONTROLLER, params={'model': 'planar_2r', 'diagnostics_period': 0.1, 'state_timeout': 0.0})
    answers = probe.collect(JointState, 'controller_state')
    state_pub = probe.publisher(JointState, 'joint_states')
    traj_pub = probe.publisher(JointTrajectory, f'/{CONTROLLER}/joint_trajectory')
    wait(probe, ctl, lambda: state_pub.get_subscription_count() >= 1 and traj_pub.get_subscription_count() >= 1,
         60)
    t = [1000 * S]

    def answer():
        def send():                      # a fresh stamp each time: a state is answered once
            t[0] += S // 100
            state_pub.publish(_state(t[0], [0.0, 0.0]))
        heard = probe.send_until(send, lambda: (answers and stamp_ns(answers[-1].header.stamp) == t[0])
                                 or ctl.returncode is not None, 10, every=1.0)
        assert heard and ctl.returncode is None, ctl.output()
        return t[0], np.array(answers[-1].position)

    answer()                             # sent again until heard (the first answer was lost once in CI)
    good = _traj(['joint2', 'joint1'], [([2.0, 1.0], 100 * S)])     # linear over 100 s
    # sent once: a sample to a reader that has not matched the probe's writer yet is not lost (the
    # writer has matched it and sends it again when asked), only late; a second copy would restart
    traj_pub.publish(good)
    wait(probe, ctl, lambda: (controller_counter(diags, 'joint_trajectory.accepted') or 0) >= 1, 30)
    t_begin, q = answer()
    np.testing.assert_allclose(q, [0.0, 0.0], atol=1e-12)            # the first segment starts here
    bad = {
        'unknown_joint': (_traj(['joint1', 'joint2', 'joint9'], [([0.0, 0.0, 0.0], S)]), "'joint9'"),
        'missing_joint': (_traj(['joint1'], [([0.0], S)]), "lacks ['joint2']"),
        'wrong_length': (_traj(['joint1', 'joint2'], [([0.0], S)]), 'points[0].positions has 1 values'),
        'non_finite': (_traj(['joint1', 'joint2'], [([0.0, math.nan], S)]), 'non-finite'),
        'time_not_increasing': (_traj(['joint1', 'joint2'], [([0.0, 0.0], S), ([1.0, 1.0], S)]),
                                'is not after points[0]'),
        'outside_limits': (_traj(['joint1', 'joint2'], [([0.0, 3.0], S)]), 'joint2 = 3 is above its upper limit 2.8'),
    }
    for cause, (msg, words) in bad.items():
        traj_pub.publish(msg)
        wait(probe, ctl, lambda: controller_counter(diags, f'joint_trajectory.rejected.{cause}') == 1, 10)
        assert wait(probe, ctl, lambda: words in ctl.output(), 5)
        tk, q = answer()
        np.testing.assert_allclose(q, np.array([1.0, 2.0]) * (tk - t_begin) / (100 * S), atol=1e-12)
    assert 'the current motion goes on' in ctl.output()
    loop = next(s for m in reversed(diags) for s in m.status if s.name.endswith('control loop'))
    assert {kv.key: kv.value for kv in loop.values}['reference_source'] == 'joint_trajectory'


def test_controller_and_plant_take_the_model_from_a_late_robot_description(launch, probe):
    import robot_dynamics as rd
    from robot_dynamics.model.urdf_export import model_to_urdf
    ctl = launch(CONTROLLER, params={'use_sim_time': True})
    plant = launch(PLANT, params={'mode': 'lockstep'})
    for node in (ctl, plant):
        assert wait(probe, node, lambda: 'waiting for the /robot_description topic' in node.output(), 30)
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    desc = probe.publisher(String, 'robot_description', latched)
    states = probe.collect(JointState, 'joint_states')
    desc.publish(String(data=model_to_urdf(rd.load_model('planar_2r'))))
    # the loop closes: the plant steps only when the controller answers (lock-step)
    wait(probe, plant, lambda: len(states) > 50, 60)
    assert list(states[-1].name) == list(rd.load_model('planar_2r').joint_names)
    assert 'robot_description received' in ctl.output() and 'robot_description received' in plant.output()
