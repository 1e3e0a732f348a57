"""The controller without the layout decoder (a message definition not installed): rclpy's own
deserialization, the same commands. In-process, on a private context."""
import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy')

from rclpy.context import Context  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

import robot_dynamics.nodes.torque_controller as tc  # noqa: E402


def test_with_and_without_the_layout_decoder_the_commands_are_equal(monkeypatch):
    state = JointState(name=['joint2', 'joint1'], position=[0.3, -0.2], velocity=[0.1, 0.4])
    state.header.stamp.sec = 5
    efforts = {}
    for mode in ('raw', 'rclpy'):
        if mode == 'rclpy':
            monkeypatch.setattr(tc, 'raw_decoder', lambda *a, **k: None)
        ctx = Context()
        rclpy.init(context=ctx)
        try:
            node = tc.make_node(context=ctx, parameter_overrides=[
                Parameter('model', value='planar_2r'), Parameter('control_law', value='pd_gravity'),
                Parameter('state_timeout', value=0.0)])
            sub = next(s for s in node.subscriptions if s.topic_name.endswith('/joint_states'))
            assert sub.raw == (mode == 'raw')
            sub.callback(serialize_message(state) if mode == 'raw' else state)
            assert node.core.counters['commands'] == 1
            efforts[mode] = np.array(node._cmd_view)
            node.destroy_node()
        finally:
            rclpy.try_shutdown(context=ctx)
    np.testing.assert_array_equal(efforts['raw'], efforts['rclpy'])
    assert np.any(efforts['raw'] != 0.0)
