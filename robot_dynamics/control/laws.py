r"""Torque control laws: τ = law(state, setpoint), then saturation.

With the tracking error e = q_d − q and ė = q̇_d − q̇ (joint order of the model, SI units):

================== ===========================================================================
``gravity``        τ = g(q): holds the arm wherever it is; a hand can push it around.
``pd``             τ = K_p e + K_d ė: the lecture's single-link PD. No gravity term, so at rest
                   it settles where K_p e_ss = g(q_ss): a steady-state error that grows with
                   the load and shrinks only as K_p grows.
``pd_gravity``     τ = K_p e + K_d ė + g(q): PD with gravity compensation; at rest e → 0.
``computed_torque`` τ = D(q)(q̈_d + K_p e + K_d ė) + C(q, q̇) q̇ + g(q) + τ_f(q̇), one RNEA call
                   (``model.inverse_dynamics``): on a perfect model the closed loop is
                   ë + K_d ė + K_p e = 0. τ_f = damping · q̇ + friction · sign(q̇) is the joint
                   friction the model knows (zero for most models).
``cartesian_impedance`` τ = Jᵀ(K_x e_x + D_x(ẋ_d − J q̇)) + g(q) + N τ_null: the task-space
                   law, :mod:`robot_dynamics.control.cartesian` (``Setpoint.pose``, ``twist``).
================== ===========================================================================

Every law then adds the setpoint's feed-forward torque τ_ff (``Setpoint.effort``) and, when a
tool wrench W is requested (``Setpoint.wrench``), the static torque Jᵀ W (``model.static_torques``:
W is what the tool exerts on its environment, base-frame axes, moment about the tool frame
origin). The sum is saturated per joint (:class:`~robot_dynamics.control.gains.EffortLimits`).

A :class:`Command` carries the torque commanded, the unsaturated torque, the mask of saturated
joints and the **terms**: an array (len(TERMS), n) whose rows, in :data:`TERMS` order, add up to
the commanded torque (to rounding):

=============== ===============================================================================
``feedback``    K_p e + K_d ė (pd, pd_gravity); D(q)(K_p e + K_d ė) (computed_torque);
                Jᵀ(K_x e_x + D_x ė_x) + N τ_null (cartesian_impedance); 0 (gravity)
``gravity``     g(q) (gravity, pd_gravity, computed_torque, cartesian_impedance); 0 (pd)
``coriolis``    C(q, q̇) q̇ (computed_torque); 0 otherwise
``inertial``    D(q) q̈_d (computed_torque); 0 otherwise
``friction``    damping · q̇ + friction · sign(q̇) (computed_torque); 0 otherwise
``feedforward`` τ_ff from the setpoint (every law)
``wrench``      Jᵀ W (every law)
``saturation``  commanded − unsaturated (≤ 0 where τ was above the limit, ≥ 0 below −limit)
=============== ===============================================================================

No rclpy here. A law holds the model it was given; a ``RobotModel`` is not thread-safe, so give
each thread its own (``model.copy()``).
"""
from __future__ import annotations

import numpy as np

from robot_dynamics.control.base import (  # noqa: F401  (re-exported: the laws' public names)
    CORIOLIS,
    FEEDBACK,
    FEEDFORWARD,
    FRICTION,
    GRAVITY,
    INERTIAL,
    SATURATION,
    TERMS,
    WRENCH,
    Command,
    ControlLaw,
    Setpoint,
    State,
)
from robot_dynamics.control.cartesian import CartesianImpedance
from robot_dynamics.control.gains import ControlConfigError, EffortLimits, Gains


class GravityCompensation(ControlLaw):
    """τ = g(q): the torque that holds the arm at rest at its measured position (the setpoint
    is not used, except for its feed-forward torque and wrench)."""

    name = 'gravity'
    uses_gains = False

    def _law(self, state, sp):
        g = self.model.gravity_torque(state.q)
        return g, g

    def _fill_terms(self, state, sp, g, terms):
        terms[GRAVITY] = g


class PD(ControlLaw):
    """τ = K_p e + K_d ė, e = q_d − q, ė = q̇_d − q̇. No gravity term: under a load g(q) the arm
    comes to rest where K_p e_ss = g(q_ss) (the lecture's single-link PD)."""

    name = 'pd'

    def _law(self, state, sp):
        fb = self.gains.kp * (sp.q - state.q) + self.gains.kd * (sp.qd - state.qd)
        return fb, fb

    def _fill_terms(self, state, sp, fb, terms):
        terms[FEEDBACK] = fb


class PDGravity(ControlLaw):
    """τ = K_p e + K_d ė + g(q): PD plus gravity compensation; at rest e → 0."""

    name = 'pd_gravity'

    def _law(self, state, sp):
        fb = self.gains.kp * (sp.q - state.q) + self.gains.kd * (sp.qd - state.qd)
        g = self.model.gravity_torque(state.q)
        return fb + g, (fb, g)

    def _fill_terms(self, state, sp, parts, terms):
        terms[FEEDBACK], terms[GRAVITY] = parts


class ComputedTorque(ControlLaw):
    """τ = D(q) a + C(q, q̇) q̇ + g(q) + τ_f(q̇) with a = q̈_d + K_p e + K_d ė, computed by one
    RNEA call (``model.inverse_dynamics(q, q̇, a)``, which includes the model's damping and
    Coulomb friction τ_f). On a perfect model q̈ = a, so ë + K_d ė + K_p e = 0.

    The terms (D q̈_d, D(K_p e + K_d ė), C q̇, g, τ_f) are evaluated separately, when asked for;
    they add up to the RNEA torque to rounding.
    """

    name = 'computed_torque'

    def __init__(self, model, gains, limits=None):
        super().__init__(model, gains, limits)
        self._damping = model.damping
        self._friction = model.friction
        self._has_friction = bool(np.any(self._damping) or np.any(self._friction))

    def _law(self, state, sp):
        q, qd = state.q, state.qd
        v = self.gains.kp * (sp.q - q) + self.gains.kd * (sp.qd - qd)
        tau = self.model.inverse_dynamics(q, qd, sp.qdd + v)
        return tau, (v, tau)

    def _fill_terms(self, state, sp, parts, terms):
        m = self.model
        v, tau = parts
        q, qd = state.q, state.qd
        g = m.gravity_torque(q)
        h = m.nonlinear_effects(q, qd)
        terms[GRAVITY] = g
        terms[CORIOLIS] = h - g
        if self._has_friction:
            terms[FRICTION] = self._damping * qd + self._friction * np.sign(qd)
        if sp.qdd.any():
            D = m.mass_matrix(q)
            terms[INERTIAL] = D @ sp.qdd
            terms[FEEDBACK] = D @ v
        else:   # q̈_d = 0: D v is what RNEA added to C q̇ + g + τ_f (saves the mass matrix)
            terms[FEEDBACK] = tau - h - terms[FRICTION]


LAWS = {cls.name: cls for cls in (GravityCompensation, PD, PDGravity, ComputedTorque, CartesianImpedance)}
CARTESIAN_OPTIONS = ('stiffness', 'damping_ratio', 'nullspace_stiffness')


def make_law(name: str, model, kp=0.0, kd=0.0, effort_limits=None, **options) -> ControlLaw:
    """The law called ``name`` (one of :data:`LAWS`) for ``model`` with gains K_p, K_d (scalar or
    per joint) and effort limits (None or empty: the model's; scalar or per joint, +inf = none).
    ``cartesian_impedance`` ignores the gains and takes ``options`` (:data:`CARTESIAN_OPTIONS`:
    ``stiffness``, ``damping_ratio``, ``nullspace_stiffness``, see
    :class:`~robot_dynamics.control.cartesian.CartesianImpedance`); the other laws take none.

    Raises:
        ControlConfigError: unknown law, bad gains or limits (the message says which and why).
    """
    try:
        cls = LAWS[name]
    except (KeyError, TypeError):
        raise ControlConfigError(f'control_law: unknown law {name!r}; choose one of {", ".join(LAWS)}') from None
    limits = EffortLimits.from_model(model, effort_limits)
    unknown = sorted(set(options) - set(CARTESIAN_OPTIONS if cls is CartesianImpedance else ()))
    if unknown:
        raise ControlConfigError(f'{name}: unknown option(s) {unknown}')
    if cls is CartesianImpedance:
        return cls(model, limits=limits, **options)
    gains = Gains(kp, kd, model.dof)
    return cls(model, gains, limits)
