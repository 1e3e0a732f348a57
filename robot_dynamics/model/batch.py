r"""Dynamics over many states at once (a trajectory, a recording): Pinocchio's C++ batch
algorithms (``rneaInParallel``, ``abaInParallel`` over a ``pin.ModelPool``) on (N, n) arrays.

One :class:`DynamicsPool` per model: it keeps the pool (a copy of the ``pin.Model`` and one
``pin.Data`` per thread) and rebuilds it when the model has changed since (gravity, inertias,
``scaled``, an edit through ``model.model``), so a batch always computes what the one-sample call
computes. Where the batch functions are missing (an older Pinocchio) a Python loop over
``pin.rnea`` / ``pin.aba`` gives the same numbers, slower.

Gravity has no C++ batch in Pinocchio's bindings, and its RNEA at rest costs as much as a full
RNEA. So :meth:`DynamicsPool.gravity` runs ``pin.computeGeneralizedGravity`` on a model made of
K copies of the arm side by side on the base (K = STACK_NV // n, e.g. 4 for a 7-joint arm): one
call computes K samples, the Python cost of a call is shared by K, and the numbers are the same
algorithm's (equal to the one-sample call to ~1e-14). K stays small because ``pin.Data`` grows
with the cube of the model's size.

Only the rigid-body part is here (RNEA: D q̈ + C q̇ + g; ABA of a given torque); the joint
damping and Coulomb friction are added by the callers (:class:`~robot_dynamics.model.robot_model.
RobotModel` and :mod:`robot_dynamics.analysis.dynamics`). No rclpy here.
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin

HAVE_BATCH = hasattr(pin, 'rneaInParallel') and hasattr(pin, 'abaInParallel') and hasattr(pin, 'ModelPool')
# RobotModel's batches: one thread unless ``model.batch_threads`` says more (Pinocchio's OpenMP
# pool). One thread is the most samples per CPU second and leaves the other cores to the caller;
# 2 threads on an idle 2-core machine nearly double the samples per wall second (bench_model.py).
DEFAULT_THREADS = 1
# fewer samples than this per thread run on fewer threads (starting a thread costs more)
MIN_SAMPLES_PER_THREAD = 512
# gravity batches: copies of the arm in one stacked model, at most this many joints in all
STACK_NV = 32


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
        """g(q_k) for k = 1..N, (N, n): K samples per call of ``computeGeneralizedGravity`` on the
        stacked model (see the module docstring), or RNEA at rest where stacking does not apply."""
        N, n = q.shape
        stack = self._current_stack()
        if stack is None or N < stack[2]:
            return self.rnea(q, None, None)
        S, d, K = stack
        M = N - N % K
        out = np.empty((N, n))
        rows = np.ascontiguousarray(q[:M], dtype=np.float64).reshape(-1, K * n)
        blocks = out[:M].reshape(-1, K * n)               # a view: rows of K samples
        g = pin.computeGeneralizedGravity
        for i in range(len(rows)):
            blocks[i] = g(S, d, rows[i])
        if M < N:
            data = self._loop_data()
            for k in range(M, N):
                out[k] = g(self.model, data, np.asarray(q[k], dtype=np.float64))
        return out

    def _current_stack(self):
        """(stacked model, its data, K) for the current model, or None (K < 2, or joints whose
        coordinates are not in joint order)."""
        model = self.model
        K = STACK_NV // max(model.nv, 1)
        if K < 2 or any(model.joints[j].idx_q != j - 1 for j in range(1, model.njoints)):
            return None
        if getattr(self, '_stack_of', None) is None or self._stack_of != model:
            S = pin.Model()
            S.gravity = model.gravity
            for k in range(K):
                ids = [0]
                for j in range(1, model.njoints):
                    jid = S.addJoint(ids[model.parents[j]], model.joints[j], model.jointPlacements[j],
                                     f'{k}:{model.names[j]}')
                    S.appendBodyToJoint(jid, model.inertias[j], pin.SE3.Identity())
                    ids.append(jid)
            self._stack = (S, S.createData(), K)
            self._stack_of = model.copy()
        return self._stack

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
