r"""Inverse dynamics over a whole recording, fast: τ_k = RNEA(q_k, q̇_k, q̈_k) + damping q̇_k +
friction sign(q̇_k) for k = 1..N (the model's ``inverse_dynamics``, vectorised).

Pinocchio's C++ batch ``rneaInParallel`` on one thread (~1 M samples/s for a 7-joint arm here),
or a Python loop over ``pin.rnea`` (~0.6 M/s) where the batch is not available. The rigid-body
part (RNEA) and the joint-friction part are returned apart, for the mass-scale fit.
"""
from __future__ import annotations

import numpy as np


def inverse_dynamics_batch(model, q, qd, qdd, threads: int = 1):
    """(τ_rigid, τ_friction), each (N, n), for states (N, n) in ``model.joint_names`` order."""
    import pinocchio as pin
    q = np.asarray(q, float)
    qd = np.asarray(qd, float)
    qdd = np.asarray(qdd, float)
    n = model.dof
    if q.ndim != 2 or q.shape[1] != n or qd.shape != q.shape or qdd.shape != q.shape:
        raise ValueError(f'inverse_dynamics_batch: expected (N, {n}) arrays, got {q.shape}, {qd.shape}, '
                         f'{qdd.shape}')
    if model.model.nq != n:
        raise ValueError(f'{model.name}: nq = {model.model.nq} differs from nv = {n} (joints without a '
                         f'single coordinate are not supported here)')
    N = q.shape[0]
    rigid = None
    if hasattr(pin, 'rneaInParallel') and hasattr(pin, 'ModelPool') and N:
        pool = pin.ModelPool(model.model, threads)
        tau = np.zeros((n, N), order='F')
        pin.rneaInParallel(threads, pool, np.asfortranarray(q.T), np.asfortranarray(qd.T),
                           np.asfortranarray(qdd.T), tau)
        rigid = tau.T
    if rigid is None:
        data = model.model.createData()
        m, rnea = model.model, pin.rnea
        rigid = np.array([rnea(m, data, a, b, c) for a, b, c in zip(q, qd, qdd)]).reshape(N, n)
    friction = qd * np.asarray(model.damping)
    coulomb = np.asarray(model.friction)
    if np.any(coulomb):
        friction += coulomb * np.sign(qd)
    return rigid, friction
