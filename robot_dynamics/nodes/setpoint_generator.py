"""The `setpoint_generator` node: plays a trajectory as a stream of setpoints.

Publishes ``setpoint`` (sensor_msgs/JointState: name, position q_d, velocity q̇_d, stamped with
the time the trajectory was sampled) at ``rate_hz`` on the node's clock, and once, at the first
tick, the whole plan as trajectory_msgs/JointTrajectory on ``trajectory`` (transient-local, so a
tool that joins later still gets it; header.stamp = the time of the trajectory's t = 0; each point
with positions, velocities, accelerations and time_from_start).

The trajectory comes from a YAML file (``trajectory_file``: segments of hold, step, sine,
trapezoid and quintic moves; format in ``robot_dynamics.trajectory.plan``) or from the flat
parameters (``trajectory_type``, ``start``, ``waypoints``, ``times``...). It is checked against the
joint limits of ``model``/``robot_description`` (if given) and of the file's ``limits:`` before
anything is published: a waypoint outside the limits stops the node with a message naming the
waypoint and the joint (exit status 1).

With ``use_sim_time:=true`` the timer runs on ``/clock`` (e.g. the simulated plant in lockstep):
nothing is published until the clock starts, and t = 0 is the first tick after that.

Lock-step relay (``relay_states_from``): a setpoint stream on a timer is not part of the
lock-step handshake, so when the loop outruns the generator (CPU contention) the controller
answers states with setpoints several steps old, irregularly. In relay mode the generator sits
between the plant and the controller instead: the plant's ``joint_states`` is remapped onto
``relay_states_from``; for each state k (stamp t_k) the generator republishes it unchanged on
``joint_states`` and then publishes the setpoint for t_k + ``relay_step``, i.e. for state k + 1,
which therefore reaches the controller a whole loop iteration before the state it belongs to
(the controller holds a setpoint stamped ahead until its state: ``setpoint_hold_ahead``).
Every state is answered with the reference sampled at its own stamp (t = 0 is the first state's
stamp), deterministically; the timer and ``rate_hz`` are not used.
"""
from __future__ import annotations

import math
import struct
import sys

import numpy as np
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from robot_dynamics.ros import topics
from robot_dynamics.ros.node_main import run_node
from robot_dynamics.ros.params import (
    MAX_SECONDS,
    ParameterError,
    ParameterTable,
    ParamSpec,
    Range,
    Type,
    declare,
    depth,
    finite_list,
    help_text,
    model_specs,
    one_of,
    seconds,
)
from robot_dynamics.trajectory import (
    FLAT_TYPES,
    TrajectoryError,
    build_trajectory,
    load_trajectory,
    spec_from_parameters,
)

NAME = 'setpoint_generator'

SPECS = [
    *model_specs('The robot model whose joint limits the trajectory must respect',
                 "joint names of the setpoint, in order; empty: the trajectory file's `joints`, else the "
                 "model's joints",
                 "no model (limits from the trajectory file's `limits:` only)"),
    ParamSpec('trajectory_file', Type.STRING, '',
              'YAML trajectory (segments: hold, step, sine, trapezoid, quintic, fourier); empty: use the '
              'flat parameters trajectory_type, start, waypoints, times, ...', read_only=True),
    ParamSpec('trajectory_type', Type.STRING, 'hold',
              f'flat form: one of {", ".join(FLAT_TYPES)}', read_only=True,
              validate=one_of(*FLAT_TYPES, 'trapezoidal')),
    ParamSpec('start', Type.DOUBLE_ARRAY, [],
              'flat form: waypoint 0, rad (m), one per joint; empty: all zero', read_only=True,
              validate=finite_list()),
    ParamSpec('waypoints', Type.DOUBLE_ARRAY, [],
              'flat form: the waypoints row after row (n values each), rad (m)', read_only=True,
              validate=finite_list()),
    ParamSpec('times', Type.DOUBLE_ARRAY, [],
              'flat form: arrival time of each waypoint (step: time of each jump), s since t = 0; '
              'empty: as fast as max_velocity/max_acceleration allow', read_only=True,
              validate=finite_list(min_value=0.0)),
    ParamSpec('max_velocity', Type.DOUBLE_ARRAY, [],
              'flat form: rad/s per joint (one value: all); empty: the joint velocity limits',
              read_only=True, validate=finite_list(min_value=0.0)),
    ParamSpec('max_acceleration', Type.DOUBLE_ARRAY, [],
              'flat form: rad/s^2 per joint (one value: all)', read_only=True,
              validate=finite_list(min_value=0.0)),
    ParamSpec('amplitude', Type.DOUBLE_ARRAY, [], 'flat form, sine: rad per joint (one value: all)',
              read_only=True, validate=finite_list()),
    ParamSpec('frequency', Type.DOUBLE_ARRAY, [], 'flat form, sine: Hz per joint (one value: all)',
              read_only=True, validate=finite_list(min_value=0.0)),
    ParamSpec('phase', Type.DOUBLE_ARRAY, [], 'flat form, sine: rad per joint (one value: all)',
              read_only=True, validate=finite_list()),
    ParamSpec('duration', Type.DOUBLE, 0.0,
              'flat form: s; hold and sine: their length; step and moves: rest after the last waypoint',
              read_only=True, validate=seconds()),
    ParamSpec('rate_hz', Type.DOUBLE, 100.0, 'setpoint publishing rate on the node clock, Hz',
              read_only=True, validate=Range(0.001, 10000.0, 'Hz')),
    ParamSpec('start_delay', Type.DOUBLE, 0.0,
              's on the node clock between the first tick and t = 0 (rests at the start meanwhile)',
              read_only=True, validate=seconds()),
    ParamSpec('loop', Type.BOOL, False,
              'play the trajectory again and again (its end must equal its start)', read_only=True),
    ParamSpec('relay_states_from', Type.STRING, '',
              'lock-step relay: take the measured states from this topic, republish each on '
              'joint_states and then publish the setpoint for the next state (see the description); '
              'empty: publish on the timer', read_only=True),
    ParamSpec('relay_step', Type.DOUBLE, 0.001,
              'relay mode: s between consecutive states (the plant dt times its publish interval); the '
              'setpoint sent after state k is for t_k + relay_step', read_only=True,
              validate=seconds(1e-6, 1000.0)),
    ParamSpec('plan_period', Type.DOUBLE, 0.01,
              's between the points of the JointTrajectory published on `trajectory` (segment '
              'boundaries are always included)', read_only=True, validate=seconds(1e-4, MAX_SECONDS)),
    ParamSpec('trajectory_to', Type.STRING, '',
              'planner mode: publish the plan once, as trajectory_msgs/JointTrajectory stamped with its '
              't = 0, on this topic (e.g. /torque_controller/joint_trajectory) as soon as a subscriber '
              'is there, instead of streaming setpoints; empty: stream setpoints', read_only=True),
    ParamSpec('qos_reliability', Type.STRING, 'reliable', 'setpoint QoS: reliable | best_effort',
              read_only=True, validate=one_of('reliable', 'best_effort')),
    ParamSpec('qos_depth', Type.INTEGER, 10, 'setpoint QoS history depth', read_only=True, validate=depth()),
]

TOPICS = [
    f'{topics.SETPOINT} (out, sensor_msgs/JointState): position and velocity, stamped, at rate_hz',
    f'{topics.TRAJECTORY} (out, trajectory_msgs/JointTrajectory, transient_local): the whole plan, once',
    '<trajectory_to> (out, trajectory_msgs/JointTrajectory, reliable, volatile): the plan, once, in '
    'planner mode (no setpoints then)',
    f'<relay_states_from> (in, sensor_msgs/JointState) and {topics.JOINT_STATES} (out, the same bytes): '
    'relay mode only',
]

# the plan topic: late joiners get the last message
PLAN_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


_STAMP = struct.Struct('<iI')
_STAMP_BE = struct.Struct('>iI')
_MAX_STAMP_NS = 2**31 * 1_000_000_000      # builtin_interfaces/Time.sec is an int32


def _stamp(msg_time, nanoseconds: int):
    msg_time.sec, msg_time.nanosec = divmod(int(nanoseconds), 1_000_000_000)


def _duration(msg_dur, seconds: float):
    ns = int(round(seconds * 1e9))
    msg_dur.sec, msg_dur.nanosec = divmod(ns, 1_000_000_000)


def load_plan(values: dict):
    """The :class:`~robot_dynamics.trajectory.Trajectory` the parameters describe (no ROS needed:
    also used by the demo and the tests). Raises TrajectoryError / ModelLoadError."""
    model = None
    source = values.get('model') or values.get('robot_description')
    if source:
        from robot_dynamics import load_model
        model = load_model(source)
    joints = list(values.get('joints') or []) or None
    if values.get('trajectory_file'):
        traj = load_trajectory(values['trajectory_file'], joint_names=joints, model=model)
    else:
        names = joints or (list(model.joint_names) if model is not None else None)
        if not names:
            raise TrajectoryError('parameters: set `joints` (or `model`) so the setpoint has joint names')
        traj = build_trajectory(spec_from_parameters(values, names), joint_names=names, model=model,
                                source='parameters')
    if values.get('loop') and not np.allclose(traj.start, traj.end, atol=1e-9):
        raise TrajectoryError(f'{traj.source}: loop is set but the trajectory ends at {traj.end.tolist()}, '
                              f'not at its start {traj.start.tolist()}: end it where it starts')
    return traj


class SetpointGenerator(Node):
    """Samples the trajectory on a timer and publishes it; see the module docstring."""

    def __init__(self, **kwargs):
        super().__init__(NAME, **kwargs)
        self.values = declare(self, SPECS)
        self.table = ParameterTable(self, SPECS, self.values)
        self.trajectory = load_plan(self.values)
        v = self.values
        self._names = list(self.trajectory.joint_names)
        self._period = 1.0 / v['rate_hz']
        self._delay = v['start_delay']
        self._loop = v['loop']
        self._t0_ns = None          # node-clock time of the first tick
        self._finished = False
        self.ticks = 0
        self.pub = self.create_publisher(JointState, topics.SETPOINT,
                                         topics.qos_profile(v['qos_reliability'], v['qos_depth']))
        self.plan_pub = self.create_publisher(JointTrajectory, topics.TRAJECTORY, PLAN_QOS)
        self._msg = JointState()
        self._msg.name = self._names
        self.relayed = 0
        self.relay_dropped = 0
        self._target = None
        if v['trajectory_to']:
            if v['relay_states_from'] or v['loop']:
                raise ParameterError('parameter trajectory_to (publish the plan once) cannot be combined '
                                     'with relay_states_from or loop: set only one of them')
            self._target = self.create_publisher(JointTrajectory, v['trajectory_to'], 10)
        if v['relay_states_from']:
            self._step_ns = int(round(v['relay_step'] * 1e9))
            qos = topics.qos_profile(v['qos_reliability'], v['qos_depth'])
            self.relay_pub = self.create_publisher(JointState, topics.JOINT_STATES, qos)
            self.create_subscription(JointState, v['relay_states_from'], self._on_state, qos, raw=True)
            self.timer = None
            how = (f'relaying {self.resolve_topic_name(v["relay_states_from"])} -> '
                   f'{self.resolve_topic_name(topics.JOINT_STATES)}, each followed by the setpoint of the next '
                   f'state (t + {v["relay_step"]:g} s)')
        else:
            self.timer = self.create_timer(self._period, self._tick)
            sim = self.get_parameter('use_sim_time').value
            how = f'{v["rate_hz"]:g} Hz on the {"/clock (sim)" if sim else "system"} clock'
            if self._target is not None:
                how = (f'planner mode: the plan once on {self._target.topic_name} when it has a subscriber '
                       f'(checked at {v["rate_hz"]:g} Hz on the {"/clock (sim)" if sim else "system"} clock)')
        self.get_logger().info(
            f'{len(self.trajectory.segments)} segments, {self.trajectory.duration:.3f} s, joints '
            f'{", ".join(self._names)}; {how}{", looping" if self._loop else ""}\n{self.trajectory.table()}')

    # t = 0 of the trajectory on the node clock, ns
    @property
    def origin_ns(self):
        return None if self._t0_ns is None else self._t0_ns + int(round(self._delay * 1e9))

    def _tick(self):
        now = self.get_clock().now().nanoseconds
        if now == 0:          # sim time, and /clock has not started yet
            return
        if self._target is not None:          # planner mode: the plan once, no setpoints
            if self._target.get_subscription_count() == 0:
                return
            self._t0_ns = now
            self._publish_plan()
            self.timer.cancel()
            self.get_logger().info(f'plan published on {self._target.topic_name}, t = 0 at '
                                   f'{self.origin_ns * 1e-9:.9g} s (node clock)')
            return
        if self._t0_ns is None:
            self._t0_ns = now
            self._publish_plan()
        self._publish_setpoint(now)

    def _publish_setpoint(self, stamp_ns):
        """The trajectory at node-clock time ``stamp_ns``, stamped with it."""
        t = (stamp_ns - self.origin_ns) * 1e-9
        if self._loop and t > 0:
            t = math.fmod(t, self.trajectory.duration) if self.trajectory.duration > 0 else 0.0
        q, qd, _ = self.trajectory.sample(t)
        msg = self._msg
        _stamp(msg.header.stamp, stamp_ns)
        msg.position = q.tolist()
        msg.velocity = qd.tolist()
        self.pub.publish(msg)
        self.ticks += 1
        if not self._loop and not self._finished and t >= self.trajectory.duration:
            self._finished = True
            self.get_logger().info(f'trajectory finished at t = {t:.3f} s; holding its last position')

    def _on_state(self, data: bytes):
        """Relay mode: republish state k, then send the setpoint for state k + 1. Bytes that
        are no CDR message, and stamps before 0 or so late that the next setpoint's stamp
        would not fit a ROS time, are dropped (counted in ``relay_dropped``, logged)."""
        # CDR: 4-byte encapsulation header (00 01 little endian, 00 00 big endian), then
        # header.stamp (int32 sec, uint32 nanosec)
        if len(data) < 12 or data[0] != 0 or data[1] not in (0, 1):
            self._relay_drop(f'{len(data)} bytes that are no CDR JointState')
            return
        sec, nsec = (_STAMP if data[1] == 1 else _STAMP_BE).unpack_from(data, 4)
        stamp = sec * 1_000_000_000 + nsec
        if not 0 <= stamp < _MAX_STAMP_NS - self._step_ns:
            self._relay_drop(f'stamp {sec} s {nsec} ns outside [0, 2^31 s - relay_step)')
            return
        if self._t0_ns is None:
            self._t0_ns = stamp
            self._publish_plan()
            self._publish_setpoint(stamp)          # the first state's own reference, before it
        self.relay_pub.publish(data)
        self.relayed += 1
        self._publish_setpoint(stamp + self._step_ns)

    def _relay_drop(self, why):
        self.relay_dropped += 1
        self.get_logger().warn(f'{self.values["relay_states_from"]}: {why}: not relayed '
                               f'({self.relay_dropped} dropped so far)', throttle_duration_sec=1.0)

    def _publish_plan(self):
        traj = self.trajectory
        msg = JointTrajectory()
        _stamp(msg.header.stamp, self.origin_ns)
        msg.joint_names = self._names
        times = traj.plan_times(self.values['plan_period'])
        q, qd, qdd = traj.sample_many(times)
        # a step jumps: its point at the jump time carries the new position
        for i, t in enumerate(times):
            p = JointTrajectoryPoint()
            p.positions = q[i].tolist()
            p.velocities = qd[i].tolist()
            p.accelerations = qdd[i].tolist()
            _duration(p.time_from_start, float(t))
            msg.points.append(p)
        self.plan_pub.publish(msg)
        if self._target is not None:
            self._target.publish(msg)


def make_node():
    return SetpointGenerator()


def node_help() -> str:
    return help_text(
        'setpoint_generator: plays a trajectory as stamped setpoints (robot_dynamics)',
        __doc__.split('\n', 2)[2] + '\nTrajectory file example (rad, s):\n'
        '  joints: [shoulder_pan_joint, ...]    # optional with a model\n'
        '  start: [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]\n'
        '  max_velocity: 1.0                      # rad/s, one or per joint\n'
        '  max_acceleration: 3.0                  # rad/s^2\n'
        '  segments:\n'
        '    - {type: hold, duration: 0.5}\n'
        '    - {type: trapezoid, to: [0.5, -1.2, 1.2, -1.5, -1.57, 0.0]}   # fastest within limits\n'
        '    - {type: quintic, to: {shoulder_pan_joint: -0.5}, time: 4.0}  # arrive at t = 4 s\n'
        '    - {type: sine, amplitude: 0.1, frequency: 0.5, duration: 2.0}\n'
        '    - {type: step, to: [...], duration: 1.0}\n',
        SPECS, TOPICS)


def main(argv=None) -> int:
    return run_node(make_node, argv, node_help, NAME)


if __name__ == '__main__':
    sys.exit(main())
