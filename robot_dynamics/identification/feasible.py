r"""A physically consistent full parameter set that reproduces the identified base parameters.

Physical consistency of link k is a linear matrix inequality on its 10 parameters (Wensing,
Kim & Slotine, "Linear matrix inequalities for physically consistent inertial parameter
identification", RA-L 2017): the pseudo-inertia

    J_k = [[Σ, h], [hᵀ, m]] ≻ 0,   Σ = ½ tr(Ī) 1 − Ī,  h = m c

(Ī the rotational inertia about the joint-frame origin) is exactly "m > 0, inertia about the COM
positive definite, triangle inequalities strict". Friction terms must be ≥ 0.

Two stages, both log-det barrier interior points (damped Newton, the barrier weight raised per
stage); numpy only (no SDP solver is installed here):

1. **Exact**: θ = θ_lin + diag(c) N z, θ_lin the smallest scaled change of θ_nom that reproduces
   θ̂_b and N a basis of the null space of K; the physical θ nearest θ_nom (min ‖z‖, J_k(z) ≻ 0,
   f ≥ 0; a phase I finds a start when θ_lin is not physical). K θ = θ̂_b holds to rounding; the
   nominal model decides the directions the data do not see.
2. **Nearest** (when no physical θ reproduces θ̂_b, e.g. a filter bias beyond σ_b):

       min_θ  ½ ‖(K θ − θ̂_b) / σ_b‖² + ½ λ w ‖(θ − θ_nom) / c_θ‖²   s.t.  J_k(θ) ≻ 0,  f(θ) ≥ 0

   σ_b the base parameters' standard deviations (floored at 1e-6 of their scale), λ = 1e-8
   relative to the data's curvature w; convex, from the nominal model, which is physical.

Unlike a projection of the least-squares solution this keeps the base parameters (stage 1), and
unlike a penalty on an unconstrained parametrisation it converges in a few hundred Newton steps.
A base parameter that is one friction term alone and came out negative (a true 0 plus noise) is
set to 0 first. c_θ are per-parameter scales (the link's mass and inertia). No rclpy here.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

if TYPE_CHECKING:
    from robot_dynamics.identification.parameters import BaseParameters, ParameterLayout

DEFAULT_REGULARISATION = 1e-8
BASIS = None          # the 10 constant matrices P_i with J = Σ θ_i P_i (filled on first use)


def pseudo_inertia(pi10: ArrayLike) -> np.ndarray:
    """J (4, 4) of Pinocchio's dynamic parameters [m, mc, Ixx, Ixy, Iyy, Ixz, Iyz, Izz] (about the origin)."""
    m, hx, hy, hz, xx, xy, yy, xz, yz, zz = pi10
    Ib = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
    S = 0.5 * np.trace(Ib) * np.eye(3) - Ib
    J = np.zeros((4, 4))
    J[:3, :3] = S
    J[:3, 3] = J[3, :3] = (hx, hy, hz)
    J[3, 3] = m
    return J


def from_pseudo_inertia(J: np.ndarray) -> np.ndarray:
    S = J[:3, :3]
    Ib = np.trace(S) * np.eye(3) - S
    return np.array([J[3, 3], J[0, 3], J[1, 3], J[2, 3],
                     Ib[0, 0], Ib[0, 1], Ib[1, 1], Ib[0, 2], Ib[1, 2], Ib[2, 2]])


def is_physical(pi10: ArrayLike, rtol: float = 1e-9) -> bool:
    """m > 0 and the inertia about the COM symmetric positive definite with the triangle inequalities."""
    m = pi10[0]
    if not m > 0:
        return False
    c = np.asarray(pi10[1:4]) / m
    J = pseudo_inertia(pi10)
    Ib = np.trace(J[:3, :3]) * np.eye(3) - J[:3, :3]
    Ic = Ib - m * (np.dot(c, c) * np.eye(3) - np.outer(c, c))
    lam = np.linalg.eigvalsh(Ic)
    tol = rtol * max(abs(lam).max(), 1e-300)
    return bool(lam[0] > -tol and lam[0] + lam[1] >= lam[2] - tol)


def all_physical(layout: ParameterLayout, theta: ArrayLike) -> bool:
    """Every link physical and every friction term >= 0."""
    n = layout.n
    return (all(is_physical(theta[10 * k:10 * k + 10]) for k in range(n))
            and bool(np.all(np.asarray(theta[10 * n:]) >= 0.0)))


def _barrier_terms(z, mats, J0, f0, F, extra=0.0):
    """−Σ log det(J0_k + Σ z_i A_ki + extra I) − Σ log(f0 + F z + extra): value, gradient, Hessian
    (None if infeasible)."""
    m = z.size
    val, g, H = 0.0, np.zeros(m), np.zeros((m, m))
    for A, J in zip(mats, J0):                      # A (m, 4, 4)
        Jz = J + np.tensordot(z, A, 1) + extra * np.eye(4)
        try:
            L = np.linalg.cholesky(Jz)
        except np.linalg.LinAlgError:
            return None
        val -= 2.0 * np.log(np.diag(L)).sum()
        Ji = np.linalg.inv(Jz)
        B = np.einsum('ab,ibc->iac', Ji, A)          # J⁻¹ A_i
        g -= np.einsum('iaa->i', B)
        H += np.einsum('iab,jba->ij', B, B)
    if F is not None and F.shape[0]:
        f = f0 + F @ z + extra
        if np.any(f <= 0):
            return None
        val -= np.log(f).sum()
        g -= F.T @ (1.0 / f)
        H += (F / f[:, None] ** 2).T @ F
    return val, g, H


def _null_space_barrier(layout, K, theta_b, theta_nom, c, tol=1e-10):
    """(θ, Newton steps, note) or None if no strictly physical θ reproduces θ̂_b."""
    n = layout.n
    Ks = K * c
    theta_lin = theta_nom + c * (Ks.T @ np.linalg.solve(Ks @ Ks.T, theta_b - K @ theta_nom))
    _u, sv, Vt = np.linalg.svd(Ks)
    rank = int(np.sum(sv > 1e-10 * sv[0]))
    N = Vt[rank:].T                                  # (p, m), scaled coordinates
    CN = c[:, None] * N                              # dθ/dz
    m = N.shape[1]
    mats, J0 = [], []
    for k in range(n):
        sl = slice(10 * k, 10 * k + 10)
        scale = c[10 * k]                            # the link's mass scale: J / scale is O(1)
        J0.append(pseudo_inertia(theta_lin[sl]) / scale)
        mats.append(np.array([pseudo_inertia(CN[sl, i]) for i in range(m)]) / scale)
    fsl = slice(10 * n, layout.size)
    F = CN[fsl] / c[fsl, None]
    f0 = theta_lin[fsl] / c[fsl]
    free = np.abs(F).sum(1) > 1e-12                 # friction terms the null space can change
    if np.any(f0[~free] < 0):                       # a base parameter that is one friction term alone:
        return None                                 # negative means no physical set reproduces it
    F, f0 = F[free], f0[free]

    def newton(obj, x, stop):
        steps = 0
        for _ in range(50):
            cur = obj(x)
            v, g, H = cur
            try:
                dx = -np.linalg.solve(H, g)
            except np.linalg.LinAlgError:
                dx = -g
            dec = float(-g @ dx)
            if dec / 2 < 1e-8 or stop(x):
                break
            step = 1.0
            while step > 1e-12:
                nxt = obj(x + step * dx)
                if nxt is not None and nxt[0] <= v - 0.25 * step * dec:
                    break
                step *= 0.5
            else:
                break
            x, steps = x + step * dx, steps + 1
        return x, steps

    z = np.zeros(m)
    total = 0
    start = _barrier_terms(z, mats, J0, f0, F)
    if start is None:                                # phase I: minimise s with J + s 1 ≻ 0, f + s > 0
        lam = min([np.linalg.eigvalsh(J)[0] for J in J0] + ([float(f0.min())] if f0.size else []))
        s0 = 1.0 - lam
        y = np.concatenate([z, [s0]])
        mats1 = [np.concatenate([A, np.eye(4)[None]], 0) for A in mats]
        F1 = np.hstack([F, np.ones((F.shape[0], 1))]) if F.shape[0] else None
        for t in (1.0, 10.0, 100.0, 1e3, 1e4, 1e5, 1e6):
            def obj1(y, t=t):
                bt = _barrier_terms(y, mats1, J0, f0, F1)
                if bt is None:
                    return None
                v, g, H = bt
                g = g.copy()
                g[-1] += t
                return v + t * y[-1], g, H
            y, st = newton(obj1, y, lambda y: y[-1] < -1e-6)
            total += st
            if y[-1] < -1e-6:
                break
        if y[-1] >= -1e-9:
            return None
        z = y[:-1]
    for t in (1.0, 1e2, 1e4, 1e6, 1e8, 1e10):
        def obj(z, t=t):
            bt = _barrier_terms(z, mats, J0, f0, F)
            if bt is None:
                return None
            v, g, H = bt
            return v + 0.5 * t * z @ z, g + t * z, H + t * np.eye(m)
        z, st = newton(obj, z, lambda z: False)
        total += st
    theta = theta_lin + CN @ z
    return theta, total, (f'log-det barrier in the {m}-dimensional null space of the base parameters '
                          f'({total} Newton steps)')


@dataclass
class FeasibleResult:
    theta: np.ndarray             # full parameters, physical
    base_mismatch: float          # max |K θ − θ̂_b| / c_b
    base_mismatch_std: float      # max |K θ − θ̂_b| / σ_b
    regularisation: float
    iterations: int
    status: str


def _scales(layout, theta_nom):
    n = layout.n
    c = np.ones(layout.size)
    for k in range(n):
        p = theta_nom[10 * k:10 * k + 10]
        m = max(abs(p[0]), 1e-3)
        inertia = max(float(np.abs(p[4:]).max()), m * 1e-2)
        c[10 * k] = m
        c[10 * k + 1:10 * k + 4] = np.maximum(np.abs(p[1:4]), m * 0.05)
        c[10 * k + 4:10 * k + 10] = np.maximum(np.abs(p[4:]), inertia)
    for f in layout.friction:
        sl = layout.friction_slice(f)
        c[sl] = np.maximum(np.abs(theta_nom[sl]), 0.1 if f != 'armature' else 0.01)
    return c


def _basis():
    global BASIS
    if BASIS is None:
        BASIS = np.array([pseudo_inertia(e) for e in np.eye(10)])      # (10, 4, 4)
    return BASIS


def _barrier(theta, n, nf):
    """−Σ log det J_k − Σ log f: (value, gradient, Hessian) or None outside the physical set."""
    P = _basis()
    p = theta.size
    val, g, H = 0.0, np.zeros(p), np.zeros((p, p))
    for k in range(n):
        sl = slice(10 * k, 10 * k + 10)
        J = np.tensordot(theta[sl], P, 1)
        try:
            L = np.linalg.cholesky(J)
        except np.linalg.LinAlgError:
            return None
        val -= 2.0 * np.log(np.diag(L)).sum()
        B = np.einsum('ab,ibc->iac', np.linalg.inv(J), P)
        g[sl] = -np.einsum('iaa->i', B)
        H[sl, sl] = np.einsum('iab,jba->ij', B, B)
    if nf:
        f = theta[10 * n:]
        if np.any(f <= 0.0):
            return None
        val -= np.log(f).sum()
        g[10 * n:] = -1.0 / f
        H[10 * n:, 10 * n:] = np.diag(1.0 / f ** 2)
    return val, g, H


def feasible_parameters(layout: ParameterLayout, base: BaseParameters, theta_b: ArrayLike,
                        theta_nom: ArrayLike, *, std=None, regularisation=DEFAULT_REGULARISATION,
                        t_final=None) -> FeasibleResult:
    n, nf = layout.n, len(layout.friction) * layout.n
    theta_nom = np.asarray(theta_nom, float)
    theta_b = np.asarray(theta_b, float)
    c_th = _scales(layout, theta_nom)
    c_b = np.maximum(np.abs(base.K) @ c_th, 1e-12)
    sigma = c_b * 1e-6 if std is None else np.maximum(np.asarray(std, float), 1e-6 * c_b)
    # a base parameter that is one friction term alone (f_v, f_c, I_a of most joints) and came out
    # negative (a true 0 plus noise) is set to 0: the nearest physical value
    theta_b_est, theta_b = theta_b, theta_b.copy()
    for i, row in enumerate(base.K):
        nz = np.flatnonzero(row)
        if nz.size == 1 and nz[0] >= 10 * n and theta_b[i] < 0.0:
            theta_b[i] = 0.0
    # first: exact reproduction, θ = θ_lin + diag(c) N z over the null space of K (θ_lin the smallest
    # scaled change of θ_nom that reproduces θ̂_b), the physical θ nearest θ_nom by a log-det barrier
    found = _null_space_barrier(layout, base.K, theta_b, theta_nom, c_th)
    if found is not None:
        th, steps, note = found
        err = base.K @ th - theta_b_est
        return FeasibleResult(theta=th, base_mismatch=float(np.max(np.abs(err) / c_b)),
                              base_mismatch_std=float(np.max(np.abs(err) / sigma)), regularisation=0.0,
                              iterations=steps, status=note)
    # no physical set reproduces θ̂_b exactly: the statistically nearest one (convex, barrier)
    theta_b = theta_b_est
    A = base.K / sigma[:, None]
    y = theta_b / sigma
    Ac = A * c_th
    weight = float(np.mean(np.sum(Ac * Ac, axis=0)))     # data curvature in scaled coordinates
    R = regularisation * weight / c_th ** 2
    Q = A.T @ A + np.diag(R)                       # the quadratic objective ½ θᵀQθ − qᵀθ
    q = A.T @ y + R * theta_nom
    # scale the objective to O(1) at the start, so the barrier stages mean the same for any data
    theta = theta_nom.copy()
    if nf:
        theta[10 * n:] = np.maximum(theta[10 * n:], 1e-3 * c_th[10 * n:])
    for k in range(n):                             # a nominal link on the boundary: move it inside
        sl = slice(10 * k, 10 * k + 10)
        if not is_physical(theta[sl]) or np.linalg.eigvalsh(pseudo_inertia(theta[sl]))[0] <= 0:
            theta[10 * k + 4] += 1e-6 * c_th[10 * k + 4]
            theta[10 * k + 6] += 1e-6 * c_th[10 * k + 6]
            theta[10 * k + 9] += 1e-6 * c_th[10 * k + 9]
    scale = 1.0 / weight
    t = 1.0
    steps = 0
    status = 'converged'
    while True:
        for _ in range(80):
            bt = _barrier(theta, n, nf)
            v = t * scale * (0.5 * theta @ Q @ theta - q @ theta) + bt[0]
            g = t * scale * (Q @ theta - q) + bt[1]
            H = t * scale * Q + bt[2]
            try:
                dx = -np.linalg.solve(H, g)
            except np.linalg.LinAlgError:
                dx = -np.linalg.lstsq(H, g, rcond=None)[0]
            dec = float(-g @ dx)
            if dec < 1e-9:
                break
            step = 1.0
            while step > 1e-14:
                nxt = theta + step * dx
                bn = _barrier(nxt, n, nf)
                if bn is not None:
                    vn = t * scale * (0.5 * nxt @ Q @ nxt - q @ nxt) + bn[0]
                    if vn <= v - 0.25 * step * dec:
                        break
                step *= 0.5
            else:
                status = 'line search stalled'
                break
            theta = nxt
            steps += 1
        if t >= (t_final or 1e8 / regularisation):
            break
        t *= 10.0
    err = base.K @ theta - theta_b
    return FeasibleResult(theta=theta, base_mismatch=float(np.max(np.abs(err) / c_b)),
                          base_mismatch_std=float(np.max(np.abs(err) / sigma)), regularisation=regularisation,
                          iterations=steps,
                          status=f'convex LMI problem by a log-det barrier from the nominal model, {steps} '
                                 'Newton '
                                 f'steps ({status})')
