"""The `simulated_plant` node: the robot, simulated, so the control loop runs without hardware.

Subscribes ``effort_commands`` (std_msgs/Float64MultiArray, the order of ``joints``), steps the
:class:`robot_dynamics.sim.Simulator`, publishes ``joint_states`` (sensor_msgs/JointState: name,
position, velocity, effort = the torque actually applied, after the effort limits) stamped in
simulated time (t = steps × dt from 0), ``/clock`` (rosgraph_msgs/Clock, the same time) and
``/diagnostics``. The service ``~/reset`` (std_srvs/Trigger) puts the plant back at its initial
state; simulated time runs on (a clock that jumps back confuses every ``use_sim_time`` node), the
reset taking one step.

Modes (``mode``):

* ``realtime``: a steady wall timer steps every ``dt`` and publishes every
  ``1/(dt·publish_rate)`` steps; the last good command is applied for at most
  ``command_timeout`` wall seconds, then ``on_command_timeout`` acts (brake: the joints are
  held). With ``start_on_first_command`` (default)
  the plant holds still (publishing its state) until the first good command arrives.
* ``lockstep``: publish state k, wait for the command that answers it, step, publish k+1:
  deterministic and as fast as the controller answers. The protocol (startup, republication
  after ``lockstep_timeout``, draining of duplicate answers) is
  :mod:`robot_dynamics.sim.lockstep`. ``command_timeout`` counts simulated time here.

``external_wrench`` (geometry_msgs/WrenchStamped) is the wrench the environment exerts on the
tool frame (``tool_frame``; base axes, moment about its origin): τ_ext = Jᵀ W_ext is added to the
dynamics every step, in both modes, held until replaced; all zeros clear it.

The physics, the checks and the protocol are in :mod:`robot_dynamics.sim` (no rclpy); this
module declares the parameters and wires the topics.
"""
from __future__ import annotations

import sys
import time

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import WrenchStamped
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from robot_dynamics.bounds import EFFORT_BOUND, NON_FINITE, clip, detail, quote_names, verdict
from robot_dynamics.exceptions import JointMismatch
from robot_dynamics.loop_stats import LoopStats
from robot_dynamics.model.poses import base_frames
from robot_dynamics.ros import topics
from robot_dynamics.ros.description import wait_for_robot_description
from robot_dynamics.ros.node_main import run_node
from robot_dynamics.ros.params import (
    MAX_SECONDS,
    ParameterError,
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
from robot_dynamics.ros.raw import LayoutDecoder, SerializedTemplate
from robot_dynamics.sim import DEFAULT_STOP_FREQUENCY, DEFAULT_STOP_TOLERANCE, INTEGRATORS, Simulator
from robot_dynamics.sim.command import ON_TIMEOUT, ON_TIMEOUT_TEXT, TIMED_OUT, CommandInput
from robot_dynamics.sim.lockstep import HALTED, REPUBLISH, WAITING_FOR_PEERS, Advance, LockstepSync

NAME = 'simulated_plant'
MODES = ('realtime', 'lockstep')
MIN_DT, MAX_DT = 1e-5, 0.1


_dt = seconds(MIN_DT, MAX_DT, what='a step in seconds')


def _three_or_empty(value):
    reason = finite_list()(value)
    if reason:
        return reason
    return None if len(value) in (0, 3) else f'must be empty or 3 numbers, got {list(value)}'


SPECS = [
    *model_specs('The plant model (as in torque_controller)',
                 "joint order of effort_commands and joint_states; empty: the model's order. For a URDF, "
                 'joints not listed are locked at zero (e.g. Panda fingers); for a DH model, list every '
                 'joint once', 'the model comes from the robot_description topic (waited for)'),
    ParamSpec('tool_frame', Type.STRING, '',
              "frame external_wrench acts on (and payload_com is given in); empty: the model's tool frame "
              '(the default of torque_controller too)', read_only=True),
    ParamSpec('dt', Type.DOUBLE, 0.001, 'integration step, s (rounded to whole ns); realtime: the timer '
              'period', read_only=True, validate=_dt),
    ParamSpec('integrator', Type.STRING, 'semi_implicit_euler', f'one of {", ".join(INTEGRATORS)}',
              read_only=True, validate=one_of(*INTEGRATORS)),
    ParamSpec('mode', Type.STRING, 'realtime', 'realtime (wall timer) | lockstep (step on each answer)',
              read_only=True, validate=one_of(*MODES)),
    ParamSpec('publish_rate', Type.DOUBLE, 0.0,
              'joint_states rate, Hz, at most 1/dt: every round(1/(dt*rate)) steps; 0: every step '
              '(lockstep: each published state is answered once and its command held for those steps)',
              read_only=True, validate=Range(0.001, 1.0 / MIN_DT, 'Hz', off=True)),
    ParamSpec('initial_positions', Type.DOUBLE_ARRAY, [],
              "rad (m), in joints order; empty: zeros (clamped into the limits). A change applies at "
              'the next reset', validate=finite_list()),
    ParamSpec('initial_velocities', Type.DOUBLE_ARRAY, [],
              'rad/s (m/s), in joints order; empty: zeros. A change applies at the next reset',
              validate=finite_list()),
    ParamSpec('payload_mass', Type.DOUBLE, 0.0,
              'kg, point mass added at payload_com in the tool frame (deliberate model mismatch)',
              read_only=True, validate=in_range(0.0, 1e5, 'kg')),
    ParamSpec('payload_com', Type.DOUBLE_ARRAY, [0.0, 0.0, 0.0], 'm, payload position in the tool frame',
              read_only=True, validate=_three_or_empty),
    ParamSpec('mass_scale', Type.DOUBLE, 1.0,
              'factor on every link mass and inertia (deliberate model mismatch; 1.1 = 10 % heavier)',
              read_only=True, validate=in_range(0.0, 1000.0, lo_open=True)),
    ParamSpec('gravity', Type.DOUBLE_ARRAY, [], "m/s^2 in the base frame; empty: the model's",
              read_only=True, validate=_three_or_empty),
    ParamSpec('command_timeout', Type.DOUBLE, 0.1,
              's a good command keeps being applied (realtime: wall time; lockstep: simulated time); '
              'then on_command_timeout acts, said once', validate=seconds(1e-6, MAX_SECONDS)),
    ParamSpec('on_command_timeout', Type.STRING, 'brake',
              'after command_timeout: brake (joints clamped where they are, at rest; effort = the '
              'holding torque g(q); released by the next good command) | zero_torque (limp: the arm '
              'falls) | hold_last (the last command stays applied: risky, its feedback is stale)',
              validate=one_of(*ON_TIMEOUT)),
    ParamSpec('start_on_first_command', Type.BOOL, True,
              'realtime: hold still (time stopped, state published) until the first good command',
              read_only=True),
    ParamSpec('publish_clock', Type.BOOL, True, 'publish /clock (simulated time) with each joint_states '
              '(while /clock has a subscriber)', read_only=True),
    ParamSpec('lockstep_timeout', Type.DOUBLE, 0.5,
              'lockstep: wall s without an answer before the state is published again; also the quiet '
              'period that ends a drain of duplicate answers', validate=seconds(0.001, MAX_SECONDS)),
    ParamSpec('lockstep_subscribers', Type.INTEGER, 1,
              'lockstep: joint_states subscribers to wait for before the first state (e.g. 2: the '
              'controller and a recorder that must not miss the start)', read_only=True,
              validate=Range(1, 1000)),
    ParamSpec('joint_limits', Type.BOOL, True, 'apply the joint position stops', read_only=True),
    ParamSpec('stop_tolerance', Type.DOUBLE, DEFAULT_STOP_TOLERANCE,
              'rad (m): largest penetration past a position limit', read_only=True,
              validate=in_range(0.0, 10.0, lo_open=True)),
    ParamSpec('stop_frequency', Type.DOUBLE, DEFAULT_STOP_FREQUENCY,
              'rad/s: natural frequency of the critically damped stop spring', read_only=True,
              validate=in_range(0.0, 1e6, 'rad/s', lo_open=True)),
    ParamSpec('velocity_bound', Type.DOUBLE_ARRAY, [],
              'rad/s (m/s) per joint (one value: all) above which the plant faults; empty: '
              'max(10 x velocity limit, 100)', read_only=True, validate=finite_list(min_value=0.0)),
    ParamSpec('qos_reliability', Type.STRING, 'reliable',
              'effort_commands/joint_states QoS: reliable | best_effort (lockstep needs reliable)',
              read_only=True, validate=one_of('reliable', 'best_effort')),
    ParamSpec('qos_depth', Type.INTEGER, 10, 'QoS history depth', read_only=True, validate=depth()),
    decoder_spec('command_decoder', 'effort_commands'),
    ParamSpec('diagnostics_period', Type.DOUBLE, 1.0, '/diagnostics period, wall s', read_only=True,
              validate=seconds(0.001, MAX_SECONDS)),
]

TOPICS = [
    f'{topics.EFFORT_COMMANDS} (in, std_msgs/Float64MultiArray): torque per joint, joints order',
    f'{topics.EXTERNAL_WRENCH} (in, geometry_msgs/WrenchStamped): the wrench the environment exerts on the '
    'tool frame (base axes, or a frame fixed to the base; moment about the tool origin), tau_ext = J^T W; '
    'held until replaced, zeros clear it',
    'robot_description (in, std_msgs/String, transient local): the URDF, waited for when neither model '
    'nor robot_description is set',
    f'{topics.JOINT_STATES} (out, sensor_msgs/JointState): position, velocity, effort = applied torque; '
    'stamp = simulated time',
    f'{topics.CLOCK} (out, rosgraph_msgs/Clock): simulated time (publish_clock)',
    f'{topics.DIAGNOSTICS} (out, diagnostic_msgs/DiagnosticArray): counters, loop statistics, faults',
    '~/reset (service, std_srvs/Trigger): back to the initial state (simulated time runs on)',
]

DESCRIPTION = __doc__.split('\n\n', 1)[1].split('The physics,')[0]


def build_model(values):
    """The plant's RobotModel from the parameters (model mismatch applied) and the index of
    each `joints` entry in the model. Raises RobotDynamicsError naming the problem."""
    joints = list(values['joints'])
    model = model_from_parameters(values, 'set `model` (bundled name or path) or `robot_description` (URDF XML)',
                                  joints=joints, tool_frame=values['tool_frame'] or None)
    gravity = list(values['gravity'])
    if gravity:
        model.gravity = gravity
    if values['mass_scale'] != 1.0 or values['payload_mass'] != 0.0:
        com = list(values['payload_com']) or [0.0, 0.0, 0.0]
        model = model.scaled(values['mass_scale'], values['payload_mass'], com)
    names = list(model.joint_names)
    if not joints:
        return model, list(range(model.dof)), names
    dupes = sorted({j for j in joints if joints.count(j) > 1})
    unknown = [j for j in joints if j not in names]
    missing = [j for j in names if j not in joints]
    if dupes or unknown or missing:
        parts = []
        if dupes:
            parts.append(f'duplicated: {", ".join(dupes)}')
        if unknown:
            parts.append(f'not in the model: {", ".join(unknown)}')
        if missing:
            parts.append(f'missing: {", ".join(missing)}')
        raise JointMismatch(f'parameter joints {joints} must list every joint of the model {names} once '
                            f'({"; ".join(parts)})')
    return model, [names.index(j) for j in joints], joints


class SimulatedPlant(Node):
    """See the module docstring."""

    def __init__(self, **kwargs):
        super().__init__(NAME, **kwargs)
        self.values = v = declare(self, SPECS)
        wait_for_robot_description(self, v)             # neither model nor robot_description set
        self.model, self.order, self.joint_names = build_model(v)
        n = self.model.dof
        self.n = n
        self.dt_ns = int(round(v['dt'] * 1e9))
        self.lockstep = v['mode'] == 'lockstep'
        if self.lockstep and v['qos_reliability'] != 'reliable':
            raise ParameterError('mode lockstep needs qos_reliability reliable (a lost message would stall '
                                 'or desynchronise the loop)')
        rate_max = 1e9 / self.dt_ns
        if v['publish_rate'] == 0.0:
            v['publish_rate'] = rate_max
        if v['publish_rate'] > rate_max * (1.0 + 1e-9):
            raise ParameterError(f'parameter publish_rate {v["publish_rate"]:g} Hz is above 1/dt = '
                                 f'{rate_max:g} Hz')
        self.steps_per_publish = max(1, int(round(rate_max / v['publish_rate'])))
        bound = list(v['velocity_bound'])
        try:
            self.sim = Simulator(self.model, dt=self.dt_ns * 1e-9, integrator=v['integrator'],
                                 joint_limits=v['joint_limits'], stop_tolerance=v['stop_tolerance'],
                                 stop_frequency=v['stop_frequency'],
                                 velocity_bound=(self._to_model(bound) if len(bound) == n else bound[0])
                                 if bound else None)
            self.sim.set_initial_state(*self._initial_state(v))
        except ValueError as exc:
            raise ParameterError(f'{NAME}: {exc}') from exc
        self.sim.reset()
        self._perm = None if self.order == list(range(n)) else np.asarray(self.order)
        self.commands = CommandInput(n, v['command_timeout'], self.order, v['on_command_timeout'])
        self.sync = LockstepSync(v['lockstep_timeout'])
        self.loop_stats = LoopStats(self.dt_ns * 1e-9)
        self._reset_requested = False
        self._fault_reported = False
        self._held_ticks = 0
        self._started = not v['start_on_first_command'] or self.lockstep
        self._publish_clock = v['publish_clock']
        self._wall_start = time.monotonic()
        self._last_diag = (self._wall_start, 0)
        self.table = ParameterTable(self, SPECS, v, cross_check=self._cross_check, apply=self._apply)

        qos = topics.qos_profile(v['qos_reliability'], v['qos_depth'])
        self.state_pub = self.create_publisher(JointState, topics.JOINT_STATES, qos)
        # /clock and /diagnostics without the default QoS-event handlers: each handler is one more
        # entity the executor walks on every wake-up, i.e. on every lock-step step
        quiet = PublisherEventCallbacks(use_default_callbacks=False)
        self.clock_pub = (self.create_publisher(ClockMsg, topics.CLOCK, 10, event_callbacks=quiet)
                          if self._publish_clock else None)
        self.diag_pub = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, 10, event_callbacks=quiet)
        # /clock goes out only while someone listens (checked every 50 ms in lockstep, every 100
        # steps in realtime): a publication nobody reads still costs ~12 µs a step
        self._clock_listeners = self.clock_pub is not None
        # effort_commands arrive serialized and are read by rclpy's deserialize_message in a try,
        # so that bytes that are no Float64MultiArray are counted as malformed (rclpy's own
        # deserializing take would drop them silently); with command_decoder: layout, bytes of the
        # layout of the last message rclpy read are read at its offsets (LayoutDecoder.take)
        self._command_reader = (LayoutDecoder('std_msgs/msg/Float64MultiArray', ('data',))
                                if v['command_decoder'] == 'layout' else None)
        self.command_sub = self.create_subscription(Float64MultiArray, topics.EFFORT_COMMANDS,
                                                    self._on_command_raw, qos, raw=True)
        self._base_frames = base_frames(self.model)[0]
        self.external_counters = {'received': 0, 'accepted': 0, 'rejected_non_finite': 0,
                                  'rejected_out_of_range': 0, 'rejected_unknown_frame': 0, 'rejected_malformed': 0}
        self.create_subscription(WrenchStamped, topics.EXTERNAL_WRENCH, self._on_external_wrench_raw, qos,
                                 raw=True)
        self.reset_srv = self.create_service(Trigger, '~/reset', self._on_reset)
        # joint_states serialized once, numbers patched per step (SerializedTemplate: rclpy's
        # per-publish serialization of the names is the larger part of a publish)
        state = JointState()
        state.name = list(self.joint_names)
        self._state_tpl = SerializedTemplate(state, {'position': n, 'velocity': n, 'effort': n})
        self._state_views = [self._state_tpl.arrays[f] for f in ('position', 'velocity', 'effort')]
        self._clock_msg = ClockMsg()
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        if self.lockstep:
            self._tick_timer = self.create_timer(min(0.05, v['lockstep_timeout'] / 5.0), self._lockstep_tick,
                                                 clock=steady)
        else:
            self._tick_timer = self.create_timer(self.dt_ns * 1e-9, self._realtime_tick, clock=steady)
        self._diag_timer = self.create_timer(v['diagnostics_period'], self._publish_diagnostics, clock=steady)
        self.get_logger().info(
            f'{self.model.name} ({n} joints: {", ".join(self.joint_names)}), {v["mode"]}, '
            f'{v["integrator"]} at dt = {self.dt_ns * 1e-6:g} ms, joint_states every '
            f'{self.steps_per_publish} step(s)'
            + (f', mass_scale {v["mass_scale"]:g}' if v['mass_scale'] != 1.0 else '')
            + (f', payload {v["payload_mass"]:g} kg' if v['payload_mass'] else '')
            + ('; waiting for a joint_states subscriber and an effort_commands publisher' if self.lockstep
               else ('; holding still until the first command' if not self._started else '')))

    # --- parameters --------------------------------------------------------------------------

    def _to_model(self, values):
        out = np.empty(self.n)
        out[self.order] = np.asarray(values, dtype=float)
        return out

    def _initial_state(self, v):
        q0, qd0 = list(v['initial_positions']), list(v['initial_velocities'])
        for name, a in (('initial_positions', q0), ('initial_velocities', qd0)):
            if a and len(a) != self.n:
                raise ValueError(f'parameter {name}: expected {self.n} values in the order '
                                 f'{self.joint_names}, got {a}')
        return (self._to_model(q0) if q0 else None), (self._to_model(qd0) if qd0 else None)

    def _cross_check(self, candidate):
        try:
            self.sim.checked_initial_state(*self._initial_state(candidate))
        except ValueError as exc:
            return str(exc)
        return None

    def _apply(self, candidate, changed):
        self.values = candidate
        if 'command_timeout' in changed:
            self.commands.timeout = candidate['command_timeout']
        if 'on_command_timeout' in changed:
            self.commands.on_timeout = candidate['on_command_timeout']
        if 'lockstep_timeout' in changed:
            self.sync.timeout = candidate['lockstep_timeout']
        if {'initial_positions', 'initial_velocities'} & set(changed):
            self.sim.set_initial_state(*self._initial_state(candidate))

    # --- publishing ----------------------------------------------------------------------------

    def _publish_state(self):
        sec, nsec = divmod(self.sim.steps * self.dt_ns, 1_000_000_000)
        if self._clock_listeners:
            self._clock_msg.clock = Time(sec=sec, nanosec=nsec)
            self.clock_pub.publish(self._clock_msg)
        x = self.sim.state
        n, p = self.n, self._perm
        tpl = self._state_tpl
        tpl.set_stamp(sec, nsec)
        pv, vv, ev = self._state_views
        if p is None:
            pv[:] = x[:n]
            vv[:] = x[n:]
            ev[:] = self.sim.applied_torque
        else:
            pv[:] = x[:n][p]
            vv[:] = x[n:][p]
            ev[:] = self.sim.applied_torque[p]
        tpl.publish(self.state_pub)

    def _report_commands(self):
        for kind, age in self.commands.events:
            if kind == 'timed_out':
                unit = 'simulated s' if self.lockstep else 's'
                self.get_logger().warn(f'no good effort command for {age:.3g} {unit} (command_timeout '
                                       f'{self.commands.timeout:g}): '
                                       f'{ON_TIMEOUT_TEXT[self.commands.on_timeout]}')
            else:
                self.get_logger().info('effort commands resumed')
        self.commands.events.clear()

    def _step(self, tau) -> bool:
        for _ in range(self.steps_per_publish):
            if not self.sim.step(tau):
                self._report_fault()
                return False
        return True

    def _report_fault(self):
        if not self._fault_reported:
            self._fault_reported = True
            self.get_logger().error(f'plant fault, integration stopped (call ~/reset to restart): '
                                    f'{self.sim.fault}')

    # --- inputs ----------------------------------------------------------------------------------

    def _on_command_raw(self, buf):
        reader = self._command_reader
        try:
            data = reader.take(buf)['data'] if reader is not None else \
                deserialize_message(buf, Float64MultiArray).data
        except Exception as exc:       # not CDR of this type at all
            self._command(None, self.commands.malformed(str(exc) or type(exc).__name__))
            return
        self._command(data)

    def _on_command(self, msg):
        self._command(msg.data)

    def _command(self, data, reason=None):
        now = time.monotonic()
        tau = self.commands.check(data) if reason is None else reason
        if isinstance(tau, str):
            self.get_logger().warn(f'{topics.EFFORT_COMMANDS} rejected: {tau} (joints: '
                                   f'{", ".join(self.joint_names)})', throttle_duration_sec=1.0)
            tau = None
        if self.lockstep:
            action = self.sync.on_answer(tau, now)
            if action is not None:
                self._advance(action)
            return
        if tau is not None:
            self.commands.accept(tau, now)
            self.loop_stats.command_arrived()
            if not self._started:
                self._started = True
                self.get_logger().info('first command: the plant is running')

    def _on_external_wrench_raw(self, buf):
        c = self.external_counters
        c['received'] += 1
        try:
            msg = deserialize_message(buf, WrenchStamped)
        except Exception as exc:       # not CDR of this type at all
            self._external_refused('malformed', f'not a readable WrenchStamped ({clip(str(exc), 300)})')
            return
        f, m = msg.wrench.force, msg.wrench.torque
        w = [f.x, f.y, f.z, m.x, m.y, m.z]
        bad = verdict(w, EFFORT_BOUND)
        if bad is not None:
            what = 'non-finite value(s): ' if bad == NON_FINITE else 'value(s) out of range: '
            self._external_refused(bad, what + detail(bad, ('fx', 'fy', 'fz', 'mx', 'my', 'mz'), wrench=w))
            return
        R = self._base_frames.get(msg.header.frame_id)
        if R is None:
            known = quote_names(sorted(k for k in self._base_frames if k))
            self._external_refused('unknown_frame', f'frame_id {quote_names([msg.header.frame_id])[1:-1]} is not '
                                   f'a frame fixed to the base; use "" (base axes) or one of {known}')
            return
        W = np.asarray(w, dtype=float)
        if R is not True:
            W = np.concatenate([R @ W[:3], R @ W[3:]])
        c['accepted'] += 1
        was = self.sim.external_wrench
        self.sim.set_external_wrench(W)
        if (was is None) != (self.sim.external_wrench is None):
            self.get_logger().info(f'{topics.EXTERNAL_WRENCH}: ' + (
                f'applying {W.tolist()} (N, N m, base axes) on {self.model.tool_frame}'
                if self.sim.external_wrench is not None else 'cleared'))

    def _external_refused(self, cause, text):
        self.external_counters[f'rejected_{cause}'] += 1
        self.get_logger().warn(f'{topics.EXTERNAL_WRENCH} rejected: {text}: message dropped',
                               throttle_duration_sec=1.0)

    def _on_reset(self, request, response):
        if self.lockstep and (self.sim.fault is not None or self.sync.phase in (WAITING_FOR_PEERS, HALTED)):
            # no exchange under way: reset now (and restart the exchange if it had stopped)
            restart = self.sync.phase == HALTED
            self._do_reset()
            if restart:
                self._publish_and_wait()
            response.message = f'reset to the initial state at t = {self.sim.t:.6f} s'
        else:
            self._reset_requested = True
            response.message = ('reset requested: applied at the next step boundary (lockstep: when the '
                                'current state is answered or published again)' if self.lockstep else
                                'reset requested: applied before the next step')
        response.success = True
        return response

    def _do_reset(self):
        self._reset_requested = False
        self._fault_reported = False
        self.sim.reset(keep_time=True)
        self.sim.steps += 1            # the reset takes one step: no two different states share a stamp
        self.commands.clear()
        if not self.lockstep:
            self.loop_stats.restart()
            self._started = not self.values['start_on_first_command']
        self.get_logger().info(f'reset to the initial state at t = {self.sim.t:.6f} s')

    # --- lockstep ---------------------------------------------------------------------------------

    def _publish_and_wait(self):
        self._publish_state()
        self.sync.published(time.monotonic())

    def _advance(self, action: Advance):
        if self._reset_requested:
            self._do_reset()
            self._publish_and_wait()
            return
        if action.command is not None:
            self.commands.accept(action.command, self.sim.t)
        tau = self.commands.torque(self.sim.t)
        if self.commands.events:
            self._report_commands()
        if not self._step(tau):
            self.sync.halt()
            self._publish_state()      # the state it stopped at
            return
        self._publish_and_wait()

    def _refresh_clock_listeners(self):
        if self.clock_pub is not None:
            self._clock_listeners = self.clock_pub.get_subscription_count() > 0

    def _lockstep_tick(self):
        now = time.monotonic()
        self._refresh_clock_listeners()
        if self.sync.phase == WAITING_FOR_PEERS:
            if (self.state_pub.get_subscription_count() >= self.values['lockstep_subscribers']
                    and self.command_sub.get_publisher_count() >= 1):
                self.get_logger().info('lockstep: controller matched, publishing the first state')
                self._publish_and_wait()
            return
        publishers = self.command_sub.get_publisher_count()
        if publishers > 1:
            self.get_logger().warn(f'lockstep: {publishers} publishers on {topics.EFFORT_COMMANDS}: with more '
                                   'than one controller answering, commands cannot be matched to states',
                                   throttle_duration_sec=5.0)
        action = self.sync.on_tick(now)
        if action == REPUBLISH:
            if self._reset_requested:
                self._do_reset()     # a copy of the reset state; the drain keeps old answers out
            self.get_logger().warn(f'lockstep: no answer to the state at t = {self.sim.t:.6f} s within '
                                   f'{self.sync.timeout:g} s, publishing it again', throttle_duration_sec=5.0)
            self._publish_and_wait()
        elif isinstance(action, Advance):
            self._advance(action)

    # --- realtime ---------------------------------------------------------------------------------

    def _realtime_tick(self):
        now = time.monotonic()
        if self._reset_requested:
            self._do_reset()
            self._publish_state()
            return
        if self.sim.fault is not None:
            return
        if not self._started:
            self._held_ticks += 1
            if self._held_ticks % self.steps_per_publish == 0:
                self._publish_state()
            return
        self.loop_stats.tick(now)
        tau = self.commands.torque(now)
        if self.commands.events:
            self._report_commands()
        if not self.sim.step(tau):
            self._report_fault()
            self._publish_state()      # the state it stopped at
            return
        if self.sim.steps % 100 == 0:
            self._refresh_clock_listeners()
        if self.sim.steps % self.steps_per_publish == 0:
            self._publish_state()
            self.loop_stats.state_published()

    # --- diagnostics -------------------------------------------------------------------------------

    def diagnostics(self) -> dict:
        """Everything the plant counts, as one flat dict (also published on /diagnostics)."""
        now = time.monotonic()
        wall0, steps0 = self._last_diag
        self._last_diag = (now, self.sim.steps)
        rtf = (self.sim.steps - steps0) * self.dt_ns * 1e-9 / max(now - wall0, 1e-9)
        d = {'mode': self.values['mode'], 'integrator': self.sim.integrator, 'dt': self.dt_ns * 1e-9,
             'sim_time': self.sim.t, 'steps': self.sim.steps, 'real_time_factor': rtf,
             'running': self._started and self.sim.fault is None,
             'zero_torque': self.commands.status != 'fresh' and self.commands.engaged in ('', 'zero_torque'),
             'on_command_timeout': self.commands.on_timeout, 'timeout_engaged': self.commands.engaged,
             'fault': str(self.sim.fault) if self.sim.fault else ''}
        d.update({f'commands_{k}': c for k, c in self.commands.counters.items()})
        d.update({f'timeouts_{k}': c for k, c in self.commands.engaged_counts.items()})
        d.update(self.sim.counters)
        d.update({f'external_wrench_{k}': c for k, c in self.external_counters.items()})
        ew = self.sim.external_wrench
        d['external_wrench'] = '' if ew is None else ', '.join(f'{x:.6g}' for x in ew)
        if self.lockstep:
            d['lockstep_phase'] = self.sync.phase
            d.update({f'lockstep_{k}': c for k, c in self.sync.counters.items()})
        else:
            d.update({f'loop_{k}': c for k, c in self.loop_stats.summary().items()})
        return d

    def _publish_diagnostics(self):
        d = self.diagnostics()
        status = DiagnosticStatus(name=f'{self.get_fully_qualified_name()}: simulated plant', hardware_id=self.model.name)
        if self.sim.fault is not None:
            status.level, status.message = DiagnosticStatus.ERROR, f'fault: {self.sim.fault}'
        elif self.commands.status == TIMED_OUT:
            status.level, status.message = (DiagnosticStatus.WARN,
                                            f'no command: {ON_TIMEOUT_TEXT[self.commands.engaged]}')
        elif not self._started or (self.lockstep and self.sync.phase == WAITING_FOR_PEERS):
            status.level, status.message = DiagnosticStatus.OK, 'waiting for the controller'
        else:
            status.level, status.message = DiagnosticStatus.OK, f'running, t = {self.sim.t:.3f} s'
        status.values = [KeyValue(key=k, value=f'{v:.6g}' if isinstance(v, float) else str(v))
                         for k, v in d.items()]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self.diag_pub.publish(msg)


def make_node():
    return SimulatedPlant()


def main(argv=None) -> int:
    return run_node(make_node, argv, lambda: help_text(f'{NAME}: the robot, simulated', DESCRIPTION, SPECS,
                                                       TOPICS), NAME)


if __name__ == '__main__':
    sys.exit(main())
