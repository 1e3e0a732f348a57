"""Bags: rosbag2-compatible MCAP recording folders, written, read, checked and repaired without ROS.

* :class:`BagWriter` writes ``NAME/NAME_0.mcap`` + ``metadata.yaml`` as ``ros2 bag record -s mcap``;
* :func:`open_bag` reads a folder or a bare ``.mcap`` (closed or not: a killed recording opens,
  every complete chunk is read), raw, decoded from the bag's schema, or as numpy columns;
* :func:`check_bag` lists what rosbag2's reader would miss, one line per finding.

Bags of CDR bytes: no rclpy import, at import or at call time. rclpy's (de)serialiser for message
objects is on the ROS side, :mod:`robot_dynamics.ros.serialization`.
"""
from robot_dynamics.bag.errors import BagError, MissingTopicsError, NotABagError, UnknownMessageType
from robot_dynamics.bag.reader import Bag, BagMessage, TopicColumns, open_bag
from robot_dynamics.bag.writer import BagWriter, WrittenBag


def check_bag(path):
    """Findings (one string each) of ``bag check``; empty if the bag is fine."""
    from robot_dynamics.bag.check import check_bag as _check
    return _check(path)


__all__ = ['Bag', 'BagError', 'BagMessage', 'BagWriter', 'MissingTopicsError', 'NotABagError',
           'TopicColumns', 'UnknownMessageType', 'WrittenBag', 'check_bag', 'open_bag']
