"""robot_dynamics.ros.topics: the QoS the recorder subscribes with and the player publishes with
(rosbag2's rule over the offered profiles), and the nodes' keep-last profiles."""
import pytest

pytest.importorskip('rclpy')

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402

from robot_dynamics.bag.qos import profile_dict  # noqa: E402
from robot_dynamics.ros.topics import qos_for, qos_profile  # noqa: E402

RELIABLE_LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                              durability=DurabilityPolicy.TRANSIENT_LOCAL)
BEST_EFFORT = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)


def test_every_publisher_reliable_and_latched_gives_reliable_transient_local():
    q = qos_for([RELIABLE_LATCHED, RELIABLE_LATCHED], 1000)
    assert (q.reliability, q.durability, q.history, q.depth) == (
        ReliabilityPolicy.RELIABLE, DurabilityPolicy.TRANSIENT_LOCAL, HistoryPolicy.KEEP_LAST, 1000)


def test_one_weaker_publisher_decides():
    q = qos_for([RELIABLE_LATCHED, BEST_EFFORT], 10)
    assert (q.reliability, q.durability, q.depth) == (ReliabilityPolicy.BEST_EFFORT, DurabilityPolicy.VOLATILE, 10)
    # and from a bag's metadata (rosbag2 mappings), as the player reads them
    recorded = profile_dict(QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE))
    assert isinstance(recorded, dict) and recorded['durability'] == 'volatile'
    q = qos_for([recorded], 7)
    assert (q.reliability, q.durability, q.depth) == (ReliabilityPolicy.RELIABLE, DurabilityPolicy.VOLATILE, 7)


def test_qos_profile_refuses_what_it_does_not_know():
    assert qos_profile('best_effort', 3, 'transient_local').durability == DurabilityPolicy.TRANSIENT_LOCAL
    for bad in (dict(reliability='sometimes'), dict(durability='forever'), dict(depth=0)):
        with pytest.raises(ValueError):
            qos_profile(**bad)
