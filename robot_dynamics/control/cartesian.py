r"""Task-space (Cartesian) impedance control: ``control_law: cartesian_impedance``.

.. math::

    τ = J(q)ᵀ (K_x e_x + D_x (ẋ_d − J(q) q̇)) + g(q) + N(q) τ_null,
    \qquad τ_null = K_null (q_posture − q) − D_null q̇

* e_x = [p_d − p; log(R_d Rᵀ)]: position error and orientation error (the rotation vector, log
  map, of R_d Rᵀ) of the **tool frame** in the base frame (m, rad); ẋ_d = [v_d; ω_d] the desired
  twist of the tool frame origin, base axes (linear first); J the 6 × n Jacobian of the tool
  frame origin in base axes, linear rows first (``model.jacobian(q)``, the package's convention:
  ``doc/conventions.md``). J q̇ is the measured tool twist.
* K_x = diag(``stiffness``): N/m × 3, N m/rad × 3, each > 0.
* **Task-space inertia** Λ = (J D⁻¹ Jᵀ)⁻¹ by a *damped* inverse, so that it stays finite where J
  loses rank: Λ⁻¹ is first made unit-free, S Λ⁻¹ S with S = diag(a_lin^{-1/2} I₃, a_ang^{-1/2} I₃),
  a_lin, a_ang the mean diagonal of its linear and angular 3 × 3 blocks (kg⁻¹, kg⁻¹ m⁻²); each
  eigenvalue σ of that matrix is inverted as σ / (σ² + λ²) with a variable damping (Nakamura's):
  λ = 0 (the exact inverse) while the smallest eigenvalue σ_min ≥ ε = :data:`SINGULAR_EPSILON`
  (1e-3), else λ² = ε² (1 − (σ_min/ε)²), continuous at σ_min = ε and λ = ε at the singularity.
  Away from singularities Λ is exact (a constant damping would bias it, and leak the posture
  torque into the task, everywhere: on the UR5e σ_min is only 0.008 at a regular configuration,
  since the light wrist dominates the angular block); at one (σ → 0) the inertia of the lost
  direction goes to 0 instead of ∞ (at most 1/(2ε) in the normalised units), so D_x and N stay
  finite.
* **Damping** D_x = 2ζ (Λ # K_x), the matrix geometric mean Λ # K = K^{1/2}(K^{-1/2} Λ K^{-1/2})^{1/2}
  K^{1/2} (ζ = ``damping_ratio``). It is the matrix for which D_x Λ⁻¹ D_x = 4ζ² K_x: the task-space
  closed loop Λ ë + D_x ė + K_x e = 0 (frozen Λ) has damping ratio exactly ζ in **every** mode,
  also where the axes are coupled through Λ (one axis alone: D = 2ζ√(Λ K), the textbook rule).
  Cheaper rules (D_x = 2ζ√K_x per axis, unit mass) damp a heavy axis far less than ζ.
* **Null space**: the dynamically consistent projector N = I − Jᵀ J̄ᵀ, J̄ = D⁻¹ Jᵀ Λ (Khatib's
  generalised inverse, with the damped Λ above): N τ_null produces no tool acceleration (J̄ᵀ N = 0
  to the damping's rounding), which the kinematic projector I − Jᵀ (Jᵀ)⁺ does not guarantee.
  τ_null is a joint PD toward ``posture`` with K_null = ``nullspace_stiffness`` (N m/rad, every
  joint) and D_null,i = 2√(K_null D_ii(q)) (N m s/rad): each joint alone, with its own inertia
  D_ii, critically damped. (The plain 2√K_null assumes a unit inertia: on the UR5e's wrist,
  D_ii ≈ 3e-4 kg m², its rate 2√K_null/D_ii ≈ 2e4 1/s would make a 1 kHz loop unstable wherever N
  is not 0, i.e. near a singularity.) For 6 joints N ≈ 0 away from singularities; near one, N
  lets the posture PD hold and damp the direction the task has lost.
* **Manipulability** w = √det(J_r J_rᵀ) (Yoshikawa; J_r the task rows of the package's convention:
  all 6 for n ≥ 6 joints, else the 3 linear rows) is computed at every step (:attr:`manipulability`)
  for the node's diagnostics.

The law takes its targets from the :class:`~robot_dynamics.control.laws.Setpoint`:
``pose`` (4 × 4 homogeneous, base frame; None: the tool pose at the setpoint's ``q``), ``twist``
(6,) or None (= 0), and its ``q`` as the null-space posture (``qd``, ``qdd`` unused). ``effort`` (feed-forward) and ``wrench`` are
added and the sum saturated by :meth:`ControlLaw.compute` as for every law.

Terms (``Command.terms``): ``feedback`` = Jᵀ(K_x e_x + D_x(ẋ_d − J q̇)) + N τ_null (the task-space
feedback plus the projected posture feedback), ``gravity`` = g(q); the other rows as for every law.

No rclpy here.
"""
from __future__ import annotations

import math

import numpy as np

from robot_dynamics.control.base import FEEDBACK, GRAVITY, ControlLaw
from robot_dynamics.control.gains import ControlConfigError, EffortLimits, Gains
from robot_dynamics.model.poses import orientation_error, pose_error  # noqa: F401 (orientation_error: exported here too)

# N/m ×3, N m/rad ×3. The fastest task-space rate is 2ζω, ω = √(K/Λ): on the UR5e the wrist's
# Λ ≈ 3e-4 kg m² gives 2ω = 394 1/s at 10 N m/rad (0.39 per 1 ms step, inside the package's 0.5
# rule for a 1 kHz loop, see gains.bandwidth_gains); 50 N m/rad would give 881 1/s (0.88).
DEFAULT_STIFFNESS = (1000.0, 1000.0, 1000.0, 10.0, 10.0, 10.0)
DEFAULT_DAMPING_RATIO = 1.0
DEFAULT_NULLSPACE_STIFFNESS = 10.0                               # N m/rad
SINGULAR_EPSILON = 1e-3      # the damped inverse of the (unit-free) J D⁻¹ Jᵀ damps below this eigenvalue


def damped_task_inertia(Lambda_inv, epsilon: float = SINGULAR_EPSILON) -> np.ndarray:
    """Λ from Λ⁻¹ = J D⁻¹ Jᵀ (6 × 6, symmetric PSD) by the block-normalised damped inverse of the
    module docstring: exact while the smallest normalised eigenvalue is ≥ ``epsilon``, finite for
    any rank."""
    L = 0.5 * (Lambda_inv + Lambda_inv.T)
    a_lin = max(float(L[0, 0] + L[1, 1] + L[2, 2]) / 3.0, 1e-300)
    a_ang = max(float(L[3, 3] + L[4, 4] + L[5, 5]) / 3.0, 1e-300)
    b, c = a_lin ** -0.5, a_ang ** -0.5
    s = np.array([b, b, b, c, c, c])
    ss = np.outer(s, s)
    sig, V = np.linalg.eigh(L * ss)
    sig = np.maximum(sig, 0.0)
    smin = float(sig[0])
    # λ² > 0 whenever some σ < ε, so σ² + λ² > 0 below: no division by zero at any rank
    lam2 = 0.0 if smin >= epsilon else epsilon * epsilon * (1.0 - (smin / epsilon) ** 2)
    d = sig / (sig * sig + lam2)
    return ((V * d) @ V.T) * ss


def geometric_mean_damping(Lambda, stiffness, ratio: float) -> np.ndarray:
    """D = 2ζ (Λ # K) = 2ζ K^{1/2} (K^{-1/2} Λ K^{-1/2})^{1/2} K^{1/2} for K = diag(stiffness) > 0
    and Λ symmetric PSD: D Λ⁻¹ D = 4ζ² K where Λ is invertible."""
    k = np.sqrt(np.asarray(stiffness, dtype=float))
    A = Lambda / np.outer(k, k)
    w, V = np.linalg.eigh(0.5 * (A + A.T))
    root = (V * np.sqrt(np.maximum(w, 0.0))) @ V.T
    return 2.0 * ratio * root * np.outer(k, k)


def manipulability_of(J) -> float:
    """Yoshikawa's √det(J_r J_rᵀ) (the product of J_r's singular values) with the package's task
    rows J_r: all 6 for ≥ 6 joints, else the 3 linear rows."""
    Jr = J if J.shape[1] >= 6 else J[:3]
    G = Jr @ Jr.T if Jr.shape[0] <= Jr.shape[1] else Jr.T @ Jr
    return math.sqrt(max(float(np.linalg.det(G)), 0.0))


class CartesianImpedance(ControlLaw):
    """τ = Jᵀ(K_x e_x + D_x(ẋ_d − J q̇)) + g(q) + N τ_null (see the module docstring).

    Args:
        model: the RobotModel (its tool frame is the controlled frame).
        stiffness: K_x diagonal, 6 values > 0 (N/m ×3, N m/rad ×3).
        damping_ratio: ζ > 0 of D_x = 2ζ (Λ # K_x).
        nullspace_stiffness: K_null ≥ 0 (N m/rad), D_null,i = 2√(K_null D_ii(q)).
        limits: effort limits (default the model's).

    Raises:
        ControlConfigError: a setting out of its range (the message names it).
    """

    name = 'cartesian_impedance'
    uses_gains = False

    def __init__(self, model, stiffness=DEFAULT_STIFFNESS, damping_ratio=DEFAULT_DAMPING_RATIO,
                 nullspace_stiffness=DEFAULT_NULLSPACE_STIFFNESS, limits=None):
        super().__init__(model, Gains(0.0, 0.0, model.dof), limits)
        k = np.asarray(stiffness, dtype=float).reshape(-1)
        if k.shape != (6,) or not np.isfinite(k).all() or (k <= 0.0).any() or (k > 1e9).any():
            raise ControlConfigError(f'cartesian_stiffness: expected 6 numbers in (0, 1e9] (N/m x3, N m/rad x3: '
                                     f'x, y, z, rx, ry, rz in base axes), got {k.tolist()}')
        for name, v, lo_open, hi in (('cartesian_damping_ratio', damping_ratio, True, 100.0),
                                     ('nullspace_stiffness', nullspace_stiffness, False, 1e6)):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and (v > 0 if lo_open else v >= 0)
                    and v <= hi):
                rel = '>' if lo_open else '>='
                raise ControlConfigError(f'{name}: must be a number {rel} 0 and <= {hi:g}, got {v!r}')
        self.stiffness = k
        self.damping_ratio = float(damping_ratio)
        self.nullspace_stiffness = float(nullspace_stiffness)
        self.manipulability = math.nan      # of the latest compute

    def _law(self, state, sp):
        m, q, qd = self.model, state.q, state.qd
        T_d = sp.pose if sp.pose is not None else m.link_pose(sp.q)
        T = m.link_pose(q)
        J = m.jacobian(q)
        D = m.mass_matrix(q)
        g = m.gravity_torque(q)
        e = pose_error(T_d, T)
        Dinv_Jt = np.linalg.solve(D, J.T)                      # D⁻¹ Jᵀ (n × 6)
        Lam = damped_task_inertia(J @ Dinv_Jt)
        Dx = geometric_mean_damping(Lam, self.stiffness, self.damping_ratio)
        xd = J @ qd
        ed = -xd if sp.twist is None else sp.twist - xd
        f = self.stiffness * e + Dx @ ed
        tau_task = J.T @ f
        kn = self.nullspace_stiffness
        tau_null = kn * (sp.q - q) - 2.0 * np.sqrt(kn * np.diag(D)) * qd
        # N τ0 = τ0 − Jᵀ J̄ᵀ τ0, J̄ᵀ = Λ J D⁻¹
        tau_ns = tau_null - J.T @ (Lam @ (Dinv_Jt.T @ tau_null))
        self.manipulability = manipulability_of(J)
        fb = tau_task + tau_ns
        return fb + g, (fb, g)

    def _fill_terms(self, state, sp, parts, terms):
        terms[FEEDBACK], terms[GRAVITY] = parts

    def __repr__(self):
        return (f'CartesianImpedance(stiffness={self.stiffness.tolist()}, damping_ratio={self.damping_ratio:g}, '
                f'nullspace_stiffness={self.nullspace_stiffness:g}, {self.limits!r})')


def make_cartesian_impedance(model, stiffness=DEFAULT_STIFFNESS, damping_ratio=DEFAULT_DAMPING_RATIO,
                             nullspace_stiffness=DEFAULT_NULLSPACE_STIFFNESS, effort_limits=None):
    """A :class:`CartesianImpedance` with effort limits as :func:`~robot_dynamics.control.laws.make_law`
    takes them (None or empty: the model's; scalar or per joint, +inf = none)."""
    return CartesianImpedance(model, stiffness, damping_ratio, nullspace_stiffness,
                              EffortLimits.from_model(model, effort_limits))
