r"""The non-smooth parts of the plant, solved at the velocity level within one step.

Both act on the end-of-step joint velocity through joint impulses ``p`` (N m s) and the inverse
mass matrix ``W = D(q)⁻¹``: ``v = v_free + W p``. Both are solved by projected Gauss–Seidel over
the joints involved (a handful), and neither can add kinetic energy to the free motion.

**Coulomb friction (stick–slip).** Friction torque ``F_i sign(q̇_i)`` is set-valued at
``q̇_i = 0``: a joint at rest sticks while the other torques on it stay below ``F_i``. The step
takes the friction impulses that solve the maximal-dissipation problem

    min_v  ½ (v − v₀)ᵀ D (v − v₀) + Δt Σ F_i |v_i|,

i.e. ``|p_i| ≤ Δt F_i``, ``p_i = −Δt F_i sign(v_i)`` where ``v_i ≠ 0``. Its optimality condition
gives ``vᵀ D (v − v₀) = −Δt Σ F_i |v_i| ≤ 0``, hence ``vᵀ D v ≤ v₀ᵀ D v₀``: friction never adds
kinetic energy, never reverses a velocity, and holds a joint exactly at rest (no creep, no
chattering), unlike ``sign(q̇)`` evaluated explicitly or a smoothed ``tanh(q̇/ε)``, which lets a
joint creep under any torque.

**Joint stops.** Past a position limit a joint meets a stiff, critically damped spring
(stiffness ``k_i = ω_s²/W_ii``, damping ``c_i = 2 ω_s/W_ii``, so the stop has the natural
frequency ``ω_s`` whatever the inertia the joint sees), integrated implicitly (backward Euler:
stable for any stiffness, and dissipative), one-sided (it pushes, never pulls), and backed by a
hard layer: the end-of-step penetration never exceeds ``tolerance`` (an inelastic velocity cap,
which can only remove kinetic energy). With penetration ``δ`` at the start of the step,
``a = ω_s Δt`` and ``u`` the velocity into the stop without the stop's own impulse, the
end-of-step velocity into the stop is

    w = min(u, (u − ω_s a δ) / (1 + 2a + a²), max(0, (tolerance − δ)/Δt)).
"""
from __future__ import annotations

import numpy as np

MAX_SWEEPS = 50


def coulomb_projection(v0, W, M, joints, bounds, p=None, tol=1e-13):
    """End-of-step velocities with Coulomb friction applied as stick–slip impulses.

    Args:
        v0: (n,) end-of-step velocity without Coulomb friction (rad/s or m/s).
        W: (n, n) inverse mass matrix at the start of the step.
        M: (n, n) mass matrix (for the energy safeguard).
        joints: indices of the joints with friction (F_i > 0).
        bounds: (len(joints),) impulse bounds Δt F_i (N m s).
        p: warm start for the impulses (same shape as ``bounds``), or None.

    Returns:
        (v, p, stuck): velocities (n,), friction impulses, and a boolean array (joints) that is
        True where the joint sticks (v_i = 0).
    """
    p = np.zeros(len(joints)) if p is None else np.clip(p, -bounds, bounds)
    # the sweeps run on Python floats: a handful of joints, where numpy's per-element cost dominates
    Wl = W.tolist()
    vl = (v0 + W[:, joints] @ p).tolist()
    pl = p.tolist()
    bl = bounds.tolist()
    idx = [int(i) for i in joints]
    n = len(vl)
    for _ in range(MAX_SWEEPS):
        largest = 0.0
        for k, i in enumerate(idx):
            row = Wl[i]                      # W is symmetric: row i = column i
            u = vl[i] - row[i] * pl[k]
            new = min(max(-u / row[i], -bl[k]), bl[k])
            change = new - pl[k]
            if change != 0.0:
                for j in range(n):
                    vl[j] += row[j] * change
                pl[k] = new
                rel = abs(change) / bl[k]
                if rel > largest:
                    largest = rel
        if largest < tol:
            break
    v = np.array(vl)
    p = np.array(pl)
    stuck = np.abs(p) < bounds * (1.0 - 1e-12)
    v[joints[stuck]] = 0.0
    _no_energy_gain(v, v0, M)
    return v, p, stuck


def stop_projection(q, v, W, M, dt, lower, upper, tolerance, omega, budget=0.0):
    """End-of-step velocities with the joint stops applied (see the module docstring).

    Args:
        q: (n,) positions at the start of the step.
        v: (n,) end-of-step velocities before the stops (friction already applied).
        W, M: (n, n) inverse mass matrix and mass matrix at the start of the step.
        dt: step (s). lower, upper: (n,) position limits (±inf where none).
        tolerance: largest penetration allowed past a limit (rad or m).
        omega: natural frequency of the stop spring ω_s (rad/s).
        budget: energy (J) the stops absorbed during the current contact and may give back
            (the caller's account, see :class:`~robot_dynamics.sim.Simulator`). The stops never
            return more than the lesser of it and the springs' ½ k δ²: over a contact their
            net work on the arm is never positive.

    Returns:
        (v, impulses, engaged): velocities (n,), stop impulses (n,) in N m s (divide by Δt for the
        mean stop torque over the step), indices of the joints whose stop acted.
    """
    v0 = v
    n = len(v)
    vl, ql, Wl = v.tolist(), q.tolist(), W.tolist()
    lo, up = lower.tolist(), upper.tolist()
    a = omega * dt
    denom = 1.0 + 2.0 * a + a * a
    wa = omega * a
    lam = [0.0] * n
    active, side = [], {}
    for _ in range(3):   # joints pushed into a stop by another stop's impulse join the set
        new = []
        for i in range(n):
            if i not in side:
                pred = ql[i] + dt * vl[i]
                if pred > up[i]:
                    side[i] = 1.0
                    new.append(i)
                elif pred < lo[i]:
                    side[i] = -1.0
                    new.append(i)
        if not new:
            break
        active += new
        for _sweep in range(MAX_SWEEPS):
            largest = 0.0
            for i in active:
                s = side[i]
                row = Wl[i]                  # W is symmetric: row i = column i
                wii = row[i]
                delta = s * (ql[i] - (up[i] if s > 0 else lo[i]))   # penetration at the start (> 0 inside)
                u = s * (vl[i] - wii * lam[i])                      # velocity into the stop, own impulse removed
                w = min(u, (u - wa * delta) / denom, max(0.0, (tolerance - delta) / dt))
                new_lam = s * (w - u) / wii
                change = new_lam - lam[i]
                if change != 0.0:
                    for j in range(n):
                        vl[j] += row[j] * change
                    lam[i] = new_lam
                    dv = abs(change) * wii
                    if dv > largest:
                        largest = dv
            if largest < 1e-13:
                break
    v = np.array(vl)
    _no_energy_gain(v, v0, M, allow=min(max(budget, 0.0), _spring_energy(q, lower, upper, W, omega)))
    return v, np.array(lam), active


def _spring_energy(q, lower, upper, W, omega):
    """Energy held by the stop springs at q: Σ ½ k_i δ_i², k_i = ω_s²/W_ii (J)."""
    over = np.maximum(q - upper, 0.0) + np.maximum(lower - q, 0.0)
    if not over.any():
        return 0.0
    k = omega * omega / np.diag(W)
    return float(0.5 * np.sum(k * over * over))


def _no_energy_gain(v, v0, M, allow=0.0):
    """Safeguard for a projection solved to a tolerance: scale ``v`` (in place) so that its
    kinetic energy does not exceed that of ``v0`` plus ``allow`` (J). A no-op at the exact
    solution, where the bound holds by construction."""
    k_new = 0.5 * float(v @ M @ v)
    k_max = 0.5 * float(v0 @ M @ v0) + allow
    if k_new > k_max and k_new > 0.0:
        v *= np.sqrt(k_max / k_new)
