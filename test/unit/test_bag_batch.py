"""MessageBatch (template serialised by rclpy, numbers patched by numpy) gives messages that rclpy
decodes exactly like serialize_message of the same message."""
import numpy as np
import pytest
from builtin_interfaces.msg import Time
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, Header, MultiArrayDimension, MultiArrayLayout

from robot_dynamics.bag import cdr
from robot_dynamics.bag.batch import MessageBatch, stamp_fields
from robot_dynamics.ros.serialization import message_batch, serialize


def test_joint_state_rows_decode_like_serialize_message():
    rng = np.random.default_rng(4)
    names = ['shoulder', 'elbow', 'wrist']
    n = 50
    stamp = 1_750_000_000_123_456_789 + np.arange(n, dtype=np.int64) * 1_000_000
    pos, vel, eff = rng.normal(size=(3, n, 3))
    template = JointState(name=names, position=[0.0] * 3, velocity=[0.0] * 3, effort=[0.0] * 3)
    template.header.frame_id = 'base'
    rows = message_batch(template).rows(n, position=pos, velocity=vel, effort=eff, **stamp_fields(stamp))
    for k in range(n):
        m = JointState(name=names, position=pos[k].tolist(), velocity=vel[k].tolist(), effort=eff[k].tolist())
        m.header.frame_id = 'base'
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(int(stamp[k]), 10**9)
        assert deserialize_message(rows[k].tobytes(), JointState) == deserialize_message(serialize_message(m), JointState)


def test_float64_multi_array_and_bad_field():
    b = message_batch(Float64MultiArray(data=[0.0] * 4))
    data = np.arange(12.0).reshape(3, 4)
    rows = b.rows(3, data=data)
    assert [list(deserialize_message(r.tobytes(), Float64MultiArray).data) for r in rows] == data.tolist()
    with pytest.raises(KeyError, match='no numeric field'):
        b.rows(3, position=data)


def test_encode_without_rclpy_gives_the_bytes_publish_sends():
    """cdr.encode (the pure template encoder) against rclpy: same message decoded, same length as
    publish(msg) sends, same layout (length prefixes and string bytes; padding is not compared)."""
    cases = [
        ('sensor_msgs/msg/JointState', {'name': ['a', 'b'], 'position': [1.0, 2.0]},
         JointState(name=['a', 'b'], position=[1.0, 2.0])),
        ('sensor_msgs/msg/JointState', {}, JointState()),
        ('sensor_msgs/msg/JointState', {'header': {'stamp': {'sec': 7, 'nanosec': 9}, 'frame_id': 'base'},
                                        'name': ['j'], 'position': [1.5], 'velocity': [-2.0], 'effort': [3.0]},
         JointState(header=Header(stamp=Time(sec=7, nanosec=9), frame_id='base'), name=['j'], position=[1.5],
                    velocity=[-2.0], effort=[3.0])),
        ('std_msgs/msg/Float64MultiArray', {'data': [1.0, 2.0, 3.0]}, Float64MultiArray(data=[1.0, 2.0, 3.0])),
        ('std_msgs/msg/Float64MultiArray', {'layout': {'dim': [{'label': 'x', 'size': 3, 'stride': 3}]}},
         Float64MultiArray(layout=MultiArrayLayout(dim=[MultiArrayDimension(label='x', size=3, stride=3)]))),
    ]
    for type_name, values, msg in cases:
        ours = cdr.encode(type_name, values)
        sent = serialize(msg)
        assert len(ours) == len(sent), (type_name, values)
        assert deserialize_message(ours, type(msg)) == msg
        types = cdr.types_of(type_name)
        assert cdr.layout_of(types, type_name, ours).key == cdr.layout_of(types, type_name, sent).key
    with pytest.raises(KeyError, match='no field posit'):
        cdr.encode('sensor_msgs/msg/JointState', {'posit': [1.0]})


def test_batch_of_values_equals_batch_of_message():
    names = ['a', 'b']
    rng = np.random.default_rng(5)
    pos = rng.normal(size=(4, 2))
    ours = MessageBatch.of('sensor_msgs/msg/JointState', name=names, position=[0.0, 0.0]).rows(4, position=pos)
    ref = message_batch(JointState(name=names, position=[0.0, 0.0])).rows(4, position=pos)
    assert ours.shape == ref.shape
    assert [deserialize_message(r.tobytes(), JointState) for r in ours] == \
        [deserialize_message(r.tobytes(), JointState) for r in ref]
