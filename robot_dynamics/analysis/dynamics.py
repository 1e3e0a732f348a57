r"""Inverse dynamics over a whole recording, fast: τ_k = RNEA(q_k, q̇_k, q̈_k) + damping q̇_k +
friction sign(q̇_k) for k = 1..N (the model's ``inverse_dynamics``, vectorised).

The batch itself is the model layer's (:class:`robot_dynamics.model.batch.DynamicsPool`:
Pinocchio's C++ ``rneaInParallel``, ~0.9 M samples/s for a 7-joint arm on one thread here, or a
Python loop over ``pin.rnea`` where the batch is not available). This module only returns the
rigid-body part (RNEA) and the joint-friction part apart, for the mass-scale fit.
"""
from __future__ import annotations

import numpy as np

from robot_dynamics.model.batch import DynamicsPool


class InverseDynamicsBatch:
    """τ = RNEA(q, q̇, q̈) (+ the joint friction) for blocks of states, one Pinocchio pool."""

    def __init__(self, model, threads: int = 1):
        self.model, self.threads = model, threads
        self.pool = DynamicsPool(model.model, threads)
        self.batch = self.pool.batch
        self.damping = np.asarray(model.damping, float)
        self.coulomb = np.asarray(model.friction, float)

    def __call__(self, q, qd, qdd):
        """(τ_rigid, τ_friction), each (N, n), for (N, n) states in ``model.joint_names`` order."""
        n = self.model.dof
        q, qd, qdd = (np.asarray(x, float) for x in (q, qd, qdd))
        if q.ndim != 2 or q.shape[1] != n or qd.shape != q.shape or qdd.shape != q.shape:
            raise ValueError(f'inverse dynamics: expected (N, {n}) arrays, got {q.shape}, {qd.shape}, {qdd.shape}')
        rigid = self.pool.rnea(q, qd, qdd)
        friction = qd * self.damping
        if np.any(self.coulomb):
            friction += self.coulomb * np.sign(qd)
        return rigid, friction


def inverse_dynamics_batch(model, q, qd, qdd, threads: int = 1):
    """(τ_rigid, τ_friction), each (N, n), for states (N, n) in ``model.joint_names`` order."""
    return InverseDynamicsBatch(model, threads)(q, qd, qdd)
