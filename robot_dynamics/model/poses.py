"""Pose errors and the frames fixed to a model's base: the geometry that the controller's task-space
law, the plant's wrench input and the offline analysis share (doc/conventions.md: poses are 4 × 4
homogeneous transforms of a frame in the base frame, orientation errors are rotation vectors in
base axes). No rclpy here."""
from __future__ import annotations

import numpy as np
import pinocchio as pin


def orientation_error(R_d, R) -> np.ndarray:
    """The rotation vector (rad, base axes) of R_d Rᵀ: the rotation that takes R to R_d."""
    return pin.log3(np.asarray(R_d, dtype=float) @ np.asarray(R, dtype=float).T)


def pose_error(T_d, T) -> np.ndarray:
    """e_x = [p_d − p; log(R_d Rᵀ)] (6,) of two 4 × 4 poses in the same frame."""
    return np.concatenate([T_d[:3, 3] - T[:3, 3], orientation_error(T_d[:3, :3], T[:3, :3])])


def base_frames(model):
    """({frame name -> rotation into base axes (True: identity)}, {frame name -> 4 × 4 placement in
    the base frame (True: identity)}) for every frame fixed to the base; '' means the base frame."""
    frames, placements = {'': True}, {'': True}
    data = model.model.createData()
    pin.framesForwardKinematics(model.model, data, np.zeros(model.model.nq))
    for k, f in enumerate(model.model.frames):
        if f.parentJoint == 0:
            T = data.oMf[k].homogeneous.copy()
            R = T[:3, :3]
            frames[f.name] = True if np.allclose(R, np.eye(3), atol=1e-15, rtol=0) else R
            placements[f.name] = True if np.allclose(T, np.eye(4), atol=1e-15, rtol=0) else T
    return frames, placements
