r"""Least-squares estimation of the base parameters from (q, q̇, q̈, τ) samples.

The regression is accumulated block by block, per joint j, in the base regressor Y_b:
G_j = Σ Y_bjᵀ Y_bj, b_j = Σ Y_bjᵀ τ_j, t_j = Σ τ_j² (and b_j, t_j for every effort lag tried),
so memory stays O(block) for any bag length, and any per-joint weighting afterwards is exact:

* ordinary least squares θ̂_b = (Σ G_j)⁻¹ Σ b_j; per-joint residual variance
  σ_j² = ‖τ_j − Y_bj θ̂_b‖² / (N_j − r/n);
* weighted least squares (default): each joint's equations divided by σ_j (Gautier's weighting),
  θ̂_b = (Σ G_j/σ_j²)⁻¹ Σ b_j/σ_j², covariance (Σ G_j/σ_j²)⁻¹ · s² (s² the weighted residual
  variance), standard deviation = √diag.

The normal equations are solved column-scaled (D⁻¹ G D⁻¹, D = √diag G). The condition number
reported is that of Y_b (√ of G's), as in the literature; the excitation check uses the
column-scaled one, independent of units: above ``max_condition`` the data do not identify every
base parameter and the count that they do identify is said. No rclpy here.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from robot_dynamics.analysis.metrics import shifted  # noqa: F401  (re-exported: est.shifted)
from robot_dynamics.identification.parameters import IdentificationError, Regressor

if TYPE_CHECKING:
    from robot_dynamics.identification.parameters import BaseParameters

BLOCK = 4096                     # states per regressor block
DEFAULT_MAX_CONDITION = 1e7      # column-scaled condition number above which the data are refused


@dataclass
class Normal:
    """The accumulated per-joint normal equations (see the module docstring)."""

    G: np.ndarray            # (n, r, r)
    b: np.ndarray            # (L, n, r): one per effort lag
    t: np.ndarray            # (L, n)
    count: np.ndarray        # (L, n) rows used
    lags: tuple




def accumulate(regressor: Regressor, base: BaseParameters, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike,
               taus: dict, block: int = BLOCK) -> Normal:
    """Sum the normal equations over the samples. ``taus``: {effort lag L: (N, n) torque that acted
    on row k}; a row with a NaN in its state or in any of the torques is left out."""
    lags = tuple(taus)
    N, n = q.shape
    r = base.count
    idx = base.independent
    L = len(lags)
    G = np.zeros((n, r, r))
    b = np.zeros((L, n, r))
    t = np.zeros((L, n))
    count = np.zeros((L, n))
    ok = np.isfinite(q).all(1) & np.isfinite(qd).all(1) & np.isfinite(qdd).all(1)
    for T in taus.values():          # a row counts when the torque of every lag tried is there
        ok &= np.isfinite(T).all(1)
    buf = np.zeros(min(block, N) * n * regressor.layout.size)
    for start in range(0, N, block):
        stop = min(N, start + block)
        rows = np.flatnonzero(ok[start:stop]) + start
        if rows.size == 0:
            continue
        Yj = regressor(q[rows], qd[rows], qdd[rows], out=buf, joint_major=True)[:, :, idx]   # (n, B, r)
        G += np.matmul(Yj.transpose(0, 2, 1), Yj)
        for li, lag in enumerate(lags):
            T = taus[lag][rows]
            b[li] += np.einsum('jbr,bj->jr', Yj, T, optimize=True)
            t[li] += (T * T).sum(0)
            count[li] += rows.size
    return Normal(G=G, b=b, t=t, count=count, lags=tuple(lags))


@dataclass
class Estimate:
    """Base parameters with their uncertainty and the fit figures."""

    theta_b: np.ndarray
    std: np.ndarray
    condition: float              # cond(Y_b), unscaled
    scaled_condition: float       # cond of Y_b with unit columns
    identifiable: int             # base parameters the data identify (= r when accepted)
    rms_before: np.ndarray        # per joint, nominal model
    rms_after: np.ndarray
    tau_rms: np.ndarray           # per joint, RMS of the measured torque
    sigma: np.ndarray             # per joint residual std (the weights' inverse)
    lag: int
    lag_rms: dict = field(default_factory=dict)     # lag -> overall residual RMS (OLS)
    weighted: bool = True
    samples: int = 0


def _solve(G, b):
    d = np.sqrt(np.maximum(np.diag(G), 1e-300))
    Gs = G / d[:, None] / d[None, :]
    x = np.linalg.solve(Gs, b / d)
    return x / d, Gs, d


def _residual(G_j, b_j, t_j, theta):
    """Per-joint ‖τ_j − Y_bj θ‖² from the normal equations."""
    return np.maximum(t_j - 2.0 * b_j @ theta + np.einsum('r,jrs,s->j', theta, G_j, theta), 0.0)


def solve(normal: Normal, theta_b_nominal: ArrayLike, *, weighted=True, max_condition=DEFAULT_MAX_CONDITION,
          lag=None, names=None) -> Estimate:
    """The (weighted) least-squares estimate; ``lag`` None picks the effort lag with the smallest
    OLS residual among ``normal.lags``. Raises IdentificationError when the data do not excite
    every base parameter."""
    G_j = normal.G
    G = G_j.sum(0)
    r = G.shape[0]
    rows = normal.count[0].sum()
    if rows < r:
        raise IdentificationError(f'{int(rows)} torque equations for {r} base parameters: '
                                  'record a longer run')
    d = np.sqrt(np.maximum(np.diag(G), 1e-300))
    Gs = G / d[:, None] / d[None, :]
    ev = np.linalg.eigvalsh(Gs)
    top = max(ev[-1], 1e-300)
    scaled_cond = float(np.sqrt(top / ev[0])) if ev[0] > 0 else float('inf')
    identifiable = int(np.sum(np.sqrt(np.maximum(ev, 0.0) / top) > 1.0 / max_condition))
    ev_raw = np.linalg.eigvalsh(G)
    cond = float(np.sqrt(ev_raw[-1] / ev_raw[0])) if ev_raw[0] > 0 else float('inf')
    if identifiable < r or not np.isfinite(scaled_cond) or scaled_cond > max_condition:
        weak = ''
        if names is not None:
            _w, V = np.linalg.eigh(Gs)
            worst = np.argsort(-np.abs(V[:, 0]))[:3]
            weak = '; least excited: ' + ', '.join(names[i] for i in worst)
        raise IdentificationError(
            f'too little excitation: the data identify only {identifiable} of the {r} base parameters '
            f'(column-scaled condition number of the base regressor {scaled_cond:.3g} > '
            f'{max_condition:.3g}'
            f'{weak}). Record a richer motion, e.g. one designed by `robot-dynamics excite MODEL`, or '
            f'switch off friction terms the motion cannot show (--no-coulomb, --no-armature)')
    lag_rms = {}
    fits = {}
    for li, L in enumerate(normal.lags):
        th, _, _ = _solve(G, normal.b[li].sum(0))
        res = _residual(G_j, normal.b[li], normal.t[li], th)
        cnt = normal.count[li]
        lag_rms[L] = float(np.sqrt(res.sum() / max(cnt.sum(), 1)))
        fits[L] = (li, th, res)
    if lag is None:
        lag = min(lag_rms, key=lambda k: lag_rms[k])
    if lag not in fits:
        raise IdentificationError(f'effort lag {lag} was not accumulated (lags tried: {list(normal.lags)})')
    li, th, res = fits[lag]
    b_j, t_j, cnt = normal.b[li], normal.t[li], np.maximum(normal.count[li], 1)
    n = G_j.shape[0]
    dof = np.maximum(cnt - r / n, 1.0)
    sigma = np.sqrt(res / dof)
    tau_rms = np.sqrt(t_j / cnt)
    if weighted:
        floor = 1e-9 * max(float(tau_rms.max()), 1e-12)
        s = np.maximum(sigma, floor)
        w = 1.0 / s ** 2
        Gw = (G_j * w[:, None, None]).sum(0)
        th, Gws, dw = _solve(Gw, (b_j * w[:, None]).sum(0))
        res = _residual(G_j, b_j, t_j, th)
        s2 = float((res * w).sum() / max(cnt.sum() - r, 1))
        cov = np.linalg.inv(Gws) / dw[:, None] / dw[None, :] * s2
    else:
        s2 = float(res.sum() / max(cnt.sum() - r, 1))
        _x, Gss, dd = _solve(G, np.zeros(r))
        cov = np.linalg.inv(Gss) / dd[:, None] / dd[None, :] * s2
    before = _residual(G_j, b_j, t_j, np.asarray(theta_b_nominal, float))
    return Estimate(theta_b=th, std=np.sqrt(np.maximum(np.diag(cov), 0.0)), condition=cond,
                    scaled_condition=scaled_cond, identifiable=identifiable,
                    rms_before=np.sqrt(before / cnt), rms_after=np.sqrt(res / cnt), tau_rms=tau_rms,
                    sigma=sigma, lag=int(lag), lag_rms=lag_rms, weighted=weighted, samples=int(cnt[0]))
