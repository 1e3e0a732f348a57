"""example-robot-data's arms for the model tests: Panda (7 arm joints, fingers locked) and UR5.

example-robot-data is a data-only (cmeel) package pinned in requirements.txt: no Python module,
the URDFs sit under ``site-packages/cmeel.prefix/share/example-robot-data/robots``.
"""
from __future__ import annotations

from pathlib import Path

import pytest

import robot_dynamics as rd
from robot_dynamics.paths import PANDA_URDF, example_robot_data_dir

PANDA_JOINTS = [f'panda_joint{i}' for i in range(1, 8)]
UR5_URDF = 'ur_description/urdf/ur5_robot.urdf'


def robots_dir():
    """The robots/ folder of example-robot-data, or None when it is not installed."""
    return example_robot_data_dir()


def require_robots_dir() -> Path:
    """robots_dir(), or skip the calling test with the reason."""
    found = robots_dir()
    if found is None:
        pytest.skip('example-robot-data is not installed (pip install -r requirements.txt)')
    return found


def load_panda(**kwargs):
    return rd.load_model(require_robots_dir() / PANDA_URDF, joints=PANDA_JOINTS, **kwargs)


def load_ur5(**kwargs):
    return rd.load_model(require_robots_dir() / UR5_URDF, **kwargs)
