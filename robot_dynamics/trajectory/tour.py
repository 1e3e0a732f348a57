"""A tour of any model's joint space, for the demo when no hand-made trajectory ships for it.

:func:`workspace_tour` builds a spec (see :mod:`robot_dynamics.trajectory.plan`) from the model's
limits alone: a home pose inside the position limits, then trapezoidal and quintic moves to
waypoints ``home ± a·pattern`` (a = min(0.6 rad, 20 % of each joint's range)), one of them a fast
trapezoid at 90 % of the joint velocity limit (at most 3 rad/s) with a high acceleration, which
challenges the controller; every move as fast as its limits allow. Pure: no rclpy.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from robot_dynamics.paths import config_path
from robot_dynamics.trajectory.plan import TrajectoryError
from robot_dynamics.yaml_io import YAMLInputError, load_yaml_file

if TYPE_CHECKING:
    from robot_dynamics.model.robot_model import RobotModel

# the ordinary moves: rad/s and rad/s^2 (capped by the joint velocity limits)
CRUISE_VELOCITY = 1.0
CRUISE_ACCELERATION = 4.0
# the fast move: share of the velocity limit, cap, and acceleration
FAST_SHARE = 0.9
FAST_VELOCITY_CAP = 3.0
FAST_ACCELERATION = 15.0


def home_pose(model: RobotModel) -> np.ndarray:
    """q = 0 moved inside [lower + 15 %, upper − 15 %] of each joint's range where it is finite."""
    lo, hi = np.asarray(model.limits.lower, float), np.asarray(model.limits.upper, float)
    home = np.zeros(model.dof)
    finite = np.isfinite(lo) & np.isfinite(hi)
    span = np.where(finite, hi - lo, 0.0)
    home[finite] = np.clip(0.0, lo[finite] + 0.15 * span[finite], hi[finite] - 0.15 * span[finite])
    return home


def workspace_tour(model: RobotModel, *, name: str | None = None) -> dict:
    """The tour's spec for ``model`` (joint order ``model.joint_names``)."""
    n = model.dof
    lo, hi = np.asarray(model.limits.lower, float), np.asarray(model.limits.upper, float)
    vlim = np.asarray(model.limits.velocity, float)
    span = np.where(np.isfinite(hi - lo), hi - lo, math.inf)
    amp = np.minimum(0.6, 0.2 * span)
    home = home_pose(model)
    alt = np.array([1.0 if i % 2 == 0 else -1.0 for i in range(n)])          # + - + - ...
    pair = np.array([1.0 if (i // 2) % 2 == 0 else -1.0 for i in range(n)])  # + + - - ...

    def inside(q):
        return np.clip(q, lo + 0.05 * np.where(np.isfinite(span), span, 0.0),
                       hi - 0.05 * np.where(np.isfinite(span), span, 0.0))

    cruise_v = np.minimum(CRUISE_VELOCITY, 0.5 * vlim)
    fast_v = np.minimum(FAST_VELOCITY_CAP, FAST_SHARE * vlim)

    def row(q):
        return [float(x) for x in inside(q)]

    segments = [
        {'type': 'hold', 'duration': 0.3},
        {'type': 'trapezoid', 'name': 'reach_out', 'to': row(home + amp * alt)},
        {'type': 'trapezoid', 'name': 'fast_swing', 'to': row(home - amp * alt),
         'max_velocity': [float(x) for x in fast_v], 'max_acceleration': FAST_ACCELERATION},
        {'type': 'hold', 'duration': 0.4},
        {'type': 'quintic', 'name': 'lift', 'to': row(home + 0.5 * amp * pair)},
        {'type': 'quintic', 'name': 'down', 'to': row(home - 0.5 * amp * pair)},
        {'type': 'trapezoid', 'name': 'across', 'to': row(home + 0.5 * amp * alt)},
        {'type': 'quintic', 'name': 'home', 'to': row(home)},
        {'type': 'hold', 'duration': 0.6},
    ]
    return {'name': name or f'{model.name}_tour', 'joints': list(model.joint_names),
            'start': row(home), 'max_velocity': [float(x) for x in cruise_v],
            'max_acceleration': CRUISE_ACCELERATION, 'segments': segments}


def choose_trajectory(model: RobotModel, trajectory_file: str | Path | None = None) -> tuple[dict, str]:
    """(spec mapping, where it came from): the given file, the shipped tour of the model
    (``config/trajectories/<name>_tour.yaml``), or the generated :func:`workspace_tour`."""
    if trajectory_file:
        try:
            return load_yaml_file(trajectory_file), str(trajectory_file)
        except (OSError, YAMLInputError) as exc:
            raise TrajectoryError(f'--trajectory {trajectory_file}: cannot read it as YAML ({exc})') from None
    shipped = config_path('trajectories', f'{model.name}_tour.yaml')
    if shipped.is_file():
        return load_yaml_file(shipped), str(shipped)
    return workspace_tour(model), f'generated tour of {model.name} (robot_dynamics.trajectory.tour)'
