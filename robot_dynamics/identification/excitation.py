r"""Excitation design: Fourier coefficients that minimise cond(Y_b) over one period.

The trajectory is the finite Fourier series of :mod:`robot_dynamics.trajectory.fourier` with
K harmonics at ω_f; the last harmonic of each joint is fixed by "starts and ends at rest"
(Σ_k a_ik = 0, Σ_k k b_ik = 0), the other 2(K−1) coefficients per joint are free. q, q̇, q̈ are
linear in them, so the limits (position within the swing about q_0 and the joint limits, |q̇| and
|q̈| below their caps, on a dense grid of the period) are linear inequalities; the objective
log cond(Y_b(q(t_m), q̇(t_m), q̈(t_m)) stacked over M times of the period) is minimised by
SLSQP (scipy) from a random start scaled into the limits. No rclpy here.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import yaml
from numpy.typing import ArrayLike

from robot_dynamics.identification.parameters import FRICTION_KINDS, Regressor, base_parameters, layout_of
from robot_dynamics.trajectory.fourier import FourierSeries, at_rest_coefficients

if TYPE_CHECKING:
    from robot_dynamics.identification.parameters import BaseParameters, ParameterLayout
    from robot_dynamics.model.robot_model import RobotModel

OBJECTIVE_SAMPLES = 80          # times of the period in the stacked regressor
CONSTRAINT_SAMPLES = 120        # times of the period where the limits are imposed
DEFAULT_SWING = 1.0             # rad about q_0


class ExcitationError(ValueError):
    """The excitation cannot be designed (limits leave no room, bad options)."""


@dataclass
class Excitation:
    model_name: str
    joint_names: tuple
    q0: np.ndarray
    a: np.ndarray
    b: np.ndarray
    base_frequency: float
    condition: float
    initial_condition: float
    base_count: int
    friction: tuple
    seconds: float
    peaks: tuple = field(default=())

    @property
    def harmonics(self) -> int:
        return self.a.shape[1]

    def series(self) -> FourierSeries:
        return FourierSeries(self.q0, self.a, self.b, self.base_frequency)

    def spec(self, periods=1, hold=0.5) -> dict:
        start = self.series().sample(0.0)[0][0]
        return {'name': f'{self.model_name}_excitation',
                'description': f'Fourier excitation, cond(Y_b) = {self.condition:.4g} over one period',
                'joints': list(self.joint_names), 'start': [float(x) for x in start],
                'segments': [{'type': 'hold', 'duration': hold},
                             {'type': 'fourier', 'name': 'excitation', 'base_frequency': self.base_frequency,
                              'periods': int(periods), 'a': self.a.tolist(), 'b': self.b.tolist()},
                             {'type': 'hold', 'duration': hold}]}

    def write(self, path, periods=1) -> Path:
        path = Path(path)
        head = ('# Excitation trajectory for identification, designed by `robot-dynamics excite '
                f'{self.model_name}`:\n'
                f'# {self.harmonics} harmonics at {self.base_frequency:g} Hz, condition number of the base '
                'regressor '
                f'{self.condition:.4g}.\n# Play it: setpoint_generator --ros-args -p '
                f'model:={self.model_name} '
                f'-p trajectory_file:={path.name}\n')
        path.write_text(head + yaml.safe_dump(self.spec(periods), sort_keys=False, default_flow_style=None,
                                              width=110))
        return path


def _basis(t, w, K):
    """Matrices Bq, Bv, Ba (m, 2K) with q = Bq [a; b], q̇ = Bv [a; b], q̈ = Ba [a; b] for one joint."""
    k = np.arange(1, K + 1)
    s, c = np.sin(w * np.outer(t, k)), np.cos(w * np.outer(t, k))
    Bq = np.hstack([s / (w * k), -c / (w * k)])
    Bv = np.hstack([c, s])
    Ba = np.hstack([-s * (w * k), c * (w * k)])
    return Bq, Bv, Ba


def _at_rest_map(K):
    """(2K, 2(K−1)) T with [a; b] = T x, x the free coefficients (last harmonic fixed by rest)."""
    T = np.zeros((2 * K, 2 * (K - 1)))
    for i in range(K - 1):
        T[i, i] = 1.0
        T[K - 1, i] = -1.0
        T[K + i, K - 1 + i] = 1.0
        T[2 * K - 1, K - 1 + i] = -(i + 1) / K
    return T


def condition_of(model: RobotModel, base: BaseParameters, layout: ParameterLayout, q: ArrayLike,
                 qd: ArrayLike, qdd: ArrayLike) -> float:
    Y = Regressor(model, layout)(q, qd, qdd)[:, :, base.independent]
    Y = Y.reshape(-1, base.count)
    s = np.linalg.svd(Y, compute_uv=False)
    return float(s[0] / s[-1]) if s[-1] > 0 else math.inf


def default_center(model: RobotModel) -> np.ndarray:
    from robot_dynamics.trajectory.tour import choose_trajectory
    try:
        spec, _src = choose_trajectory(model)
        start = spec.get('start')
        if start is not None and len(start) == model.dof:
            return np.asarray(start, float)
    except Exception:
        pass
    lo, hi = model.limits.lower, model.limits.upper
    return np.where(np.isfinite(lo) & np.isfinite(hi), 0.5 * (lo + hi), 0.0)


def design_excitation(model: RobotModel, *, harmonics=5, base_frequency=0.1, center=None, max_velocity=None,
                      max_acceleration=3.0, swing=None, friction=FRICTION_KINDS, seed=0, max_seconds=45.0,
                      max_iterations=200) -> Excitation:
    from scipy.optimize import minimize
    t_start = time.perf_counter()
    n, K = model.dof, int(harmonics)
    if K < 2:
        raise ExcitationError('harmonics must be >= 2 (the last one is fixed by starting at rest)')
    if not base_frequency > 0:
        raise ExcitationError(f'base frequency must be > 0 Hz, got {base_frequency}')
    w = 2 * math.pi * base_frequency
    q0 = default_center(model) if center is None else np.asarray(center, float)
    if q0.shape != (n,):
        raise ExcitationError(f'center: expected {n} values (joints {", ".join(model.joint_names)})')
    swing = DEFAULT_SWING if swing is None else float(swing)
    lo = np.maximum(q0 - swing, model.limits.lower)
    hi = np.minimum(q0 + swing, model.limits.upper)
    bad = np.flatnonzero(~(lo < q0) | ~(q0 < hi))
    if bad.size:
        j = int(bad[0])
        raise ExcitationError(f'centre {q0[j]:.4g} of joint {model.joint_names[j]} is not inside its limits '
                              f'[{model.limits.lower[j]:.4g}, {model.limits.upper[j]:.4g}]')
    vmax = np.asarray(model.limits.velocity, float).copy()
    if max_velocity is not None:
        vmax = np.minimum(vmax, max_velocity)
    vmax = np.where(np.isfinite(vmax), vmax, 2.0)
    amax = np.broadcast_to(np.asarray(max_acceleration, float), (n,)).copy()
    layout = layout_of(model, friction)
    base = base_parameters(model, layout)
    period = 1.0 / base_frequency
    T = _at_rest_map(K)
    tc = np.linspace(0.0, period, CONSTRAINT_SAMPLES, endpoint=False)
    Cq, Cv, Ca = (B @ T for B in _basis(tc, w, K))
    to = np.linspace(0.0, period, OBJECTIVE_SAMPLES, endpoint=False)
    Oq, Ov, Oa = (B @ T for B in _basis(to, w, K))
    # the offset of q: q(t) = q0 + Bq [a; b] (q0 is the series' constant term)
    m = 2 * (K - 1)
    reg = Regressor(model, layout)

    def unpack(x):
        return x.reshape(n, m)

    def trajectory(x, Bq, Bv, Ba):
        X = unpack(x)
        return q0 + Bq @ X.T, Bv @ X.T, Ba @ X.T

    def objective(x):
        q, qd, qdd = trajectory(x, Oq, Ov, Oa)
        Y = reg(q, qd, qdd)[:, :, base.independent].reshape(-1, base.count)
        s = np.linalg.svd(Y, compute_uv=False)
        return float(np.log(s[0] / max(s[-1], 1e-300)))

    # linear constraints G x <= h, stacked per joint
    rows, rhs = [], []
    for j in range(n):
        bounds = ((Cq, hi[j] - q0[j], q0[j] - lo[j]), (Cv, vmax[j], vmax[j]), (Ca, amax[j], amax[j]))
        for B, upper, lower in bounds:
            blk = np.zeros((B.shape[0], n * m))
            blk[:, j * m:(j + 1) * m] = B
            rows += [blk, -blk]
            rhs += [np.full(B.shape[0], upper), np.full(B.shape[0], lower)]
    G, h = np.vstack(rows), 0.98 * np.concatenate(rhs)     # 2 % margin: the grid misses the exact peaks
    rng = np.random.default_rng(seed)
    x0 = rng.normal(0.0, 1.0, n * m)
    scale = np.min(np.where(G @ x0 > 0, h / np.maximum(G @ x0, 1e-300), np.inf))
    x0 *= 0.8 * scale
    initial = float(np.exp(objective(x0)))
    deadline = t_start + max_seconds

    def stop(_xk):
        if time.perf_counter() > deadline:
            raise StopIteration

    cons = [{'type': 'ineq', 'fun': lambda x: h - G @ x, 'jac': lambda x: -G}]
    try:
        sol = minimize(objective, x0, method='SLSQP', constraints=cons, callback=stop,
                       options={'maxiter': max_iterations, 'ftol': 1e-6})
        x = sol.x if np.all(G @ sol.x <= h + 1e-9 * np.abs(h).max()) else x0
    except StopIteration:
        x = x0
    if objective(x) > objective(x0):
        x = x0
    X = unpack(x)
    a = np.zeros((n, K))
    b = np.zeros((n, K))
    for j in range(n):
        ab = T @ X[j]
        a[j], b[j] = ab[:K], ab[K:]
    a, b = at_rest_coefficients(a, b)
    series = FourierSeries(q0, a, b, base_frequency)
    qmin, qmax, v, acc = series.extremes()
    return Excitation(model.name, tuple(model.joint_names), q0, a, b, float(base_frequency),
                      condition=float(np.exp(objective(x))), initial_condition=initial, base_count=base.count,
                      friction=tuple(layout.friction), seconds=time.perf_counter() - t_start,
                      peaks=(v, acc, qmin, qmax))


def tour_condition(model: RobotModel, friction=FRICTION_KINDS,
                   rate: float = 100.0) -> tuple[float, str] | None:
    """(cond(Y_b) over the demo's tour of the model, where the tour came from), or None."""
    from robot_dynamics.trajectory import build_trajectory
    from robot_dynamics.trajectory.tour import choose_trajectory
    try:
        spec, source = choose_trajectory(model)
        traj = build_trajectory(spec, model=model, source=source)
    except Exception:
        return None
    layout = layout_of(model, friction)
    base = base_parameters(model, layout)
    q, qd, qdd = traj.sample_many(np.arange(0.0, traj.duration, 1.0 / rate))
    return condition_of(model, base, layout, q, qd, qdd), Path(source).name if '/' in source else source
