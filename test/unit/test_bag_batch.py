"""MessageBatch (template serialised by rclpy, numbers patched by numpy) gives messages that rclpy
decodes exactly like serialize_message of the same message."""
import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from robot_dynamics.bag.batch import MessageBatch, stamp_fields


def test_joint_state_rows_decode_like_serialize_message():
    rng = np.random.default_rng(4)
    names = ['shoulder', 'elbow', 'wrist']
    n = 50
    stamp = 1_750_000_000_123_456_789 + np.arange(n, dtype=np.int64) * 1_000_000
    pos, vel, eff = rng.normal(size=(3, n, 3))
    template = JointState(name=names, position=[0.0] * 3, velocity=[0.0] * 3, effort=[0.0] * 3)
    template.header.frame_id = 'base'
    rows = MessageBatch(template).rows(n, position=pos, velocity=vel, effort=eff, **stamp_fields(stamp))
    for k in range(n):
        m = JointState(name=names, position=pos[k].tolist(), velocity=vel[k].tolist(), effort=eff[k].tolist())
        m.header.frame_id = 'base'
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(int(stamp[k]), 10**9)
        assert deserialize_message(rows[k].tobytes(), JointState) == deserialize_message(serialize_message(m), JointState)


def test_float64_multi_array_and_bad_field():
    b = MessageBatch(Float64MultiArray(data=[0.0] * 4))
    data = np.arange(12.0).reshape(3, 4)
    rows = b.rows(3, data=data)
    assert [list(deserialize_message(r.tobytes(), Float64MultiArray).data) for r in rows] == data.tolist()
    with pytest.raises(KeyError, match='no numeric field'):
        b.rows(3, position=data)
