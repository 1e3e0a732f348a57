r"""A recorded control run as aligned numpy arrays, read from a bag without a ROS graph.

The time base is the measured state: one row per ``joint_states`` message (sorted by header
stamp; a republished state, i.e. a repeated stamp, counts once), ``t`` = stamp − first stamp (s).
Joints are matched **by name** (the model's order when a model is given, else the order of the
first ``joint_states``); a joint a message lacks, or an empty array, is NaN there.

Onto that base:

* ``controller_state`` (q_d, q̇_d, τ commanded) and ``controller_terms`` (name ``<term>/<joint>``)
  by **equal stamp**: their stamp is the stamp of the state they answer (the first answer counts
  if there are several); a state without an answer is NaN;
* without ``controller_state``, the reference comes from ``setpoint`` held from one message to the
  next (by stamp when the setpoint stamps run on the same clock as the states and none is zero,
  else by receive time: an unstamped message counts from its receipt);
* ``effort_commands`` (Float64MultiArray, no stamp) only for its receive times (command rate);
* ``pose_setpoint`` (PoseStamped, the tool pose ``cartesian_impedance`` tracks) as its messages
  (:class:`PoseTable`); which one is in force at each state (held from one message to the next,
  by the rule of ``setpoint``) is :func:`held_index`, after the analysis has dropped the ones the
  controller would refuse (it needs the model for their frames).

Receive (log) times of every topic are kept for latency and loop-period figures.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from robot_dynamics.bag.errors import BagError

# The topic names of robot_dynamics.ros.topics (which imports rclpy, so they are repeated here).
JOINT_STATES, SETPOINT, EFFORT_COMMANDS = 'joint_states', 'setpoint', 'effort_commands'
CONTROLLER_STATE, CONTROLLER_TERMS = 'controller_state', 'controller_terms'
POSE_SETPOINT = 'pose_setpoint'

JOINT_STATE_TYPE = 'sensor_msgs/msg/JointState'
POSE_STAMPED_TYPE = 'geometry_msgs/msg/PoseStamped'


@dataclass
class JointTable:
    """The messages of one JointState topic: stamps and receive times (ns) and the three arrays
    (messages × joints, NaN where missing), in message order."""

    joints: tuple
    stamp_ns: np.ndarray
    log_ns: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray
    name_sets: list = field(default_factory=list)
    pub_ns: Optional[np.ndarray] = None   # send (source) times, as the recorder wrote publish_time


@dataclass
class PoseTable:
    """The messages of a PoseStamped topic in message order: stamps and receive times (ns),
    ``frame_id`` per message, position (M, 3) and orientation quaternion (M, 4: x, y, z, w);
    ``same_clock``: the stamps run on the states' clock and none is zero (unstamped) (then a pose
    is held by stamp, else by receive time)."""

    stamp_ns: np.ndarray
    log_ns: np.ndarray
    frame_id: list
    position: np.ndarray
    orientation: np.ndarray
    same_clock: bool

    @property
    def source(self) -> str:
        return POSE_SETPOINT + (' (by stamp)' if self.same_clock else ' (by receive time)')


@dataclass
class RunSeries:
    """Aligned arrays of a run (see the module docstring). Shapes: (N,) and (N, n)."""

    joints: tuple
    stamp_ns: np.ndarray
    t: np.ndarray
    js_log_ns: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray                       # joint_states.effort: the torque the plant applied
    q_d: np.ndarray                       # reference (NaN where none)
    qd_d: np.ndarray
    tau_cmd: np.ndarray                   # controller_state.effort (NaN where not answered)
    cs_log_ns: np.ndarray                 # receive time of the answer, -1 where none
    reference_source: Optional[str]
    terms: dict = field(default_factory=dict)        # term -> (N, n)
    topic_log_ns: dict = field(default_factory=dict)  # topic -> receive times of every message
    js_pub_ns: Optional[np.ndarray] = None            # send times of the states (publish_time)
    cs_pub_ns: Optional[np.ndarray] = None            # send time of the answer, -1 where none
    counts: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)
    pose_setpoint: Optional[PoseTable] = None         # the pose_setpoint messages, if recorded

    @property
    def n(self) -> int:
        return len(self.joints)

    @property
    def joint_reference(self) -> bool:
        """Whether there is a joint reference q_d to track at all (not under cartesian_impedance,
        whose controller_state has no position)."""
        return bool(self.reference_source) and self.q_d is not None and not np.isnan(self.q_d).all()


def _stamps(cols) -> np.ndarray:
    sec = cols.column('header.stamp.sec').astype(np.int64)
    nsec = cols.column('header.stamp.nanosec').astype(np.int64)
    return sec * 1_000_000_000 + nsec


def joint_table(cols, joints=None) -> JointTable:
    """A :class:`JointTable` from the columns of a JointState topic (joints: the wanted order;
    default: the names of the largest group, then any others in order of appearance)."""
    groups = sorted(cols.groups, key=lambda g: -g.index.size)
    if joints is None:
        order = []
        for g in groups:
            for name in g.strings.get('name', ()):
                if name not in order:
                    order.append(name)
        joints = tuple(order)
    joints = tuple(joints)
    where = {name: i for i, name in enumerate(joints)}
    N, n = len(cols), len(joints)
    name_sets = [(tuple(g.strings.get('name', ())), int(g.index.size)) for g in groups]
    stamps = _stamps(cols) if N else np.zeros(0, np.int64)
    if len(groups) == 1 and name_sets[0][0] == joints and np.array_equal(groups[0].index, np.arange(N)):
        g = groups[0]       # the usual case: one layout, the wanted order: the decoded arrays as they are
        arrays = {f: g.arrays[f] if g.arrays.get(f) is not None and g.arrays[f].shape == (N, n)
                  else np.full((N, n), np.nan) for f in ('position', 'velocity', 'effort')}
        return JointTable(joints, stamps, cols.log_time, arrays['position'], arrays['velocity'],
                          arrays['effort'], name_sets, cols.publish_time)
    arrays = {f: np.full((N, n), np.nan) for f in ('position', 'velocity', 'effort')}
    name_sets = []
    for g in groups:
        names = tuple(g.strings.get('name', ()))
        name_sets.append((names, int(g.index.size)))
        pick = [(i, where[nm]) for i, nm in enumerate(names) if nm in where]
        if not pick:
            continue
        src = np.array([p[0] for p in pick])
        dst = np.array([p[1] for p in pick])
        for f in arrays:
            a = g.arrays.get(f)
            if a is None or a.shape[1] == 0 or a.shape[1] != len(names):
                continue
            arrays[f][g.index[:, None], dst[None, :]] = a[:, src]
    return JointTable(joints, stamps, cols.log_time, arrays['position'], arrays['velocity'], arrays['effort'],
                      name_sets, cols.publish_time)


def terms_table(cols, joints):
    """{term: (messages, n)} from a controller_terms topic (names ``<term>/<joint>``)."""
    where = {name: i for i, name in enumerate(joints)}
    N = len(cols)
    out = {}
    for g in cols.groups:
        names = g.strings.get('name', ())
        eff = g.arrays.get('effort')
        if eff is None or eff.shape[1] != len(names):
            continue
        for i, full in enumerate(names):
            term, _, joint = full.partition('/')
            if not joint or joint not in where or term == 'reference_acceleration':   # qdd_d, no torque
                continue
            if term not in out:
                out[term] = np.full((N, len(joints)), np.nan)
            out[term][g.index, where[joint]] = eff[:, i]
    return out


def _match_stamps(base_stamps, stamps, log_ns):
    """For each message (stamp, receive time): the row of ``base_stamps`` (sorted, unique) with
    the same stamp, or -1; for several messages with one stamp only the first received counts."""
    order = np.lexsort((log_ns, stamps))
    s = stamps[order]
    first = np.ones(s.size, bool)
    first[1:] = s[1:] != s[:-1]
    keep = order[first]
    pos = np.searchsorted(base_stamps, stamps[keep])
    pos = np.clip(pos, 0, max(0, base_stamps.size - 1))
    hit = base_stamps.size > 0
    ok = (base_stamps[pos] == stamps[keep]) if hit else np.zeros(keep.size, bool)
    return keep[ok], pos[ok], int(keep.size - ok.sum())


def _hold(base_keys, keys, values):
    """Zero-order hold of ``values`` (sorted by ``keys``) at ``base_keys``; NaN before the first."""
    order = np.argsort(keys, kind='stable')
    k = keys[order]
    v = values[order]
    idx = np.searchsorted(k, base_keys, side='right') - 1
    out = np.full((base_keys.size,) + v.shape[1:], np.nan)
    ok = idx >= 0
    out[ok] = v[idx[ok]]
    return out


def _same_clock(stamps, base_stamps) -> bool:
    """Whether ``stamps`` run on the clock of ``base_stamps`` (sorted): their ranges overlap, and
    none is zero. A zero stamp is an unstamped message (``ros2 topic pub``, a probe): the controller
    takes it when it receives it, and a zero would sit at the start of a simulated-time run's
    clock (every such message in force from the first state, the last one over the first)."""
    return bool(stamps.size and stamps.min() <= base_stamps[-1] and stamps.max() >= base_stamps[0]
                and (stamps != 0).all())


def pose_table(cols, base_stamps) -> PoseTable:
    """A :class:`PoseTable` from the columns of a PoseStamped topic."""
    stamps = _stamps(cols) if len(cols) else np.zeros(0, np.int64)
    if len(cols):
        position = np.column_stack([cols.column(f'pose.position.{a}') for a in 'xyz']).astype(float)
        orientation = np.column_stack([cols.column(f'pose.orientation.{a}') for a in 'xyzw']).astype(float)
    else:
        position, orientation = np.zeros((0, 3)), np.zeros((0, 4))
    frames = [f or '' for f in cols.strings('header.frame_id')]
    return PoseTable(stamps, cols.log_time, frames, position, orientation, _same_clock(stamps, base_stamps))


def held_index(series: RunSeries, keep=None) -> np.ndarray:
    """(N,) the pose_setpoint message in force at each state (an index into the PoseTable; -1
    before the first): held from one message to the next, by stamp or by receive time (the rule
    of ``setpoint``); ``keep`` (M,) bool: the messages that count (the others are as if never sent,
    as the controller refuses them and keeps the pose it had)."""
    p = series.pose_setpoint
    keys, base = (p.stamp_ns, series.stamp_ns) if p.same_clock else (p.log_ns, series.js_log_ns)
    idx = np.arange(keys.size)
    if keep is not None:
        idx, keys = idx[keep], keys[keep]
    N = base.size
    if idx.size == 0:
        return np.full(N, -1, np.int64)
    held = _hold(base, keys, idx.astype(float))
    return np.nan_to_num(held, nan=-1.0).astype(np.int64)


def load_run(bag, joints=None, progress=None) -> RunSeries:
    """Read the run's topics from an opened :class:`robot_dynamics.bag.Bag` and align them."""
    bag.require([JOINT_STATES], 'the analysis (the measured states)')
    js_info = bag.topic(JOINT_STATES)
    if js_info.type != JOINT_STATE_TYPE:
        raise BagError(f'{bag.path}: {js_info.name} has type {js_info.type}, expected {JOINT_STATE_TYPE}')
    wanted = [t for t in (JOINT_STATES, CONTROLLER_STATE, CONTROLLER_TERMS, SETPOINT, EFFORT_COMMANDS,
                          POSE_SETPOINT) if bag.topic(t) is not None]
    notes = []
    for t in (CONTROLLER_STATE, CONTROLLER_TERMS, SETPOINT):
        info = bag.topic(t)
        if info is not None and info.type != JOINT_STATE_TYPE:
            notes.append(f'{info.name} has type {info.type}, not {JOINT_STATE_TYPE}: ignored')
            wanted.remove(t)
    info = bag.topic(POSE_SETPOINT)
    if info is not None and info.type != POSE_STAMPED_TYPE:
        notes.append(f'{info.name} has type {info.type}, not {POSE_STAMPED_TYPE}: ignored')
        wanted.remove(POSE_SETPOINT)
    cols = bag.read_columns(wanted, progress=progress)
    by = {t: cols[bag.topic(t).name] for t in wanted}
    js = joint_table(by[JOINT_STATES], joints)
    if js.stamp_ns.size == 0:
        raise BagError(f'{bag.path}: {js_info.name} has no messages')
    if joints is not None:
        missing = [j for j in joints if j not in {n for names, _ in js.name_sets for n in names}]
        if missing:
            from robot_dynamics.exceptions import JointMismatch
            have = sorted({n for names, _ in js.name_sets for n in names})
            raise JointMismatch(f'{bag.path}: {js_info.name} has no joint(s) {", ".join(missing)} '
                                f'(it has {", ".join(have) or "no names"}); pick the model of this run')
    # the base: sorted unique stamps
    order = np.lexsort((js.log_ns, js.stamp_ns))
    s = js.stamp_ns[order]
    first = np.ones(s.size, bool)
    first[1:] = s[1:] != s[:-1]
    rows = order[first]
    if rows.size < js.stamp_ns.size:
        notes.append(f'{js.stamp_ns.size - rows.size} joint_states messages repeat a stamp (republished '
                     f'states): counted once')
    N, n = rows.size, len(js.joints)
    identity = N == js.stamp_ns.size and bool(np.all(np.diff(rows) == 1)) if N > 1 else True

    def pick(a):           # rows of the base, without a copy when the messages are in stamp order already
        return a if identity else a[rows]
    stamp = pick(js.stamp_ns)
    series = RunSeries(
        joints=js.joints, stamp_ns=stamp, t=(stamp - stamp[0]) / 1e9, js_log_ns=pick(js.log_ns),
        q=pick(js.position), qd=pick(js.velocity), tau=pick(js.effort), q_d=None, qd_d=None,
        tau_cmd=None, cs_log_ns=np.full(N, -1, np.int64), reference_source=None, notes=notes,
        js_pub_ns=None if js.pub_ns is None else pick(js.pub_ns), cs_pub_ns=np.full(N, -1, np.int64))
    series.counts = {bag.topic(t).name: len(by[t]) for t in wanted}
    series.topic_log_ns = {bag.topic(t).name: np.sort(by[t].log_time) for t in wanted}
    if np.isnan(series.qd).all():
        notes.append('joint_states carry no velocities: q̇ is not available (no power, no residual)')
    if np.isnan(series.tau).all():
        notes.append('joint_states carry no efforts: the applied torque is not known (commanded torque used '
                     'where a figure needs a torque)')
    if CONTROLLER_STATE in by:
        cs = joint_table(by[CONTROLLER_STATE], js.joints)
        keep, pos, unmatched = _match_stamps(stamp, cs.stamp_ns, cs.log_ns)
        direct = (cs.stamp_ns.size == N and pos.size == N and np.array_equal(pos, np.arange(N))
                  and np.array_equal(keep, np.arange(N)))
        for attr, src in (('q_d', cs.position), ('qd_d', cs.velocity), ('tau_cmd', cs.effort)):
            if direct:       # one answer per state, in order: the decoded arrays as they are
                setattr(series, attr, src)
            else:
                full = np.full((N, n), np.nan)
                full[pos] = src[keep]
                setattr(series, attr, full)
        series.cs_log_ns[pos] = cs.log_ns[keep]
        if cs.pub_ns is not None:
            series.cs_pub_ns[pos] = cs.pub_ns[keep]
        series.reference_source = 'controller_state'
        if unmatched:
            notes.append(f'{unmatched} controller_state stamps match no joint_states stamp (answers to '
                         f'states the recorder did not get, or a different clock)')
        if keep.size < N:
            notes.append(f'{N - keep.size} of {N} states have no controller_state answer')
        if keep.size and np.isnan(cs.position[keep]).all():
            notes.append('controller_state carries no joint reference (empty position, as under '
                         'cartesian_impedance, which tracks a tool pose): no joint tracking figures')
        if CONTROLLER_TERMS in by:
            ct_cols = by[CONTROLLER_TERMS]
            terms = terms_table(ct_cols, js.joints)
            ct_stamp = _stamps(ct_cols)
            keep_t, pos_t, _u = _match_stamps(stamp, ct_stamp, ct_cols.log_time)
            for name, arr in terms.items():
                full = np.full((N, n), np.nan)
                full[pos_t] = arr[keep_t]
                series.terms[name] = full
    elif SETPOINT in by:
        sp = joint_table(by[SETPOINT], js.joints)
        same_clock = _same_clock(sp.stamp_ns, stamp)
        keys, base = (sp.stamp_ns, stamp) if same_clock else (sp.log_ns, series.js_log_ns)
        series.q_d = _hold(base, keys, sp.position)
        series.qd_d = _hold(base, keys, sp.velocity)
        series.reference_source = 'setpoint' + (' (by stamp)' if same_clock else ' (by receive time)')
        notes.append('no controller_state: the reference is the setpoint topic, held between messages')
    else:
        notes.append('neither controller_state nor setpoint: no reference, no tracking figures')
    if POSE_SETPOINT in by:
        series.pose_setpoint = pose_table(by[POSE_SETPOINT], stamp)
    for attr in ('q_d', 'qd_d', 'tau_cmd'):
        if getattr(series, attr) is None:
            setattr(series, attr, np.full((N, n), np.nan))
    return series
