"""Setpoint trajectories (pure: no rclpy): hold, step, sine, trapezoidal (LSPB) and quintic
moves between waypoints and Fourier series (excitation), checked against joint limits and sampled as (q, q̇, q̈) at time t.

>>> from robot_dynamics.trajectory import build_trajectory
>>> traj = build_trajectory({'joints': ['j1'], 'start': [0.0], 'max_velocity': 1.0,
...                          'max_acceleration': 2.0, 'segments': [{'type': 'trapezoid', 'to': [1.0]}]})
>>> round(traj.duration, 6)
1.5
"""
from robot_dynamics.trajectory.fourier import Fourier, FourierSeries
from robot_dynamics.trajectory.plan import (
                                            FLAT_TYPES,
                                            SEGMENT_TYPES,
                                            JointBounds,
                                            Trajectory,
                                            TrajectoryError,
                                            Waypoint,
                                            build_trajectory,
                                            load_trajectory,
                                            spec_from_parameters,
)
from robot_dynamics.trajectory.profiles import LSPB, ProfileError, Quintic
from robot_dynamics.trajectory.segments import Hold, Move, Segment, Sine, Step

__all__ = ['FLAT_TYPES', 'SEGMENT_TYPES', 'Fourier', 'FourierSeries', 'Hold', 'JointBounds', 'LSPB', 'Move', 'ProfileError', 'Quintic',
           'Segment', 'Sine', 'Step', 'Trajectory', 'TrajectoryError', 'Waypoint',
           'build_trajectory', 'load_trajectory', 'spec_from_parameters']
