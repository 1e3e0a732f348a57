"""Simulation: the plant that closes the loop without hardware (pure, no rclpy).

:class:`Simulator` integrates the model's forward dynamics with joint stops, stick–slip friction,
effort limits and faults; :mod:`robot_dynamics.sim.lockstep` is the lock-step protocol of the
``simulated_plant`` node; :mod:`robot_dynamics.sim.command` validates and holds torque commands.
"""
from robot_dynamics.sim.simulator import (
                                          DEFAULT_DT,
                                          DEFAULT_STOP_FREQUENCY,
                                          DEFAULT_STOP_TOLERANCE,
                                          INTEGRATORS,
                                          Fault,
                                          Simulator,
)

__all__ = ['DEFAULT_DT', 'DEFAULT_STOP_FREQUENCY', 'DEFAULT_STOP_TOLERANCE', 'INTEGRATORS', 'Fault',
           'Simulator']
