r"""A trajectory: segments played one after the other, sampled as (q, q̇, q̈) at time t.

Built from a *spec* — a mapping, a YAML file, or the flat parameters of the setpoint generator
node — and checked against the joint limits before anything moves: a waypoint (or a sine's swing)
outside [lower, upper], a move faster than the joint velocity limit, or a stated time too short
for the move's velocity/acceleration limits is refused with a :class:`TrajectoryError` that names
the source, the waypoint/segment and the joint, and says how to fix it.

The spec (SI units: rad, rad/s, rad/s², s; m for prismatic joints)::

    joints: [j1, j2]              # optional with a model: default the model's joints, in order
    start: [0.0, 0.0]             # waypoint 0 (list in `joints` order, or {joint: value}); default 0
    max_velocity: 1.0             # default limits of every move: one number or one per joint;
    max_acceleration: 2.0         #   max_velocity defaults to the joints' velocity limits
    blend_fraction: 0.333         # trapezoid with a stated time: share of T in each blend
    limits: {lower: [...], upper: [...], velocity: [...], acceleration: [...]}   # optional overrides
    segments:
      - {type: hold, duration: 0.5}
      - {type: trapezoid, to: [0.5, -0.3], name: reach}          # fastest within the limits
      - {type: quintic, to: {j2: 0.4}, time: 3.0}                # arrive at t = 3 s (absolute)
      - {type: trapezoid, to: [0.0, 0.0], duration: 1.2, max_velocity: [2.0, 2.0]}
      - {type: sine, amplitude: [0.1, 0.0], frequency: [0.5, 0.0], phase: 0.0, duration: 4.0}
      - {type: step, to: [0.2, 0.1], duration: 2.0}
      - {type: fourier, base_frequency: 0.1, periods: 1, a: [[...K], [...K]], b: [[...], [...]]}

A ``fourier`` segment (:mod:`robot_dynamics.trajectory.fourier`: a finite Fourier series per
joint, the excitation trajectory of identification) lasts ``periods`` whole periods of
1/``base_frequency`` and must start at rest (Σ_k a_ik = 0, Σ_k k b_ik = 0); its positions,
speeds and accelerations over a period are checked against the limits.

Each segment starts where the previous one ended; ``to`` given as a mapping changes only the
joints it names. A segment's length is ``duration`` (s), or ``time`` (s since the trajectory's
start, when the segment ends: for a move, when its waypoint is reached), or, for a move with
neither, the shortest the limits allow (a step jumps at its start and then holds). Before
t = 0 the trajectory rests at ``start``; after its end it rests at the last position.
"""
from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Sequence

import numpy as np
from numpy.typing import ArrayLike

from robot_dynamics.exceptions import RobotDynamicsError
from robot_dynamics.trajectory.profiles import DEFAULT_BLEND_FRACTION, LSPB, ProfileError, Quintic
from robot_dynamics.trajectory.segments import Hold, Move, Sample, Segment, Sine, Step
from robot_dynamics.yaml_io import YAMLInputError, load_yaml_file

if TYPE_CHECKING:
    from robot_dynamics.model.robot_model import RobotModel

SEGMENT_TYPES = ('hold', 'step', 'sine', 'trapezoid', 'quintic', 'fourier')
# the kinds the setpoint generator's flat parameters describe (a fourier series needs a file)
FLAT_TYPES = ('hold', 'step', 'sine', 'trapezoid', 'quintic')
_ALIASES = {'trapezoidal': 'trapezoid', 'lspb': 'trapezoid', 'minimum_jerk': 'quintic',
            'min_jerk': 'quintic'}
_KEYS = {
    'hold': {'type', 'name', 'duration', 'time'},
    'step': {'type', 'name', 'to', 'duration', 'time'},
    'sine': {'type', 'name', 'amplitude', 'frequency', 'phase', 'duration', 'time'},
    'trapezoid': {'type', 'name', 'to', 'duration', 'time', 'max_velocity', 'max_acceleration',
                  'blend_fraction'},
    'quintic': {'type', 'name', 'to', 'duration', 'time', 'max_velocity', 'max_acceleration'},
    'fourier': {'type', 'name', 'base_frequency', 'periods', 'a', 'b'},
}
_TOP_KEYS = {'joints', 'start', 'max_velocity', 'max_acceleration', 'blend_fraction', 'limits',
             'segments', 'name', 'description'}
# slack on limit checks (rounding in the closed forms), relative
_LIMIT_SLACK = 1e-9
# the plan's point before a step's jump, s (so an interpolating follower jumps, not ramps)
JUMP_LEAD = 1e-6


class TrajectoryError(RobotDynamicsError, ValueError):
    """A trajectory spec that cannot be played: the message names source, waypoint/segment,
    joint and the fix."""


@dataclass(frozen=True)
class JointBounds:
    """Per-joint bounds in the trajectory's joint order (``inf`` where none is known)."""

    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    origin: str = 'limits'

    @classmethod
    def unbounded(cls, n: int) -> JointBounds:
        inf = np.full(n, math.inf)
        return cls(-inf, inf.copy(), inf.copy(), inf.copy(), origin='no limits')

    @classmethod
    def from_model(cls, model: RobotModel, joint_names: Sequence[str] | None = None) -> JointBounds:
        """The position and velocity limits of a :class:`~robot_dynamics.RobotModel` for
        ``joint_names`` (default all, in model order). Raises TrajectoryError for unknown joints."""
        names = list(model.joint_names if joint_names is None else joint_names)
        unknown = [j for j in names if j not in model.joint_names]
        if unknown:
            raise TrajectoryError(f'joints {unknown} are not joints of model {model.name!r} '
                                  f'(its joints: {", ".join(model.joint_names)})')
        idx = [model.joint_names.index(j) for j in names]
        lim = model.limits
        return cls(np.asarray(lim.lower, float)[idx], np.asarray(lim.upper, float)[idx],
                   np.asarray(lim.velocity, float)[idx], np.full(len(idx), math.inf),
                   origin=f'model {model.name}')


@dataclass(frozen=True)
class Waypoint:
    """A position the trajectory passes at rest (start, each move's and step's target)."""

    index: int
    name: str
    time: float
    position: np.ndarray
    segment: int        # the segment that ends here (0: the start)


class Trajectory:
    """Segments in sequence, sampled at trajectory time t (s since the start).

    Attributes: ``joint_names``, ``segments``, ``start_times`` (s), ``duration`` (s), ``source``,
    ``bounds`` (:class:`JointBounds`), ``waypoints`` (list of :class:`Waypoint`).
    """

    def __init__(self, joint_names, segments, *, source='<trajectory>', bounds=None, waypoints=None,
                 name=None):
        self.joint_names = tuple(joint_names)
        self.dof = len(self.joint_names)
        self.segments = list(segments)
        if not self.segments:
            raise TrajectoryError(f'{source}: a trajectory needs at least one segment')
        starts, t = [], 0.0
        for seg in self.segments:
            starts.append(t)
            t += seg.duration
        self.start_times = np.array(starts)
        self.duration = t
        self.source = source
        self.name = name
        self.bounds = bounds or JointBounds.unbounded(self.dof)
        self.start = self.segments[0].start.copy()
        self.end = self.segments[-1].end.copy()
        self.waypoints = waypoints if waypoints is not None else [
            Waypoint(0, 'start', 0.0, self.start, 0)]

    def __repr__(self):
        return (f'Trajectory({self.name or self.source!r}, {len(self.segments)} segments, '
                f'{self.duration:.3f} s, joints={list(self.joint_names)})')

    def _index(self, t):
        return max(0, bisect.bisect_right(self.starts_list, t) - 1)

    @property
    def starts_list(self):
        return self.start_times.tolist()

    def sample(self, t: float) -> Sample:
        """(q, q̇, q̈) at trajectory time ``t`` (s): three (n,) arrays. At rest at ``start`` for
        t < 0 and at the last position for t ≥ duration."""
        t = float(t)
        if not math.isfinite(t):
            raise ValueError(f'trajectory time must be finite, got {t}')
        if t < 0.0:
            z = np.zeros(self.dof)
            return self.start.copy(), z, z.copy()
        if t >= self.duration:
            z = np.zeros(self.dof)
            return self.end.copy(), z, z.copy()
        i = self._index(t)
        return self.segments[i].sample(t - self.start_times[i])

    def sample_many(self, times: ArrayLike) -> Sample:
        """(q, q̇, q̈) as three (m, n) arrays at the m times given."""
        times = np.asarray(times, dtype=float).ravel()
        q = np.empty((times.size, self.dof))
        qd = np.zeros_like(q)
        qdd = np.zeros_like(q)
        q[times < 0.0] = self.start
        q[times >= self.duration] = self.end
        for i, seg in enumerate(self.segments):
            t0 = self.start_times[i]
            mask = (times >= t0) & (times < t0 + seg.duration) & (times < self.duration)
            if i + 1 < len(self.segments):
                mask &= times < self.start_times[i + 1]
            if mask.any():
                q[mask], qd[mask], qdd[mask] = seg.sample(times[mask] - t0)
        return q, qd, qdd

    def plan_times(self, period: float) -> np.ndarray:
        """Sample times for the whole plan, 0..T: every ``period`` s, plus every segment boundary
        and every LSPB blend corner, each also :data:`JUMP_LEAD` s before (where the acceleration,
        or a step's position, jumps: the point before carries the left-hand value). So the points,
        interpolated with quintic Hermite polynomials
        (:class:`~robot_dynamics.trajectory.sampled.PlanSampler`), give back every hold, step,
        trapezoid and quintic exactly (to rounding) outside those 1 µs transitions, and a sine to
        ~1e-9 at 10 ms spacing."""
        if not (period > 0 and math.isfinite(period)):
            raise ValueError(f'period must be a finite number > 0 s, got {period}')
        grid = np.arange(0.0, self.duration, period)
        corners = list(self.start_times[1:]) + [self.duration]
        for t0, seg in zip(self.start_times, self.segments):
            if isinstance(seg, Move) and isinstance(seg.profile, LSPB):
                corners += [t0 + seg.profile.blend_time, t0 + seg.duration - seg.profile.blend_time]
        extra = corners + [c - JUMP_LEAD for c in corners if c > JUMP_LEAD]
        special = np.unique(np.concatenate([self.start_times, extra, [self.duration]]))
        # a grid point within 1 ns of a special one would make a near-zero interval, or stand in
        # for a corner on its wrong side: the special point wins
        near = np.abs(grid[:, None] - special[None, :]).min(axis=1) <= 1e-9 if grid.size else grid.astype(bool)
        return np.unique(np.concatenate([grid[~near], special]))

    def peaks(self) -> tuple[np.ndarray, np.ndarray]:
        """(max |q̇|, max |q̈|) per joint over the whole trajectory (closed form per segment)."""
        v = np.zeros(self.dof)
        a = np.zeros(self.dof)
        for seg in self.segments:
            sv, sa = seg.peaks()
            v, a = np.maximum(v, sv), np.maximum(a, sa)
        return v, a

    def table(self) -> str:
        """One line per segment: start/end time, kind, name, peak joint speed."""
        lines = [f'{"#":>3}  {"from":>7}  {"to":>7}  {"kind":<28} {"name":<16} peak |qd| (rad/s)']
        for i, seg in enumerate(self.segments):
            v, _ = seg.peaks()
            t0 = self.start_times[i]
            lines.append(f'{i + 1:>3}  {t0:7.3f}  {t0 + seg.duration:7.3f}  {seg.describe():<28} '
                         f'{seg.name or "":<16} {float(np.max(v)) if v.size else 0.0:.3f}')
        return '\n'.join(lines)

    def to_spec(self) -> dict:
        """The resolved spec (every duration explicit), loadable again by :func:`build_trajectory`."""
        segs = []
        for seg in self.segments:
            d = {'type': seg.kind, 'duration': float(seg.duration)}
            if seg.name:
                d['name'] = seg.name
            if isinstance(seg, (Move, Step)):
                d['to'] = [float(x) for x in seg.target]
            if isinstance(seg, Move) and isinstance(seg.profile, LSPB) and seg.duration > 0:
                # the same blends again on reload
                d['blend_fraction'] = float(seg.profile.blend_time / seg.duration)
            if seg.kind == 'fourier':
                d = {**seg.to_spec(), **({'name': seg.name} if seg.name else {})}
            if isinstance(seg, Sine):
                d['amplitude'] = seg.amplitude.tolist()
                d['frequency'] = seg.frequency.tolist()
                d['phase'] = seg.phase.tolist()
            segs.append(d)
        return {'joints': list(self.joint_names), 'start': self.start.tolist(), 'segments': segs}


# --- building from a spec ---------------------------------------------------------------------

def _where(source, what):
    return f'{source}: {what}'


def _vector(value, n, joint_names, field, where, previous=None, allow_scalar=True):
    """A per-joint vector from a list (n entries), a scalar (broadcast) or a {joint: value}
    mapping (joints not named keep ``previous``)."""
    if isinstance(value, dict):
        if previous is None:
            base = np.zeros(n)
        else:
            base = np.array(previous, dtype=float)
        for k, v in value.items():
            if k not in joint_names:
                raise TrajectoryError(f'{where}: {field} names unknown joint {k!r} '
                                      f'(joints: {", ".join(joint_names)})')
            base[joint_names.index(k)] = _number(v, f'{field}[{k}]', where)
        return base
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        if not allow_scalar:
            raise TrajectoryError(f'{where}: {field} must list {n} values (one per joint: '
                                  f'{", ".join(joint_names)}), got the single number {value}')
        return np.full(n, _number(value, field, where))
    if isinstance(value, (list, tuple, np.ndarray)):
        vals = list(value)
        if len(vals) == 1 and allow_scalar:
            vals = vals * n
        if len(vals) != n:
            raise TrajectoryError(f'{where}: {field} has {len(vals)} values, expected {n} '
                                  f'(one per joint: {", ".join(joint_names)})')
        return np.array([_number(v, f'{field}[{i}]', where) for i, v in enumerate(vals)])
    raise TrajectoryError(f'{where}: {field} must be a number, a list of {n} numbers or a '
                          f'{{joint: value}} mapping, got {value!r}')


def _number(value, field, where):
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise TrajectoryError(f'{where}: {field} must be a number, got {value!r}')
    v = float(value)
    if not math.isfinite(v):
        raise TrajectoryError(f'{where}: {field} must be finite, got {value!r}')
    return v


def _positive_vector(value, n, names, field, where, allow_zero=False):
    vec = _vector(value, n, names, field, where)
    bad = (vec < 0) if allow_zero else (vec <= 0)
    if bad.any():
        j = int(np.flatnonzero(bad)[0])
        raise TrajectoryError(f'{where}: {field} for joint {names[j]!r} must be '
                              f'{">= 0" if allow_zero else "> 0"}, got {vec[j]}')
    return vec


def _fmt(x):
    return f'{x:.6g}'


def _check_position(q, bounds, names, where, what):
    """Refuse a position outside [lower, upper], naming the joint."""
    for j, name in enumerate(names):
        lo, hi = bounds.lower[j], bounds.upper[j]
        slack = _LIMIT_SLACK * max(1.0, abs(lo), abs(hi)) if math.isfinite(lo) and math.isfinite(hi) else 0.0
        if q[j] < lo - slack or q[j] > hi + slack:
            side = 'below its lower' if q[j] < lo else 'above its upper'
            raise TrajectoryError(
                f'{where}: {what} joint {name!r} = {_fmt(q[j])} is {side} limit '
                f'{_fmt(lo if q[j] < lo else hi)} ({bounds.origin}: [{_fmt(lo)}, {_fmt(hi)}] rad or m); '
                f'move it inside the limits')


def _check_rates(seg, bounds, names, where):
    v, a = seg.peaks()
    for j, name in enumerate(names):
        if v[j] > bounds.velocity[j] * (1 + _LIMIT_SLACK):
            raise TrajectoryError(
                f'{where}: joint {name!r} would move at {_fmt(v[j])} rad/s, above its velocity limit '
                f'{_fmt(bounds.velocity[j])} ({bounds.origin}); lower the amplitude/frequency or '
                f'lengthen the move')
        if a[j] > bounds.acceleration[j] * (1 + _LIMIT_SLACK):
            raise TrajectoryError(
                f'{where}: joint {name!r} would accelerate at {_fmt(a[j])} rad/s^2, above its '
                f'acceleration limit {_fmt(bounds.acceleration[j])}; lower the amplitude/frequency '
                f'or lengthen the move')


def _merge_bounds(base: JointBounds, overrides, names, source) -> JointBounds:
    if not overrides:
        return base
    if not isinstance(overrides, dict):
        raise TrajectoryError(f'{source}: limits must be a mapping with lower/upper/velocity/'
                              f'acceleration, got {overrides!r}')
    unknown = set(overrides) - {'lower', 'upper', 'velocity', 'acceleration'}
    if unknown:
        raise TrajectoryError(f'{source}: limits has unknown keys {sorted(unknown)} '
                              f'(allowed: lower, upper, velocity, acceleration)')
    n = len(names)
    fields = {}
    for key in ('lower', 'upper', 'velocity', 'acceleration'):
        if key in overrides:
            fields[key] = _vector(overrides[key], n, list(names), f'limits.{key}', source)
        else:
            fields[key] = getattr(base, key)
    if np.any(fields['lower'] > fields['upper']):
        j = int(np.flatnonzero(fields['lower'] > fields['upper'])[0])
        raise TrajectoryError(f'{source}: limits for joint {names[j]!r}: lower '
                              f'{fields["lower"][j]} > upper {fields["upper"][j]}')
    return JointBounds(fields['lower'], fields['upper'], fields['velocity'], fields['acceleration'],
                       origin=f'{base.origin} + limits of {source}')


def build_trajectory(spec: dict, *, joint_names: Sequence[str] | None = None, model: RobotModel | None = None,
                     bounds: JointBounds | None = None, source: str = '<trajectory>',
                     resolve_paths_from: str | Path | None = None) -> Trajectory:
    """Build and check a :class:`Trajectory` from a spec mapping (format: module docstring).

    Args:
        spec: the mapping (a top-level ``trajectory:`` key is unwrapped).
        joint_names: the joints, in order, if the spec does not list them (default: the model's).
        model: a RobotModel whose position/velocity limits the trajectory must respect.
        bounds: explicit :class:`JointBounds` (instead of, or after, the model's).
        source: how errors name the spec (a file path).
    Raises:
        TrajectoryError: a malformed spec, or a waypoint/move outside the limits.
    """
    if isinstance(spec, dict) and set(spec) == {'trajectory'}:
        spec = spec['trajectory']
    if not isinstance(spec, dict):
        raise TrajectoryError(f'{source}: a trajectory spec must be a mapping, got {type(spec).__name__}')
    unknown = set(spec) - _TOP_KEYS
    if unknown:
        raise TrajectoryError(f'{source}: unknown keys {sorted(unknown)} (allowed: {", ".join(sorted(_TOP_KEYS))})')

    names = spec.get('joints', joint_names)
    if names is None and model is not None:
        names = model.joint_names
    if not names:
        raise TrajectoryError(f'{source}: no joint names: list them under `joints:` or give a model')
    names = [str(n) for n in names]
    if len(set(names)) != len(names):
        raise TrajectoryError(f'{source}: joints has duplicates: {names}')
    if joint_names is not None and list(joint_names) != names:
        raise TrajectoryError(f'{source}: joints {names} differ from the joints asked for '
                              f'{list(joint_names)}; make them the same (order included)')
    n = len(names)
    if bounds is None:
        bounds = JointBounds.from_model(model, names) if model is not None else JointBounds.unbounded(n)
    bounds = _merge_bounds(bounds, spec.get('limits'), names, source)

    default_v = _positive_vector(spec['max_velocity'], n, names, 'max_velocity', source) \
        if 'max_velocity' in spec else bounds.velocity.copy()
    default_a = _positive_vector(spec['max_acceleration'], n, names, 'max_acceleration', source) \
        if 'max_acceleration' in spec else bounds.acceleration.copy()
    default_blend = _number(spec.get('blend_fraction', DEFAULT_BLEND_FRACTION), 'blend_fraction', source)

    start = _vector(spec.get('start', [0.0] * n), n, names, 'start', source, previous=np.zeros(n),
                    allow_scalar=False)
    _check_position(start, bounds, names, source, 'waypoint 0 (start):')

    raw_segments = spec.get('segments')
    if not isinstance(raw_segments, list) or not raw_segments:
        raise TrajectoryError(f'{source}: `segments` must be a non-empty list of moves '
                              f'(types: {", ".join(SEGMENT_TYPES)})')

    segments: list[Segment] = []
    waypoints = [Waypoint(0, 'start', 0.0, start.copy(), 0)]
    q, t = start.copy(), 0.0
    for k, raw in enumerate(raw_segments, start=1):
        if not isinstance(raw, dict) or 'type' not in raw:
            raise TrajectoryError(f'{source}: segment {k} must be a mapping with a `type` '
                                  f'({", ".join(SEGMENT_TYPES)}), got {raw!r}')
        kind = _ALIASES.get(str(raw['type']).lower(), str(raw['type']).lower())
        label = raw.get('name')
        where = f'{source}: segment {k}' + (f' ({label!r}, {kind})' if label else f' ({kind})')
        if kind not in SEGMENT_TYPES:
            raise TrajectoryError(f'{where}: unknown type {raw["type"]!r} (types: {", ".join(SEGMENT_TYPES)})')
        extra = set(raw) - _KEYS[kind]
        if extra:
            raise TrajectoryError(f'{where}: unknown keys {sorted(extra)} for a {kind} '
                                  f'(allowed: {", ".join(sorted(_KEYS[kind]))})')
        if 'duration' in raw and 'time' in raw:
            raise TrajectoryError(f'{where}: give `duration` or `time`, not both')
        duration = None
        if 'duration' in raw:
            duration = _number(raw['duration'], 'duration', where)
            if duration < 0:
                raise TrajectoryError(f'{where}: duration must be >= 0 s, got {duration}')
        elif 'time' in raw:
            at = _number(raw['time'], 'time', where)
            if at < t or (at == t and kind != 'step'):
                raise TrajectoryError(f'{where}: time {at} s (when this segment ends) is not after the '
                                      f'previous segment ends ({t:.6g} s); times count from the '
                                      f'trajectory start')
            duration = at - t

        wp_label = f'waypoint {len(waypoints)}' + (f' ({label!r})' if label else '')
        if kind == 'hold':
            if duration is None or duration <= 0:
                raise TrajectoryError(f'{where}: a hold needs a duration > 0 s (or a time)')
            seg = Hold(q, duration, name=label)
        elif kind == 'step':
            if 'to' not in raw:
                raise TrajectoryError(f'{where}: a step needs `to` (the position to jump to)')
            target = _vector(raw['to'], n, names, 'to', where, previous=q, allow_scalar=False)
            _check_position(target, bounds, names, where, f'{wp_label}:')
            seg = Step(q, target, duration or 0.0, name=label)
        elif kind == 'sine':
            if duration is None or duration <= 0:
                raise TrajectoryError(f'{where}: a sine needs a duration > 0 s (or a time)')
            for key in ('amplitude', 'frequency'):
                if key not in raw:
                    raise TrajectoryError(f'{where}: a sine needs `{key}` (one number or one per joint)')
            amp = _vector(raw['amplitude'], n, names, 'amplitude', where)
            freq = _positive_vector(raw['frequency'], n, names, 'frequency', where, allow_zero=True)
            phase = _vector(raw.get('phase', 0.0), n, names, 'phase', where)
            seg = Sine(q, amp, freq, duration, phase=phase, name=label)
            lo, hi = seg.position_range()
            _check_position(lo, bounds, names, where, 'the sine\'s lowest point:')
            _check_position(hi, bounds, names, where, 'the sine\'s highest point:')
            _check_rates(seg, bounds, names, where)
        elif kind == 'fourier':
            if duration is not None:
                raise TrajectoryError(f'{where}: a fourier segment lasts `periods` whole periods; '
                                      f'give periods, not duration/time')
            seg = _fourier_segment(raw, q, n, names, where)
            lo, hi = seg.position_range()
            _check_position(lo, bounds, names, where, 'the series\' lowest point:')
            _check_position(hi, bounds, names, where, 'the series\' highest point:')
            _check_rates(seg, bounds, names, where)
        else:   # trapezoid / quintic
            if 'to' not in raw:
                raise TrajectoryError(f'{where}: a {kind} move needs `to` (the waypoint)')
            target = _vector(raw['to'], n, names, 'to', where, previous=q, allow_scalar=False)
            _check_position(target, bounds, names, where, f'{wp_label}:')
            vmax = _positive_vector(raw['max_velocity'], n, names, 'max_velocity', where) \
                if 'max_velocity' in raw else default_v
            amax = _positive_vector(raw['max_acceleration'], n, names, 'max_acceleration', where) \
                if 'max_acceleration' in raw else default_a
            over = vmax > bounds.velocity * (1 + _LIMIT_SLACK)
            if over.any():
                j = int(np.flatnonzero(over)[0])
                raise TrajectoryError(f'{where}: max_velocity {_fmt(vmax[j])} for joint {names[j]!r} '
                                      f'exceeds its velocity limit {_fmt(bounds.velocity[j])} ({bounds.origin})')
            vmax = np.minimum(vmax, bounds.velocity)
            amax = np.minimum(amax, bounds.acceleration)
            delta = target - q
            moving = np.abs(delta) > 0
            if not moving.any():
                if duration is None or duration <= 0:
                    raise TrajectoryError(f'{where}: {wp_label} equals the current position: give a '
                                          f'duration (a hold), or move somewhere')
                seg = Hold(q, duration, name=label)
            else:
                v_s = float(np.min(vmax[moving] / np.abs(delta[moving])))
                a_s = float(np.min(amax[moving] / np.abs(delta[moving])))
                try:
                    if kind == 'trapezoid':
                        blend = _number(raw.get('blend_fraction', default_blend), 'blend_fraction', where)
                        profile = LSPB.fastest(v_s, a_s) if duration is None else \
                            LSPB.with_duration(duration, v_s, a_s, blend)
                    else:
                        profile = Quintic.fastest(v_s, a_s) if duration is None else \
                            Quintic.with_duration(duration, v_s, a_s)
                except ProfileError as exc:
                    hint = (' (give a longer duration or a later time, or raise max_velocity/'
                            'max_acceleration)' if duration is not None else ', top level or in the segment')
                    raise TrajectoryError(f'{where}: {exc}{hint}') from None
                seg = Move(q, target, profile, name=label)
                _check_rates(seg, bounds, names, where)
        segments.append(seg)
        t += seg.duration
        if seg.target is not None:
            waypoints.append(Waypoint(len(waypoints), label or f'waypoint {len(waypoints)}', t
                                      if kind != 'step' else t - seg.duration, seg.target, k))
        q = seg.end.copy()
    return Trajectory(names, segments, source=source, bounds=bounds, waypoints=waypoints,
                      name=spec.get('name'))


def _fourier_segment(raw, q, n, names, where):
    from robot_dynamics.trajectory.fourier import Fourier, rest_violation
    for key in ('base_frequency', 'a', 'b'):
        if key not in raw:
            raise TrajectoryError(f'{where}: a fourier segment needs `{key}` (base_frequency in Hz; a, b: '
                                  f'one list of K coefficients per joint, rad/s)')
    f = _number(raw['base_frequency'], 'base_frequency', where)
    if not f > 0:
        raise TrajectoryError(f'{where}: base_frequency must be > 0 Hz, got {f}')
    periods = raw.get('periods', 1)
    if isinstance(periods, bool) or not isinstance(periods, int) or periods < 1:
        raise TrajectoryError(f'{where}: periods must be a whole number >= 1, got {periods!r}')
    coeffs = []
    for key in ('a', 'b'):
        v = raw[key]
        ok = isinstance(v, list) and len(v) == n and all(isinstance(r, list) and r for r in v)
        if ok:
            try:
                arr = np.array(v, dtype=float)
            except (TypeError, ValueError):
                ok = False
        if not ok or arr.ndim != 2 or not np.isfinite(arr).all():
            raise TrajectoryError(f'{where}: `{key}` must be {n} lists (one per joint: {", ".join(names)}) '
                                  f'of the same number K of finite coefficients, got {v!r}')
        coeffs.append(arr)
    a, b = coeffs
    if a.shape != b.shape:
        raise TrajectoryError(f'{where}: a and b must have the same number of harmonics, got {a.shape[1]} '
                              f'and {b.shape[1]}')
    v0, a0 = rest_violation(a, b, f)
    K = a.shape[1]
    tol_v = 1e-9 * K * max(float(np.abs(a).max()), float(np.abs(b).max()), 1e-12)
    bad = np.flatnonzero((v0 > tol_v) | (a0 > tol_v * 2 * math.pi * f * K))
    if bad.size:
        j = int(bad[0])
        raise TrajectoryError(f'{where}: joint {names[j]!r} does not start at rest (q_dot(0) = sum_k a_k = '
                              f'{_fmt(a[j].sum())}, sum_k k b_k = '
                              f'{_fmt((b[j] * np.arange(1, b.shape[1] + 1)).sum())}); '
                              f'choose the coefficients so that both sums are 0 (robot-dynamics excite does)')
    return Fourier(q, a, b, f, periods, name=raw.get('name'))


def load_trajectory(path: str | Path, *, joint_names: Sequence[str] | None = None,
                    model: RobotModel | None = None, bounds: JointBounds | None = None) -> Trajectory:
    """Read a trajectory YAML file (format: module docstring) and build it."""
    p = Path(path)
    try:
        spec = load_yaml_file(p)
    except OSError as exc:
        raise TrajectoryError(f'{p}: cannot read the trajectory file ({exc.strerror})') from None
    except YAMLInputError as exc:   # one line that starts with the file name
        raise TrajectoryError(str(exc)) from None
    return build_trajectory(spec, joint_names=joint_names, model=model, bounds=bounds, source=str(p))


def spec_from_parameters(values: dict, joint_names: Sequence[str]) -> dict:
    """The spec that the setpoint generator's flat parameters describe (one kind of trajectory).

    ``values`` keys: ``trajectory_type`` (hold, step, sine, trapezoid, quintic), ``start``,
    ``waypoints`` (row after row, n values per waypoint), ``times`` (arrival time of each
    waypoint, s since the start; step: the time of each jump; empty = as fast as the limits
    allow), ``max_velocity``, ``max_acceleration`` (empty, one value, or n), ``amplitude``,
    ``frequency``, ``phase`` (sine), ``duration`` (hold, sine: its length; step: how long the last
    target is held before the end).
    """
    names = list(joint_names)
    n = len(names)
    kind = _ALIASES.get(values.get('trajectory_type', 'hold'), values.get('trajectory_type', 'hold'))
    where = 'parameters'
    if kind == 'fourier':
        raise TrajectoryError(f'{where}: a fourier trajectory needs its coefficients from a file: set '
                              f'trajectory_file (robot-dynamics excite MODEL writes one)')
    if kind not in FLAT_TYPES:
        raise TrajectoryError(f'{where}: trajectory_type must be one of {", ".join(FLAT_TYPES)}, got {kind!r}')
    spec = {'joints': names}
    start = list(values.get('start') or [])
    if start:
        spec['start'] = start
    for key in ('max_velocity', 'max_acceleration'):
        if values.get(key):
            spec[key] = list(values[key])
    flat = list(values.get('waypoints') or [])
    if len(flat) % n:
        raise TrajectoryError(f'{where}: waypoints has {len(flat)} values, not a multiple of the '
                              f'{n} joints ({", ".join(names)}); list them row after row')
    rows = [flat[i:i + n] for i in range(0, len(flat), n)]
    times = list(values.get('times') or [])
    duration = float(values.get('duration', 0.0) or 0.0)
    if times and len(times) != len(rows):
        raise TrajectoryError(f'{where}: times has {len(times)} values for {len(rows)} waypoints; '
                              f'give one arrival time per waypoint, or none')
    segs = []
    if kind == 'hold':
        segs.append({'type': 'hold', 'duration': duration if duration > 0 else 1.0})
    elif kind == 'sine':
        segs.append({'type': 'sine', 'amplitude': list(values.get('amplitude') or [0.0]),
                     'frequency': list(values.get('frequency') or [0.0]),
                     'phase': list(values.get('phase') or [0.0]), 'duration': duration})
    elif kind == 'step':
        if not rows:
            raise TrajectoryError(f'{where}: trajectory_type step needs waypoints (the positions to jump to)')
        if not times:
            raise TrajectoryError(f'{where}: trajectory_type step needs times (when each jump happens)')
        if times[0] > 0:
            segs.append({'type': 'hold', 'duration': float(times[0])})
        for i, row in enumerate(rows):
            end = float(times[i + 1]) if i + 1 < len(rows) else float(times[i]) + duration
            if end < float(times[i]):
                raise TrajectoryError(f'{where}: times must not decrease, got {times}')
            segs.append({'type': 'step', 'to': row, 'duration': end - float(times[i])})
    else:
        if not rows:
            raise TrajectoryError(f'{where}: trajectory_type {kind} needs waypoints')
        for i, row in enumerate(rows):
            seg = {'type': kind, 'to': row}
            if times:
                seg['time'] = float(times[i])
            segs.append(seg)
        if duration > 0:
            segs.append({'type': 'hold', 'duration': duration})
    spec['segments'] = segs
    return spec
