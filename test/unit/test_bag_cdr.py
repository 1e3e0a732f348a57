"""The numpy columnar CDR decoder against rclpy's deserialiser, on the messages a bag of this
package holds (JointState with every mix of empty and filled arrays, Float64MultiArray, stamped and
nested types), and its grouping of messages by layout."""
import numpy as np
import pytest
from builtin_interfaces.msg import Duration
from geometry_msgs.msg import WrenchStamped
from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from robot_dynamics.bag import cdr, msgdefs

names = st.lists(st.text(st.characters(min_codepoint=33, max_codepoint=0x2FF), max_size=12), max_size=8)
floats = st.floats(allow_nan=False, width=64)
arrays = st.lists(floats, max_size=9)


def decoder(type_name):
    return cdr.parse_schema(msgdefs.message_definition(type_name), type_name)


JS = 'sensor_msgs/msg/JointState'
JS_TYPES = decoder(JS)


@settings(max_examples=150, deadline=None)
@given(frame=st.text(max_size=9), name=names, pos=arrays, vel=arrays, eff=arrays,
       sec=st.integers(-2**31, 2**31 - 1), nsec=st.integers(0, 2**32 - 1))
def test_joint_state_layout_matches_rclpy(frame, name, pos, vel, eff, sec, nsec):
    m = JointState()
    m.header.frame_id, m.name, m.position, m.velocity, m.effort = frame, name, pos, vel, eff
    m.header.stamp.sec, m.header.stamp.nanosec = sec, nsec
    data = serialize_message(m)
    ref = deserialize_message(data, JointState)
    v = cdr.values(cdr.layout_of(JS_TYPES, JS, data), data)
    assert v['header.frame_id'] == ref.header.frame_id
    assert list(v['name']) == list(ref.name)
    assert (int(v['header.stamp.sec']), int(v['header.stamp.nanosec'])) == (sec, nsec)
    for f in ('position', 'velocity', 'effort'):
        np.testing.assert_array_equal(v[f], np.array(getattr(ref, f), dtype=float))


@settings(max_examples=60, deadline=None)
@given(dims=st.lists(st.tuples(st.text(max_size=6), st.integers(0, 2**32 - 1), st.integers(0, 2**32 - 1)),
                     max_size=3), offset=st.integers(0, 2**32 - 1), data=arrays)
def test_float64_multi_array_matches_rclpy(dims, offset, data):
    m = Float64MultiArray()
    m.layout.dim = [MultiArrayDimension(label=a, size=b, stride=c) for a, b, c in dims]
    m.layout.data_offset = offset
    m.data = data
    raw = serialize_message(m)
    ref = deserialize_message(raw, Float64MultiArray)      # (a label with a NUL is cut there by rclpy)
    t = 'std_msgs/msg/Float64MultiArray'
    v = cdr.values(cdr.layout_of(decoder(t), t, raw), raw)
    assert int(v['layout.data_offset']) == offset
    for i, d in enumerate(ref.layout.dim):
        assert (v[f'layout.dim[{i}].label'], int(v[f'layout.dim[{i}].size']), int(v[f'layout.dim[{i}].stride'])) == \
            (d.label, d.size, d.stride)
    assert len(ref.layout.dim) == len(dims)
    np.testing.assert_array_equal(v['data'], np.array(data, dtype=float))


def test_nested_sequences_and_durations():
    m = JointTrajectory()
    m.header.frame_id = 'base_link'
    m.joint_names = ['a', 'bb', 'ccc']
    for k in range(3):
        p = JointTrajectoryPoint()
        p.positions = [k + 0.5, 2.0, 3.0]
        p.velocities = [] if k == 1 else [0.1, 0.2, 0.3]
        p.time_from_start = Duration(sec=k, nanosec=250_000_000)
        m.points.append(p)
    raw = serialize_message(m)
    t = 'trajectory_msgs/msg/JointTrajectory'
    v = cdr.values(cdr.layout_of(decoder(t), t, raw), raw)
    assert v['joint_names'] == ('a', 'bb', 'ccc')
    assert v['points[1].velocities'].size == 0
    np.testing.assert_array_equal(v['points[2].positions'], [2.5, 2.0, 3.0])
    assert int(v['points[2].time_from_start.sec']) == 2
    assert int(v['points[2].time_from_start.nanosec']) == 250_000_000


def test_wrench_stamped_scalars():
    m = WrenchStamped()
    m.header.frame_id = 'tool0'
    m.wrench.force.x, m.wrench.torque.z = 1.5, -2.25
    raw = serialize_message(m)
    t = 'geometry_msgs/msg/WrenchStamped'
    v = cdr.values(cdr.layout_of(decoder(t), t, raw), raw)
    assert float(v['wrench.force.x']) == 1.5 and float(v['wrench.torque.z']) == -2.25
    assert v['header.frame_id'] == 'tool0'


def rows_of(messages):
    raws = [serialize_message(m) for m in messages]
    assert len({len(r) for r in raws}) == 1
    return np.frombuffer(b''.join(raws), np.uint8).reshape(len(raws), -1).copy()


def test_decoder_groups_by_layout_and_ignores_padding():
    msgs = []
    for k in range(40):
        m = JointState()
        m.name = ['j1', 'j2'] if k % 4 else ['k1', 'k2']     # same length, different names
        m.position = [float(k), -float(k)]
        m.velocity = [1.0, 2.0]
        m.effort = [3.0, 4.0]
        msgs.append(m)
    rows = rows_of(msgs)
    lay = cdr.layout_of(JS_TYPES, JS, rows[1])
    padding = np.setdiff1d(np.arange(rows.shape[1]), np.concatenate(
        [lay.struct_pos] + [np.arange(o, o + 8 * n) for _d, o, n, _s in lay.numbers.values()] +
        [np.arange(4, 12)]))
    assert padding.size > 0
    rows[:, padding] = np.random.default_rng(3).integers(0, 256, size=(rows.shape[0], padding.size))
    dec = cdr.ColumnDecoder(msgdefs.message_definition(JS), JS)
    dec.add(rows, np.arange(rows.shape[0]))
    groups = {g.strings['name']: g for g in dec.finish()}
    assert set(groups) == {('j1', 'j2'), ('k1', 'k2')}
    g = groups[('j1', 'j2')]
    assert g.index.tolist() == [k for k in range(40) if k % 4]
    np.testing.assert_array_equal(g.arrays['position'][:, 0], [float(k) for k in range(40) if k % 4])


def test_decoder_falls_back_to_one_by_one_beyond_max_scans():
    msgs = []
    for k in range(30):
        m = JointState()
        m.header.frame_id = f'f{k:02d}'          # every message its own layout
        m.position = [float(k)]
        msgs.append(m)
    dec = cdr.ColumnDecoder(msgdefs.message_definition(JS), JS)
    dec.add(rows_of(msgs), np.arange(30))
    groups = dec.finish()
    assert len(groups) == 30
    assert sorted(float(g.arrays['position'][0, 0]) for g in groups) == [float(k) for k in range(30)]


def test_not_columnar_cases():
    with pytest.raises(cdr.NotColumnar, match='encapsulation'):
        cdr.layout_of(JS_TYPES, JS, b'\x00\x07\x00\x00' + bytes(40))
    with pytest.raises(cdr.NotColumnar, match='ends inside'):
        cdr.layout_of(JS_TYPES, JS, serialize_message(JointState(name=['a']))[:22])
    with pytest.raises(cdr.NotColumnar, match='does not define'):
        cdr.parse_schema('std_msgs/Header header\n', JS)
