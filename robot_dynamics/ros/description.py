"""Wait for the ``robot_description`` topic when a node is given no model.

``robot_state_publisher`` publishes the URDF on ``robot_description`` (std_msgs/String, reliable,
transient local, so a late subscriber still gets it). A node whose ``model`` and
``robot_description`` parameters are both empty calls :func:`wait_for_robot_description` in its
constructor: it logs that it waits, serves its own node until the message arrives (parameter
services answer meanwhile) and puts the XML into the parameter values it loads the model from.
"""
from __future__ import annotations

import time

TOPIC = 'robot_description'


def description_qos():
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def wait_for_robot_description(node, values: dict, log_period: float = 10.0) -> bool:
    """When ``values`` has neither ``model`` nor ``robot_description``: wait for the topic and set
    ``values['robot_description']``. Returns True if it waited. Raises KeyboardInterrupt /
    rclpy's ExternalShutdownException if the process is stopped meanwhile."""
    if values.get('model') or values.get('robot_description'):
        return False
    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import String

    got = []
    sub = node.create_subscription(String, TOPIC, lambda msg: got.append(msg.data), description_qos())
    topic = node.resolve_topic_name(TOPIC)
    log = node.get_logger()
    log.info(f'no model and no robot_description parameter: waiting for the {topic} topic '
             '(std_msgs/String, transient local, as robot_state_publisher publishes it)')
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    try:
        t_log = time.monotonic()
        while not got:
            executor.spin_once(timeout_sec=0.2)
            if not got and time.monotonic() - t_log > log_period:
                t_log = time.monotonic()
                log.info(f'still waiting for {topic}')
    finally:
        executor.remove_node(node)
        executor.shutdown(timeout_sec=0)
        node.destroy_subscription(sub)
    values['robot_description'] = got[-1]
    log.info(f'{topic} received ({len(got[-1])} characters): loading the model from it')
    return True
