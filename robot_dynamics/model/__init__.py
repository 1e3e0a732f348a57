"""The model layer: a Pinocchio rigid-body model from a URDF or a DH table. No rclpy here."""
from robot_dynamics.model.loader import bundled_models, load_model
from robot_dynamics.model.robot_model import JointLimits, RobotModel

__all__ = ['JointLimits', 'RobotModel', 'bundled_models', 'load_model']
