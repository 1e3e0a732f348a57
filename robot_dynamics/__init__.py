"""robot_dynamics: manipulator dynamics for ROS 2.

``load_model(source)`` gives a :class:`RobotModel` with the terms of
τ = D(q) q̈ + C(q, q̇) q̇ + g(q). Importing this package does not import rclpy.
"""
from robot_dynamics.exceptions import (
                                       InvalidDHTable,
                                       JointMismatch,
                                       ModelLoadError,
                                       RobotDynamicsError,
                                       UnknownLink,
)
from robot_dynamics.model import JointLimits, RobotModel, bundled_models, load_model
from robot_dynamics.version import __version__

__all__ = ['InvalidDHTable', 'JointLimits', 'JointMismatch', 'ModelLoadError', 'RobotDynamicsError',
           'RobotModel', 'UnknownLink', 'bundled_models', 'load_model', '__version__']
