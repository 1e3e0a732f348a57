"""Joint-space torque control without ROS: laws, gains and limits, name matching, timeouts.

* :mod:`~robot_dynamics.control.laws`: ``gravity``, ``pd``, ``pd_gravity``, ``computed_torque``,
  ``cartesian_impedance``, each a class with ``compute(state, setpoint) -> Command`` (terms and
  saturation reported);
* :mod:`~robot_dynamics.control.cartesian`: the task-space impedance law
  (:class:`CartesianImpedance`: Jᵀ(K_x e_x + D_x ė_x) + g + N τ_null) and its parts;
* :mod:`~robot_dynamics.control.gains`: per-joint gains and effort limits (scalar broadcast);
* :mod:`~robot_dynamics.control.joint_map`: (names, values) from messages into model order;
* :mod:`~robot_dynamics.control.reference`: the reference acceleration from velocity setpoints;
* :mod:`~robot_dynamics.control.controller`: :class:`TorqueControllerCore`, what the
  ``torque_controller`` node runs (hold, clamping, timeouts, counters).

Its loop statistics (also the plant's) are :mod:`robot_dynamics.loop_stats`.

Never imports rclpy.
"""
from robot_dynamics.control.cartesian import (
                                              CartesianImpedance,
                                              make_cartesian_impedance,
                                              orientation_error,
                                              pose_error,
)
from robot_dynamics.control.controller import Output, TorqueControllerCore
from robot_dynamics.control.gains import ControlConfigError, EffortLimits, Gains, per_joint
from robot_dynamics.control.joint_map import InputRejected, JointMap
from robot_dynamics.control.laws import (
                                         LAWS,
                                         PD,
                                         TERMS,
                                         Command,
                                         ComputedTorque,
                                         ControlLaw,
                                         GravityCompensation,
                                         PDGravity,
                                         Setpoint,
                                         State,
                                         make_law,
)
from robot_dynamics.control.reference import ReferenceAcceleration

__all__ = ['LAWS', 'TERMS', 'CartesianImpedance', 'Command', 'ComputedTorque', 'ControlConfigError', 'ControlLaw',
           'EffortLimits', 'Gains', 'GravityCompensation', 'InputRejected', 'JointMap', 'Output',
           'PD', 'PDGravity', 'ReferenceAcceleration', 'Setpoint', 'State', 'TorqueControllerCore',
           'make_cartesian_impedance', 'make_law', 'orientation_error', 'per_joint', 'pose_error']
