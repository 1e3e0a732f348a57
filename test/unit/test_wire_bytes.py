"""What the nodes put on the wire is what rclpy's ``publish(msg)`` sends: the pre-serialized
templates (controller: effort_commands, controller_state, controller_terms; plant: joint_states)
have no slack bytes, for every shape the nodes use, empty arrays included.

``rclpy.serialization.serialize_message()`` returns a buffer sized by an estimate: after an
empty sequence it leaves 4 or 8 unused bytes at the end, which strict readers (rosbags: "CDR
message size mismatch") refuse. ``publish(msg)`` sends the exact size. The reference here is a
subscriber with ``raw=True`` receiving ``publish(msg)``: the template must have its byte length,
and equal bytes wherever a reader looks (length prefixes, strings, numbers; padding bytes are not
initialised by Fast CDR and differ between calls)."""
import numpy as np
import pytest

pytest.importorskip('rclpy')

from rclpy.serialization import serialize_message  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from robot_dynamics.bag import cdr, msgdefs  # noqa: E402
from robot_dynamics.control.laws import TERMS  # noqa: E402
from robot_dynamics.ros.raw import SerializedTemplate  # noqa: E402
from robot_dynamics.ros.serialization import serialize  # noqa: E402
from robot_dynamics.testing import RosProbe  # noqa: E402

JS, F64 = 'sensor_msgs/msg/JointState', 'std_msgs/msg/Float64MultiArray'


def _names(n, prefix='joint'):
    return [f'{prefix}{i}' for i in range(1, n + 1)]


def _cmd(n):           # the controller's effort_commands
    return Float64MultiArray(), {'data': n}, False


def _state(n):         # the controller's controller_state and the plant's joint_states
    return JointState(name=_names(n)), {'position': n, 'velocity': n, 'effort': n}, True


def _terms(n):         # the controller's controller_terms: position and velocity empty
    names = [f'{t}/{j}' for t in TERMS for j in _names(n)]
    return JointState(name=names), {'position': 0, 'velocity': 0, 'effort': n * len(TERMS)}, True


def _empty_state(_n):  # no joints at all
    return JointState(), {'position': 0, 'velocity': 0, 'effort': 0}, True


SHAPES = [('effort_commands', _cmd, n) for n in (0, 1, 2, 6, 7)] + \
         [('joint_states', _state, n) for n in (1, 2, 3, 6, 7)] + \
         [('controller_terms', _terms, n) for n in (1, 2, 6, 7)] + \
         [('empty_joint_state', _empty_state, 0)]


@pytest.fixture(scope='module')
def wire():
    """publish(msg) through a raw subscriber: {topic: [bytes received]}."""
    probe = RosProbe('rd_wire_probe')
    got = {}

    def send(topic, msg):
        if topic not in got:
            got[topic] = []
            probe.node.create_subscription(type(msg), topic, got[topic].append, 10, raw=True)
            probe.pubs = getattr(probe, 'pubs', {})
            probe.pubs[topic] = probe.publisher(type(msg), topic)
            assert probe.wait_for_subscribers(probe.pubs[topic], timeout=10)
        before = len(got[topic])
        probe.pubs[topic].publish(msg)
        assert probe.wait_until(lambda: len(got[topic]) > before, timeout=10)
        return got[topic][-1]

    yield send
    probe.close()


def _meaningful(type_name, buf):
    """The byte positions a reader uses: length prefixes, string bytes and numbers."""
    types = cdr.parse_schema(msgdefs.message_definition(type_name), type_name)
    lay = cdr.layout_of(types, type_name, buf)
    pos = [lay.struct_pos]
    for dtype, off, count, _shape in lay.numbers.values():
        pos.append(np.arange(off, off + np.dtype(dtype).itemsize * count))
    return np.unique(np.concatenate(pos))


@pytest.mark.parametrize('label,make,n', SHAPES, ids=[f'{s[0]}-{s[2]}' for s in SHAPES])
def test_template_bytes_are_what_publish_sends(wire, label, make, n):
    msg, arrays, stamp = make(n)
    tpl = SerializedTemplate(msg, dict(arrays), stamp=stamp)
    rng = np.random.default_rng(n)
    values = {f: rng.normal(size=k) for f, k in arrays.items()}
    for f, v in values.items():
        if f in tpl.arrays:
            tpl.arrays[f][:] = v
    # the same message as an rclpy object, sent by publish(msg)
    ref, _arrays, _stamp = make(n)
    for f, v in values.items():
        setattr(ref, f, v.tolist())
    if stamp:
        tpl.set_stamp(1_234, 567_890_123)
        ref.header.stamp.sec, ref.header.stamp.nanosec = 1_234, 567_890_123
    sent = bytes(wire(label, ref))
    ours = bytes(tpl.buf)
    type_name = msgdefs.type_name_of(ref)
    assert len(ours) == len(sent), (f'{label} n={n}: template {len(ours)} bytes, publish(msg) sends '
                                    f'{len(sent)} (serialize_message gives {len(serialize_message(ref))})')
    where = _meaningful(type_name, sent)
    a, b = np.frombuffer(ours, np.uint8), np.frombuffer(sent, np.uint8)
    assert (a[where] == b[where]).all(), \
        f'{label} n={n}: bytes differ at {where[a[where] != b[where]].tolist()}'
    # and nothing after the last field: the exact CDR length
    assert cdr.message_end(cdr.types_of(type_name), type_name, ours) == len(ours)


def test_serialize_cuts_rclpy_slack_and_keeps_exact_messages():
    """ros.serialization.serialize: serialize_message's bytes up to the end of the last field (the shapes where
    serialize_message has slack, and where it has none)."""
    for msg in (JointState(name=['a', 'b'], position=[1.0, 2.0]), JointState(), Float64MultiArray(),
                JointState(name=['a'], position=[1.0], velocity=[2.0], effort=[3.0]),
                Float64MultiArray(data=[1.0, 2.0, 3.0])):
        raw = serialize_message(msg)
        exact = serialize(msg)
        t = msgdefs.type_name_of(msg)
        assert raw[:len(exact)] == exact and cdr.message_end(cdr.types_of(t), t, exact) == len(exact)
    # the slack case: 2 empty float64[] after the names and positions (68 bytes of fields, 76 given)
    assert len(serialize_message(JointState(name=['a', 'b'], position=[1.0, 2.0]))) > \
        len(serialize(JointState(name=['a', 'b'], position=[1.0, 2.0])))
