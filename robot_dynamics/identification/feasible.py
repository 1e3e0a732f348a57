r"""A physically consistent full parameter set that reproduces the identified base parameters.

Each link's 10 inertial parameters are written through the log-Cholesky factor of its
pseudo-inertia (Rucker & Wensing, "Smooth parameterization of rigid-body inertia", RA-L 2022)::

    J = [[Σ, h], [hᵀ, m]] = U Uᵀ,   Σ = ½ tr(Ī) 1 − Ī,  h = m c,
    U = e^α [[e^d₁, s₁₂, s₁₃, t₁], [0, e^d₂, s₂₃, t₂], [0, 0, e^d₃, t₃], [0, 0, 0, 1]]

J ≻ 0 is exactly "positive mass, inertia about the COM positive definite, triangle inequalities
strict", and every real x = (α, d, s, t) gives such a J, so an unconstrained search never leaves
the physical set. The friction terms are bounded below by 0.

Solved with ``scipy.optimize.least_squares`` (trust region) from the nominal model:

    min_x ‖(K θ(x) − θ̂_b) / c_b‖² + λ ‖(θ(x) − θ_nom) / c_θ‖²

K θ = θ_b fixes only the identifiable combinations; the small regulariser λ (default 1e-6)
chooses, among the physical sets that reproduce them, the one nearest the nominal model (the
data say nothing about the other directions, so the nominal model is the best information left).
c_b, c_θ are per-parameter scales (the estimate's magnitude, the link's mass and inertia). This
is chosen over a semidefinite program (LMI) because it needs only scipy, and over projection of
a least-squares solution because that would not reproduce the base parameters. No rclpy here.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

DEFAULT_REGULARISATION = 1e-6


def pseudo_inertia(pi10) -> np.ndarray:
    """J (4, 4) of Pinocchio's dynamic parameters [m, mc, Ixx, Ixy, Iyy, Ixz, Iyz, Izz] (about the origin)."""
    m, hx, hy, hz, xx, xy, yy, xz, yz, zz = pi10
    Ib = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
    S = 0.5 * np.trace(Ib) * np.eye(3) - Ib
    J = np.zeros((4, 4))
    J[:3, :3] = S
    J[:3, 3] = J[3, :3] = (hx, hy, hz)
    J[3, 3] = m
    return J


def from_pseudo_inertia(J) -> np.ndarray:
    S = J[:3, :3]
    Ib = np.trace(S) * np.eye(3) - S
    return np.array([J[3, 3], J[0, 3], J[1, 3], J[2, 3], Ib[0, 0], Ib[0, 1], Ib[1, 1], Ib[0, 2], Ib[1, 2], Ib[2, 2]])


def log_cholesky_to_params(x) -> np.ndarray:
    a, d1, d2, d3, s12, s23, s13, t1, t2, t3 = x
    U = np.exp(a) * np.array([[np.exp(d1), s12, s13, t1], [0.0, np.exp(d2), s23, t2],
                              [0.0, 0.0, np.exp(d3), t3], [0.0, 0.0, 0.0, 1.0]])
    return from_pseudo_inertia(U @ U.T)


def log_cholesky_jacobian(x) -> np.ndarray:
    """d params / d x (10, 10) of :func:`log_cholesky_to_params` (θ is linear in J = U Uᵀ)."""
    a, d1, d2, d3, s12, s23, s13, t1, t2, t3 = x
    V = np.array([[np.exp(d1), s12, s13, t1], [0.0, np.exp(d2), s23, t2],
                  [0.0, 0.0, np.exp(d3), t3], [0.0, 0.0, 0.0, 1.0]])
    e2a = np.exp(2.0 * a)
    out = np.empty((10, 10))
    out[:, 0] = from_pseudo_inertia(2.0 * e2a * V @ V.T)
    entries = ((0, 0, np.exp(d1)), (1, 1, np.exp(d2)), (2, 2, np.exp(d3)), (0, 1, 1.0), (1, 2, 1.0),
               (0, 2, 1.0), (0, 3, 1.0), (1, 3, 1.0), (2, 3, 1.0))
    for col, (i, j, dv) in enumerate(entries, start=1):
        E = np.zeros((4, 4))
        E[i, j] = dv
        dJ = e2a * (E @ V.T + V @ E.T)
        out[:, col] = from_pseudo_inertia(dJ)
    return out


def params_to_log_cholesky(pi10, floor=1e-9) -> np.ndarray:
    """The inverse map (an upper Cholesky factor); a J on the boundary is moved inside by ``floor``."""
    J = pseudo_inertia(pi10)
    scale = max(float(np.abs(J).max()), 1e-12)
    E = np.eye(4)[::-1]
    for k in range(8):
        try:
            L = np.linalg.cholesky(E @ (J + floor * scale * 10 ** k * np.eye(4)) @ E)
            break
        except np.linalg.LinAlgError:
            continue
    else:
        raise ValueError('pseudo-inertia is far from positive definite')
    U = E @ L @ E
    a = np.log(U[3, 3])
    U = U / U[3, 3]
    return np.array([a, np.log(U[0, 0]), np.log(U[1, 1]), np.log(U[2, 2]), U[0, 1], U[1, 2], U[0, 2],
                     U[0, 3], U[1, 3], U[2, 3]])


def is_physical(pi10, rtol=1e-9) -> bool:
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


def all_physical(layout, theta) -> bool:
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


def feasible_parameters(layout, base, theta_b, theta_nom, *, regularisation=DEFAULT_REGULARISATION,
                        base_scale=None) -> FeasibleResult:
    from scipy.optimize import least_squares
    n, nf = layout.n, len(layout.friction) * layout.n
    theta_nom = np.asarray(theta_nom, float)
    theta_b = np.asarray(theta_b, float)
    c_th = _scales(layout, theta_nom)
    c_b = np.abs(base.K) @ c_th if base_scale is None else np.asarray(base_scale, float)
    c_b = np.maximum(c_b, 1e-12)
    x0 = np.concatenate([params_to_log_cholesky(theta_nom[10 * k:10 * k + 10]) for k in range(n)]
                        + [np.maximum(theta_nom[10 * n:], 0.0)])

    def theta_of(x):
        inertial = [log_cholesky_to_params(x[10 * k:10 * k + 10]) for k in range(n)]
        return np.concatenate(inertial + [x[10 * n:]])

    def residual(x):
        th = theta_of(x)
        return np.concatenate([(base.K @ th - theta_b) / c_b, A[len(c_b):].diagonal() * (th - theta_nom)])

    A = None

    def jacobian(x):
        D = np.zeros((layout.size, layout.size))
        for k in range(n):
            D[10 * k:10 * k + 10, 10 * k:10 * k + 10] = log_cholesky_jacobian(x[10 * k:10 * k + 10])
        D[10 * n:, 10 * n:] = np.eye(nf)
        return A @ D

    # exact reproduction: θ = θ_lin + diag(c) N z, N an orthonormal basis of the null space of K diag(c)
    # (θ_lin the smallest scaled change of θ_nom that reproduces θ̂_b); among these the physical θ
    # nearest θ_nom, by a log-det barrier (interior point, Newton) in z
    found = _null_space_barrier(layout, base.K, theta_b, theta_nom, c_th)
    if found is not None:
        th, steps, note = found
        mismatch = float(np.max(np.abs(base.K @ th - theta_b) / c_b))
        return FeasibleResult(theta=th, base_mismatch=mismatch, regularisation=0.0, iterations=steps,
                              status=note)
    lower = np.concatenate([np.full(10 * n, -np.inf), np.zeros(nf)])
    upper = np.full(10 * n + nf, np.inf)
    x = np.clip(x0, lower, upper)
    if nf:
        x[10 * n:] = np.maximum(x[10 * n:], 1e-9)
    nfev = 0
    # continuation in λ: each stage starts from the last one's solution (well conditioned at first)
    stages = [lam for lam in (1e-1, 1e-2, 1e-3, 1e-4, 1e-5) if lam > regularisation] + [regularisation]
    for lam in stages:
        w_reg = np.sqrt(lam)
        A = np.vstack([base.K / c_b[:, None], np.diag(w_reg / c_th)])
        sol = least_squares(residual, x, bounds=(lower, upper), method='trf', jac=jacobian,
                            xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=100)
        x, nfev = sol.x, nfev + sol.nfev
    th = theta_of(x)
    mismatch = float(np.max(np.abs(base.K @ th - theta_b) / c_b))
    return FeasibleResult(theta=th, base_mismatch=mismatch, regularisation=regularisation,
                          iterations=int(nfev), status=str(sol.message))
