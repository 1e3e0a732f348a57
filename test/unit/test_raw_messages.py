"""robot_dynamics.ros.raw: serialized messages read by byte layout, and written from a template,
checked against rclpy's own serializer (the reference both ways)."""
import numpy as np
import pytest

pytest.importorskip('rclpy')

from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, MultiArrayLayout  # noqa: E402

from robot_dynamics.ros.raw import (  # noqa: E402
    LayoutDecoder,
    NotColumnar,
    SerializedTemplate,
    UnreadableMessage,
    raw_decoder,
)

FIELDS = ('header.stamp.sec', 'header.stamp.nanosec', 'name', 'position', 'velocity', 'effort')


def joint_state(rng, names, with_velocity=True, with_effort=False, frame=''):
    m = JointState(name=list(names))
    m.header.frame_id = frame
    m.header.stamp.sec, m.header.stamp.nanosec = int(rng.integers(0, 2**31 - 1)), int(rng.integers(0, 10**9))
    m.position = rng.normal(size=len(names)).tolist()
    m.velocity = rng.normal(size=len(names)).tolist() if with_velocity else []
    m.effort = rng.normal(size=len(names)).tolist() if with_effort else []
    return m


def assert_decoded(f, m):
    assert f['header.stamp.sec'] == m.header.stamp.sec and f['header.stamp.nanosec'] == m.header.stamp.nanosec
    assert f['name'] == list(m.name)
    for key in ('position', 'velocity', 'effort'):
        np.testing.assert_array_equal(f[key], np.asarray(getattr(m, key), dtype=float))


def test_joint_states_decode_like_rclpy_and_walk_once_per_layout():
    rng = np.random.default_rng(7)
    d = LayoutDecoder('sensor_msgs/msg/JointState', FIELDS)
    panda = [f'panda_joint{i}' for i in range(1, 8)]
    for _ in range(50):                                # one layout: walked once
        m = joint_state(rng, panda)
        assert_decoded(d.decode(serialize_message(m)), m)
    assert d.walks == 1
    # every change of layout is noticed: other names (same lengths), another frame, empty or
    # filled arrays, another joint count, odd name lengths that shift the alignment
    variants = [joint_state(rng, ['a', 'bb', 'ccc']), joint_state(rng, ['x', 'yy', 'zzz']),
                joint_state(rng, panda, frame='base_link'), joint_state(rng, panda, with_velocity=False),
                joint_state(rng, panda, with_effort=True), joint_state(rng, panda[:2]),
                joint_state(rng, ['j' * k for k in range(1, 8)], with_effort=True), joint_state(rng, [])]
    for m in variants:
        assert_decoded(d.decode(serialize_message(m)), m)
    assert d.walks == 1 + len(variants)


def test_float64_multi_array_with_and_without_a_layout():
    d = LayoutDecoder('std_msgs/msg/Float64MultiArray', ['data'])
    for msg in (Float64MultiArray(data=[1.5, -2.0, 3.25]), Float64MultiArray(data=[]),
                Float64MultiArray(layout=MultiArrayLayout(dim=[MultiArrayDimension(label='joints', size=3, stride=3)],
                                                          data_offset=0), data=[0.1, 0.2, 0.3])):
        np.testing.assert_array_equal(d.decode(serialize_message(msg))['data'], np.asarray(msg.data, dtype=float))


def test_truncated_bytes_are_refused_not_misread():
    d = LayoutDecoder('std_msgs/msg/Float64MultiArray', ['data'])
    good = serialize_message(Float64MultiArray(data=[1.0, 2.0]))
    d.decode(good)
    for bad in (good[:-8], b'\x00\x01\x00\x00\x07\x00\x00\x00', b'\x00'):
        with pytest.raises(NotColumnar):
            d.decode(bad)
    with pytest.raises(NotColumnar):
        LayoutDecoder('std_msgs/msg/Float64MultiArray', ['no_such_field']).decode(good)


def test_missing_definitions_give_no_decoder():
    assert raw_decoder('no_such_pkg/msg/Nothing', ['data']) is None
    assert isinstance(raw_decoder('sensor_msgs/msg/JointState', FIELDS), LayoutDecoder)


def test_serialized_template_round_trips_through_rclpy():
    names = [f'joint{i}' for i in range(1, 7)]
    tpl = SerializedTemplate(JointState(name=list(names)), {'position': 6, 'velocity': 6, 'effort': 6})
    rng = np.random.default_rng(3)
    for _ in range(5):
        values = rng.normal(size=(3, 6))
        for view, v in zip((tpl.arrays['position'], tpl.arrays['velocity'], tpl.arrays['effort']), values):
            view[:] = v
        tpl.set_stamp(12345, 678_000_001)
        m = deserialize_message(bytes(tpl.buf), JointState)
        assert list(m.name) == names and (m.header.stamp.sec, m.header.stamp.nanosec) == (12345, 678_000_001)
        np.testing.assert_array_equal([m.position, m.velocity, m.effort], values)
    cmd = SerializedTemplate(Float64MultiArray(), {'data': 4}, stamp=False)
    cmd.arrays['data'][:] = [1.0, 2.0, 3.0, 4.0]
    assert list(deserialize_message(bytes(cmd.buf), Float64MultiArray).data) == [1.0, 2.0, 3.0, 4.0]


def test_read_falls_back_to_rclpy_with_the_same_fields_and_refuses_garbage():
    rng = np.random.default_rng(11)
    d = LayoutDecoder('sensor_msgs/msg/JointState', FIELDS)
    m = joint_state(rng, [f'panda_joint{i}' for i in range(1, 8)], with_effort=True)
    raw = serialize_message(m)
    fast = d.read(raw)

    def refuse(_buf):
        raise NotColumnar('as if the walker could not read it')

    d.decode = refuse                    # force rclpy's path
    slow = d.read(raw)
    assert_decoded(slow, m)
    assert slow.keys() == fast.keys() and type(slow['name']) is list
    for key in ('position', 'velocity', 'effort'):
        np.testing.assert_array_equal(slow[key], fast[key])
    empty = JointState()
    got = d.read(serialize_message(empty))
    assert got['name'] == [] and got['position'].dtype == float and got['position'].size == 0
    with pytest.raises(UnreadableMessage):
        d.read(b'\x00\x01\x00\x00\x07\x00\x00\x00')


def rclpy_fields(buf):
    """The controller's joint_states fields as rclpy reads them, or None when it cannot."""
    try:
        m = deserialize_message(buf, JointState)
    except Exception:
        return None
    return m


def test_take_reads_exactly_the_bytes_rclpy_reads_with_rclpys_values():
    # the controller's live path (state_decoder: layout): rclpy is the judge. Mutated bytes of
    # every kind (numbers, padding, length prefixes, name bytes, the CDR header, truncated and
    # extended), interleaved with good messages of the same layout: take() refuses exactly what
    # rclpy refuses and reads the rest with rclpy's values
    rng = np.random.default_rng(12)
    d = LayoutDecoder('sensor_msgs/msg/JointState', FIELDS)
    panda = [f'panda_joint{i}' for i in range(1, 8)]
    good = [serialize_message(joint_state(rng, panda, with_effort=True)) for k in range(4)]
    refused = read = 0
    for k in range(3000):
        buf = bytearray(good[k % len(good)])
        kind = k % 4
        if kind == 1:                                   # flip 1-3 bytes anywhere
            for i in rng.integers(0, len(buf), size=rng.integers(1, 4)):
                buf[i] = int(rng.integers(0, 256))
        elif kind == 2:                                 # cut or extend
            buf = buf[:int(rng.integers(0, len(buf)))] if rng.random() < 0.5 else \
                buf + bytes(rng.integers(0, 256, size=int(rng.integers(1, 12)), dtype=np.uint8))
        elif kind == 3:                                 # a length prefix or the header changed
            i = int(rng.choice([0, 1, 12, 16, 20, 24]))
            buf[i] ^= 1 << int(rng.integers(0, 8))
        buf = bytes(buf)
        ref = rclpy_fields(buf)
        if ref is None:
            with pytest.raises(UnreadableMessage):
                d.take(buf)
            refused += 1
            continue
        f = d.take(buf)
        read += 1
        assert_decoded(f, ref)
    # both verdicts were exercised, and many reads took the fast path (no rclpy)
    assert refused > 300 and read > 1500
    assert 3000 - d.rclpy_reads > 300


def test_take_hands_rclpy_every_layout_it_has_not_read():
    rng = np.random.default_rng(3)
    d = LayoutDecoder('sensor_msgs/msg/JointState', FIELDS)
    panda = [f'panda_joint{i}' for i in range(1, 8)]
    first = joint_state(rng, panda)
    assert_decoded(d.take(serialize_message(first)), first)
    assert d.rclpy_reads == 1
    for _ in range(20):                                 # new numbers, the same layout: no rclpy
        m = joint_state(rng, panda)
        assert_decoded(d.take(serialize_message(m)), m)
    assert d.rclpy_reads == 1
    other = joint_state(rng, ['a', 'b', 'c', 'd', 'e', 'f', 'gg'])   # same lengths but one name byte
    assert_decoded(d.take(serialize_message(other)), other)
    assert d.rclpy_reads == 2
    # a name's length prefix made too long: rclpy refuses the bytes (counted as a read), nothing
    # is learned from them, and the good layout is still read without rclpy
    bad = bytearray(serialize_message(other))
    at = bad.index(b'gg\x00') - 4
    bad[at] = 200
    with pytest.raises(UnreadableMessage):
        d.take(bytes(bad))
    assert d.rclpy_reads == 3
    assert_decoded(d.take(serialize_message(other)), other)
    assert d.rclpy_reads == 3


@pytest.mark.parametrize('change', ['no_nul', 'not_utf8'])
def test_take_keeps_no_fast_path_for_strings_rclpy_reads_its_own_way(change):
    # rclpy reads a name without its terminating NUL ('ggx') and invalid UTF-8 (a replacement
    # character); whatever the walker makes of such bytes, take() gives rclpy's reading, now and
    # for the next message with those bytes
    d = LayoutDecoder('sensor_msgs/msg/JointState', FIELDS)
    buf = bytearray(serialize_message(JointState(name=['a', 'gg'], position=[1.0, 2.0], velocity=[0.0, 0.0])))
    i = buf.index(b'gg\x00')
    if change == 'no_nul':
        buf[i + 2] = ord('x')
    else:
        buf[i] = 0xff
    buf = bytes(buf)
    ref = deserialize_message(buf, JointState)
    for _ in range(3):
        assert_decoded(d.take(buf), ref)


def test_take_of_effort_commands_reads_exactly_what_rclpy_reads():
    # the plant's live path (command_decoder: layout): mutated Float64MultiArray bytes, with and
    # without a dimension label, against rclpy's verdict and values
    rng = np.random.default_rng(5)
    d = LayoutDecoder('std_msgs/msg/Float64MultiArray', ['data'])
    good = [serialize_message(Float64MultiArray(data=rng.normal(size=7).tolist())),
            serialize_message(Float64MultiArray(
                layout=MultiArrayLayout(dim=[MultiArrayDimension(label='joints', size=7, stride=7)]),
                data=rng.normal(size=7).tolist()))]
    refused = 0
    for k in range(2000):
        buf = bytearray(good[(k // 50) % 2])
        if k % 3 == 1:
            for i in rng.integers(0, len(buf), size=rng.integers(1, 3)):
                buf[i] = int(rng.integers(0, 256))
        elif k % 3 == 2:
            buf = buf[:int(rng.integers(0, len(buf)))]
        buf = bytes(buf)
        try:
            ref = np.asarray(deserialize_message(buf, Float64MultiArray).data, dtype=float)
        except Exception:
            with pytest.raises(UnreadableMessage):
                d.take(buf)
            refused += 1
            continue
        np.testing.assert_array_equal(d.take(buf)['data'], ref)
    assert refused > 300 and 2000 - d.rclpy_reads > 300
