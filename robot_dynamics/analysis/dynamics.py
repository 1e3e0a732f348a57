r"""Inverse dynamics over a whole recording, fast: τ_k = RNEA(q_k, q̇_k, q̈_k) + damping q̇_k +
friction sign(q̇_k) for k = 1..N (the model's ``inverse_dynamics``, vectorised).

Pinocchio's C++ batch ``rneaInParallel`` on one thread (~1 M samples/s for a 7-joint arm here),
or a Python loop over ``pin.rnea`` (~0.6 M/s) where the batch is not available. The rigid-body
part (RNEA) and the joint-friction part are returned apart, for the mass-scale fit.
"""
from __future__ import annotations

import numpy as np


class InverseDynamicsBatch:
    """τ = RNEA(q, q̇, q̈) (+ the joint friction) for blocks of states, one Pinocchio pool."""

    def __init__(self, model, threads: int = 1):
        import pinocchio as pin
        self.model, self.threads, self.pin = model, threads, pin
        if model.model.nq != model.dof:
            raise ValueError(f'{model.name}: nq = {model.model.nq} differs from nv = {model.dof} (joints '
                             f'without a single coordinate are not supported here)')
        self.batch = hasattr(pin, 'rneaInParallel') and hasattr(pin, 'ModelPool')
        self.pool = pin.ModelPool(model.model, threads) if self.batch else None
        self.data = None if self.batch else model.model.createData()
        self.damping = np.asarray(model.damping, float)
        self.coulomb = np.asarray(model.friction, float)

    def __call__(self, q, qd, qdd):
        """(τ_rigid, τ_friction), each (N, n), for (N, n) states in ``model.joint_names`` order."""
        n = self.model.dof
        q, qd, qdd = (np.asarray(x, float) for x in (q, qd, qdd))
        if q.ndim != 2 or q.shape[1] != n or qd.shape != q.shape or qdd.shape != q.shape:
            raise ValueError(f'inverse dynamics: expected (N, {n}) arrays, got {q.shape}, {qd.shape}, {qdd.shape}')
        N = q.shape[0]
        if self.batch and N:
            tau = np.zeros((n, N), order='F')
            self.pin.rneaInParallel(self.threads, self.pool, np.asfortranarray(q.T), np.asfortranarray(qd.T),
                                    np.asfortranarray(qdd.T), tau)
            rigid = tau.T
        else:
            m, data, rnea = self.model.model, self.data, self.pin.rnea
            rigid = np.array([rnea(m, data, a, b, c) for a, b, c in zip(q, qd, qdd)]).reshape(N, n)
        friction = qd * self.damping
        if np.any(self.coulomb):
            friction += self.coulomb * np.sign(qd)
        return rigid, friction


def inverse_dynamics_batch(model, q, qd, qdd, threads: int = 1):
    """(τ_rigid, τ_friction), each (N, n), for states (N, n) in ``model.joint_names`` order."""
    return InverseDynamicsBatch(model, threads)(q, qd, qdd)
