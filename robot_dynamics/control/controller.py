r"""The torque controller without ROS: inputs checked and matched by name, a law, timeouts.

:class:`TorqueControllerCore` is what the ``torque_controller`` node runs; the node only moves
message fields in and out. Every input method takes plain sequences (``names`` a list of
strings, values lists / ``array.array`` / numpy arrays) and integer nanosecond times on the
node's clock, so the whole behaviour is unit-testable with explicit times.

Behaviour (``doc/torque_controller.md`` has the user's view):

* **Measured state** (:meth:`~TorqueControllerCore.on_state`): position and velocity required,
  joints matched by name, extra joints ignored. Each accepted state returns exactly one
  :class:`Output` (the command that answers it); a refused one raises
  :class:`~robot_dynamics.control.joint_map.InputRejected` and returns nothing.
* **Hold**: until the first setpoint (and after a stale setpoint or a stale state), the law
  tracks q_d = the held position (the first measured position, or the position measured when
  the hold began), q̇_d = q̈_d = 0, no feed-forward: the arm never jumps.
* **Setpoint** (:meth:`~TorqueControllerCore.on_setpoint`): position required, velocity and
  effort (feed-forward torque) optional (0), no unknown joints. Positions outside the model's
  joint limits are clamped to them (counted), and the velocity and acceleration of a clamped
  joint are set to 0. q̈_d comes from :class:`~robot_dynamics.control.reference.ReferenceAcceleration`.
* **Trajectory** (:meth:`~TorqueControllerCore.on_trajectory`): a point outside the joint limits
  refuses the whole trajectory (``outside_limits``); where the spline between points overshoots
  a limit, the sample is clamped like a setpoint (counted in ``joint_trajectory.clamped``).
* **Setpoints stamped ahead**: a setpoint stamped ahead of the latest state by at most
  ``setpoint_hold_ahead`` (s) is held and comes in force at the first state whose stamp reaches it
  (``on_state(..., stamp_ns=)``); any other is in force at once.
* **Wrench** (:meth:`~TorqueControllerCore.on_wrench`): W = [f; m] the tool should exert, in the
  axes of a frame fixed to the base (``''`` = base axes), rotated into base axes; all zeros clears it.
* **Pose and twist** (:meth:`~TorqueControllerCore.on_pose`, :meth:`~TorqueControllerCore.on_twist`,
  for ``control_law: cartesian_impedance``): the tool pose (position, unit quaternion) in the base
  frame or a frame fixed to it, and the tool twist, each held until replaced (or until
  ``setpoint_timeout``: a stale pose leaves the tool held where it is, a stale twist is zero). Without a pose the
  task-space law tracks the tool pose at the joint reference (the held position, or the joint
  setpoint's q), which is also its null-space posture; its :class:`Output` carries the measured
  q, q̇ as ``q_d``, ``qd_d``.
* **Timeouts** (node-clock times): a setpoint older than ``setpoint_timeout`` (time since it was
  received) is dropped at the next state and the controller holds the position measured then;
  no accepted state for ``state_timeout`` → :meth:`~TorqueControllerCore.watchdog` returns True
  once (the node publishes zero effort once and stops commanding) until a fresh state resumes
  the loop (holding the position measured then, unless a fresh setpoint is there).
  A timeout of 0 disables the check; any other is between :data:`TIMEOUT_MIN` and
  :data:`TIMEOUT_MAX` s (a value in between 0 and the minimum would round to "off").
* **Default gains** (``kp`` / ``kd`` empty, the default): from the closed-loop ``bandwidth`` ω and
  ``damping_ratio`` ζ (:func:`~robot_dynamics.control.gains.bandwidth_gains`): computed torque
  ω², 2ζω; PD laws ω² D_ii(q₀), 2ζω D_ii(q₀) with q₀ the **first measured position** (the start
  configuration; until then no command is computed), kept for the life of the controller (a
  later law or bandwidth change uses the same q₀). An explicit ``kp`` or ``kd`` wins.

Determinism: the command depends only on the inputs, the settings and the times passed in;
equal inputs give bit-identical outputs.
No rclpy here.
"""
from __future__ import annotations

import math
from typing import Optional

import numpy as np

from robot_dynamics.bounds import (
    EFFORT_BOUND,
    NON_FINITE,
    POSITION_BOUND,
    QUATERNION_TOLERANCE,
    VELOCITY_BOUND,
    detail,
    quote_names,
    verdict,
)
from robot_dynamics.control import cartesian
from robot_dynamics.control.gains import ControlConfigError, bandwidth_gains
from robot_dynamics.control.joint_map import CAUSES, InputRejected, JointMap
from robot_dynamics.control.laws import LAWS, TERMS, CartesianImpedance, Setpoint, State, make_law
from robot_dynamics.control.reference import MODES as REFERENCE_MODES
from robot_dynamics.control.reference import ReferenceAcceleration
from robot_dynamics.exceptions import JointMismatch
from robot_dynamics.model.poses import base_frames
from robot_dynamics.trajectory.joint_trajectory import CAUSES as TRAJECTORY_CAUSES
from robot_dynamics.trajectory.joint_trajectory import TrajectoryRejected, check_trajectory

WAITING, HOLDING, TRACKING, STOPPED = 'waiting_for_state', 'holding', 'tracking', 'stopped_stale_state'

WRENCH_CAUSES = ('non_finite', 'out_of_range', 'unknown_frame', 'malformed')
POSE_CAUSES = ('non_finite', 'out_of_range', 'unknown_frame', 'bad_quaternion', 'malformed')
TWIST_CAUSES = WRENCH_CAUSES
CARTESIAN = CartesianImpedance.name

# settings (the node's runtime parameters of the same names) and their defaults
DEFAULTS = {
    'control_law': 'pd_gravity',
    'kp': [],                   # []: from bandwidth and damping_ratio (bandwidth_gains)
    'kd': [],
    'bandwidth': 20.0,          # rad/s, closed-loop natural frequency of the default gains
    'damping_ratio': 1.0,
    'effort_limits': [],
    'gravity': [],
    'reference_acceleration': 'differentiate',
    'state_timeout': 0.5,
    'setpoint_timeout': 0.0,
    'wrench_timeout': 0.0,
    'setpoint_hold_ahead': 0.1,
    'cartesian_stiffness': list(cartesian.DEFAULT_STIFFNESS),   # cartesian_impedance: K_x (6)
    'cartesian_damping_ratio': cartesian.DEFAULT_DAMPING_RATIO,
    'nullspace_stiffness': cartesian.DEFAULT_NULLSPACE_STIFFNESS,
}

# the timeouts and setpoint_hold_ahead: 0 = off, else in [TIMEOUT_MIN, TIMEOUT_MAX] s (1 us, 11.6 days)
TIMEOUT_MIN, TIMEOUT_MAX = 1e-6, 1e6
TIMEOUTS = ('state_timeout', 'setpoint_timeout', 'wrench_timeout', 'setpoint_hold_ahead')

MAX_HELD_SETPOINTS = 1000     # setpoints stamped ahead, waiting for their state (oldest applied beyond)


class Output:
    """A command, every array in the order of the controller's ``joints``: ``effort`` commanded
    (after saturation), ``q_d``/``qd_d`` the reference the law used, ``saturated`` mask,
    ``terms`` (len(TERMS), n) rows in TERMS order summing to ``effort`` (evaluated on first
    access: read it before the next command); ``event`` is a message for the log when this
    state changed the mode (else None)."""

    __slots__ = ('effort', 'q_d', 'qd_d', 'qdd_d', 'saturated', 'event', '_command', '_index')

    def __init__(self, effort, q_d, qd_d, saturated, command, index, event=None, qdd_d=None):
        self.effort = effort
        self.q_d = q_d
        self.qd_d = qd_d
        self.qdd_d = qdd_d if qdd_d is not None else np.zeros(len(effort))
        self.saturated = saturated
        self.event = event
        self._command = command
        self._index = index

    @property
    def terms(self) -> np.ndarray:
        if self._command is None:
            return np.zeros((len(TERMS), len(self.effort)))
        t = self._command.terms
        return t if self._index is None else t[:, self._index]


def counter_names() -> list:
    """Every counter key of :attr:`TorqueControllerCore.counters`, in a stable order."""
    keys = ['joint_states.received', 'joint_states.accepted']
    keys += [f'joint_states.rejected.{c}' for c in CAUSES if c != 'unknown_joint']
    keys += ['joint_states.rejected.command_not_finite', 'joint_states.rejected.malformed']
    keys += ['setpoint.received', 'setpoint.accepted', 'setpoint.clamped', 'setpoint.held_ahead']
    keys += [f'setpoint.rejected.{c}' for c in CAUSES if c != 'missing_velocity']
    keys += ['setpoint.rejected.malformed']
    keys += ['wrench.received', 'wrench.accepted'] + [f'wrench.rejected.{c}' for c in WRENCH_CAUSES]
    keys += ['pose_setpoint.received', 'pose_setpoint.accepted', 'pose_setpoint.normalised']
    keys += [f'pose_setpoint.rejected.{c}' for c in POSE_CAUSES]
    keys += ['twist_setpoint.received', 'twist_setpoint.accepted']
    keys += [f'twist_setpoint.rejected.{c}' for c in TWIST_CAUSES]
    keys += ['joint_trajectory.received', 'joint_trajectory.accepted', 'joint_trajectory.started',
             'joint_trajectory.clamped']
    keys += [f'joint_trajectory.rejected.{c}' for c in TRAJECTORY_CAUSES + ('malformed',)]
    keys += ['commands', 'commands_not_finite', 'events.setpoint_stale', 'events.pose_setpoint_stale',
             'events.twist_setpoint_stale', 'events.state_stale', 'events.wrench_stale', 'events.resumed']
    return keys


class TorqueControllerCore:
    """Joint-space torque controller for one model.

    Args:
        model: the :class:`~robot_dynamics.RobotModel` used for control (owned: not shared
            with another thread).
        joints: output order (names of the model's joints, each once); default the model's.
        **settings: any of :data:`DEFAULTS` (``control_law``, ``kp``, ``kd``, ``effort_limits``,
            ``gravity``, ``reference_acceleration``, ``state_timeout``, ``setpoint_timeout``,
            ``wrench_timeout``; times in s). Per-joint values (``kp``, ``kd``,
            ``effort_limits``: one value for all joints, or one per joint) are in ``joints`` order.

    Raises:
        JointMismatch: ``joints`` is not a permutation of the model's joints.
        ControlConfigError: a bad setting.
    """

    def __init__(self, model, joints=None, **settings):
        self.model = model
        mj = tuple(model.joint_names)
        joints = tuple(joints) if joints else mj
        if sorted(joints) != sorted(mj):
            unknown = [j for j in joints if j not in mj]
            missing = [j for j in mj if j not in joints]
            dup = sorted({j for j in joints if joints.count(j) > 1})
            raise JointMismatch(f'joints {list(joints)} must list each joint of the model once '
                                f'(model joints: {list(mj)}); unknown: {unknown}, missing: {missing}, '
                                f'duplicate: {dup}')
        self.joints = joints
        self.n = model.dof
        self.out_index = np.array([mj.index(j) for j in joints], dtype=np.intp)
        self._out_identity = joints == mj
        self.state_map = JointMap(mj, allow_extra=True)
        self.setpoint_map = JointMap(mj, allow_extra=False)
        self.lower = np.asarray(model.limits.lower, dtype=float)
        self.upper = np.asarray(model.limits.upper, dtype=float)
        self._zero = np.zeros(self.n)
        self._zero.flags.writeable = False
        self._model_gravity = model.gravity
        self._base_frames, self._base_placements = base_frames(model)

        self.counters = dict.fromkeys(counter_names(), 0)
        self.saturated_count = np.zeros(self.n, dtype=np.int64)   # commands with joint saturated
        self.ignored_joints = ()                                   # extra names in joint_states

        self.mode = WAITING
        self.state: Optional[State] = None
        self._setpoint: Optional[Setpoint] = None
        self._hold: Optional[Setpoint] = None
        self._setpoint_ns = None
        self._state_ns = None
        self._wrench = None
        self._wrench_ns = None
        self._pose = None               # the pose setpoint in force (4 × 4, base frame), or None
        self._twist = None              # the twist setpoint (6,), base axes, or None
        self._pose_ns = self._twist_ns = 0      # when they were received (setpoint_timeout)
        self.pose_source = 'joint_reference'   # or 'pose_setpoint': what cartesian_impedance tracks
        self.manipulability = math.nan  # cartesian_impedance: of the latest command
        self.manipulability_min = math.inf   # ... and the smallest since take_manipulability_min()
        self._held = []                 # (stamp_ns, q, qd_received, qd, ff, outside), by stamp
        self._trajectory = None         # the JointTrajectory in force (reference_source 'joint_trajectory')
        self._pending = None            # an accepted one whose start time has not come yet
        self.reference_source = 'hold'  # 'setpoint' | 'joint_trajectory' | 'hold': which input is in force
        self._last_state_stamp = None
        self.q_start = None             # the first measured position: D(q0) of the default gains
        self._gains_pending = False
        self.gain_info = None
        self.settings = {}
        self.configure(**{**DEFAULTS, **settings})

    # --- settings ------------------------------------------------------------------------

    def check(self, **settings) -> Optional[str]:
        """The reason why ``settings`` (a complete or partial dict) cannot be applied, or None."""
        try:
            self._build({**self.settings, **settings})
        except (ControlConfigError, ValueError) as exc:
            return str(exc)
        return None

    def configure(self, **settings):
        """Apply settings (all-or-nothing). Raises ControlConfigError with the reason."""
        unknown = sorted(set(settings) - set(DEFAULTS))
        if unknown:
            raise ControlConfigError(f'unknown controller setting(s) {unknown}; known: {", ".join(DEFAULTS)}')
        merged = {**self.settings, **settings}
        law, ref, gravity, timeouts, info = self._build(merged)
        self.gain_info = info
        self._gains_pending = info['pending']
        self.model.gravity = gravity
        if ref.mode != getattr(getattr(self, 'reference', None), 'mode', None):
            self.reference = ref
        self.law = law
        self.state_timeout_ns, self.setpoint_timeout_ns, self.wrench_timeout_ns, self.hold_ahead_ns = timeouts
        self.settings = merged

    def _to_model_order(self, value):
        """Per-joint settings are given in ``joints`` order; the laws work in model order."""
        a = np.asarray(value, dtype=float).reshape(-1) if not isinstance(value, str) else value
        if isinstance(a, np.ndarray) and a.size == self.n and not self._out_identity:
            m = np.empty(self.n)
            m[self.out_index] = a
            return m
        return value

    def _build(self, s):
        missing = sorted(set(DEFAULTS) - set(s))
        if missing:
            raise ControlConfigError(f'missing controller setting(s) {missing}')
        if s['control_law'] not in LAWS:
            raise ControlConfigError(f'control_law: unknown law {s["control_law"]!r}; '
                                     f'choose one of {", ".join(LAWS)}')
        g = np.asarray(s['gravity'], dtype=float).reshape(-1)
        if g.size == 0:
            gravity = self._model_gravity
        elif g.shape != (3,) or not np.isfinite(g).all():
            raise ControlConfigError(f'gravity: expected [] (the model\'s) or 3 finite numbers '
                                     f'(m/s^2, base frame), got {g.tolist()}')
        else:
            gravity = g
        kp, kd, info = self._gains(s)
        options = {'stiffness': s['cartesian_stiffness'], 'damping_ratio': s['cartesian_damping_ratio'],
                   'nullspace_stiffness': s['nullspace_stiffness']}
        CartesianImpedance(self.model, **options)       # checked whatever the law (all-or-nothing)
        law = make_law(s['control_law'], self.model, kp, kd, self._to_model_order(s['effort_limits']),
                       **(options if s['control_law'] == CARTESIAN else {}))
        if s['reference_acceleration'] not in REFERENCE_MODES:
            raise ControlConfigError(f'reference_acceleration: must be one of {", ".join(REFERENCE_MODES)}, '
                                     f'got {s["reference_acceleration"]!r}')
        ref = ReferenceAcceleration(self.n, s['reference_acceleration'])
        timeouts = []
        for key in TIMEOUTS:
            v = s[key]
            if not (isinstance(v, (int, float)) and (v == 0 or TIMEOUT_MIN <= v <= TIMEOUT_MAX)):
                raise ControlConfigError(f'{key}: must be 0 (off) or a number of seconds from '
                                         f'{TIMEOUT_MIN:g} to {TIMEOUT_MAX:g}, got {v!r}')
            timeouts.append(int(round(v * 1e9)))
        return law, ref, gravity, tuple(timeouts), info

    def _gains(self, s):
        """(kp, kd, info) in model order: the explicit ``kp`` / ``kd``, or for an empty one the
        default gains from ``bandwidth`` and ``damping_ratio`` (D(q₀) at the first measured
        position; before it, at the clamped zero position, never used for a command)."""
        auto = tuple(k for k in ('kp', 'kd') if np.size(s[k]) == 0)
        law = s['control_law']
        needs_q0 = law in ('pd', 'pd_gravity') and bool(auto)
        q0 = self.q_start
        if q0 is None:
            q0 = np.clip(np.zeros(self.n), self.lower, self.upper)
        kp_b, kd_b, w = bandwidth_gains(self.model, law, q0, s['bandwidth'], s['damping_ratio'])
        kp = kp_b if 'kp' in auto else self._to_model_order(s['kp'])
        kd = kd_b if 'kd' in auto else self._to_model_order(s['kd'])
        info = {'auto': auto, 'omega': w, 'capped': w < float(s['bandwidth']),
                'pending': needs_q0 and self.q_start is None, 'uses_q0': needs_q0}
        return kp, kd, info

    def gains_text(self) -> str:
        """One line on where the gains come from, in ``joints`` order (for the node's log)."""
        info, g = self.gain_info, self.law.gains
        if self.law.name == CARTESIAN:
            s = self.settings
            return (f'cartesian_stiffness={_fmt(s["cartesian_stiffness"])}, cartesian_damping_ratio='
                    f'{s["cartesian_damping_ratio"]:g}, nullspace_stiffness={s["nullspace_stiffness"]:g} '
                    f'(tool frame {self.model.tool_frame!r})')
        kp, kd = _fmt(g.kp[self.out_index]), _fmt(g.kd[self.out_index])
        if not info['auto'] or self.law.name not in ('pd', 'pd_gravity', 'computed_torque'):
            return f'gains kp={kp}, kd={kd}'
        s = self.settings
        w = (f'{info["omega"]:g} rad/s (capped from {s["bandwidth"]:g}: the fastest closed-loop '
             f'rate x 1 ms <= 0.5)'
             if info['capped'] else f'{info["omega"]:g} rad/s')
        where = ' with D(q0) at the first measured position' if info['uses_q0'] else ''
        which = ' and '.join(info['auto'])
        return (f'{which} from bandwidth {w}, damping ratio {s["damping_ratio"]:g}{where}: '
                f'kp={kp}, kd={kd}')

    # --- inputs ----------------------------------------------------------------------------

    def count_malformed(self, topic: str = 'joint_states'):  # or 'setpoint', 'wrench'
        """A message on ``topic`` that could not be read as its type at all (counted)."""
        self.counters[f'{topic}.received'] += 1
        self.counters[f'{topic}.rejected.malformed'] += 1

    def on_state(self, names, position, velocity, effort, now_ns: int, stamp_ns: int = 0) -> Output:
        """A measured state (message-like arrays) received at ``now_ns``: returns the command
        that answers it. Raises InputRejected (counted) for a state that cannot be used."""
        c = self.counters
        c['joint_states.received'] += 1
        try:
            q, qd, _ = self.state_map.gather(names, position, velocity, effort, require_velocity=True)
        except InputRejected as exc:
            c['joint_states.rejected.' + exc.cause] += 1
            raise
        self.ignored_joints = self.state_map.ignored
        self._state_ns = now_ns
        if stamp_ns:
            held = self._held
            while held and held[0][0] <= stamp_ns:          # their time has come: in force now
                self._apply_setpoint(*held.pop(0), now_ns)
            self._last_state_stamp = stamp_ns
        self.state = State(q, qd)
        event = None
        if self._pending is not None or self._trajectory is not None:
            event = self._sample_trajectory(stamp_ns or now_ns, q, qd, now_ns)
        if self.q_start is None:
            self.q_start = q.copy()
            if self._gains_pending:          # the default PD gains need D(q0): now they have it
                self.configure()
                event = self.gains_text()
        mode = self.mode
        if mode == WAITING or mode == STOPPED:
            if mode == STOPPED:
                c['events.resumed'] += 1
            if self._setpoint is not None and not self._setpoint_stale(now_ns):
                self.mode = TRACKING
                what = 'the joint_trajectory' if self._trajectory is not None else 'the setpoint'
                track = (f'tracking {what}' if mode == WAITING else
                         f'fresh joint_states: resumed, tracking {what}')
                event = track if event is None else f'{track}; {event}'
            else:
                self._start_hold(q)
                hold = (f'holding the first measured position {_fmt(q)} until a setpoint arrives'
                        if mode == WAITING else
                        f'fresh joint_states: resumed, holding the measured position {_fmt(q)}')
                event = hold if event is None else f'{hold}; {event}'
        elif mode == TRACKING and self._setpoint_stale(now_ns):
            c['events.setpoint_stale'] += 1
            self._setpoint = None
            self._start_hold(q)
            event = (f'setpoint older than setpoint_timeout={self.settings["setpoint_timeout"]} s: '
                     f'holding the measured position {_fmt(q)}')
        if self._wrench is not None and self.wrench_timeout_ns and now_ns - self._wrench_ns > self.wrench_timeout_ns:
            c['events.wrench_stale'] += 1
            self._wrench = None
            event = (event + '; ' if event else '') + \
                f'wrench older than wrench_timeout={self.settings["wrench_timeout"]} s: dropped'
        if self.setpoint_timeout_ns and (self._pose is not None or self._twist is not None):
            event = self._drop_stale_task_setpoints(q, now_ns, event)
        try:
            out = self._command(event)
        except InputRejected:
            c['joint_states.rejected.command_not_finite'] += 1
            raise
        c['joint_states.accepted'] += 1
        return out

    def on_setpoint(self, names, position, velocity, effort, stamp_ns: int, now_ns: int) -> list:
        """A setpoint (message-like arrays) stamped ``stamp_ns`` (0: use ``now_ns``), received at
        ``now_ns``. Returns the names of the joints clamped to their limits (usually []).
        Raises InputRejected (counted) for a setpoint that cannot be used.

        A setpoint stamped ahead of the latest state's stamp by at most ``setpoint_hold_ahead``
        (a plan streamed ahead, as the lock-step relay does) is held and comes in force at the
        first state whose stamp reaches it (:meth:`on_state` with ``stamp_ns``), whatever the
        order in which the two arrive; any other setpoint (unstamped, on another clock, or the
        option off) is in force at once."""
        c = self.counters
        c['setpoint.received'] += 1
        try:
            q, qd, ff = self.setpoint_map.gather(names, position, velocity, effort)
        except InputRejected as exc:
            c['setpoint.rejected.' + exc.cause] += 1
            raise
        c['setpoint.accepted'] += 1
        if qd is None:
            qd = self._zero
        qd_received = qd
        clamped = []
        q, outside = self._clamp_to_limits(q)
        if outside is not None:
            c['setpoint.clamped'] += 1
            clamped = [self.model.joint_names[i] for i in np.flatnonzero(outside)]
            qd = np.where(outside, 0.0, qd)
        last = self._last_state_stamp
        if (self.hold_ahead_ns and stamp_ns and last is not None
                and 0 < stamp_ns - last <= self.hold_ahead_ns):
            # stamped ahead of the latest state: in force from the state whose stamp reaches it
            c['setpoint.held_ahead'] += 1
            held = self._held
            k = len(held)
            while k and held[k - 1][0] > stamp_ns:
                k -= 1
            held.insert(k, (stamp_ns, q, qd_received, qd, ff, outside))
            if len(held) > MAX_HELD_SETPOINTS:
                self._apply_setpoint(*held.pop(0), now_ns)
            return clamped
        self._apply_setpoint(stamp_ns or now_ns, q, qd_received, qd, ff, outside, now_ns)
        return clamped

    def _apply_setpoint(self, stamp_ns, q, qd_received, qd, ff, outside, now_ns):
        self._trajectory = self._pending = None          # the input that arrived last is in force
        self.reference_source = 'setpoint'
        qdd = self.reference.update(stamp_ns, qd_received)
        if outside is not None:
            qdd = np.where(outside, 0.0, qdd)
        self._setpoint = Setpoint(q, qd, qdd, ff)
        self._setpoint_ns = now_ns
        if self.mode == HOLDING:
            self.mode = TRACKING

    def on_trajectory(self, names, points, stamp_ns: int, now_ns: int) -> str:
        """A JointTrajectory (:func:`~robot_dynamics.trajectory.joint_trajectory.check_trajectory`
        fields) stamped ``stamp_ns`` (0: start now), received at ``now_ns``. It replaces what is
        in force from its start time on (sampled at each state's stamp); an empty one stops at
        once (holds the measured position). Returns a line for the log. Raises InputRejected
        (counted; what is in force goes on)."""
        c = self.counters
        c['joint_trajectory.received'] += 1
        try:
            traj = check_trajectory(self.model.joint_names, names, points, stamp_ns, self.lower, self.upper)
        except TrajectoryRejected as exc:
            c['joint_trajectory.rejected.' + exc.cause] += 1
            raise InputRejected(exc.cause, f'trajectory refused: {exc}') from None
        c['joint_trajectory.accepted'] += 1
        if traj.empty:
            self._trajectory = self._pending = None
            self._setpoint = None
            if self.state is not None and self.mode in (HOLDING, TRACKING):
                self._start_hold(self.state.q)
            self.reference_source = 'hold'
            return 'empty trajectory: stopped, holding the measured position'
        self._pending = traj
        self._held.clear()            # setpoints streamed ahead arrived before it: superseded
        ahead = (traj.start_ns - now_ns) * 1e-9 if traj.start_ns else 0.0
        if ahead > 0:
            when = f'in {ahead:.6g} s'
        elif ahead < 0:                # arrived after its stamp: it joins its plan where that is now
            when = f'now, {-ahead:.6g} s after its stamp (late: the points before are skipped)'
        else:
            when = 'now'
        return (f'trajectory of {len(traj.t_ns)} point(s) over {traj.t_ns[-1] * 1e-9:g} s accepted, '
                f'starting {when}')

    def _sample_trajectory(self, t_ns, q, qd, now_ns):
        """Start a pending trajectory whose time has come, and sample the one in force at ``t_ns``
        into the setpoint the law tracks. Returns a log line when one started, else None."""
        event = None
        p = self._pending
        if p is not None and t_ns >= p.start_ns:
            p.begin(t_ns, q, qd)
            self._trajectory, self._pending = p, None
            self.reference_source = 'joint_trajectory'
            self.counters['joint_trajectory.started'] += 1
            self.reference.reset()
            event = f'joint_trajectory started at t = {t_ns * 1e-9:.9g} s'
        traj = self._trajectory
        if traj is not None:
            qs, qds, qdds = traj.sample(t_ns)
            qs, outside = self._clamp_to_limits(qs)
            if outside is not None:   # the spline between points within the limits overshoots them
                self.counters['joint_trajectory.clamped'] += 1
                qds, qdds = np.where(outside, 0.0, qds), np.where(outside, 0.0, qdds)
            self._setpoint = Setpoint(qs, qds, qdds, None)
            self._setpoint_ns = now_ns
            if self.mode == HOLDING:
                self.mode = TRACKING
        return event

    def on_wrench(self, frame_id: str, wrench, now_ns: int):
        """A wrench [fx, fy, fz, mx, my, mz] (N, N m) the tool should exert on its environment,
        in the axes of ``frame_id`` (``''`` or a frame fixed to the base), moment about the tool
        frame origin. All zeros clears it. Raises InputRejected (counted)."""
        self.counters['wrench.received'] += 1
        self._wrench = self._six_in_base_axes(
            'wrench', 'wrench', wrench, ('fx', 'fy', 'fz', 'mx', 'my', 'mz'), 'wrench', EFFORT_BOUND, frame_id,
            lambda known: (f'wrench frame_id {quote_names([frame_id])[1:-1]} is not a frame fixed to the base; '
                           f'use "" (base axes) or one of {known}'))
        self._wrench_ns = now_ns

    def on_pose(self, frame_id: str, position, orientation, now_ns: int) -> Optional[str]:
        """A pose setpoint of the tool frame for ``cartesian_impedance``: ``position`` (x, y, z, m)
        and ``orientation`` (a quaternion x, y, z, w) in ``frame_id`` (``''`` = the base frame, or
        a frame fixed to the base: transformed into the base frame). A quaternion whose norm is
        within :data:`QUATERNION_TOLERANCE` of 1 is normalised (counted; the returned note says
        so, else None); a zero or farther one is refused. Held until replaced; with another law
        it is kept and used once ``cartesian_impedance`` is selected. Raises InputRejected
        (counted)."""
        c = self.counters
        c['pose_setpoint.received'] += 1
        values = list(position) + list(orientation)
        if len(values) != 7:
            c['pose_setpoint.rejected.malformed'] += 1
            raise InputRejected('malformed', f'pose: expected 3 position and 4 quaternion values, got {len(values)}')
        bad = verdict(values, POSITION_BOUND)
        if bad is not None:
            c['pose_setpoint.rejected.' + bad] += 1
            what = 'non-finite pose value(s): ' if bad == NON_FINITE else 'pose value(s) out of range: '
            raise InputRejected(bad, what + detail(bad, ('x', 'y', 'z', 'qx', 'qy', 'qz', 'qw'), position=values))
        T_frame = self._base_placements.get(frame_id)
        if T_frame is None:
            c['pose_setpoint.rejected.unknown_frame'] += 1
            raise InputRejected('unknown_frame', self._frame_text('pose_setpoint', frame_id))
        quat = np.asarray(values[3:], dtype=float)
        norm = float(np.sqrt(quat @ quat))
        if abs(norm - 1.0) > QUATERNION_TOLERANCE:
            c['pose_setpoint.rejected.bad_quaternion'] += 1
            raise InputRejected('bad_quaternion', f'pose orientation: quaternion (x, y, z, w) = {_fmt(quat)} has '
                                f'norm {norm:.4g}, not 1 (within {QUATERNION_TOLERANCE:g}); send a unit '
                                'quaternion (identity: w = 1)')
        note = None
        if abs(norm - 1.0) > 1e-9:
            c['pose_setpoint.normalised'] += 1
            note = f'pose orientation: quaternion of norm {norm:.6g} normalised'
        T = np.eye(4)
        T[:3, :3] = _rotation(quat / norm)
        T[:3, 3] = values[:3]
        if T_frame is not True:
            T = T_frame @ T
        c['pose_setpoint.accepted'] += 1
        self._pose = T
        self._pose_ns = now_ns
        self.pose_source = 'pose_setpoint'
        return note

    def on_twist(self, frame_id: str, twist, now_ns: int):
        """A twist setpoint ẋ_d = [vx, vy, vz, wx, wy, wz] (m/s, rad/s) of the tool frame origin for
        ``cartesian_impedance``, in the axes of ``frame_id`` (``''`` or a frame fixed to the base),
        rotated into base axes. Held until replaced; all zeros clears it. Raises InputRejected
        (counted)."""
        c = self.counters
        c['twist_setpoint.received'] += 1
        v = list(twist)
        if len(v) != 6:
            c['twist_setpoint.rejected.malformed'] += 1
            raise InputRejected('malformed', f'twist: expected 6 values, got {len(v)}')
        self._twist = self._six_in_base_axes(
            'twist_setpoint', 'twist', v, ('vx', 'vy', 'vz', 'wx', 'wy', 'wz'), 'velocity', VELOCITY_BOUND, frame_id,
            lambda _known: self._frame_text('twist_setpoint', frame_id))
        self._twist_ns = now_ns

    def _six_in_base_axes(self, topic, noun, values, labels, field, bound, frame_id, frame_text):
        """The wrench or twist ``values`` [linear; angular] (6) in ``frame_id``'s axes, checked
        against ``bound`` and rotated into base axes (None for all zeros); counted as
        ``<topic>.accepted`` or ``<topic>.rejected.<cause>``. Raises InputRejected."""
        c = self.counters
        bad = verdict(values, bound)
        if bad is not None:
            c[f'{topic}.rejected.{bad}'] += 1
            what = f'non-finite {noun} value(s): ' if bad == NON_FINITE else f'{noun} value(s) out of range: '
            raise InputRejected(bad, what + detail(bad, labels, **{field: values}))
        R = self._base_frames.get(frame_id)
        if R is None:
            c[f'{topic}.rejected.unknown_frame'] += 1
            raise InputRejected('unknown_frame', frame_text(quote_names(sorted(k for k in self._base_frames if k))))
        c[f'{topic}.accepted'] += 1
        w = np.asarray(values, dtype=float).reshape(6)
        if R is not True:
            w = np.concatenate([R @ w[:3], R @ w[3:]])
        return w if np.any(w) else None

    def _frame_text(self, topic, frame_id):
        known = quote_names(sorted(k for k in self._base_frames if k))
        return (f'{topic} frame_id {quote_names([frame_id])[1:-1]} is not the base frame or a frame fixed to it; '
                f'use "" (the base frame) or one of {known}')

    def take_manipulability_min(self) -> float:
        """The smallest manipulability of the ``cartesian_impedance`` commands since the last call
        (inf when there was none); resets it."""
        w, self.manipulability_min = self.manipulability_min, math.inf
        return w

    @property
    def twist_target(self) -> Optional[np.ndarray]:
        """The twist setpoint in force (6,), base axes, or None (ẋ_d = 0)."""
        return self._twist

    @property
    def pose_target(self) -> Optional[np.ndarray]:
        """The tool pose the task-space law tracks now (4 × 4, base frame): the pose setpoint, or
        the tool pose at the joint reference q (None before the first state)."""
        if self._pose is not None:
            return self._pose
        sp = self.reference_setpoint
        return None if sp is None else self.model.link_pose(sp.q)

    def watchdog(self, now_ns: int) -> bool:
        """Call periodically: True exactly once when the measured state went stale (no accepted
        state for ``state_timeout``); the caller then publishes zero effort and stops."""
        if (self.mode in (HOLDING, TRACKING) and self.state_timeout_ns
                and now_ns - self._state_ns > self.state_timeout_ns):
            self.mode = STOPPED
            self.counters['events.state_stale'] += 1
            return True
        return False

    def recompute(self) -> Optional[Output]:
        """The command for the latest accepted state (timer mode); None when not commanding
        (or when the command would not be finite)."""
        if self.mode not in (HOLDING, TRACKING):
            return None
        try:
            return self._command(None)
        except InputRejected:
            return None

    # --- internals -------------------------------------------------------------------------

    def _drop_stale_task_setpoints(self, q, now_ns, event):
        """The pose and twist setpoints older than ``setpoint_timeout`` dropped (counted, said in the
        returned event): a stale pose leaves the tool held where it is (the position measured
        now), a stale twist is zero."""
        timeout = self.setpoint_timeout_ns
        older = f'older than setpoint_timeout={self.settings["setpoint_timeout"]} s: dropped'
        said = []
        if self._pose is not None and now_ns - self._pose_ns > timeout:
            self.counters['events.pose_setpoint_stale'] += 1
            self._pose = None
            self.pose_source = 'joint_reference'
            held = ''
            if self.law.name == CARTESIAN:        # another law only kept it: nothing to hold
                self._start_hold(q)
                held = f'; the tool is held where it is (measured position {_fmt(q)})'
            said.append(f'pose_setpoint {older}{held}')
        if self._twist is not None and now_ns - self._twist_ns > timeout:
            self.counters['events.twist_setpoint_stale'] += 1
            self._twist = None
            said.append(f'twist_setpoint {older} (zero twist)')
        if not said:
            return event
        return '; '.join(([event] if event else []) + said)

    def _clamp_to_limits(self, q):
        """(q clamped to the joint limits, the mask of the joints that were outside them, or None
        when none was): the one rule for setpoints and trajectory samples."""
        outside = (q < self.lower) | (q > self.upper)
        if not outside.any():
            return q, None
        return np.minimum(np.maximum(q, self.lower), self.upper), outside

    def _setpoint_stale(self, now_ns):
        return bool(self.setpoint_timeout_ns) and now_ns - self._setpoint_ns > self.setpoint_timeout_ns

    def _start_hold(self, q):
        self._hold = Setpoint(q.copy(), self._zero, self._zero, None)
        self.reference_source = 'hold'
        self.reference.reset()
        self.mode = HOLDING

    @property
    def reference_setpoint(self) -> Optional[Setpoint]:
        """The setpoint the law tracks now (the held position while holding)."""
        if self.mode == TRACKING:
            return self._setpoint
        if self.mode == HOLDING:
            return self._hold
        return None

    @property
    def wrench(self):
        """The wrench in force (base axes), or None."""
        return self._wrench

    def _command(self, event) -> Output:
        sp = self._setpoint if self.mode == TRACKING else self._hold
        sp.wrench = self._wrench
        cart = self.law.name == CARTESIAN
        try:
            if cart:
                sp = self._task_setpoint(sp)
            cmd = self.law.compute(self.state, sp)
            # the torque before saturation: saturation would clip an infinite torque to a finite
            # command while its terms (feedback, saturation) stayed infinite
            ok = math.isfinite(sum(cmd.unsaturated.tolist()))
        except ValueError:     # the model refuses values too large to compute with
            ok = False
        if not ok:
            self.counters['commands_not_finite'] += 1
            raise InputRejected('command_not_finite',
                                f'the {self.law.name} command for q={_fmt(self.state.q)}, '
                                f'qd={_fmt(self.state.qd)} is not finite (values too large?); nothing published')
        self.counters['commands'] += 1
        mask = cmd.saturated
        self.saturated_count += mask
        if cart:
            w = self.manipulability = self.law.manipulability
            if w < self.manipulability_min:
                self.manipulability_min = w
            # controller_state shows the measured q, q̇: the law tracks a pose, not a joint reference
            sp = Setpoint(self.state.q, self.state.qd, self._zero)
        if self._out_identity:
            return Output(cmd.effort, sp.q, sp.qd, mask, cmd, None, event, sp.qdd)
        i = self.out_index
        return Output(cmd.effort[i], sp.q[i], sp.qd[i], mask[i], cmd, i, event, sp.qdd[i])

    def _task_setpoint(self, sp) -> Setpoint:
        """The setpoint of the task-space law: the pose setpoint in force, else None (the law then
        tracks the tool pose at the joint reference q: while holding, the pose at the position
        measured when the hold began), the twist, and the joint reference q as the null-space
        posture."""
        return Setpoint(sp.q, self._zero, self._zero, sp.effort, sp.wrench, self._pose, self._twist)

    def zero_output(self) -> Output:
        """Zero effort (what the node publishes once when the state goes stale)."""
        q = self.state.q[self.out_index] if self.state is not None else np.zeros(self.n)
        z = np.zeros(self.n)
        return Output(z, q, z, np.zeros(self.n, dtype=bool), None, None)

    @property
    def saturated_share_total(self) -> np.ndarray:
        """Share of all commands so far with each joint saturated, (n,) in ``joints`` order."""
        total = max(self.counters['commands'], 1)
        return self.saturated_count[self.out_index] / total


def _rotation(quat) -> np.ndarray:
    """The rotation matrix of the unit quaternion (x, y, z, w)."""
    x, y, z, w = quat
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _fmt(v) -> str:
    return '[' + ', '.join(f'{x:.4g}' for x in v) + ']'


