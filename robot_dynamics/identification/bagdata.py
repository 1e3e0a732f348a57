"""The identification data of a bag: ``joint_states`` only (q, q̇, effort), from any recorder.

One row per header stamp (sorted; a repeated stamp counts once), joints matched by name in the
model's order. No rclpy here.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from robot_dynamics.identification.parameters import IdentificationError

if TYPE_CHECKING:
    from robot_dynamics.model.robot_model import RobotModel

JOINT_STATES = 'joint_states'


@dataclass
class JointData:
    source: str
    joints: tuple
    t: np.ndarray          # s since the first stamp
    q: np.ndarray
    qd: np.ndarray         # NaN where the bag has no velocities
    tau: np.ndarray


def read_joint_states(path: str | Path, model: RobotModel) -> JointData:
    from robot_dynamics.analysis.run import joint_table
    from robot_dynamics.bag import open_bag
    from robot_dynamics.bag.errors import BagError
    try:
        bag = open_bag(path)
    except (BagError, OSError) as exc:
        raise IdentificationError(f'{path}: cannot open the bag ({exc})') from None
    with bag:
        info = bag.topic(JOINT_STATES)
        if info is None:
            raise IdentificationError(f'{path}: the bag has no joint_states topic (topics: '
                                      f'{", ".join(t.name for t in bag.topics.values()) or "none"}); '
                                      f'record sensor_msgs/JointState on joint_states')
        if info.type != 'sensor_msgs/msg/JointState':
            raise IdentificationError(f'{path}: {info.name} has type {info.type}, expected '
                                      'sensor_msgs/msg/JointState')
        cols = bag.read_columns([JOINT_STATES])[info.name]
    table = joint_table(cols, model.joint_names)
    have = sorted({n for names, _ in table.name_sets for n in names})
    missing = [j for j in model.joint_names if j not in have]
    if missing:
        raise IdentificationError(f'{path}: joint_states has no joint(s) {", ".join(missing)} of the model '
                                  f'{model.name} (the bag has {", ".join(have) or "no names"}); give the '
                                  'model '
                                  f'of this robot (--model)')
    if table.stamp_ns.size == 0:
        raise IdentificationError(f'{path}: joint_states has no messages')
    order = np.lexsort((table.log_ns, table.stamp_ns))
    s = table.stamp_ns[order]
    first = np.ones(s.size, bool)
    first[1:] = s[1:] != s[:-1]
    rows = order[first]
    q, qd, tau = table.position[rows], table.velocity[rows], table.effort[rows]
    if not np.isfinite(tau).any():
        raise IdentificationError(f'{path}: joint_states carries no efforts (the effort arrays are empty): '
                                  f'identification needs the applied torque of each state; record a driver '
                                  f'or plant that fills JointState.effort')
    if not np.isfinite(q).all():
        bad = [model.joint_names[j] for j in np.flatnonzero(~np.isfinite(q).all(0))]
        raise IdentificationError(f'{path}: joint_states lacks positions of {", ".join(bad)} in some '
                                  'messages')
    t = (table.stamp_ns[rows] - table.stamp_ns[rows][0]) * 1e-9
    return JointData(str(path), tuple(model.joint_names), t, q, qd, tau)
