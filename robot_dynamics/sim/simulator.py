r"""The plant: a fixed-step integrator of D(q) q̈ + C(q, q̇) q̇ + g(q) + damping q̇ + friction sign(q̇) = τ.

State x = (q, q̇) (rad, rad/s; m, m/s for prismatic joints), input τ (N m, N) held constant over
a step (zero-order hold). The acceleration comes from :meth:`RobotModel.forward_dynamics` (ABA;
viscous damping, Coulomb friction and armature from the model file). Around it:

* **effort limits**: τ is saturated to the model's per-joint effort limits (or ``effort_limits``);
  :attr:`Simulator.applied_torque` is what was applied;
* **Coulomb friction near q̇ = 0**: a step in which a joint with friction is at rest or reverses
  is solved as a stick–slip (maximal dissipation) velocity projection, see
  :mod:`robot_dynamics.sim.nonsmooth`: a joint sticks while the torque on it is below its
  friction, and friction never adds energy. Steps where every such joint keeps its direction use
  the model's ``friction · sign(q̇)`` as a constant torque, which is exact there;
* **joint stops**: stiff, critically damped, one-sided springs past the position limits, solved
  implicitly, with a hard layer at ``stop_tolerance``: the penetration never exceeds it. An
  energy account per contact (what the stops absorbed since the joint touched) caps what they
  may give back, so over a contact their net work on the arm is never positive;
* **brakes**: ``step(None)`` is a step with the joints' holding brakes engaged: they clamp
  every joint, q̇ = 0 and q stays where it was when they engaged (the kinetic energy goes into
  the brakes at once; a real brake stops in a few ms to tens of ms), and
  :attr:`Simulator.applied_torque` is the torque the brakes supply to hold the arm there,
  g(q) (the inverse dynamics at rest; the motors apply nothing, and the brakes are not bound by
  the motors' effort limits). The next ``step(tau)`` releases them and starts from (q, 0);
  ``counters['brake_steps']`` counts the braked steps;
* **external wrench** (:meth:`Simulator.set_external_wrench`): W_ext = [f; m], the wrench the
  **environment exerts on the tool frame** (base axes, moment about the tool frame origin; the
  opposite of the controller's ``wrench``, which is what the tool exerts), enters the dynamics as
  the joint torque τ_ext = J_tool(q)ᵀ W_ext, J evaluated at the start of each step and held over
  it (like the command). It is not an actuator torque: not limited, not in
  :attr:`Simulator.applied_torque`; held until replaced, zeros clear it;
* **faults**: a state that turns non-finite or a joint speed above ``velocity_bound`` stops the
  simulator; it keeps the last good state and :attr:`Simulator.fault` says why.

Integrators (``integrator``):

* ``semi_implicit_euler`` (symplectic Euler): q̇ₖ₊₁ = q̇ₖ + Δt q̈(qₖ, q̇ₖ, τ), qₖ₊₁ = qₖ + Δt q̇ₖ₊₁;
  first order, bounded energy error on conservative systems, one ABA per step;
* ``rk4``: classic fourth-order Runge–Kutta on (q, q̇), four ABA per step. A step that engages a
  stop or a stick–slip transition is taken with semi-implicit Euler and the projections (a
  non-smooth event is first order for any fixed-step method); ``counters['nonsmooth_steps']``
  counts them.

No rclpy here.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from robot_dynamics.sim.nonsmooth import coulomb_projection, stop_projection

INTEGRATORS = ('semi_implicit_euler', 'rk4')
DEFAULT_DT = 1e-3
DEFAULT_STOP_TOLERANCE = 0.01      # rad (or m): largest penetration past a position limit
DEFAULT_STOP_FREQUENCY = 500.0     # rad/s: natural frequency ω_s of the stop spring
VELOCITY_BOUND_FACTOR = 10.0       # default bound: 10 × the model's velocity limit,
DEFAULT_VELOCITY_BOUND = 100.0     # and at least 100 rad/s (m/s): a blow-up, not a fast joint
STOP_TORQUE = 'stop'


@dataclass(frozen=True)
class Fault:
    """Why the simulator stopped. ``q``/``qd`` are the state it kept (the last good one)."""

    reason: str          # 'non_finite' | 'velocity_bound' | 'dynamics_error'
    message: str
    step: int            # the step that failed (the kept state is the one before it)
    time: float          # simulated time of the kept state (s)
    q: tuple
    qd: tuple

    def __str__(self):
        return f'{self.reason} at t = {self.time:.6f} s (step {self.step}): {self.message}'


def _per_joint(value, n, name, default):
    if value is None:
        return np.array(default, dtype=float)
    a = np.asarray(value, dtype=float)
    if a.ndim == 0:
        a = np.full(n, float(a))
    if a.shape != (n,):
        raise ValueError(f'{name}: expected one value or {n} values (joint order), got {value!r}')
    return a


class Simulator:
    """Fixed-step simulation of a :class:`RobotModel` (see the module docstring).

    Args:
        model: the plant's model (use ``model.scaled(...)`` or another model than the
            controller's for a deliberate mismatch). The simulator owns it: pass a copy if the
            caller keeps using it (a RobotModel is not thread-safe).
        dt: step (s), > 0. Default 1 ms.
        integrator: ``'semi_implicit_euler'`` or ``'rk4'``.
        q0, qd0: initial state (n,), default zeros (clamped into the limits for q0 = None).
        effort_limits: per-joint |τ| bound (one value or n), default the model's (inf = none).
        joint_limits: apply the position stops (default True).
        stop_tolerance: largest penetration past a limit (rad or m), > 0.
        stop_frequency: natural frequency of the stop spring ω_s (rad/s), > 0.
        velocity_bound: per-joint |q̇| above which the state is a fault (one value or n);
            default max(10 × the model's velocity limit, 100 rad/s). A limp arm (zero torque,
            no damping) whips its light distal joints to tens of rad/s: the bound is there to
            catch a blow-up (unstable gains, too large a step), which it does within a few steps.

    Raises:
        ValueError: naming the argument, the value and what it should be.
    """

    def __init__(self, model, *, dt=DEFAULT_DT, integrator='semi_implicit_euler', q0=None, qd0=None,
                 effort_limits=None, joint_limits=True, stop_tolerance=DEFAULT_STOP_TOLERANCE,
                 stop_frequency=DEFAULT_STOP_FREQUENCY, velocity_bound=None):
        n = model.dof
        self.model = model
        self.n = n
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0.0):
            raise ValueError(f'dt must be a finite number of seconds > 0, got {dt!r}')
        if integrator not in INTEGRATORS:
            raise ValueError(f'integrator must be one of {", ".join(INTEGRATORS)}, got {integrator!r}')
        if not (math.isfinite(stop_tolerance) and stop_tolerance > 0.0):
            raise ValueError(f'stop_tolerance must be a finite number > 0 (rad or m), got {stop_tolerance!r}')
        if not (math.isfinite(stop_frequency) and stop_frequency > 0.0):
            raise ValueError(f'stop_frequency must be a finite number > 0 (rad/s), got {stop_frequency!r}')
        self.dt = float(dt)
        self.integrator = integrator
        self.stop_tolerance = float(stop_tolerance)
        self.stop_frequency = float(stop_frequency)
        lim = model.limits
        self.effort_limits = _per_joint(effort_limits, n, 'effort_limits', lim.effort)
        if np.any(np.isnan(self.effort_limits)) or np.any(self.effort_limits <= 0.0):
            raise ValueError(f'effort_limits must be > 0 (inf for none), got {self.effort_limits.tolist()}')
        self._saturate = bool(np.isfinite(self.effort_limits).any())
        self.joint_limits = bool(joint_limits)
        self.lower = np.array(lim.lower, dtype=float) if joint_limits else np.full(n, -np.inf)
        self.upper = np.array(lim.upper, dtype=float) if joint_limits else np.full(n, np.inf)
        default_bound = np.where(np.isfinite(lim.velocity),
                                 np.maximum(VELOCITY_BOUND_FACTOR * lim.velocity, DEFAULT_VELOCITY_BOUND),
                                 DEFAULT_VELOCITY_BOUND)
        self.velocity_bound = _per_joint(velocity_bound, n, 'velocity_bound', default_bound)
        if not (np.all(np.isfinite(self.velocity_bound)) and np.all(self.velocity_bound > 0.0)):
            raise ValueError(f'velocity_bound must be finite and > 0 (rad/s or m/s), '
                             f'got {self.velocity_bound.tolist()}')
        # one box for the fast check of a whole step: positions inside the limits, speeds inside
        # the bound, everything finite (a NaN fails both comparisons)
        both = np.isfinite(self.lower) & np.isfinite(self.upper)
        centre = 0.5 * (np.where(both, self.lower, 0.0) + np.where(both, self.upper, 0.0))
        half = np.where(both, 0.5 * (np.where(both, self.upper, 0.0) - np.where(both, self.lower, 0.0)), np.inf)
        one_sided = np.isfinite(self.lower) != np.isfinite(self.upper)
        if one_sided.any():    # a joint with only one limit: no fast box, every step checks it
            half[one_sided] = -1.0
        self._box_centre = np.concatenate([centre, np.zeros(n)])
        self._box_half = np.concatenate([half, self.velocity_bound])
        self._effort_list = self.effort_limits.tolist()
        self._rk4_on = integrator == 'rk4'
        self._damping = np.array(model.damping, dtype=float)
        self._has_damping = bool(np.any(self._damping != 0.0))
        self._stop_active = False
        self._friction = np.array(model.friction, dtype=float)
        self._fj = np.flatnonzero(self._friction > 0.0)
        self._has_friction = len(self._fj) > 0
        self._p_friction = None          # warm start of the stick–slip impulses
        self._pin_model, self._pin_data = model.model, model.data
        self.external_wrench = None      # W_ext (6,), base axes, environment on the tool; or None
        self._x = np.zeros(2 * n)        # the state, one buffer: q = x[:n], qd = x[n:]
        self._view = self._x.view()
        self._view.flags.writeable = False
        self.set_initial_state(q0, qd0)
        self.reset()

    # --- state ---------------------------------------------------------------------------

    def set_initial_state(self, q0=None, qd0=None):
        """Set the state :meth:`reset` returns to (validated: finite, inside the limits and the
        velocity bound; ValueError naming the joint otherwise)."""
        self.q0, self.qd0 = self.checked_initial_state(q0, qd0)

    def checked_initial_state(self, q0=None, qd0=None):
        """(q0, qd0) as arrays after the checks of :meth:`set_initial_state`, without setting
        them."""
        n = self.n
        if q0 is None:
            q0 = np.clip(np.zeros(n), self.lower, self.upper)
        q0 = np.array(q0, dtype=float).reshape(-1) if np.ndim(q0) else np.full(n, float(q0))
        qd0 = np.zeros(n) if qd0 is None else np.array(qd0, dtype=float).reshape(-1)
        names = list(self.model.joint_names)
        for label, a in (('initial positions', q0), ('initial velocities', qd0)):
            if a.shape != (n,):
                raise ValueError(f'{label}: expected {n} values in joint order {names}, got {a.tolist()}')
            if not np.isfinite(a).all():
                raise ValueError(f'{label}: every value must be finite, got {a.tolist()}')
        outside = [f'{names[i]}={q0[i]:g} not in [{self.lower[i]:g}, {self.upper[i]:g}]'
                   for i in range(n) if not self.lower[i] <= q0[i] <= self.upper[i]]
        if outside:
            raise ValueError(f'initial positions outside the joint limits: {"; ".join(outside)}')
        fast = [f'{names[i]}={qd0[i]:g} (bound {self.velocity_bound[i]:g})'
                for i in range(n) if abs(qd0[i]) > self.velocity_bound[i]]
        if fast:
            raise ValueError(f'initial velocities above the velocity bound: {"; ".join(fast)}')
        return q0, qd0

    def reset(self, keep_time=False):
        """Back to the initial state; clears a fault. ``keep_time`` keeps the step count and
        the simulated time running on (for a node whose clock must not jump back)."""
        n = self.n
        self._x[:n] = self.q0
        self._x[n:] = self.qd0
        if not keep_time:
            self.steps = 0
        self.fault = None
        self.applied_torque = np.zeros(n)
        self.stop_torque = np.zeros(n)
        self._stop_active = False
        self._stop_budget = 0.0          # energy the stops absorbed in the current contact (J)
        self._p_friction = None
        self._braked = False
        self.counters = {'saturated_steps': 0, 'stop_steps': 0, 'stick_steps': 0,
                         'nonsmooth_steps': 0, 'brake_steps': 0}

    @property
    def q(self) -> np.ndarray:
        """Joint positions (n,), a copy."""
        return self._x[:self.n].copy()

    @property
    def qd(self) -> np.ndarray:
        """Joint velocities (n,), a copy."""
        return self._x[self.n:].copy()

    @property
    def state(self) -> np.ndarray:
        """(2n,) read-only view of the state [q; q̇], updated in place by each step (no copy:
        for a publisher that reads it every step)."""
        return self._view

    @property
    def t(self) -> float:
        """Simulated time (s) = steps × dt."""
        return self.steps * self.dt

    def energy(self) -> float:
        """Total energy K + P of the current state (J), from the model."""
        return self.model.total_energy(self._x[:self.n], self._x[self.n:])

    # --- stepping ------------------------------------------------------------------------

    def step(self, tau) -> bool:
        """Advance one step with torque ``tau`` (n,) held over it, or with the brakes engaged
        for ``tau = None`` (see the module docstring). Returns False (and changes nothing) once
        the simulator has a fault.

        Raises:
            ValueError: ``tau`` is not n finite numbers (a caller error, not a plant fault).
        """
        if self.fault is not None:
            return False
        if tau is None:
            return self._brake_step()
        self._braked = False
        try:
            tau = np.asarray(tau, dtype=float)
            values = tau.tolist() if tau.ndim == 1 else None
        except (TypeError, ValueError):
            values = None
        if values is None or len(values) != self.n or not math.isfinite(sum(values)):
            raise ValueError(f'tau: expected {self.n} finite numbers (N m, joint order '
                             f'{list(self.model.joint_names)}; their sum must not overflow), got {tau!r}')
        if self._saturate:
            for x, lim in zip(values, self._effort_list):
                if x > lim or x < -lim:
                    tau = np.minimum(np.maximum(tau, -self.effort_limits), self.effort_limits)
                    self.counters['saturated_steps'] += 1
                    break
        self.applied_torque = tau
        n = self.n
        x = self._x
        q, v = x[:n], x[n:]
        if self.external_wrench is not None:
            tau = tau + self.external_torque()
        try:
            if self._rk4_on:
                new, a0 = self._rk4(q, v, tau)
            else:
                t_net = tau - self._damping * v if self._has_damping else tau
                if self._has_friction:
                    t_net = t_net - self._friction * np.sign(v)
                a0 = pin.aba(self._pin_model, self._pin_data, q, v, t_net)    # = self._accel
                dt = self.dt
                vn = v + dt * a0
                new = x + dt * np.concatenate((vn, a0))        # [q + Δt q̇ₖ₊₁; q̇ + Δt q̈]
                if self._has_friction and not self._same_direction(v, vn):
                    new = None
            # fast path: positions inside the limits, speeds inside the bound, all finite (a NaN
            # fails the comparison)
            if new is not None and (np.abs(new - self._box_centre) <= self._box_half).all():
                self._stop_budget = 0.0
                if self._stop_active:
                    self.stop_torque = np.zeros(n)
                    self._stop_active = False
                x[:] = new
                self.steps += 1
                return True
            if not math.isfinite(sum(a0.tolist())):
                raise FloatingPointError(f'the acceleration is not finite: {a0.tolist()}')
            with np.errstate(over='ignore', invalid='ignore'):   # a blow-up becomes a fault below
                new = self._nonsmooth_step(q, v, a0)
        except FloatingPointError as exc:
            return self._set_fault('non_finite', str(exc))
        except (ValueError, RuntimeError) as exc:      # Pinocchio refused the numbers
            return self._set_fault('dynamics_error', str(exc))
        return self._commit_checked(new)

    @property
    def braked(self) -> bool:
        """True while the brakes hold the joints (the last step was ``step(None)``)."""
        return self._braked

    def _brake_step(self) -> bool:
        n = self.n
        if not self._braked:            # the brakes engage: stop, and hold this q against gravity
            self._braked = True
            self._x[n:] = 0.0
            self.applied_torque = self.model.gravity_torque(self._x[:n].copy())
            if self.external_wrench is not None:     # the brakes also hold against W_ext
                self.applied_torque = self.applied_torque - self.external_torque()
            self.stop_torque = np.zeros(n)
            self._stop_active = False
            self._stop_budget = 0.0
            self._p_friction = None
        self.counters['brake_steps'] += 1
        self.steps += 1
        return True

    def set_external_wrench(self, wrench):
        """W_ext = [fx, fy, fz, mx, my, mz] (N, N m): the wrench the environment exerts on the tool
        frame, base axes, moment about the tool frame origin; None or all zeros clears it.
        Raises ValueError unless 6 finite numbers."""
        if wrench is None:
            wrench = np.zeros(6)
        try:
            w = np.array(wrench, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            w = np.full(1, np.nan)
        if w.shape != (6,) or not np.isfinite(w).all():
            raise ValueError(f'external wrench: expected 6 finite numbers [fx, fy, fz, mx, my, mz] (N, N m, '
                             f'base axes), got {wrench!r}')
        self.external_wrench = w if np.any(w) else None
        if self._braked:      # the brakes now hold against the new wrench (their torque is g(q) − τ_ext)
            self.applied_torque = self.model.gravity_torque(self._x[:self.n].copy()) - self.external_torque()

    def external_torque(self) -> np.ndarray:
        """τ_ext = J_tool(q)ᵀ W_ext at the current state (zeros without an external wrench)."""
        if self.external_wrench is None:
            return np.zeros(self.n)
        return self.model.jacobian(self._x[:self.n].copy()).T @ self.external_wrench

    def acceleration(self, q, qd, tau) -> np.ndarray:
        """q̈ of the plant's law at (q, q̇, τ): :meth:`RobotModel.forward_dynamics` (no limits,
        no stick–slip), for inspection and tests."""
        return self.model.forward_dynamics(np.asarray(q, dtype=float), np.asarray(qd, dtype=float),
                                           np.asarray(tau, dtype=float))

    def _accel(self, q, v, tau):
        """The hot path of :meth:`RobotModel.forward_dynamics`: the same ABA call with the same
        damping and friction law, without its input checks (the step checks its result), so a
        step costs one ABA plus a few vector operations (a non-finite result fails the step's
        state check and becomes a ``non_finite`` fault). Pinned equal to it by a test."""
        if self._has_damping:
            tau = tau - self._damping * v
        if self._has_friction:
            tau = tau - self._friction * np.sign(v)
        return pin.aba(self._pin_model, self._pin_data, q, v, tau)

    def _same_direction(self, v, v_new):
        """True when every joint with friction moves, and keeps its direction over the step."""
        fj = self._fj
        return bool(np.all(v[fj] * v_new[fj] > 0.0))

    def _rk4(self, q, v, tau):
        """One RK4 step of (q̇, q̈) = (v, FD(q, v, τ)); returns (new state or None when the step
        needs the non-smooth treatment, acceleration at the start)."""
        fd, h = self._accel, self.dt
        a1 = fd(q, v, tau)
        v2 = v + 0.5 * h * a1
        a2 = fd(q + 0.5 * h * v, v2, tau)
        v3 = v + 0.5 * h * a2
        a3 = fd(q + 0.5 * h * v2, v3, tau)
        v4 = v + h * a3
        a4 = fd(q + h * v3, v4, tau)
        if not math.isfinite(sum(a4.tolist()) + sum(a1.tolist())):
            raise FloatingPointError('the acceleration overflowed within the RK4 step')
        n = self.n
        new = np.empty(2 * n)
        new[:n] = q + (h / 6.0) * (v + 2.0 * v2 + 2.0 * v3 + v4)
        new[n:] = v + (h / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        if self._has_friction:
            fj = self._fj
            s = np.sign(v[fj])
            if not (np.all(s != 0.0) and np.all(np.sign(v2[fj]) == s) and np.all(np.sign(v3[fj]) == s)
                    and np.all(np.sign(v4[fj]) == s) and np.all(np.sign(new[n:][fj]) == s)):
                return None, a1
        return new, a1

    def _nonsmooth_step(self, q, v, a0):
        """Semi-implicit Euler with the stick–slip and stop projections (a step that engages a
        stop, a joint with friction at rest or reversing, or an RK4 step that did)."""
        n, dt = self.n, self.dt
        self.counters['nonsmooth_steps'] += 1
        M = self.model.mass_matrix(q)
        W = pin.computeMinverse(self._pin_model, self._pin_data, q)
        v_new = v + dt * a0
        if self._has_friction:
            fj = self._fj
            # a0 included −F sign(v) (the model's law, evaluated at the start): take it out and
            # solve the friction impulses instead
            v_free = v_new + dt * (W[:, fj] @ (self._friction[fj] * np.sign(v[fj])))
            if self._p_friction is None:
                self._p_friction = -dt * self._friction[fj] * np.sign(v_free[fj])
            v_new, self._p_friction, stuck = coulomb_projection(
                v_free, W, M, fj, dt * self._friction[fj], self._p_friction)
            if stuck.any():
                self.counters['stick_steps'] += 1
        self.stop_torque = np.zeros(n)
        if self.joint_limits:
            pred = q + dt * v_new
            if np.any(pred > self.upper) or np.any(pred < self.lower):
                k_in = 0.5 * float(v_new @ M @ v_new)
                v_new, impulses, engaged = stop_projection(q, v_new, W, M, dt, self.lower, self.upper,
                                                           self.stop_tolerance, self.stop_frequency,
                                                           self._stop_budget)
                if engaged:
                    self.counters['stop_steps'] += 1
                    self.stop_torque = impulses / dt
                    self._stop_active = True
                    self._stop_budget += k_in - 0.5 * float(v_new @ M @ v_new)
            q_new = q + dt * v_new
            if not (np.all(q_new <= self.upper) and np.all(q_new >= self.lower)):
                return np.concatenate([q_new, v_new])
        self._stop_budget = 0.0      # out of every stop: the contact is over
        return np.concatenate([q + dt * v_new, v_new])

    def _commit_checked(self, new) -> bool:
        n = self.n
        if not np.isfinite(new).all():
            bad = [self.model.joint_names[i % n] for i in np.flatnonzero(~np.isfinite(new))]
            return self._set_fault('non_finite', f'the state turned non-finite at joint(s) {", ".join(bad)}')
        speed = np.abs(new[n:])
        over = np.flatnonzero(speed > self.velocity_bound)
        if len(over):
            what = ', '.join(f'{self.model.joint_names[i]} |qd| = {speed[i]:.6g} > {self.velocity_bound[i]:g}'
                             for i in over)
            return self._set_fault('velocity_bound', f'joint speed above the velocity bound: {what}')
        self._x[:] = new
        self.steps += 1
        return True

    def _set_fault(self, reason, message) -> bool:
        self.fault = Fault(reason, message, self.steps + 1, self.t, tuple(self.q.tolist()),
                           tuple(self.qd.tolist()))
        return False

    def run(self, steps, tau=None):
        """Take ``steps`` steps with a constant ``tau`` (default zero), or with ``tau(sim)`` if
        callable; returns the arrays (t, q, qd) of the states visited, start included (fewer
        rows if a fault stops it)."""
        n = self.n
        ts, qs, vs = [self.t], [self.q], [self.qd]
        fixed = np.zeros(n) if tau is None else (None if callable(tau) else np.asarray(tau, dtype=float))
        for _ in range(int(steps)):
            if not self.step(tau(self) if fixed is None else fixed):
                break
            ts.append(self.t)
            qs.append(self._x[:n].copy())
            vs.append(self._x[n:].copy())
        return np.array(ts), np.array(qs), np.array(vs)
