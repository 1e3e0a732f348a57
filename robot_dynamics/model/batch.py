r"""Dynamics over many states at once (a trajectory, a recording): Pinocchio's C++ batch
algorithms (``rneaInParallel``, ``abaInParallel`` over a ``pin.ModelPool``) on (N, n) arrays.

One :class:`DynamicsPool` per model: it keeps the pool (a copy of the ``pin.Model`` and one
``pin.Data`` per thread) and rebuilds it when the model has changed since (gravity, inertias,
``scaled``, an edit through ``model.model``), so a batch always computes what the one-sample call
computes. Where the batch functions are missing (an older Pinocchio) a Python loop over
``pin.rnea`` / ``pin.aba`` gives the same numbers, slower.

Only the rigid-body part is here (RNEA: D q̈ + C q̇ + g; ABA of a given torque); the joint
damping and Coulomb friction are added by the callers (:class:`~robot_dynamics.model.robot_model.
RobotModel` and :mod:`robot_dynamics.analysis.dynamics`). No rclpy here.
"""
from __future__ import annotations

import os

import numpy as np
import pinocchio as pin

HAVE_BATCH = hasattr(pin, 'rneaInParallel') and hasattr(pin, 'abaInParallel') and hasattr(pin, 'ModelPool')
# RobotModel's batches: up to this many threads (Pinocchio's OpenMP pool), never more than the CPUs
DEFAULT_THREADS = max(1, min(4, os.cpu_count() or 1))
# fewer samples than this per thread run on fewer threads (starting a thread costs more)
MIN_SAMPLES_PER_THREAD = 512


class DynamicsPool:
    """Batch RNEA / ABA / gravity for one ``pin.Model`` (a fixed-base model with nq == nv), on up
    to ``threads`` threads (at least MIN_SAMPLES_PER_THREAD samples each)."""

    def __init__(self, pin_model, threads: int = 1):
        if pin_model.nq != pin_model.nv:
            raise ValueError(f'{pin_model.name}: nq = {pin_model.nq} differs from nv = {pin_model.nv} '
                             f'(joints without a single coordinate are not supported in batches)')
        if not (isinstance(threads, int) and threads >= 1):
            raise ValueError(f'threads must be an integer >= 1, got {threads!r}')
        self.model, self.threads = pin_model, threads
        self.batch = HAVE_BATCH
        self._pool = None
        self._data = None
        self._zeros = np.zeros((pin_model.nv, 0), order='F')

    def _current_pool(self):
        """The pool, rebuilt when ``self.model`` differs from the pool's copy (≈ 1.5 µs to check)."""
        if self._pool is None or self._pool.getModel(0) != self.model:
            self._pool = pin.ModelPool(self.model, self.threads)
        return self._pool

    def _threads_for(self, N):
        return max(1, min(self.threads, N // MIN_SAMPLES_PER_THREAD))

    def _zeros_like(self, N):
        if self._zeros.shape[1] != N:
            self._zeros = np.zeros((self.model.nv, N), order='F')
        return self._zeros

    @staticmethod
    def _columns(x):
        """(N, n) C-ordered rows → the (n, N) column-major view Pinocchio wants (no copy)."""
        return np.asfortranarray(np.asarray(x, dtype=np.float64).T)

    def rnea(self, q, qd, qdd) -> np.ndarray:
        """RNEA(q_k, q̇_k, q̈_k) for k = 1..N: (N, n) from (N, n) arrays (``None`` = zeros)."""
        N, n = q.shape
        if N == 0:
            return np.zeros((0, n))
        zeros = self._zeros_like(N) if qd is None or qdd is None else None
        Q = self._columns(q)
        V = zeros if qd is None else self._columns(qd)
        A = zeros if qdd is None else self._columns(qdd)
        if self.batch:
            tau = np.empty((n, N), order='F')
            pin.rneaInParallel(self._threads_for(N), self._current_pool(), Q, V, A, tau)
            return tau.T
        data = self._loop_data()
        return np.array([pin.rnea(self.model, data, Q[:, k], V[:, k], A[:, k]) for k in range(N)])

    def gravity(self, q) -> np.ndarray:
        """g(q_k) for k = 1..N, (N, n): RNEA at rest."""
        return self.rnea(q, None, None)

    def aba(self, q, qd, tau) -> np.ndarray:
        """ABA(q_k, q̇_k, τ_k) for k = 1..N: the accelerations, (N, n)."""
        N, n = q.shape
        if N == 0:
            return np.zeros((0, n))
        Q, V, T = self._columns(q), self._columns(qd), self._columns(tau)
        if self.batch:
            qdd = np.empty((n, N), order='F')
            pin.abaInParallel(self._threads_for(N), self._current_pool(), Q, V, T, qdd)
            return qdd.T
        data = self._loop_data()
        return np.array([pin.aba(self.model, data, Q[:, k], V[:, k], T[:, k]) for k in range(N)])

    def _loop_data(self):
        if self._data is None:
            self._data = self.model.createData()
        return self._data
