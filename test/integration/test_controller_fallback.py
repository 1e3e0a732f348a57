"""The controller reads its inputs serialized, through rclpy's ``deserialize_message``: the same
commands as from the message object, and bytes that are no JointState are counted as malformed,
never a crash. In-process, on a private context."""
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
    for mode in ('raw', 'message'):
        ctx = Context()
        rclpy.init(context=ctx)
        try:
            node = tc.make_node(context=ctx, parameter_overrides=[
                Parameter('model', value='planar_2r'), Parameter('control_law', value='pd_gravity'),
                Parameter('state_timeout', value=0.0)])
            sub = next(s for s in node.subscriptions if s.topic_name.endswith('/joint_states'))
            assert sub.raw
            if mode == 'raw':
                sub.callback(serialize_message(state))
            else:
                node._on_state(state)
            assert node.core.counters['commands'] == 1
            efforts[mode] = np.array(node._cmd_view)
            sub.callback(b'\x00\x01\x00\x00\xff\xff\xff\x7f')      # a string length past the end
            assert node.core.counters['commands'] == 1
            assert sum(v for k, v in node.core.counters.items() if 'malformed' in k) == 1
            node.destroy_node()
        finally:
            rclpy.try_shutdown(context=ctx)
    np.testing.assert_array_equal(efforts['raw'], efforts['message'])
    assert np.any(efforts['raw'] != 0.0)
