"""The ``torque_controller`` node: joint-space torque control of a manipulator model.

A thin adapter around :class:`robot_dynamics.control.TorqueControllerCore`: it declares the
parameters, loads the model, moves message fields in and out, keeps the counters and loop
statistics for ``/diagnostics``. The law, the name matching, the hold/timeout logic and the
input checks live in :mod:`robot_dynamics.control` (no rclpy there).

The command is computed in the ``joint_states`` callback: exactly one ``effort_commands``
message per accepted ``joint_states`` message (and, with ``rate_hz`` > 0, also on a timer).
See ``doc/torque_controller.md`` for topics, parameters, QoS, diagnostics and bad-input behaviour.
"""
from __future__ import annotations

import gc
import math
import sys
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory

from robot_dynamics.bounds import clip, quote_names
from robot_dynamics.control.cartesian import CartesianImpedance
from robot_dynamics.control.controller import (
    DEFAULTS,
    HOLDING,
    STOPPED,
    TIMEOUT_MAX,
    TIMEOUT_MIN,
    TRACKING,
    WAITING,
    TorqueControllerCore,
)
from robot_dynamics.control.joint_map import InputRejected
from robot_dynamics.control.laws import LAWS, TERMS
from robot_dynamics.control.reference import MODES as REFERENCE_MODES
from robot_dynamics.loop_stats import Period, Window
from robot_dynamics.ros import topics
from robot_dynamics.ros.description import wait_for_robot_description
from robot_dynamics.ros.params import (
    MAX_SECONDS,
    ParameterTable,
    ParamSpec,
    Range,
    Type,
    declare,
    decoder_spec,
    depth,
    finite_list,
    help_text,
    in_range,
    model_from_parameters,
    model_specs,
    one_of,
    seconds,
)
from robot_dynamics.ros.raw import LayoutDecoder, SerializedTemplate, UnreadableMessage

NAME = 'torque_controller'
JOINT_TRAJECTORY = '~/joint_trajectory'     # the name joint_trajectory_controller uses
REFERENCE_ACCELERATION = 'reference_acceleration'   # the extra row of controller_terms: qdd_d
SETTINGS = tuple(DEFAULTS)     # parameters that the controller core takes (runtime-changeable)


# how joint_states bytes are read (parameter state_decoder) and the fields the controller uses
STATE_FIELDS = ('name', 'position', 'velocity', 'effort', 'header.stamp.sec', 'header.stamp.nanosec')


def _limits_check(value):
    for x in value:
        if math.isnan(x) or x <= 0.0:
            return f'every entry must be > 0 N m (or .inf for no limit), got {list(value)}'
    return None


def _stiffness_check(value):
    v = list(value)
    if len(v) != 6 or not all(math.isfinite(x) and 0.0 < x <= 1e9 for x in v):
        return f'must be 6 numbers in (0, 1e9] (N/m x3, N m/rad x3), got {v}'
    return None


def _gravity_check(value):
    v = list(value)
    if len(v) not in (0, 3) or not all(math.isfinite(x) for x in v):
        return f'must be [] (the model\'s gravity) or 3 finite numbers (m/s^2, base frame), got {v}'
    return None


_depth_check = depth()
_TIMEOUT = seconds(TIMEOUT_MIN, TIMEOUT_MAX, off=True)     # 0 = off


_RELIABILITY = one_of('reliable', 'best_effort')

SPECS = [
    *model_specs('The model of the controlled arm',
                 'Controlled joints, in the order of effort_commands, controller_state and controller_terms. '
                 'Default []: the model joint order. For a URDF model, joints not listed are locked at zero '
                 '(e.g. Panda: the 7 arm joints). For a DH model: a permutation of its joints.',
                 'the model comes from the robot_description topic (waited for)'),
    ParamSpec('tool_frame', Type.STRING, '',
              'Frame of the tool (wrench input, Jacobian in diagnostics, the frame cartesian_impedance '
              'controls); default: the model\'s.', read_only=True),
    ParamSpec('control_law', Type.STRING, DEFAULTS['control_law'],
              f'Control law: {", ".join(LAWS)} (e = q_d - q): gravity: tau = g(q); pd: Kp e + Kd de; '
              'pd_gravity: Kp e + Kd de + g(q); computed_torque: D(q)(qdd_d + Kp e + Kd de) + C qd + g; '
              'cartesian_impedance: J^T (Kx e_x + Dx (xd_d - J qd)) + g + N tau_null, tracking pose_setpoint.',
              validate=one_of(*LAWS)),
    ParamSpec('kp', Type.DOUBLE_ARRAY, DEFAULTS['kp'],
              'Proportional gain per joint (one value = all joints), >= 0. pd/pd_gravity: N m/rad; '
              'computed_torque: 1/s^2 (omega^2). Default []: from bandwidth and damping_ratio.',
              validate=finite_list(min_value=0.0)),
    ParamSpec('kd', Type.DOUBLE_ARRAY, DEFAULTS['kd'],
              'Derivative gain per joint (one value = all joints), >= 0. pd/pd_gravity: N m s/rad; '
              'computed_torque: 1/s (2 zeta omega). Default []: from bandwidth and damping_ratio.',
              validate=finite_list(min_value=0.0)),
    ParamSpec('bandwidth', Type.DOUBLE, DEFAULTS['bandwidth'],
              'rad/s: closed-loop natural frequency omega of the default gains (kp/kd empty): '
              'computed_torque omega^2, 2 zeta omega; pd/pd_gravity omega^2 D_ii(q0), 2 zeta omega D_ii(q0), '
              'q0 = the first measured position; lowered so that the fastest closed-loop rate x 1 ms <= 0.5.',
              validate=in_range(0.0, 10000.0, 'rad/s', lo_open=True)),
    ParamSpec('damping_ratio', Type.DOUBLE, DEFAULTS['damping_ratio'],
              'Damping ratio zeta of the default gains (1 = critically damped), > 0.',
              validate=in_range(0.0, 100.0, lo_open=True)),
    ParamSpec('effort_limits', Type.DOUBLE_ARRAY, [],
              'Saturation |tau_i| <= limit_i per joint (one value = all joints), N m (N for prismatic), '
              '> 0, .inf = none. Default []: the model\'s effort limits.', validate=_limits_check),
    ParamSpec('gravity', Type.DOUBLE_ARRAY, [],
              'Gravitational acceleration used by the controller, m/s^2, base frame (3 values). '
              'Default []: the model\'s.', validate=_gravity_check),
    ParamSpec('reference_acceleration', Type.STRING, DEFAULTS['reference_acceleration'],
              'qdd_d for computed_torque: differentiate (backward difference of consecutive velocity '
              'setpoints over their header stamps) or zero.', validate=one_of(*REFERENCE_MODES)),
    ParamSpec('state_timeout', Type.DOUBLE, DEFAULTS['state_timeout'],
              'Seconds (node clock) without an accepted joint_states after which the controller publishes '
              'zero effort once and stops commanding until fresh data; 0 = off.', validate=_TIMEOUT),
    ParamSpec('setpoint_timeout', Type.DOUBLE, DEFAULTS['setpoint_timeout'],
              'Seconds (node clock) after which the last setpoint (also pose_setpoint, twist_setpoint) is '
              'stale: the controller then holds the position measured at that moment (a stale twist is '
              'zero); 0 = a setpoint holds until replaced.', validate=_TIMEOUT),
    ParamSpec('setpoint_hold_ahead', Type.DOUBLE, DEFAULTS['setpoint_hold_ahead'],
              'Seconds: a setpoint stamped ahead of the latest joint_states stamp by at most this much is '
              'held and comes in force at the first state whose stamp reaches it (a plan streamed ahead, '
              'e.g. the lock-step relay); others are in force at once. 0 = every setpoint at once.',
              validate=_TIMEOUT),
    ParamSpec('wrench_timeout', Type.DOUBLE, DEFAULTS['wrench_timeout'],
              'Seconds (node clock) after which the last wrench is dropped; 0 = it holds until replaced.',
              validate=_TIMEOUT),
    ParamSpec('cartesian_stiffness', Type.DOUBLE_ARRAY, DEFAULTS['cartesian_stiffness'],
              'cartesian_impedance: Kx, 6 values > 0 along/about the base axes x, y, z: N/m x3, N m/rad x3.',
              validate=_stiffness_check),
    ParamSpec('cartesian_damping_ratio', Type.DOUBLE, DEFAULTS['cartesian_damping_ratio'],
              'cartesian_impedance: damping ratio zeta of Dx = 2 zeta (Lambda # Kx), Lambda the task-space '
              'inertia (every task-space mode gets zeta).', validate=in_range(0.0, 100.0, lo_open=True)),
    ParamSpec('nullspace_stiffness', Type.DOUBLE, DEFAULTS['nullspace_stiffness'],
              'cartesian_impedance: N m/rad of the joint PD toward the posture (the joint setpoint, else '
              'the first measured configuration), projected into the null space of the task.',
              validate=in_range(0.0, 1e6, 'N m/rad')),
    ParamSpec('manipulability_threshold', Type.DOUBLE, 0.01,
              'cartesian_impedance: diagnostics WARN when the manipulability sqrt(det(J J^T)) of a command '
              'in the last period was below this.', validate=in_range(0.0, 1000.0)),
    ParamSpec('rate_hz', Type.DOUBLE, 0.0,
              'Also publish the command on a timer at this rate (node clock), from the latest state; '
              '0 = only in the joint_states callback.', read_only=True,
              validate=Range(0.001, 10000.0, 'Hz', off=True)),
    ParamSpec('publish_terms', Type.BOOL, True,
              'Publish controller_terms (the terms of each command) next to controller_state.'),
    ParamSpec('singularity_threshold', Type.DOUBLE, 0.01,
              'Diagnostics WARN when the smallest singular value of the tool Jacobian (task rows: 6 for '
              '>= 6 joints, else the 3 linear rows) is below this (m/rad).', validate=in_range(0.0, 1000.0)),
    ParamSpec('diagnostics_period', Type.DOUBLE, 1.0,
              'Seconds (steady clock) between /diagnostics messages.', read_only=True,
              validate=seconds(0.001, MAX_SECONDS)),
    decoder_spec('state_decoder', 'joint_states'),
    ParamSpec('state_qos_reliability', Type.STRING, 'reliable',
              'QoS reliability of the joint_states subscription: reliable or best_effort.', read_only=True,
              validate=_RELIABILITY),
    ParamSpec('state_qos_depth', Type.INTEGER, 10, 'QoS depth (keep last) of the joint_states subscription.',
              read_only=True, validate=_depth_check),
    ParamSpec('setpoint_qos_reliability', Type.STRING, 'reliable',
              'QoS reliability of the setpoint, wrench, pose_setpoint and twist_setpoint subscriptions: '
              'reliable or best_effort.', read_only=True, validate=_RELIABILITY),
    ParamSpec('setpoint_qos_depth', Type.INTEGER, 10,
              'QoS depth of the setpoint, wrench, pose_setpoint and twist_setpoint subscriptions.',
              read_only=True, validate=_depth_check),
    ParamSpec('command_qos_reliability', Type.STRING, 'reliable',
              'QoS reliability of the effort_commands publisher (reliable also serves best_effort '
              'subscribers).', read_only=True, validate=_RELIABILITY),
    ParamSpec('command_qos_depth', Type.INTEGER, 10, 'QoS depth of the effort_commands publisher.',
              read_only=True, validate=_depth_check),
    ParamSpec('output_qos_depth', Type.INTEGER, 10,
              'QoS depth (reliable, keep last) of the controller_state and controller_terms publishers: '
              'raise it (e.g. 1000) when a recorder must not lose a message under CPU load.',
              read_only=True, validate=_depth_check),
]

TOPICS = [
    f'subscribes {topics.JOINT_STATES} (sensor_msgs/JointState): measured q, qd by joint name',
    f'subscribes {topics.SETPOINT} (sensor_msgs/JointState): q_d; qd_d, feed-forward effort optional',
    f'subscribes {topics.WRENCH} (geometry_msgs/WrenchStamped): wrench the tool exerts, tau += J^T W',
    f'subscribes {topics.POSE_SETPOINT} (geometry_msgs/PoseStamped): tool pose for cartesian_impedance, '
    'frame "" or the base frame (or a frame fixed to it)',
    f'subscribes {topics.TWIST_SETPOINT} (geometry_msgs/TwistStamped): tool twist xd_d for cartesian_impedance, '
    'base axes, linear first; zeros clear it',
    f'subscribes {JOINT_TRAJECTORY} (trajectory_msgs/JointTrajectory): a trajectory, sampled as JTC does '
    '(linear / cubic / quintic splines); it or setpoint, whichever arrived last, is in force',
    'subscribes robot_description (std_msgs/String, transient local) when neither model nor '
    'robot_description is set: waits for it',
    f'publishes {topics.EFFORT_COMMANDS} (std_msgs/Float64MultiArray): tau, order of `joints`',
    f'publishes {topics.CONTROLLER_STATE} (sensor_msgs/JointState): q_d, qd_d, tau; stamp of the answered state '
    '(cartesian_impedance: tau only, position and velocity empty)',
    f'publishes {topics.CONTROLLER_TERMS} (sensor_msgs/JointState): name "<term>/<joint>", effort = term; '
    'then "reference_acceleration/<joint>" = qdd_d (rad/s^2, not a torque)',
    f'publishes {topics.DIAGNOSTICS} (diagnostic_msgs/DiagnosticArray), every diagnostics_period s',
]

DESCRIPTION = """
Torque controller: gravity, pd, pd_gravity or computed_torque in joint space, or
cartesian_impedance in task space (pose_setpoint), with feed-forward torque, a tool wrench
(tau += J^T W) and per-joint saturation. The command is computed in the
joint_states callback: one effort_commands message per accepted joint_states message. Until
the first setpoint the controller holds the first measured position. Bad input is dropped with
a throttled warning and counted in /diagnostics; nothing non-finite is ever published.
"""



def make_help() -> str:
    return help_text(f'{NAME}: robot_dynamics torque controller', DESCRIPTION, SPECS, TOPICS)


def load_controller_model(values):
    """The RobotModel from the ``model`` / ``robot_description`` / ``joints`` / ``tool_frame``
    parameters. Raises ModelLoadError or ParameterError naming the parameter and the problem."""
    return model_from_parameters(
        values, 'no model: set the parameter model (a bundled name such as planar_2r, a DH YAML or URDF '
        'path, or URDF XML) or robot_description (URDF XML)',
        joints=values['joints'], tool_frame=values['tool_frame'] or None)


class _Throttle:
    """At most one log line per key per ``period`` seconds (steady clock), with the number of
    occurrences suppressed in between."""

    def __init__(self, period=1.0):
        self.period = period
        self._last = {}
        self._suppressed = {}

    def __call__(self, key, log, text):
        now = time.monotonic()
        last = self._last.get(key)
        if last is not None and now - last < self.period:
            self._suppressed[key] = self._suppressed.get(key, 0) + 1
            return
        n = self._suppressed.pop(key, 0)
        self._last[key] = now
        log(text + (f' ({n} more since the last report)' if n else ''))


class TorqueController(Node):
    """Subscribes joint_states/setpoint/wrench, publishes effort_commands, controller_state,
    controller_terms and /diagnostics (see the module docstring)."""

    def __init__(self, **node_kwargs):
        super().__init__(NAME, **node_kwargs)
        values = declare(self, SPECS)
        wait_for_robot_description(self, values)     # neither model nor robot_description set
        model = load_controller_model(values)
        self.core = TorqueControllerCore(model, joints=list(values['joints']) or None,
                                         **{k: values[k] for k in SETTINGS})
        self.values = values
        n = self.core.n
        self.n = n
        self._clock = self.get_clock()
        self._throttle = _Throttle(1.0)
        self._log = self.get_logger()

        # the outgoing messages, serialized once and patched per command (SerializedTemplate)
        cmd = Float64MultiArray()
        self._cmd_tpl = SerializedTemplate(cmd, {'data': n}, stamp=False)
        self._cmd_view = self._cmd_tpl.arrays['data']
        st = JointState()
        st.name = list(self.core.joints)
        self._state_tpl = SerializedTemplate(st, {'position': n, 'velocity': n, 'effort': n})
        self._state_views = [self._state_tpl.arrays[f] for f in ('position', 'velocity', 'effort')]
        # cartesian_impedance has no joint reference: position and velocity empty, effort = tau
        st_task = JointState()
        st_task.name = list(self.core.joints)
        self._task_state_tpl = SerializedTemplate(st_task, {'position': 0, 'velocity': 0, 'effort': n})
        self._task_state_view = self._task_state_tpl.arrays['effort']
        tm = JointState()
        tm.name = [f'{t}/{j}' for t in TERMS + (REFERENCE_ACCELERATION,) for j in self.core.joints]
        nt = len(TERMS)
        self._terms_tpl = SerializedTemplate(tm, {'position': 0, 'velocity': 0, 'effort': n * (nt + 1)})
        rows = self._terms_tpl.arrays['effort'].reshape(nt + 1, n)
        self._terms_view, self._qdd_view = rows[:nt], rows[nt]
        self._last_stamp = None
        self._publish_terms = bool(values['publish_terms'])
        self._singular_threshold = float(values['singularity_threshold'])
        self._manip_threshold = float(values['manipulability_threshold'])

        # loop statistics (hot path: one store each)
        self._compute_us = Window()
        self._callback_us = Window()
        self._latency_ms = Window()
        self._period = Period()
        self._window_counters = dict(self.core.counters)
        self._window_saturated = self.core.saturated_count.copy()

        qos_state = topics.qos_profile(values['state_qos_reliability'], values['state_qos_depth'])
        qos_sp = topics.qos_profile(values['setpoint_qos_reliability'], values['setpoint_qos_depth'])
        qos_cmd = topics.qos_profile(values['command_qos_reliability'], values['command_qos_depth'])
        self._pub_cmd = self.create_publisher(Float64MultiArray, topics.EFFORT_COMMANDS, qos_cmd)
        qos_out = topics.qos_profile('reliable', values['output_qos_depth'])
        self._pub_state = self.create_publisher(JointState, topics.CONTROLLER_STATE, qos_out)
        self._pub_terms = self.create_publisher(JointState, topics.CONTROLLER_TERMS, qos_out)
        self._pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, topics.DEFAULT_QOS)
        # joint_states, the hot path: by its byte layout once rclpy has read one (state_decoder)
        self._state_reader = (LayoutDecoder('sensor_msgs/msg/JointState', STATE_FIELDS)
                              if values['state_decoder'] == 'layout' else None)
        # the inputs arrive serialized and are read by rclpy's deserialize_message in a try, so
        # that bytes that are no message of the type are counted and logged (rclpy's own
        # deserializing take would drop them silently); events are served in arrival order
        # (EventsExecutor), so a setpoint that arrived before a state is taken into account by it
        self.create_subscription(JointState, topics.JOINT_STATES, self._on_state_raw, qos_state, raw=True)
        self._sp_sub = self.create_subscription(JointState, topics.SETPOINT, self._on_setpoint_raw, qos_sp,
                                                raw=True)
        self.create_subscription(WrenchStamped, topics.WRENCH, self._on_wrench_raw, qos_sp, raw=True)
        self.create_subscription(PoseStamped, topics.POSE_SETPOINT, self._on_pose_raw, qos_sp, raw=True)
        self.create_subscription(TwistStamped, topics.TWIST_SETPOINT, self._on_twist_raw, qos_sp, raw=True)
        self.create_subscription(JointTrajectory, JOINT_TRAJECTORY, self._on_trajectory_raw, qos_sp, raw=True)

        self._DiagnosticArray, self._DiagnosticStatus, self._KeyValue = DiagnosticArray, DiagnosticStatus, KeyValue
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(float(values['diagnostics_period']), self._on_diagnostics, clock=self._steady)
        self._watchdog = None
        self._make_watchdog()
        rate = float(values['rate_hz'])
        if rate > 0:
            self.create_timer(1.0 / rate, self._on_rate_timer)

        self._table = ParameterTable(self, SPECS, values, cross_check=self._cross_check,
                                     apply=self._apply)
        self._sim_time = bool(self.get_parameter('use_sim_time').value)
        self.add_post_set_parameters_callback(self._on_use_sim_time)
        gains = ('gains from bandwidth and D(q0) at the first measured position'
                 if self.core.gain_info['pending'] else self.core.gains_text())
        self._log.info(
            f'model {model.name!r} ({model.source}), joints {list(self.core.joints)}, law '
            f'{values["control_law"]}, {gains}, effort limits {self.core.law.limits.limit.tolist()}; '
            f'waiting for {self.resolve_topic_name(topics.JOINT_STATES)}')
        # everything allocated so far (model, modules) lives as long as the node: keep it
        # out of the collector's full passes, which would otherwise pause a callback
        gc.collect()
        gc.freeze()

    # --- parameters --------------------------------------------------------------------

    def _cross_check(self, candidate):
        return self.core.check(**{k: candidate[k] for k in SETTINGS})

    def _apply(self, candidate, changed):
        self.core.configure(**{k: candidate[k] for k in SETTINGS})
        self.values = candidate
        self._publish_terms = bool(candidate['publish_terms'])
        self._singular_threshold = float(candidate['singularity_threshold'])
        self._manip_threshold = float(candidate['manipulability_threshold'])
        if 'state_timeout' in changed:
            self._make_watchdog()
        text = 'parameters changed: ' + ', '.join(f'{k}={candidate[k]!r}' for k in changed)
        if set(changed) & {'control_law', 'kp', 'kd', 'bandwidth', 'damping_ratio', 'cartesian_stiffness',
                           'cartesian_damping_ratio', 'nullspace_stiffness'}:
            text += '; ' + self.core.gains_text()
        self._log.info(text)

    def _on_use_sim_time(self, params):
        for p in params:
            if p.name == 'use_sim_time':
                self._sim_time = bool(p.value)

    def _make_watchdog(self):
        if self._watchdog is not None:
            self.destroy_timer(self._watchdog)
            self._watchdog = None
        timeout = self.core.state_timeout_ns * 1e-9
        if timeout > 0:
            self._watchdog = self.create_timer(min(max(timeout / 4, 0.01), 0.25), self._on_watchdog)

    # --- callbacks (hot path first) ------------------------------------------------------

    def _read(self, buf, msg_type, topic):
        """The message of ``msg_type`` in ``buf``, or None (counted, logged) if it is none."""
        try:
            return deserialize_message(buf, msg_type)
        except Exception as exc:      # not CDR of this type at all
            self._malformed(topic, msg_type.__name__, exc)
            return None

    def _on_state_raw(self, buf):
        reader = self._state_reader
        if reader is not None:
            try:
                f = reader.take(buf)
            except UnreadableMessage as exc:
                self._malformed('joint_states', 'JointState', exc)
                return
            self._state(f['name'], f['position'], f['velocity'], f['effort'], f['header.stamp.sec'],
                        f['header.stamp.nanosec'])
            return
        msg = self._read(buf, JointState, 'joint_states')
        if msg is not None:
            self._on_state(msg)

    def _on_state(self, msg):
        stamp = msg.header.stamp
        self._state(msg.name, msg.position, msg.velocity, msg.effort, stamp.sec, stamp.nanosec)

    def _state(self, names, position, velocity, effort, sec, nsec):
        # the hot path: check, compute, publish effort_commands; everything else after
        t0 = time.perf_counter_ns()
        # the node clock: /clock with use_sim_time, else the system clock (= time.time_ns)
        now = self._clock.now().nanoseconds if self._sim_time else time.time_ns()
        try:
            out = self.core.on_state(names, position, velocity, effort, now, sec * 1_000_000_000 + nsec)
        except InputRejected as exc:
            self._reject('joint_states', exc)
            return
        self._cmd_view[:] = out.effort
        t1 = time.perf_counter_ns()
        self._cmd_tpl.publish(self._pub_cmd)
        t2 = time.perf_counter_ns()
        stamp = (sec, nsec)
        self._publish_side(out, stamp)
        self._last_stamp = stamp
        self._period.tick(t0)
        self._compute_us.add((t1 - t0) * 1e-3)
        self._latency_ms.add((now + (t2 - t0) - sec * 1_000_000_000 - nsec) * 1e-6)
        self._callback_us.add((time.perf_counter_ns() - t0) * 1e-3)
        if out.event is not None:
            self._log.info(out.event)

    def _publish_state(self, sec, nsec, q_d, qd_d, effort):
        """controller_state: q_d, q̇_d, τ; under cartesian_impedance, τ only (no joint reference)."""
        if self.core.law.name == CartesianImpedance.name:
            tpl = self._task_state_tpl
            self._task_state_view[:] = effort
        else:
            tpl = self._state_tpl
            pv, vv, ev = self._state_views
            pv[:] = q_d
            vv[:] = qd_d
            ev[:] = effort
        tpl.set_stamp(sec, nsec)
        tpl.publish(self._pub_state)

    def _publish_side(self, out, stamp):
        sec, nsec = stamp
        self._publish_state(sec, nsec, out.q_d, out.qd_d, out.effort)
        if self._publish_terms:
            terms = out.terms
            if not math.isfinite(sum(terms.ravel().tolist())):     # never a non-finite number out
                self._throttle(('controller_terms', 'not_finite'), self._log.error,
                               'controller_terms: a term is not finite: not published')
                return
            tpl = self._terms_tpl
            tpl.set_stamp(sec, nsec)
            self._terms_view[:] = terms
            self._qdd_view[:] = out.qdd_d
            tpl.publish(self._pub_terms)

    def _on_rate_timer(self):
        out = self.core.recompute()
        if out is None:
            return
        self._cmd_view[:] = out.effort
        self._cmd_tpl.publish(self._pub_cmd)
        self._publish_side(out, self._last_stamp)

    def _malformed(self, topic, type_name, exc):
        self.core.count_malformed(topic)
        self._throttle((topic, 'malformed'), self._log.warning,
                       f'{topic}: not a readable {type_name} ({clip(str(exc), 300)}): message dropped')

    def _on_setpoint_raw(self, buf):
        msg = self._read(buf, JointState, 'setpoint')
        if msg is not None:
            self._on_setpoint(msg)

    def _on_setpoint(self, msg):
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        self._setpoint_in(msg.name, msg.position, msg.velocity, msg.effort, stamp)

    def _setpoint_in(self, names, position, velocity, effort, stamp):
        now = self._clock.now().nanoseconds
        was = self.core.mode
        try:
            clamped = self.core.on_setpoint(names, position, velocity, effort, stamp, now)
        except InputRejected as exc:
            self._reject('setpoint', exc)
            return
        if clamped:
            mj = self.core.model.joint_names
            limits = ', '.join(f'{j} to [{self.core.lower[mj.index(j)]:g}, {self.core.upper[mj.index(j)]:g}]'
                               for j in clamped)
            self._throttle(('setpoint', 'clamped'), self._log.warning,
                           clip(f'setpoint: position of {quote_names(clamped)} outside the joint limits: '
                                f'clamped ({limits})'))
        if was == HOLDING and self.core.mode == TRACKING:
            self._log.info('setpoint received: tracking it')

    def _on_wrench_raw(self, buf):
        msg = self._read(buf, WrenchStamped, 'wrench')
        if msg is not None:
            self._on_wrench(msg)

    def _on_wrench(self, msg):
        w = msg.wrench
        self._wrench_in(msg.header.frame_id,
                        (w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z))

    def _wrench_in(self, frame_id, values):
        try:
            self.core.on_wrench(frame_id, values, self._clock.now().nanoseconds)
        except InputRejected as exc:
            self._reject('wrench', exc)

    def _on_pose_raw(self, buf):
        msg = self._read(buf, PoseStamped, 'pose_setpoint')
        if msg is None:
            return
        p, o = msg.pose.position, msg.pose.orientation
        try:
            note = self.core.on_pose(msg.header.frame_id, (p.x, p.y, p.z), (o.x, o.y, o.z, o.w),
                                     self._clock.now().nanoseconds)
        except InputRejected as exc:
            self._reject('pose_setpoint', exc)
            return
        if note is not None:
            self._throttle(('pose_setpoint', 'normalised'), self._log.warning, f'pose_setpoint: {note}')
        if self.core.counters['pose_setpoint.accepted'] == 1:
            law = self.core.law.name
            self._log.info('pose_setpoint received: tracking it' if law == CartesianImpedance.name else
                           f'pose_setpoint received: kept, but control_law is {law} (it is tracked with '
                           'cartesian_impedance)')

    def _on_twist_raw(self, buf):
        msg = self._read(buf, TwistStamped, 'twist_setpoint')
        if msg is None:
            return
        v, w = msg.twist.linear, msg.twist.angular
        try:
            self.core.on_twist(msg.header.frame_id, (v.x, v.y, v.z, w.x, w.y, w.z), self._clock.now().nanoseconds)
        except InputRejected as exc:
            self._reject('twist_setpoint', exc)

    def _on_trajectory_raw(self, buf):
        msg = self._read(buf, JointTrajectory, 'joint_trajectory')
        if msg is not None:
            self._on_trajectory(msg)

    def _on_trajectory(self, msg):
        points = [(p.positions, p.velocities, p.accelerations,
                   p.time_from_start.sec * 1_000_000_000 + p.time_from_start.nanosec) for p in msg.points]
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        try:
            text = self.core.on_trajectory(msg.joint_names, points, stamp, self._clock.now().nanoseconds)
        except InputRejected as exc:
            self._throttle(('joint_trajectory', exc.cause), self._log.warning,
                           clip(f'joint_trajectory: {exc}') + ': the current motion goes on')
            return
        self._log.info(f'joint_trajectory: {text}')

    def _on_watchdog(self):
        if self.core.watchdog(self._clock.now().nanoseconds):
            timeout = self.core.state_timeout_ns * 1e-9
            self._log.error(f'joint_states stale: none accepted for {timeout:g} s (state_timeout): '
                            'published zero effort once, commanding stopped until fresh joint_states')
            out = self.core.zero_output()
            self._cmd_view[:] = 0.0
            self._cmd_tpl.publish(self._pub_cmd)
            sec, nsec = divmod(self._clock.now().nanoseconds, 1_000_000_000)
            self._publish_state(sec, nsec, out.q_d, 0.0, 0.0)

    def _reject(self, topic, exc):
        self._throttle((topic, exc.cause), self._log.warning,
                       clip(f'{topic}: {exc}') + ': message dropped')

    # --- diagnostics (off the hot path) ----------------------------------------------------

    def _on_diagnostics(self):
        self._pub_diag.publish(self.diagnostics())

    def diagnostics(self):
        DS, KV = self._DiagnosticStatus, self._KeyValue
        core = self.core
        fq = self.get_fully_qualified_name()
        hw = core.model.name
        counters = core.counters
        delta = {k: v - self._window_counters.get(k, 0) for k, v in counters.items()}
        self._window_counters = dict(counters)
        commands = delta['commands']
        sat_window = core.saturated_count - self._window_saturated
        self._window_saturated = core.saturated_count.copy()
        share_w = (sat_window / commands)[core.out_index] if commands else np.zeros(self.n)
        share_t = core.saturated_share_total

        def kv(key, value):
            return KV(key=key, value=value if isinstance(value, str) else _num(value))

        # control loop
        loop = []
        loop.append(kv('mode', core.mode))
        loop.append(kv('reference_source', core.reference_source))
        loop.append(kv('control_law', core.settings['control_law']))
        loop.append(kv('kp', ', '.join(_num(x) for x in core.law.gains.kp[core.out_index])))
        loop.append(kv('kd', ', '.join(_num(x) for x in core.law.gains.kd[core.out_index])))
        loop.append(kv('commands', counters['commands']))
        loop.append(kv('commands_in_window', commands))
        for label, w, unit in (('compute_time', self._compute_us, 'us'),
                               ('callback_time', self._callback_us, 'us'),
                               ('latency_stamp_to_publish', self._latency_ms, 'ms')):
            s = w.summary()
            for stat in ('median', 'p99', 'max'):
                loop.append(kv(f'{label}_{stat}_{unit}', s[stat] if s else math.nan))
        p = self._period.summary()
        loop.append(kv('state_period_mean_ms', p['mean'] * 1e3 if p else math.nan))
        loop.append(kv('state_rate_hz', 1.0 / p['mean'] if p and p['mean'] > 0 else math.nan))
        loop.append(kv('state_jitter_std_ms', p['std'] * 1e3 if p else math.nan))
        loop.append(kv('state_period_max_ms', p['max'] * 1e3 if p else math.nan))
        for j, name in enumerate(core.joints):
            loop.append(kv(f'saturation_share/{name}', float(share_w[j])))
        for j, name in enumerate(core.joints):
            loop.append(kv(f'saturation_share_total/{name}', float(share_t[j])))
        if core.mode == STOPPED:
            level, message = DS.ERROR, 'joint_states stale: commanding stopped'
        elif core.mode == WAITING:
            level, message = DS.WARN, 'no joint_states received yet'
        elif commands and share_w.max() > 0:
            worst = core.joints[int(np.argmax(share_w))]
            level, message = DS.WARN, f'{core.mode}; saturating (worst {worst}: {share_w.max():.0%} of commands)'
        else:
            level, message = DS.OK, core.mode
        if core.law.name == CartesianImpedance.name:
            loop.append(kv('pose_source', core.pose_source))
            if level == DS.OK:
                message += ('; cartesian_impedance tracks the pose_setpoint' if core.pose_source == 'pose_setpoint'
                            else '; cartesian_impedance holds the tool pose at the joint reference')
        s_loop = DS(level=level, name=f'{fq}: control loop', message=message, hardware_id=hw, values=loop)

        # inputs
        inputs = [kv(k, v) for k, v in counters.items()]
        ignored = core.ignored_joints
        inputs.append(kv('ignored_joint_names', clip(','.join(ignored[:20]), 400)
                         + (f',... ({len(ignored)} names)' if len(ignored) > 20 else '')))
        rejected = {k: v for k, v in delta.items() if '.rejected.' in k and v}
        clamped = delta['setpoint.clamped']
        if rejected or clamped:
            parts = [f'{k} +{v}' for k, v in rejected.items()] + ([f'setpoint.clamped +{clamped}'] if clamped else [])
            level, message = DS.WARN, 'bad input in the last period: ' + ', '.join(parts)
        else:
            level, message = DS.OK, (f'{delta["joint_states.accepted"]} joint_states, '
                                     f'{delta["setpoint.accepted"]} setpoints accepted in the last period')
        s_in = DS(level=level, name=f'{fq}: inputs', message=message, hardware_id=hw, values=inputs)

        # kinematics at the latest measured position
        kin = []
        sv = None
        if core.state is not None:
            try:
                sv = core.model.singular_values(core.state.q)
            except ValueError as exc:      # never raise from a timer: it would end the node
                level, message = DS.ERROR, clip(f'cannot evaluate the Jacobian: {exc}', 300)
        if sv is not None:
            smin = float(sv[-1]) if len(sv) else 0.0
            manip = float(np.prod(sv))
            kin += [kv('manipulability', manip), kv('smallest_singular_value', smin),
                    kv('singularity_threshold', self._singular_threshold), kv('tool_frame', core.model.tool_frame)]
            if smin < self._singular_threshold:
                level, message = DS.WARN, (f'near a singularity: smallest singular value {smin:.3g} < '
                                           f'{self._singular_threshold:g}')
            else:
                level, message = DS.OK, f'smallest singular value {smin:.3g}'
        elif core.state is None:
            level, message = DS.STALE, 'no joint_states yet'
        if core.law.name == CartesianImpedance.name:
            w_min = core.take_manipulability_min()
            kin += [kv('manipulability_min_in_window', w_min),
                    kv('manipulability_threshold', self._manip_threshold)]
            if w_min < self._manip_threshold and level != DS.ERROR:
                level, message = DS.WARN, (f'cartesian_impedance near a singularity: manipulability {w_min:.3g} < '
                                           f'manipulability_threshold {self._manip_threshold:g} in the last '
                                           'period')
        s_kin = DS(level=level, name=f'{fq}: kinematics', message=message, hardware_id=hw, values=kin)

        arr = self._DiagnosticArray()
        arr.header.stamp = self._clock.now().to_msg()
        arr.status = [s_loop, s_in, s_kin]
        return arr


def make_node(**node_kwargs):
    """The node; ``node_kwargs`` go to ``rclpy.node.Node`` (e.g. ``context=``,
    ``parameter_overrides=`` to run it in-process)."""
    return TorqueController(**node_kwargs)



def _num(x) -> str:
    if isinstance(x, (int, np.integer)) and not isinstance(x, bool):
        return str(int(x))
    x = float(x)
    return 'nan' if math.isnan(x) else f'{x:.6g}'


def main(argv=None) -> int:
    from robot_dynamics.ros.node_main import run_node
    return run_node(make_node, argv, make_help, NAME)


if __name__ == '__main__':
    sys.exit(main())
