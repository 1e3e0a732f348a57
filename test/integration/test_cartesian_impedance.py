"""control_law: cartesian_impedance with real processes (torque_controller + simulated_plant in
lock-step, ur5e):

* a pose_setpoint 10 cm away is reached within 1 mm and 0.01 rad; then, at rest, an
  external_wrench applied in the plant displaces the tool by K_x⁻¹ W (within 5 %) — one run, two
  phases, to keep the wall time short; a pose in an unknown frame is refused and counted;
* a motion through a wrist singularity (wrist_2 from −0.2 to +0.2 rad, through 0) gives only
  finite effort_commands, and /diagnostics WARNs with the manipulability.
"""
import math

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped, WrenchStamped
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

import robot_dynamics as rd
from robot_dynamics.control import pose_error
from robot_dynamics.control.cartesian import DEFAULT_STIFFNESS
from test.integration.test_closed_loop import CONTROLLER, DEEP, controller_counter
from test.integration.test_simulated_plant import PLANT, latest_diagnostics, stamp_ns, wait

MODEL = rd.load_model('ur5e')
Q0 = [0.0, -1.2, 1.5, -1.9, -1.57, 0.0]           # a regular configuration
MS = 1_000_000


def pose_msg(T, frame='base'):
    msg = PoseStamped()
    msg.header.frame_id = frame
    p = msg.pose.position
    p.x, p.y, p.z = (float(x) for x in T[:3, 3])
    o = msg.pose.orientation
    o.x, o.y, o.z, o.w = (float(x) for x in Rotation.from_matrix(T[:3, :3]).as_quat())
    return msg


def start(launch, probe, q0, T_d, **params):
    """Controller (cartesian_impedance, sim time) with the pose setpoint ``T_d`` accepted before
    the plant (lock-step, ``q0``) starts; returns (controller, plant, states, commands, diagnostics)."""
    diags = probe.collect(DiagnosticArray, '/diagnostics')
    ctl = launch(CONTROLLER, params={'model': 'ur5e', 'use_sim_time': True, 'publish_terms': False,
                                     'control_law': 'cartesian_impedance', 'diagnostics_period': 0.2,
                                     **params})
    pub = probe.publisher(PoseStamped, 'pose_setpoint')
    wait(probe, ctl, lambda: pub.get_subscription_count() >= 1, 60)
    # the good pose first, sent again until accepted (the same pose: harmless): matched on the
    # probe's side does not mean the node's reader has matched the probe's writer yet
    counter = lambda key: controller_counter(diags, f'pose_setpoint.{key}') or 0
    assert probe.send_until(lambda: pub.publish(pose_msg(T_d)),
                            lambda: counter('accepted') >= 1 or ctl.returncode is not None, 30, every=1.0), \
        ctl.output()
    pub.publish(pose_msg(T_d, frame='tool'))                # not fixed to the base: refused, once
    wait(probe, ctl, lambda: counter('rejected.unknown_frame') >= 1, 30)
    assert controller_counter(diags, 'pose_setpoint.rejected.unknown_frame') == 1
    states, commands = [], []
    probe.node.create_subscription(JointState, 'joint_states',
                                   lambda m: states.append((stamp_ns(m.header.stamp), np.array(m.position))), DEEP)
    probe.node.create_subscription(Float64MultiArray, 'effort_commands',
                                   lambda m: commands.append(np.array(m.data)), DEEP)
    plant = launch(PLANT, params={'mode': 'lockstep', 'model': 'ur5e', 'initial_positions': q0,
                                  'qos_depth': DEEP, 'lockstep_subscribers': 2,   # controller + this probe
                                  'diagnostics_period': 0.2})
    return ctl, plant, states, commands, diags


def error(T_d, q):
    return pose_error(T_d, MODEL.link_pose(np.asarray(q)))


def test_a_pose_10_cm_away_is_reached_then_an_external_wrench_displaces_it_by_k_inverse_w(launch, probe):
    T_d = MODEL.link_pose(np.array(Q0))
    T_d[:3, 3] += [0.1, 0.0, 0.0]
    ctl, plant, states, commands, diags = start(launch, probe, Q0, T_d)
    answers = probe.collect(JointState, 'controller_state', DEEP)
    wait(probe, plant, lambda: states and states[-1][0] >= 1500 * MS, 120)     # 1.5 s of sim time
    # controller_state: tau only; this law has no joint reference to show as position, velocity
    assert answers and all(not a.position and not a.velocity and len(a.effort) == 6 for a in answers)
    assert list(answers[-1].name) == list(MODEL.joint_names)
    assert tuple(answers[len(answers) // 2].effort) in {tuple(c) for c in commands}      # tau commanded
    e = error(T_d, states[-1][1])
    assert np.linalg.norm(e[:3]) < 1e-3 and np.linalg.norm(e[3:]) < 0.01, e
    assert np.linalg.norm(error(T_d, Q0)[:3]) > 0.099                        # it did move 10 cm

    # phase 2: the environment pushes on the tool; at rest K_x e = −W, so the tool sits at K_x⁻¹ W
    W = np.array([10.0, -6.0, 15.0, 0.15, 0.0, -0.1])                    # N, N m (base axes)
    pub = probe.publisher(WrenchStamped, 'external_wrench')
    wait(probe, plant, lambda: pub.get_subscription_count() >= 1, 30)

    def wrench(values, frame=''):
        msg = WrenchStamped()
        msg.header.frame_id = frame
        f, m = msg.wrench.force, msg.wrench.torque
        f.x, f.y, f.z, m.x, m.y, m.z = (float(x) for x in values)
        return msg

    pub.publish(wrench([math.nan, 0, 0, 0, 0, 0]))               # refused: not finite
    pub.publish(wrench(W, frame='tool'))                          # refused: moves with the arm
    pub.publish(wrench(W, frame='base'))
    # in force by the time the plant's diagnostics say so (the lock-step loop runs on meanwhile)
    wait(probe, plant, lambda: (latest_diagnostics(diags) or {}).get('external_wrench_accepted') == '1', 30)
    t_applied = states[-1][0]
    wait(probe, plant, lambda: states[-1][0] >= t_applied + 1500 * MS, 120)
    d = latest_diagnostics(diags)
    assert d['external_wrench_rejected_non_finite'] == d['external_wrench_rejected_unknown_frame'] == '1', d
    np.testing.assert_allclose([float(x) for x in d['external_wrench'].split(',')], W)
    plant.stop()
    ctl.stop()
    displacement = -error(T_d, states[-1][1])          # [p − p_d; log(R R_dᵀ)]
    expected = W / np.array(DEFAULT_STIFFNESS)
    for rows in (slice(0, 3), slice(3, 6)):
        assert np.linalg.norm(displacement[rows] - expected[rows]) < 0.05 * np.linalg.norm(expected[rows]), \
            (displacement, expected)
    assert all(np.isfinite(c).all() for c in commands)


def kinematics_status(diags):
    return [s for msg in diags for s in msg.status if s.name.endswith(f'{CONTROLLER}: kinematics')]


def test_through_a_wrist_singularity_the_output_stays_finite_and_diagnostics_warn(launch, probe):
    qa = [0.3, -1.0, 1.2, -1.5, -0.2, 0.2]
    qb = np.array(qa)
    qb[4] = 0.2                                        # wrist_2 across 0: wrist 1 and 3 axes aligned there
    T_d = MODEL.link_pose(qb)
    ctl, plant, states, commands, diags = start(launch, probe, qa, T_d)
    wait(probe, plant, lambda: states and states[-1][0] >= 1200 * MS, 120)
    wait(probe, ctl, lambda: any(s.level == DiagnosticStatus.WARN and 'manipulability' in s.message
                                 for s in kinematics_status(diags)), 10)
    plant.stop()
    ctl.stop()
    wrist = np.array([q[4] for _, q in states])
    assert wrist.min() < -0.19 and wrist.max() > 0.19 and np.abs(wrist).min() < 0.02   # went through 0
    assert len(commands) >= len(states) - 5 and all(np.isfinite(c).all() for c in commands)
    warn = next(s for s in kinematics_status(diags) if s.level == DiagnosticStatus.WARN)
    values = {kv.key: kv.value for kv in warn.values}
    assert float(values['manipulability_min_in_window']) < float(values['manipulability_threshold'])
    assert math.isfinite(float(values['manipulability_min_in_window']))
    e = error(T_d, states[-1][1])
    assert np.linalg.norm(e[:3]) < 1e-3 and np.linalg.norm(e[3:]) < 0.01, e
