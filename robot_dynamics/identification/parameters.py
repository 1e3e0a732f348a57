r"""The dynamic parameters of a model, the regressor Y(q, q̇, q̈) and the base parameters.

τ = Y(q, q̇, q̈) θ. The full parameter vector θ is, per link k = 1..n (Pinocchio's order, the
body of joint k in the joint's frame, inertia about the joint frame's origin)::

    m, m c_x, m c_y, m c_z, Ī_xx, Ī_xy, Ī_yy, Ī_xz, Ī_yz, Ī_zz        (10 per link)

followed, per joint and each switchable, by the viscous coefficient f_v (τ = f_v q̇), the
Coulomb friction f_c (τ = f_c sign q̇) and the armature I_a (τ = I_a q̈). The inertial columns
are Pinocchio's ``computeJointTorqueRegressor``.

Base parameters (Gautier's numerical method): Y evaluated at random states W, QR with column
pivoting W P = Q R; the rank r is the number of |R_ii| > tol |R_11|; with R = [R₁ R₂] the base
parameters are θ_b = θ₁ + R₁⁻¹R₂ θ₂ = K θ (θ₁ the r independent columns, θ₂ the others), and
Y θ = Y₁ θ_b for every state. No rclpy here.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

if TYPE_CHECKING:
    from robot_dynamics.model.robot_model import RobotModel

INERTIAL_NAMES = ('m', 'mx', 'my', 'mz', 'Ixx', 'Ixy', 'Iyy', 'Ixz', 'Iyz', 'Izz')
FRICTION_KINDS = ('viscous', 'coulomb', 'armature')
DEFAULT_QR_TOLERANCE = 1e-8
BASE_SAMPLES = 20               # random states per joint used to find the base parameters


class IdentificationError(ValueError):
    """Identification cannot proceed: the message says what is wrong with the input and the fix."""


@dataclass(frozen=True)
class ParameterLayout:
    """Which parameters θ holds and their names (``m_2``, ``Ixx_3``, ``fv_elbow_joint``...)."""

    n: int                       # joints
    link_names: tuple
    joint_names: tuple
    friction: tuple              # the switched-on kinds among FRICTION_KINDS, in that order

    @property
    def size(self) -> int:
        return 10 * self.n + len(self.friction) * self.n

    @property
    def names(self) -> list:
        out = [f'{p}_{k + 1}' for k in range(self.n) for p in INERTIAL_NAMES]
        short = {'viscous': 'fv', 'coulomb': 'fc', 'armature': 'Ia'}
        out += [f'{short[f]}_{k + 1}' for f in self.friction for k in range(self.n)]
        return out

    def friction_slice(self, kind) -> slice:
        i = self.friction.index(kind)
        return slice(10 * self.n + i * self.n, 10 * self.n + (i + 1) * self.n)


def layout_of(model: RobotModel, friction=FRICTION_KINDS) -> ParameterLayout:
    unknown = [f for f in friction if f not in FRICTION_KINDS]
    if unknown:
        raise IdentificationError(f'unknown friction term(s) {unknown}; choose among '
                                  f'{", ".join(FRICTION_KINDS)}')
    if model.model.nq != model.dof:
        raise IdentificationError(f'{model.name}: joints with more than one coordinate are not supported')
    return ParameterLayout(model.dof, tuple(model.link_names), tuple(model.joint_names),
                           tuple(f for f in FRICTION_KINDS if f in friction))


def model_parameters(model: RobotModel, layout: ParameterLayout) -> np.ndarray:
    """θ of ``model`` (its inertias, damping, friction and armature) in ``layout``."""
    pm = model.model
    theta = [np.asarray(pm.inertias[j].toDynamicParameters(), float) for j in range(1, pm.njoints)]
    extra = {'viscous': model.damping, 'coulomb': model.friction, 'armature': model.armature}
    theta += [np.asarray(extra[f], float) for f in layout.friction]
    return np.concatenate(theta)


def with_parameters(model: RobotModel, layout: ParameterLayout, theta: ArrayLike) -> RobotModel:
    """A copy of ``model`` with the parameters θ (inertias, and the friction terms the layout holds)."""
    import pinocchio as pin
    theta = np.asarray(theta, float)
    new = model.copy()
    pm = new.model
    for k in range(layout.n):
        pm.inertias[k + 1] = pin.Inertia.FromDynamicParameters(theta[10 * k:10 * k + 10])
    target = {'viscous': pm.damping, 'coulomb': pm.friction, 'armature': pm.armature}
    for f in layout.friction:
        sl = layout.friction_slice(f)
        vec = target[f]
        vec[:] = theta[sl]
        if f == 'viscous':
            pm.damping = vec
        elif f == 'coulomb':
            pm.friction = vec
        else:
            pm.armature = vec
    from robot_dynamics.model.robot_model import RobotModel
    return RobotModel(pm, name=new.name, link_names=new.link_names, tool_frame=new.tool_frame,
                      limits=new.limits, source=new.source, dh=new.dh, urdf_xml=new.urdf_xml)


class Regressor:
    """Y(q, q̇, q̈) for blocks of states: (N, n, p) with p = layout.size."""

    def __init__(self, model, layout: ParameterLayout):
        import pinocchio as pin
        self.pm = model.model.copy()
        self.pm.armature[:] = 0.0        # the regressor has its own armature columns
        self.data = self.pm.createData()
        self.layout = layout
        self._reg = pin.computeJointTorqueRegressor

    def __call__(self, q, qd, qdd, out=None, joint_major=False) -> np.ndarray:
        """Y (N, n, p); with ``joint_major`` (n, N, p), the layout the per-joint sums want."""
        q, qd, qdd = (np.ascontiguousarray(x, dtype=float) for x in (q, qd, qdd))
        N, n = q.shape
        L = self.layout
        shape = (n, N, L.size) if joint_major else (N, n, L.size)
        Y = np.zeros(shape) if out is None else out.reshape(-1)[:N * n * L.size].reshape(shape)
        if out is not None:
            Y[..., 10 * n:] = 0.0
        reg, pm, data = self._reg, self.pm, self.data
        if joint_major:
            inertial = Y[:, :, :10 * n]
            for i in range(N):
                inertial[:, i] = reg(pm, data, q[i], qd[i], qdd[i])
        else:
            inertial = Y[:, :, :10 * n]
            for i in range(N):
                inertial[i] = reg(pm, data, q[i], qd[i], qdd[i])
        rows = np.arange(n)
        for f in L.friction:
            cols = rows + L.friction_slice(f).start
            src = qd if f == 'viscous' else np.sign(qd) if f == 'coulomb' else qdd
            if joint_major:
                Y[rows, :, cols] = src.T
            else:
                Y[:, rows, cols] = src
        return Y


@dataclass
class BaseParameters:
    """The base parameters θ_b = K θ: ``independent`` columns of Y (its first r pivots) and K (r, p)."""

    independent: np.ndarray       # (r,) column indices of Y, Y_b = Y[..., independent]
    K: np.ndarray                 # (r, p)
    names: list                   # readable combination per base parameter
    tolerance: float

    @property
    def count(self) -> int:
        return int(self.independent.size)

    def of(self, theta) -> np.ndarray:
        return self.K @ np.asarray(theta, float)


def _combination_name(row, names, top=4) -> str:
    order = np.argsort(-np.abs(row))
    lead = [i for i in order if abs(row[i]) > 1e-10][:top + 1]
    parts = []
    for i in lead[:top]:
        c = row[i]
        if abs(abs(c) - 1.0) < 1e-12:
            parts.append(f'{"+" if c > 0 else "-"} {names[i]}')
        else:
            parts.append(f'{"+" if c >= 0 else "-"} {abs(c):.4g} {names[i]}')
    text = ' '.join(parts)
    text = text[2:] if text.startswith('+ ') else '-' + text[2:] if text.startswith('- ') else text
    if len(lead) > top:
        text += ' + ...'
    return text


def base_parameters(model: RobotModel, layout: ParameterLayout, tolerance: float = DEFAULT_QR_TOLERANCE,
                    seed: int = 0) -> BaseParameters:
    """Gautier's numerical base parameters from Y at random states (positions within the limits
    where finite, speeds and accelerations of order 1)."""
    from scipy.linalg import qr
    rng = np.random.default_rng(seed)
    n = layout.n
    S = BASE_SAMPLES * n
    lo = np.where(np.isfinite(model.limits.lower), model.limits.lower, -np.pi)
    hi = np.where(np.isfinite(model.limits.upper), model.limits.upper, np.pi)
    lo, hi = np.maximum(lo, -np.pi), np.minimum(hi, np.pi)
    q = rng.uniform(lo, hi, (S, n))
    qd = rng.normal(0.0, 1.0, (S, n))
    qdd = rng.normal(0.0, 3.0, (S, n))
    W = Regressor(model, layout)(q, qd, qdd).reshape(S * n, layout.size)
    _Q, R, P = qr(W, mode='economic', pivoting=True)
    d = np.abs(np.diag(R))
    r = int(np.sum(d > tolerance * d[0]))
    R1, R2 = R[:r, :r], R[:r, r:]
    beta = np.linalg.solve(R1, R2) if r < layout.size else np.zeros((r, 0))
    beta[np.abs(beta) < 1e-10] = 0.0
    K = np.zeros((r, layout.size))
    K[np.arange(r), P[:r]] = 1.0
    K[:, P[r:]] = beta
    # keep the parameters in layout order (stable, readable reports)
    order = np.argsort(P[:r])
    independent, K = P[:r][order], K[order]
    names = layout.names
    return BaseParameters(independent=independent, K=K, names=[_combination_name(k, names) for k in K],
                          tolerance=tolerance)
