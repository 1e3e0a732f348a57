"""Topic-level fuzzing (issue 16): hypothesis generates messages and publishes them to running
torque_controller (pd_gravity, computed_torque, cartesian_impedance; planar_2r) and
simulated_plant processes, on every input topic they have.

Generated: JointState on ``joint_states`` and ``setpoint`` (names drawn from the joints plus
unknown and duplicate ones, arrays of length 0 … n+3, values among NaN, ±Inf, ±1e308, −0.0, the
bounds and just beyond them, any float; stamps zero, negative, far future, nanoseconds beyond a
second), WrenchStamped on ``wrench`` (any frame_id), JointTrajectory on ``~/joint_trajectory``
(names drawn like JointState's, 0–5 points, arrays of any length with the same values,
``time_from_start`` increasing, equal, decreasing, negative or with nanoseconds beyond a second,
stamps zero, just past, just ahead of the node's clock or anything; also well formed ones with
those values, and valid ones; each batch is followed by valid states stamped now, so that an
accepted trajectory is started and sampled), PoseStamped on ``pose_setpoint`` and TwistStamped
on ``twist_setpoint`` (frame_id among '', the base frames, the tool's, links and any text;
positions and twists with the special values; quaternions zero, unit, near unit, far off, huge,
NaN; zeros that clear the twist; cartesian_impedance computes with them in the states that follow
each batch, pd_gravity keeps and counts the pose), Float64MultiArray on ``effort_commands`` (any
length, a nonsense ``layout.dim``), WrenchStamped on the plant's ``external_wrench`` (frames and
values as for the pose, zeros that clear it, huge wrenches in range: each batch is followed by a
command, so that the plant integrates the wrench in force, and may fault on its velocity bound,
then ~/reset), and raw bytes on every topic (garbage, a CDR header and garbage, a valid message
truncated or with a byte changed), published serialized through rclpy's publisher.

Each example is a batch of 1–4 messages; after it (every message handled, as the node's
``*.received`` counters in /diagnostics say), the invariants:
* the processes are alive;
* the node's rejection counters grew by exactly the number of invalid messages of the batch, its
  accepted counter by the others (the oracle below states what is valid, independently of the
  node's code: for bytes, whether rclpy can deserialize them at all, then the rules);
* every ``effort_commands`` value is finite and within the effort limits, every
  ``controller_state`` and ``controller_terms`` value finite, one command per accepted state;
* every ``joint_states`` value of the plant finite, its effort within the limits while no
  external wrench is in force; while the brakes hold, its effort g(q) − Jᵀ W with the wrench in
  force, whenever that arrived (the brakes' torque is not bound by the motors' limits);
* a near-unit quaternion counted as normalised, the external wrench in force the last valid one.

A process that dies is restarted before the next example, so a failure shrinks to a minimal
batch (hypothesis prints it): put that into a named test in test_hostile_input.py.

Budget: FUZZ_EXAMPLES examples per test (default 40, ~0.05–0.2 s each: the whole module takes
~45 s in ``make test``), derandomized so that ``make test`` is repeatable. A longer, random fuzz:
``ROBOT_DYNAMICS_FUZZ_EXAMPLES=2000 pytest test/integration/test_fuzz_topics.py`` (a random seed
each run; hypothesis prints the seed of a failure).
"""
import math
import os
import struct
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robot_dynamics.bounds import ACCELERATION_BOUND, EFFORT_BOUND, POSITION_BOUND, VELOCITY_BOUND
from test.integration.hostile_rig import (
    CARTESIAN,
    CONTROLLERS,
    LIMITS,
    PLANAR,
    PLANT_NS,
    Rig,
    all_finite,
    js,
    jt,
    pose,
    rejected,
    twist,
    wrench_stamped,
)


def _planar_limits():
    import robot_dynamics as rd
    m = rd.load_model('planar_2r')
    return {j: (lo, hi) for j, lo, hi in zip(m.joint_names, m.limits.lower, m.limits.upper)}


JOINT_LIMITS = _planar_limits()       # position limits per joint name (rad)
_ENV_EXAMPLES = os.environ.get('ROBOT_DYNAMICS_FUZZ_EXAMPLES')
FUZZ_EXAMPLES = int(_ENV_EXAMPLES or 40)
FUZZ = settings(max_examples=FUZZ_EXAMPLES, deadline=None, derandomize=_ENV_EXAMPLES is None, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                       HealthCheck.function_scoped_fixture], print_blob=True)
SETTLE = 30.0        # s for a batch to be handled (a few ms normally; a loaded machine, a DDS resend)
BASE_FRAMES = ('', 'universe', 'base')     # planar_2r's frames fixed to the base (parentJoint 0)

# --- what is valid (the oracle) ----------------------------------------------------------------


def _ok(values, bound):
    return all(math.isfinite(x) and abs(x) <= bound for x in values)


def valid_joint_state(msg, *, setpoint):
    names, p, v, e = list(msg.name), list(msg.position), list(msg.velocity), list(msg.effort)
    n = len(names)
    if any(len(a) not in (0, n) for a in (p, v, e)):
        return False
    if not (_ok(p, POSITION_BOUND) and _ok(v, VELOCITY_BOUND) and _ok(e, EFFORT_BOUND)):
        return False
    if not p or (not v and not setpoint) or len(set(names)) != n:
        return False
    if setpoint and any(nm not in PLANAR for nm in names):
        return False
    return all(j in names for j in PLANAR)


def valid_wrench(msg):
    f, t = msg.wrench.force, msg.wrench.torque
    return _ok([f.x, f.y, f.z, t.x, t.y, t.z], EFFORT_BOUND) and msg.header.frame_id in BASE_FRAMES


def valid_joint_trajectory(msg):
    """doc/torque_controller.md, "Following a JointTrajectory": no points = stop (whatever the
    names); else every controlled joint once and nothing else, per point one position per joint
    and velocities / accelerations empty or one per joint, every value finite and within the
    input bounds, time_from_start (sec + nanosec, as it is) >= 0 and strictly increasing, every
    position within its joint's limits (planar_2r's)."""
    names, points = list(msg.joint_names), list(msg.points)
    if not points:
        return True
    n = len(names)
    if len(set(names)) != n or sorted(names) != sorted(PLANAR):
        return False
    prev = -1
    for p in points:
        if len(p.positions) != n or len(p.velocities) not in (0, n) or len(p.accelerations) not in (0, n):
            return False
        if not (_ok(p.positions, POSITION_BOUND) and _ok(p.velocities, VELOCITY_BOUND)
                and _ok(p.accelerations, ACCELERATION_BOUND)):
            return False
        if not all(JOINT_LIMITS[j][0] <= x <= JOINT_LIMITS[j][1] for j, x in zip(names, p.positions)):
            return False
        t = p.time_from_start.sec * 1_000_000_000 + p.time_from_start.nanosec
        if t <= prev:
            return False
        prev = t
    return True


def _frame_ok(frame_id):
    """doc/torque_controller.md, doc/simulated_plant.md: '' or a frame fixed to the base (planar_2r:
    universe, base); tool, link and unknown frames move or do not exist."""
    return frame_id in BASE_FRAMES


QUATERNION_TOLERANCE = 0.1     # doc/torque_controller.md: a norm within 0.1 of 1 is normalised, else refused
UNIT = 1e-9                    # what counts as norm 1 (not normalised, not counted)


def _quaternion_norm(o):
    return math.sqrt(o.x * o.x + o.y * o.y + o.z * o.z + o.w * o.w)


def valid_pose(msg):
    """doc/torque_controller.md, Bad input: finite, |position| <= 1e6 m, the frame '' or fixed
    to the base, the quaternion's norm within 0.1 of 1 (zero and NaN refused)."""
    p, o = msg.pose.position, msg.pose.orientation
    if not _ok([p.x, p.y, p.z], POSITION_BOUND) or not _ok([o.x, o.y, o.z, o.w], math.inf):
        return False
    return _frame_ok(msg.header.frame_id) and abs(_quaternion_norm(o) - 1.0) <= QUATERNION_TOLERANCE


def normalised(msg):
    """A valid pose whose quaternion is not of norm 1: normalised and counted."""
    return valid_pose(msg) and abs(_quaternion_norm(msg.pose.orientation) - 1.0) > UNIT


def valid_twist(msg):
    v, w = msg.twist.linear, msg.twist.angular
    return _ok([v.x, v.y, v.z, w.x, w.y, w.z], VELOCITY_BOUND) and _frame_ok(msg.header.frame_id)


def wrench_values(msg):
    f, t = msg.wrench.force, msg.wrench.torque
    return [f.x, f.y, f.z, t.x, t.y, t.z]


def valid_external_wrench(msg):
    """doc/simulated_plant.md, topics: refused when NaN/±Inf, a component > 1e9 or a frame that
    is not fixed to the base."""
    return _ok(wrench_values(msg), EFFORT_BOUND) and _frame_ok(msg.header.frame_id)


def valid_command(msg):
    return len(msg.data) == 2 and _ok(msg.data, EFFORT_BOUND)


def decoded(item, msg_type):
    """The message a published item is (None: bytes that are no message of the type)."""
    if not isinstance(item, bytes):
        return item
    from rclpy.serialization import deserialize_message
    try:
        return deserialize_message(item, msg_type)
    except Exception:
        return None


# --- what is generated ---------------------------------------------------------------------------

SPECIAL = [math.nan, math.inf, -math.inf, 1e308, -1e308, -0.0, 0.0, 5e-324, POSITION_BOUND, -VELOCITY_BOUND,
           POSITION_BOUND * (1 + 1e-15), EFFORT_BOUND, -EFFORT_BOUND * (1 + 1e-15), 1e200, 1e307]
VALUES = st.one_of(st.sampled_from(SPECIAL), st.floats(-3.0, 3.0), st.floats(width=64))
NAMES = st.sampled_from(PLANAR + ['gripper', '', 'joint1 ', 'JOINT1', 'j' * 300, 'ümlaut/ß'])
SEC = st.one_of(st.just(0), st.sampled_from([-1, -2**31, 2**31 - 1, 1]), st.integers(-2**31, 2**31 - 1))
NSEC = st.one_of(st.just(0), st.integers(0, 2**32 - 1))


PLAIN = st.floats(-3.0, 3.0)       # what a sane message carries


@st.composite
def joint_state(draw, values=VALUES):
    names = draw(st.one_of(st.permutations(PLANAR), st.permutations(PLANAR + ['gripper']),
                           st.lists(NAMES, max_size=5)))
    n = len(names)

    def array():
        k = draw(st.one_of(st.just(n), st.just(0), st.integers(0, len(PLANAR) + 3)))
        return draw(st.lists(values, min_size=k, max_size=k))
    return js(names, array(), array(), array(), sec=draw(SEC), nanosec=draw(NSEC))


@st.composite
def sane_joint_state(draw):
    """Mostly valid: the joints (maybe a gripper too) in any order, plain numbers."""
    names = draw(st.one_of(st.permutations(PLANAR), st.permutations(PLANAR + ['gripper'])))
    n = len(names)
    arrays = [draw(st.lists(PLAIN, min_size=n, max_size=n)) for _ in range(2)]
    effort = draw(st.one_of(st.just([]), st.lists(PLAIN, min_size=n, max_size=n)))
    return js(names, *arrays, effort, sec=draw(SEC), nanosec=draw(NSEC))


@st.composite
def wrench(draw, values=st.one_of(VALUES, PLAIN)):
    from geometry_msgs.msg import WrenchStamped
    m = WrenchStamped()
    m.header.frame_id = draw(st.one_of(st.sampled_from(BASE_FRAMES + ('tool', 'link1', 'map')),
                                       st.text(max_size=20)))
    m.header.stamp.sec, m.header.stamp.nanosec = draw(SEC), draw(NSEC)
    for vec in (m.wrench.force, m.wrench.torque):
        vec.x, vec.y, vec.z = (draw(values) for _ in range(3))
    return m


FRAMES = st.one_of(st.sampled_from(BASE_FRAMES + ('tool', 'link1', 'link2', 'joint2', 'map', 'world', 'base ',
                                                  'BASE', '/base', 'base_link')),
                   st.text(max_size=20))
SANE_FRAMES = st.one_of(st.sampled_from(BASE_FRAMES), st.sampled_from(BASE_FRAMES), st.just('tool'))


def _clear_of_the_edges(q):
    """Not within 1e-12 of a norm the rules decide at (1 ± 0.1, 1 ± 1e-9): the node's sum of
    squares may round differently from the oracle's there."""
    x = abs(math.sqrt(sum(c * c for c in q)) - 1.0) if all(math.isfinite(c) for c in q) else math.nan
    return not any(abs(x - edge) < 1e-12 for edge in (QUATERNION_TOLERANCE, UNIT))


@st.composite
def _unit(draw):
    q = draw(st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4))
    n = math.sqrt(sum(c * c for c in q))
    if n < 0.1:
        return [0.0, 0.0, 0.0, 1.0]
    return [c / n for c in q]


def quaternion(hostile=True):
    """Unit, near unit (norm within 0.1 of 1), and with ``hostile`` also zero, far off, huge,
    NaN/±Inf and anything."""
    unit = st.one_of(st.just([0.0, 0.0, 0.0, 1.0]), st.just([0.0, 0.0, 1.0, 0.0]), _unit())
    near = st.one_of(st.sampled_from([1e-12, -1e-12, 1e-6, -1e-6, 0.05, -0.05, 0.0999, -0.0999]),
                     st.floats(-0.0999, 0.0999))
    kinds = [st.tuples(unit, near).map(lambda t: [c * (1 + t[1]) for c in t[0]]), unit]
    if hostile:
        far = st.one_of(st.sampled_from([0.0, 1e-300, 0.5, 0.8999, 1.1001, 2.0, 1e3, 1e6, 1e7, 1e300]),
                        st.floats(0.0, 10.0))
        kinds += [st.just([0.0, 0.0, 0.0, 0.0]), st.tuples(unit, far).map(lambda t: [c * t[1] for c in t[0]]),
                  st.lists(VALUES, min_size=4, max_size=4)]
    return st.one_of(*kinds).filter(_clear_of_the_edges)


@st.composite
def pose_setpoint(draw, values=st.one_of(VALUES, PLAIN), frames=FRAMES, quaternions=quaternion()):
    return pose(draw(frames), [draw(values) for _ in range(3)], draw(quaternions), sec=draw(SEC),
                nanosec=draw(NSEC))


def sane_pose_setpoint():
    """Mostly valid: a base frame (sometimes the tool's), a position within a few metres (planar_2r
    reaches 2 m), a unit or near-unit quaternion."""
    return pose_setpoint(values=PLAIN, frames=SANE_FRAMES, quaternions=quaternion(hostile=False))


@st.composite
def twist_setpoint(draw, values=st.one_of(VALUES, PLAIN), frames=FRAMES):
    zero = draw(st.integers(0, 5)) == 0        # zeros clear the twist
    return twist(draw(frames), [0.0] * 6 if zero else [draw(values) for _ in range(6)], sec=draw(SEC),
                 nanosec=draw(NSEC))


@st.composite
def external_wrench(draw, values=st.one_of(VALUES, PLAIN), frames=FRAMES, huge=True):
    """With ``huge``, also plain values but one component huge and in range (up to 1e9 N: the
    plant faults on its velocity bound and is reset)."""
    kind = draw(st.sampled_from(['values', 'zero', 'values', 'huge'] if huge else ['values', 'zero', 'values']))
    if kind == 'zero':
        w = [0.0] * 6                          # zeros clear the wrench
    elif kind == 'huge':
        w = [draw(PLAIN) for _ in range(6)]
        w[draw(st.integers(0, 5))] = draw(st.sampled_from([1e4, -1e6, EFFORT_BOUND, -EFFORT_BOUND]))
    else:
        w = [draw(values) for _ in range(6)]
    return wrench_stamped(draw(frames), w, sec=draw(SEC), nanosec=draw(NSEC))


@st.composite
def command(draw, values=VALUES):
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension
    m = Float64MultiArray()
    m.data = draw(st.one_of(st.lists(values, max_size=len(PLANAR) + 3),
                            st.lists(PLAIN, min_size=len(PLANAR), max_size=len(PLANAR))))
    m.layout.dim = [MultiArrayDimension(label=draw(st.text(max_size=8)), size=draw(st.integers(0, 2**32 - 1)),
                                        stride=draw(st.integers(0, 2**32 - 1)))
                    for _ in range(draw(st.integers(0, 3)))]
    m.layout.data_offset = draw(st.integers(0, 2**32 - 1))
    return m


TFS_STEPS = st.one_of(st.integers(1, 2 * 10**9), st.sampled_from([0, -1, -10**9, 1]),
                      st.integers(-2 * 10**9, 2 * 10**9))      # ns from the previous point's time


def _duration(draw, prev_ns):
    """A time_from_start (sec, nanosec): after, equal to or before the previous one, negative,
    or nanosec beyond a second."""
    if draw(st.integers(0, 4)) == 0:
        return draw(SEC), draw(NSEC)
    sec, nsec = divmod(prev_ns + draw(TFS_STEPS), 1_000_000_000)
    if draw(st.integers(0, 5)) == 0 and sec > 0:
        sec, nsec = sec - 1, nsec + 1_000_000_000        # the same time, nanosec beyond 1e9
    return max(min(sec, 2**31 - 1), -2**31), nsec


def _stamp(draw):
    """header.stamp: zero (start now), a little in the past or the future of the node's clock, or anything."""
    kind = draw(st.integers(0, 3))
    if kind == 0:
        return 0, 0
    if kind == 3:
        return draw(SEC), draw(NSEC)
    sec, nsec = divmod(time.time_ns() + draw(st.integers(-2 * 10**9, 2 * 10**9)), 1_000_000_000)
    return sec, nsec


@st.composite
def joint_trajectory(draw, values=VALUES):
    names = draw(st.one_of(st.permutations(PLANAR), st.permutations(PLANAR + ['gripper']),
                           st.lists(NAMES, max_size=4)))
    n = len(names)

    def array(empty_ok):
        k = draw(st.one_of(st.just(n), st.just(0) if empty_ok else st.just(n), st.integers(0, len(PLANAR) + 3)))
        return draw(st.lists(values, min_size=k, max_size=k))
    points, prev = [], 0
    for _ in range(draw(st.integers(0, 5))):
        sec, nsec = _duration(draw, prev)
        prev = sec * 1_000_000_000 + nsec
        points.append((array(False), array(True), array(True), (sec, nsec)))
    return jt(names, points, *_stamp(draw))


@st.composite
def sane_joint_trajectory(draw, values=PLAIN):
    """Well formed: the joints in any order, 0–4 points (mostly some), times strictly
    increasing; with plain numbers (the default) valid."""
    names = draw(st.permutations(PLANAR))
    n = len(names)
    with_v, with_a = draw(st.booleans()), draw(st.booleans())
    points, t = [], 0
    for _ in range(draw(st.sampled_from([1, 2, 3, 4, 1, 2, 0]))):
        t += draw(st.integers(1_000_000, 1_000_000_000))
        plain = lambda on: draw(st.lists(values, min_size=n, max_size=n)) if on else []
        points.append((plain(True), plain(with_v), plain(with_v and with_a), divmod(t, 1_000_000_000)))
    return jt(names, points, *_stamp(draw))


def _whole_words(b: bytes) -> bytes:
    """``b`` cut to a multiple of 4 bytes. Between processes the middleware pads a sample to 4
    bytes (RTPS alignment, with the CDR header's padding count left at 0), so the node would get
    up to 3 zero bytes the sender did not write: a 93-byte truncated JointTrajectory that rclpy
    cannot read arrives as 96 bytes it can. Sent whole, what the oracle reads is what arrives."""
    return b[:len(b) // 4 * 4]


def raw_bytes(valid):
    """Garbage, a CDR header and garbage, or a message's bytes truncated or with a byte changed;
    each a whole number of 4-byte words (:func:`_whole_words`)."""
    from rclpy.serialization import serialize_message

    @st.composite
    def mangled(draw):
        buf = bytearray(serialize_message(draw(valid)))
        if draw(st.booleans()):
            return bytes(buf[:draw(st.integers(1, len(buf) - 1))])
        k = draw(st.integers(0, len(buf) - 1))
        buf[k] = draw(st.integers(0, 255))
        return bytes(buf)
    # not b'': a zero-length sample never reaches a subscription in another process (Fast DDS
    # drops it), so the node cannot count it
    return st.one_of(st.binary(min_size=4, max_size=64),
                     st.binary(max_size=64).map(lambda b: b'\x00\x01\x00\x00' + b),
                     mangled()).map(_whole_words).filter(len)


def batch(typed, sane=None, sane_first=False):
    """1–4 messages: generated, sane (mostly valid: the checks must let those through), raw bytes.
    ``sane_first``: half of them sane, a third generated, a sixth bytes (a plain one_of gave the
    pose and twist fuzz a valid message in one item of ten)."""
    if sane_first:
        kinds = {'sane': sane, 'typed': typed, 'raw': raw_bytes(typed)}
        one = st.sampled_from(['sane', 'sane', 'typed', 'raw', 'sane', 'typed']).flatmap(kinds.get)
        return st.lists(one, min_size=1, max_size=4)
    return st.lists(st.one_of(typed, *([sane] if sane is not None else []), raw_bytes(typed)), min_size=1,
                    max_size=4)


# --- the rig and the checks ---------------------------------------------------------------------


@pytest.fixture(scope='module')
def rig(tmp_path_factory):
    r = Rig(tmp_path_factory.mktemp('fuzz'), controllers={**CONTROLLERS, **CARTESIAN})
    r.last = {}
    try:
        r.ready()
        yield r
    finally:
        codes = r.close()
    deaths = {n.fq: n.exits for n in r.nodes if n.exits}
    assert not deaths, f'processes died during the fuzz: {deaths}'
    assert all(c == 0 for c in codes.values()), codes


def _base(rig, node):
    if not node.alive():
        node.restart()
        rig.last.pop(node.fq, None)
    if node is rig.plant and node.fq not in rig.last:     # after a failed example: start afresh
        node.publish('external_wrench', wrench_stamped())  # a wrench it left in force cleared
        rig.settle(node)
        if _faulted(node):
            _plant_reset(rig)
    if node.fq not in rig.last:
        rig.last[node.fq] = rig.base(node)
    return rig.last[node.fq]


def _describe(items):
    return '\n'.join(f'  {"bytes " + item.hex() if isinstance(item, bytes) else item}' for item in items)


def publish_batch(rig, ctl, topic, items, msg_type, valid):
    """Publish ``items`` on ``topic`` of ``ctl``: (its counters before, outputs seen before, how
    many of the items are invalid by the oracle ``valid``)."""
    base = _base(rig, ctl)
    seen = {t: len(v) for t, v in ctl.out.items()}
    bad = 0
    for item in items:
        msg = decoded(item, msg_type)
        bad += msg is None or not valid(msg)
        ctl.publish(topic, item)
    rig.last.pop(ctl.fq)           # back only when this example passes: a failure starts afresh
    return base, seen, bad


def run_controller_batch(rig, key, topic, items, msg_type, valid):
    ctl = rig.ctl[key]
    base, seen, bad = publish_batch(rig, ctl, topic, items, msg_type, valid)
    c = rig.settle(ctl, timeout=SETTLE)
    b = base[0]
    what = f'{ctl.fq} {topic}, batch:\n{_describe(items)}'
    assert rejected(c, topic) - rejected(b, topic) == bad, what
    assert c[f'{topic}.accepted'] - b[f'{topic}.accepted'] == len(items) - bad, what
    if topic == 'joint_states':
        assert c['commands'] - b['commands'] == len(items) - bad, what
    new = {t: v[seen[t]:] for t, v in ctl.out.items()}
    assert all_finite(new['effort_commands'], ['data']), what
    assert all(abs(x) <= lim for m in new['effort_commands'] for x, lim in zip(m.data, LIMITS)), what
    assert all_finite(new['controller_state'], ['position', 'velocity', 'effort']), what
    assert all_finite(new['controller_terms'], ['effort']), what
    rig.last[ctl.fq] = (c, dict(ctl.sent))


@pytest.mark.parametrize('key', ['pd', 'ct'])
@FUZZ
@given(items=batch(joint_state(), sane_joint_state()))
def test_fuzz_joint_states(rig, key, items):
    from sensor_msgs.msg import JointState
    run_controller_batch(rig, key, 'joint_states', items, JointState,
                         lambda m: valid_joint_state(m, setpoint=False))


@FUZZ
@given(items=batch(joint_state(), sane_joint_state()))
def test_fuzz_setpoint(rig, items):
    from sensor_msgs.msg import JointState
    run_controller_batch(rig, 'ct', 'setpoint', items, JointState, lambda m: valid_joint_state(m, setpoint=True))


@FUZZ
@given(items=batch(wrench(), wrench(values=PLAIN)))
def test_fuzz_wrench(rig, items):
    from geometry_msgs.msg import WrenchStamped
    run_controller_batch(rig, 'pd', 'wrench', items, WrenchStamped, valid_wrench)


def run_batch_then_states(rig, key, topic, items, msg_type, valid, states):
    """``items`` on ``topic``, then ``states`` valid joint_states stamped now (the rig's model:
    planar_2r at rest), so that what was accepted is used by the law: each state is answered,
    with finite outputs within the limits. Returns (counters before, counters after, what)."""
    ctl = rig.ctl[key]
    base, seen, bad = publish_batch(rig, ctl, topic, items, msg_type, valid)
    rig.settle(ctl, timeout=SETTLE)          # every input handled before the states
    for _ in range(states):
        sec, nsec = divmod(time.time_ns(), 1_000_000_000)
        ctl.publish('joint_states', js(PLANAR, [0.1, 0.2], [0.0, 0.0], sec=sec, nanosec=nsec))
    c = rig.settle(ctl, timeout=SETTLE)
    b = base[0]
    what = f'{ctl.fq} {topic}, batch:\n{_describe(items)}\ncounters {c}'
    assert rejected(c, topic) - rejected(b, topic) == bad, what
    assert c[f'{topic}.accepted'] - b[f'{topic}.accepted'] == len(items) - bad, what
    assert c['joint_states.accepted'] - b['joint_states.accepted'] == states, what
    assert c['commands'] - b['commands'] == states, what
    assert rig.probe.wait_until(lambda: len(ctl.out['effort_commands']) >= seen['effort_commands'] + states,
                                SETTLE), what
    new = {t: v[seen[t]:] for t, v in ctl.out.items()}
    assert all_finite(new['effort_commands'], ['data']), what
    assert all(abs(x) <= lim for m in new['effort_commands'] for x, lim in zip(m.data, LIMITS)), what
    assert all_finite(new['controller_state'], ['position', 'velocity', 'effort']), what
    assert all_finite(new['controller_terms'], ['effort']), what
    rig.last[ctl.fq] = (c, dict(ctl.sent))
    return b, c, what


@pytest.mark.parametrize('key', ['pd', 'ct'])
@FUZZ
@given(items=batch(st.one_of(joint_trajectory(), sane_joint_trajectory(values=st.one_of(VALUES, PLAIN))),
                   sane_joint_trajectory()), states=st.integers(1, 2))
def test_fuzz_joint_trajectory(rig, key, items, states):
    """Trajectories, then 1–2 valid joint_states stamped now, so that what was accepted is
    started and sampled."""
    from trajectory_msgs.msg import JointTrajectory
    run_batch_then_states(rig, key, 'joint_trajectory', items, JointTrajectory, valid_joint_trajectory, states)


@pytest.mark.parametrize('key', ['ci', 'pd'])
@FUZZ
@given(items=batch(pose_setpoint(), sane_pose_setpoint(), sane_first=True), states=st.integers(1, 2))
def test_fuzz_pose_setpoint(rig, key, items, states):
    """PoseStamped on ``pose_setpoint`` (frames among '', the base frames, the tool's, links,
    text; positions with the special values; quaternions zero, unit, near unit, far, NaN), then
    1–2 valid states: cartesian_impedance (ci) computes with the pose accepted last; pd_gravity
    keeps and counts it (doc: used once cartesian_impedance is selected). A near-unit
    quaternion is counted as normalised."""
    from geometry_msgs.msg import PoseStamped
    b, c, what = run_batch_then_states(rig, key, 'pose_setpoint', items, PoseStamped, valid_pose, states)
    norm = sum(1 for item in items if (m := decoded(item, PoseStamped)) is not None and normalised(m))
    assert c['pose_setpoint.normalised'] - b['pose_setpoint.normalised'] == norm, what
    if key == 'ci' and c['pose_setpoint.accepted'] > 0:
        assert c['pose_source'] == 'pose_setpoint', what


@FUZZ
@given(items=batch(twist_setpoint(), twist_setpoint(values=PLAIN, frames=SANE_FRAMES), sane_first=True),
       states=st.integers(1, 2))
def test_fuzz_twist_setpoint(rig, items, states):
    """TwistStamped on ``twist_setpoint`` (frames as for the pose, special values, zeros that
    clear it), then 1–2 valid states: cartesian_impedance computes with the twist accepted last."""
    from geometry_msgs.msg import TwistStamped
    run_batch_then_states(rig, 'ci', 'twist_setpoint', items, TwistStamped, valid_twist, states)


@FUZZ
@given(items=batch(command()))
def test_fuzz_effort_commands(rig, items):
    from std_msgs.msg import Float64MultiArray
    plant = rig.plant
    base = _base(rig, plant)
    seen = len(plant.out['joint_states'])
    bad = 0
    for item in items:
        msg = decoded(item, Float64MultiArray)
        bad += msg is None or not valid_command(msg)
        plant.publish('effort_commands', item)
    rig.last.pop(plant.fq)
    c = rig.settle(plant, timeout=SETTLE)
    b = base[0]
    what = f'plant effort_commands, batch:\n{_describe(items)}'
    refused = sum(c[f'commands_{k}'] - b[f'commands_{k}']
                  for k in ('wrong_length', 'non_finite', 'out_of_range', 'malformed'))
    assert refused == bad, what
    assert c['commands_accepted'] - b['commands_accepted'] == len(items) - bad, what
    assert c['fault'] in ('', None), what
    new = plant.out['joint_states'][seen:]
    assert all_finite(new, ['position', 'velocity', 'effort']), what
    assert all(abs(x) <= lim for m in new for x, lim in zip(m.effort, LIMITS)), what
    rig.last[plant.fq] = (c, dict(plant.sent))


def _plant_reset(rig):
    from std_srvs.srv import Trigger
    client = getattr(rig, 'reset_client', None)
    if client is None:
        client = rig.reset_client = rig.probe.node.create_client(Trigger, f'{PLANT_NS}/simulated_plant/reset')
        assert rig.probe.wait_until(client.service_is_ready, SETTLE)
    future = client.call_async(Trigger.Request())
    assert rig.probe.wait_until(future.done, SETTLE) and future.result().success, future.result()
    start = len(rig.diag)
    assert rig.probe.wait_until(lambda: (d := rig.plant.counters(newer_than=start)) is not None
                                and d['fault'] in ('', None), SETTLE)
    return rig.settle(rig.plant, timeout=SETTLE)


def _faulted(plant, newer_than=0):
    d = plant.counters(newer_than=newer_than)
    return d is not None and d['fault'] not in ('', None)


EXTERNAL_REFUSED = ('non_finite', 'out_of_range', 'unknown_frame', 'malformed')
GENTLE = 10.0     # N, N m: an external wrench this small cannot drive planar_2r to its velocity bound


@FUZZ
@given(items=batch(external_wrench(), external_wrench(values=PLAIN, frames=SANE_FRAMES), sane_first=True))
def test_fuzz_external_wrench(rig, items):
    """WrenchStamped on the plant's ``external_wrench`` (frames among '', the base frames, the
    tool's, links, text; special values; zeros that clear it). After the batch: the counters, the
    wrench in force as /diagnostics reports it (the last valid one; none after zeros); then one
    zero command, so that the plant integrates the wrench for ``command_timeout``: its
    joint_states stay finite, and it faults (the documented blow-up detector, then ~/reset) only
    under a wrench above GENTLE. Zeros at the end clear it for the next example."""
    from geometry_msgs.msg import WrenchStamped
    from std_msgs.msg import Float64MultiArray
    plant = rig.plant
    base = _base(rig, plant)
    bad, in_force = 0, None
    for item in items:
        msg = decoded(item, WrenchStamped)
        if msg is None or not valid_external_wrench(msg):
            bad += 1
        else:
            in_force = wrench_values(msg)
        plant.publish('external_wrench', item)
    rig.last.pop(plant.fq)
    c = rig.settle(plant, timeout=SETTLE)
    b = base[0]
    what = f'plant external_wrench, batch:\n{_describe(items)}\ncounters {c}'
    refused = sum(c[f'external_wrench_rejected_{k}'] - b[f'external_wrench_rejected_{k}'] for k in EXTERNAL_REFUSED)
    assert refused == bad, what
    assert c['external_wrench_accepted'] - b['external_wrench_accepted'] == len(items) - bad, what
    if in_force is not None:
        expected = ', '.join(f'{x:.6g}' for x in in_force) if any(in_force) else ''
        assert c['external_wrench'] == expected, what
    if c['timeout_engaged'] == 'brake' and not _faulted(plant):
        # braked (the previous example's command timed out): the brakes hold against the wrench
        # in force, their torque g(q) − Jᵀ W (doc/simulated_plant.md), whenever it arrived
        assert rig.probe.wait_until(lambda: _states_after(plant, c), SETTLE), what
        _assert_brakes_hold(_states_after(plant, c)[0], in_force or [0.0] * 6, what)
    seen, start = len(plant.out['joint_states']), len(rig.diag)
    plant.publish('effort_commands', Float64MultiArray(data=[0.0, 0.0]))
    # states published after the command arrived (100 Hz): the wrench has been integrated; or a
    # fault (the plant then publishes its last good state once and stops)
    assert rig.probe.wait_until(lambda: len(plant.out['joint_states']) >= seen + 4 or _faulted(plant, start),
                                SETTLE), what
    plant.publish('external_wrench', wrench_stamped())        # zeros: cleared for the next example
    c = rig.settle(plant, timeout=SETTLE)
    assert all_finite(plant.out['joint_states'][seen:], ['position', 'velocity', 'effort']), what
    assert c['external_wrench'] == '', what
    if c['fault'] not in ('', None):
        assert in_force is not None and max(abs(x) for x in in_force) > GENTLE, what
        rig.plant_faults = getattr(rig, 'plant_faults', 0) + 1
        c = _plant_reset(rig)
    elif in_force is not None:
        # the brakes engage command_timeout after the command and then hold against the wrench in
        # force, none now: their torque is g(q) (doc/simulated_plant.md), whenever they engaged
        braked = lambda: next((m for m in _states_after(plant, c) if not any(m.velocity)), None)
        assert rig.probe.wait_until(lambda: braked() is not None, SETTLE), what
        _assert_brakes_hold(braked(), [0.0] * 6, what)
    rig.last[plant.fq] = (c, dict(plant.sent))


def _states_after(plant, counters):
    """The plant's joint_states published after the /diagnostics report ``counters`` (stamped
    later than its sim_time, which it quotes to 6 digits): a state published before the report
    may arrive after it (two topics, no order between them)."""
    t = counters['sim_time']
    after = t + 2e-3 + abs(t) * 1e-5
    return [m for m in plant.out['joint_states'][-50:] if m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 > after]


def _assert_brakes_hold(state, wrench, what):
    model = _planar_2r()
    q = np.array(state.position)
    assert not any(state.velocity), (list(state.velocity), what)
    expected = model.gravity_torque(q) - model.jacobian(q).T @ np.array(wrench, dtype=float)
    assert np.allclose(state.effort, expected, rtol=1e-9, atol=1e-9), (list(state.effort), expected.tolist(), what)


def _planar_2r():
    import robot_dynamics as rd
    global _PLANAR_2R
    if _PLANAR_2R is None:
        _PLANAR_2R = rd.load_model('planar_2r')
    return _PLANAR_2R


_PLANAR_2R = None


def test_everything_published_during_the_fuzz_was_finite(rig):
    """Also the messages that arrived after their example's check."""
    for ctl in rig.ctl.values():
        assert ctl.alive()
        assert all_finite(ctl.out['effort_commands'], ['data'])
        assert all_finite(ctl.out['controller_terms'], ['effort'])
        assert all_finite(ctl.out['controller_state'], ['position', 'velocity', 'effort'])
    assert rig.plant.alive() and all_finite(rig.plant.out['joint_states'], ['position', 'velocity', 'effort'])
    # the fuzz exercised the accepting side too, on every input
    for node, key in ((rig.ctl['pd'], 'joint_states.accepted'), (rig.ctl['ct'], 'joint_states.accepted'),
                      (rig.ctl['ct'], 'setpoint.accepted'), (rig.ctl['pd'], 'wrench.accepted'),
                      (rig.ctl['pd'], 'joint_trajectory.started'), (rig.ctl['ct'], 'joint_trajectory.started'),
                      (rig.ctl['ci'], 'pose_setpoint.accepted'), (rig.ctl['ci'], 'pose_setpoint.normalised'),
                      (rig.ctl['pd'], 'pose_setpoint.accepted'), (rig.ctl['ci'], 'twist_setpoint.accepted'),
                      (rig.plant, 'commands_accepted'), (rig.plant, 'external_wrench_accepted')):
        assert rig.base(node)[0][key] > 0, (node.fq, key)
    assert all(len(c.out['effort_commands']) > 0 for c in rig.ctl.values())


# --- parameters ----------------------------------------------------------------------------------

# every parameter torque_controller declares (test_the_parameter_fuzz_knows_every_parameter: a
# parameter added to the node must be added here), rclpy's own aside
DECLARED = ['model', 'robot_description', 'joints', 'tool_frame', 'control_law', 'kp', 'kd', 'bandwidth',
            'damping_ratio', 'effort_limits', 'gravity', 'reference_acceleration', 'state_timeout',
            'setpoint_timeout', 'setpoint_hold_ahead', 'wrench_timeout', 'cartesian_stiffness',
            'cartesian_damping_ratio', 'nullspace_stiffness', 'manipulability_threshold', 'rate_hz',
            'publish_terms', 'singularity_threshold', 'diagnostics_period', 'state_decoder', 'state_qos_reliability',
            'state_qos_depth', 'setpoint_qos_reliability', 'setpoint_qos_depth', 'command_qos_reliability',
            'command_qos_depth', 'output_qos_depth']
PARAM_NAMES = st.sampled_from(DECLARED + ['no_such_parameter', 'kp ', ''])
DOUBLES = st.one_of(st.sampled_from([math.nan, math.inf, -math.inf, -1.0, -0.0, 0.0, 1e308, 5e-324]),
                    st.floats(0.0, 500.0), st.floats())


@st.composite
def parameter_value(draw):
    from rcl_interfaces.msg import ParameterType as T
    from rcl_interfaces.msg import ParameterValue
    kind = draw(st.sampled_from(['double', 'integer', 'string', 'bool', 'double_array', 'integer_array',
                                 'string_array', 'bool_array', 'not_set']))
    v = ParameterValue()
    if kind == 'double':
        v.type, v.double_value = T.PARAMETER_DOUBLE, draw(DOUBLES)
    elif kind == 'integer':
        v.type, v.integer_value = T.PARAMETER_INTEGER, draw(st.integers(-2**63, 2**63 - 1))
    elif kind == 'string':
        v.type, v.string_value = T.PARAMETER_STRING, draw(st.one_of(
            st.sampled_from(['pd', 'pd_gravity', 'computed_torque', 'cartesian_impedance', 'gravity', 'zero',
                             'differentiate', 'planar_2r', 'tool', 'link1', 'best_effort']),
            st.text(max_size=10)))
    elif kind == 'bool':
        v.type, v.bool_value = T.PARAMETER_BOOL, draw(st.booleans())
    elif kind == 'double_array':
        v.type, v.double_array_value = T.PARAMETER_DOUBLE_ARRAY, draw(st.one_of(
            st.lists(DOUBLES, max_size=5), st.lists(DOUBLES, min_size=6, max_size=7)))   # 6: cartesian_stiffness
    elif kind == 'integer_array':
        v.type, v.integer_array_value = T.PARAMETER_INTEGER_ARRAY, draw(st.lists(st.integers(-5, 500), max_size=4))
    elif kind == 'string_array':
        v.type, v.string_array_value = T.PARAMETER_STRING_ARRAY, draw(st.lists(st.text(max_size=5), max_size=3))
    elif kind == 'bool_array':
        v.type, v.bool_array_value = T.PARAMETER_BOOL_ARRAY, draw(st.lists(st.booleans(), max_size=3))
    return v


def _pv_key(v):
    """A ParameterValue as a comparable tuple (doubles by their bits: NaN equals itself)."""
    bits = lambda x: struct.pack('<d', x)
    return (v.type, v.bool_value, v.integer_value, bits(v.double_value), v.string_value,
            tuple(v.bool_array_value), tuple(v.integer_array_value), tuple(bits(x) for x in v.double_array_value),
            tuple(v.string_array_value))


class ParameterClient:
    def __init__(self, rig, fq):
        from rcl_interfaces.srv import GetParameters, SetParameters, SetParametersAtomically
        node = rig.probe.node
        self.rig = rig
        self.get = node.create_client(GetParameters, f'{fq}/get_parameters')
        self.set = node.create_client(SetParameters, f'{fq}/set_parameters')
        self.atomic = node.create_client(SetParametersAtomically, f'{fq}/set_parameters_atomically')
        for c in (self.get, self.set, self.atomic):
            assert rig.probe.wait_until(c.service_is_ready, 30.0)

    def call(self, client, request):
        future = client.call_async(request)
        assert self.rig.probe.wait_until(future.done, 30.0), 'no answer from the parameter service'
        return future.result()

    def values(self):
        """{name: value key} of DECLARED; None for a parameter declared without a value (rclpy
        then answers a get_parameters that names it with no values at all: asked one by one)."""
        from rcl_interfaces.srv import GetParameters
        got = self.call(self.get, GetParameters.Request(names=DECLARED)).values
        if len(got) == len(DECLARED):
            return {name: _pv_key(v) for name, v in zip(DECLARED, got)}
        out = {}
        for name in DECLARED:
            one = self.call(self.get, GetParameters.Request(names=[name])).values
            out[name] = _pv_key(one[0]) if one else None
        return out


@pytest.fixture(scope='module')
def params(rig):
    return ParameterClient(rig, rig.ctl['pd'].fq)


@FUZZ
@given(batch_=st.lists(st.tuples(PARAM_NAMES, parameter_value()), min_size=1, max_size=3),
       atomic=st.booleans())
def test_fuzz_set_parameters(rig, params, batch_, atomic):
    """A refused batch (set_parameters_atomically) or parameter (set_parameters) changes nothing;
    an accepted one is what get_parameters returns; no gain or limit that is not a number is
    ever accepted."""
    from rcl_interfaces.msg import Parameter
    from rcl_interfaces.srv import SetParameters, SetParametersAtomically
    ctl = rig.ctl['pd']
    before = params.values()
    msgs = [Parameter(name=name, value=value) for name, value in batch_]
    what = f'{"atomic" if atomic else "one by one"}: ' + ', '.join(f'{n}={_pv_key(v)}' for n, v in batch_)
    if atomic:
        ok = params.call(params.atomic, SetParametersAtomically.Request(parameters=msgs)).result.successful
        results = [ok] * len(msgs)
    else:
        results = [r.successful for r in params.call(params.set, SetParameters.Request(parameters=msgs)).results]
        assert len(results) == len(msgs), what
    after = params.values()
    assert ctl.alive(), ctl.proc.output()[-3000:]
    expected = dict(before)
    for (name, value), ok in zip(batch_, results):
        if ok and value.type == 0:
            assert name not in DECLARED, what     # NOT_SET undeclares: rclpy allows it for unknown names only
        elif ok:
            assert name in DECLARED, what
            expected[name] = _pv_key(value)
    assert after == expected, what
    arrays = {name: _unbits(after[name][7]) if after[name] else []
              for name in ('kp', 'kd', 'effort_limits', 'gravity')}
    for name, values in arrays.items():
        assert all(math.isfinite(x) or (name == 'effort_limits' and x == math.inf) for x in values), (name, what)
    assert all(x >= 0 for x in arrays['kp'] + arrays['kd']) and all(x > 0 for x in arrays['effort_limits']), what
    stiffness = _unbits(after['cartesian_stiffness'][7])
    assert len(stiffness) == 6 and all(math.isfinite(x) and 0 < x <= 1e9 for x in stiffness), what
    double = {name: struct.unpack('<d', after[name][3])[0]
              for name in ('cartesian_damping_ratio', 'nullspace_stiffness', 'manipulability_threshold',
                           'bandwidth', 'damping_ratio', 'singularity_threshold')}
    assert all(math.isfinite(x) and x >= 0 for x in double.values()), (double, what)
    assert double['cartesian_damping_ratio'] > 0 and double['damping_ratio'] > 0, what


def _unbits(doubles):
    return [struct.unpack('<d', b)[0] for b in doubles]


def test_the_parameter_fuzz_knows_every_parameter(rig, params):
    """DECLARED is what the node declares: a parameter main adds is fuzzed too, or this fails."""
    from rcl_interfaces.srv import ListParameters
    client = rig.probe.node.create_client(ListParameters, f'{rig.ctl["pd"].fq}/list_parameters')
    assert rig.probe.wait_until(client.service_is_ready, 30.0)
    names = set(params.call(client, ListParameters.Request()).result.names)
    names -= {'use_sim_time', 'start_type_description_service'}      # rclpy's
    assert names == set(DECLARED), (sorted(names - set(DECLARED)), sorted(set(DECLARED) - names))


def test_the_controller_answers_after_the_parameter_fuzz(rig):
    from test.integration.test_hostile_input import good_state
    ctl = rig.ctl['pd']
    n = len(ctl.out['effort_commands'])
    good_state(ctl, 7777)
    assert rig.probe.wait_until(lambda: len(ctl.out['effort_commands']) > n, 30.0)
    assert all_finite(ctl.out['effort_commands'][n:], ['data'])
