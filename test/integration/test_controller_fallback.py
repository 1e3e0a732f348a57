"""The controller reads its inputs serialized (joint_states by its byte layout once rclpy has read
one, ``state_decoder: layout``, or through rclpy's ``deserialize_message`` for each, ``rclpy``): the
same commands as from the message object, and bytes that are no JointState are counted as
malformed, never a crash. In-process, on a private context."""
import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy')

from rclpy.context import Context  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

import robot_dynamics.nodes.torque_controller as tc  # noqa: E402


def test_serialized_and_message_inputs_give_equal_commands_and_malformed_bytes_are_counted():
    state = JointState(name=['joint2', 'joint1'], position=[0.3, -0.2], velocity=[0.1, 0.4])
    state.header.stamp.sec = 5
    efforts = {}
    moved = JointState(name=['joint2', 'joint1'], position=[0.5, -0.1], velocity=[0.2, 0.3])
    moved.header.stamp.sec = 6
    for mode in ('layout', 'rclpy', 'message'):
        ctx = Context()
        rclpy.init(context=ctx)
        try:
            node = tc.make_node(context=ctx, parameter_overrides=[
                Parameter('model', value='planar_2r'), Parameter('control_law', value='pd_gravity'),
                Parameter('state_timeout', value=0.0),
                Parameter('state_decoder', value='layout' if mode == 'message' else mode)])
            sub = next(s for s in node.subscriptions if s.topic_name.endswith('/joint_states'))
            assert sub.raw
            for k, msg in enumerate((state, moved)):    # the second one: the layout's fast path
                if mode == 'message':
                    node._on_state(msg)
                else:
                    sub.callback(serialize_message(msg))
                assert node.core.counters['commands'] == k + 1
                efforts[mode, k] = np.array(node._cmd_view)
            sub.callback(b'\x00\x01\x00\x00\xff\xff\xff\x7f')      # a string length past the end
            assert node.core.counters['commands'] == 2
            assert sum(v for k, v in node.core.counters.items() if 'malformed' in k) == 1
            if mode == 'layout':
                assert node._state_reader.rclpy_reads == 2          # the first state and the bad bytes
            elif mode == 'rclpy':
                assert node._state_reader is None
            node.destroy_node()
        finally:
            rclpy.try_shutdown(context=ctx)
    for k in (0, 1):
        np.testing.assert_array_equal(efforts['layout', k], efforts['message', k])
        np.testing.assert_array_equal(efforts['rclpy', k], efforts['message', k])
        assert np.any(efforts['message', k] != 0.0)
    assert np.any(efforts['message', 0] != efforts['message', 1])
