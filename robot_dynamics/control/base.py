"""The shape every control law shares: :class:`State`, :class:`Setpoint`, :class:`Command` (the
torque, its saturation and its :data:`TERMS`) and the base class :class:`ControlLaw`.

The laws themselves are in :mod:`robot_dynamics.control.laws` (joint space) and
:mod:`robot_dynamics.control.cartesian` (task space); both re-use this module, which is why it is
separate (the task-space law is one of :data:`~robot_dynamics.control.laws.LAWS`). No rclpy here.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from robot_dynamics.control.gains import ControlConfigError, EffortLimits, Gains

TERMS = ('feedback', 'gravity', 'coriolis', 'inertial', 'friction', 'feedforward', 'wrench', 'saturation')
FEEDBACK, GRAVITY, CORIOLIS, INERTIAL, FRICTION, FEEDFORWARD, WRENCH, SATURATION = range(len(TERMS))


@dataclass(slots=True)
class State:
    """The measured state, (n,) each, model joint order: q (rad or m), qd (rad/s or m/s)."""
    q: np.ndarray
    qd: np.ndarray


@dataclass(slots=True)
class Setpoint:
    """The reference, model joint order: q, qd, qdd (rad, rad/s, rad/s²), optional feed-forward
    torque ``effort`` (N m, (n,)) and tool ``wrench`` [fx, fy, fz, mx, my, mz] (N, N m, base
    axes, exerted by the tool on the environment). ``cartesian_impedance`` tracks ``pose`` (the
    tool frame's 4 × 4 pose in the base frame) and ``twist`` (None = 0) and takes ``q`` as its
    null-space posture."""
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    effort: Optional[np.ndarray] = None
    wrench: Optional[np.ndarray] = None
    pose: Optional[np.ndarray] = None      # cartesian_impedance: tool pose 4 × 4, base frame
    twist: Optional[np.ndarray] = None     # cartesian_impedance: tool twist [v; ω] (6,), base axes


class Command:
    """The output of a law. ``effort`` = commanded (saturated) torque (n,); ``unsaturated`` the
    torque before saturation; ``saturated`` a bool mask (n,); ``terms`` (len(TERMS), n), rows
    in :data:`TERMS` order, summing to ``effort``.

    ``terms`` is evaluated on first access (the reporting terms of computed torque cost a
    mass matrix, g(q) and C q̇ more than the command itself), so a caller can publish the
    command first and the terms after. It uses the model as it is at that moment: read it
    before the next ``compute`` or a change of the model's gravity.
    """

    __slots__ = ('effort', 'unsaturated', 'saturated', '_law', '_state', '_setpoint', '_parts',
                 '_wrench', '_terms')

    def __init__(self, effort, unsaturated, saturated, law, state, setpoint, parts, wrench):
        self.effort = effort
        self.unsaturated = unsaturated
        self.saturated = saturated
        self._law = law
        self._state = state
        self._setpoint = setpoint
        self._parts = parts
        self._wrench = wrench
        self._terms = None

    @property
    def terms(self) -> np.ndarray:
        if self._terms is None:
            terms = np.zeros((len(TERMS), self._law.n))
            self._law._fill_terms(self._state, self._setpoint, self._parts, terms)
            if self._setpoint.effort is not None:
                terms[FEEDFORWARD] = self._setpoint.effort
            if self._wrench is not None:
                terms[WRENCH] = self._wrench
            terms[SATURATION] = self.effort - self.unsaturated
            self._terms = terms
        return self._terms

    def term(self, name: str) -> np.ndarray:
        return self.terms[TERMS.index(name)]

    def __repr__(self):
        return (f'Command(effort={self.effort.tolist()}, unsaturated={self.unsaturated.tolist()}, '
                f'saturated={self.saturated.tolist()})')


class ControlLaw:
    """Base class: subclasses implement :meth:`_law` (the law's own torque and the partial
    results its terms reuse) and :meth:`_fill_terms` (its rows of the terms array);
    :meth:`compute` adds feed-forward and wrench torques and saturates."""

    name = ''
    uses_gains = True

    def __init__(self, model, gains: Gains, limits: Optional[EffortLimits] = None):
        n = model.dof
        if gains.kp.shape != (n,) or gains.kd.shape != (n,):
            raise ControlConfigError(f'{self.name}: gains for {gains.kp.size} joints, the model has {n}')
        self.model = model
        self.gains = gains
        self.limits = limits if limits is not None else EffortLimits.from_model(model)
        if self.limits.limit.shape != (n,):
            raise ControlConfigError(f'{self.name}: effort limits for {self.limits.limit.size} joints, '
                                     f'the model has {n}')
        self.n = n

    def _law(self, state: State, sp: Setpoint):
        """(τ_law, parts): the law's torque (n,) and what :meth:`_fill_terms` reuses."""
        raise NotImplementedError

    def _fill_terms(self, state: State, sp: Setpoint, parts, terms: np.ndarray) -> None:
        raise NotImplementedError

    def compute(self, state: State, setpoint: Setpoint) -> Command:
        """τ = saturate(law(state, setpoint) + τ_ff + Jᵀ W); see the module docstring."""
        tau, parts = self._law(state, setpoint)
        if setpoint.effort is not None:
            tau = tau + setpoint.effort
        w = None
        if setpoint.wrench is not None:
            w = self.model.static_torques(state.q, setpoint.wrench)
            tau = tau + w
        sat, mask = self.limits.apply(tau)
        return Command(sat, tau, mask, self, state, setpoint, parts, w)

    def __repr__(self):
        return f'{type(self).__name__}({self.gains!r}, {self.limits!r})'
