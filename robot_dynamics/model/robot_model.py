r"""The rigid-body model: τ = D(q) q̈ + C(q, q̇) q̇ + g(q) (+ damping q̇ + friction sign(q̇)).

Every algorithm runs on Pinocchio's C++ core; this class owns one ``pin.Model`` and one
``pin.Data`` (scratch space, so a ``RobotModel`` is not thread-safe: give each thread its own,
see :meth:`RobotModel.copy`). Conventions (``doc/conventions.md``):

* joint vectors are in ``model.joint_names`` order, SI units (rad, m, N m, N);
* ``gravity`` is the gravitational acceleration in the base frame (``[0, 0, -9.81]`` for z up);
  ``gravity_torque(q)`` is the torque that holds the arm at rest, ``g = ∂P/∂q``;
* Jacobians are 6 × n geometric Jacobians, **linear rows first**, by default of a point in
  base-frame axes (``frame='local_world_aligned'``; also ``'local'`` and ``'world'``, Pinocchio's
  reference frames);
* every method takes one sample ((n,) arrays; a scalar for a one-joint model) or a batch of N
  samples ((N, n) arrays) and then returns the results stacked along a first axis of length N;
* ``model.model`` and ``model.data`` are the ``pin.Model`` and ``pin.Data``, for anything else
  Pinocchio computes;
* a wrench ``W = [f; m]`` is what the tool exerts on its environment, in base-frame axes, the
  moment taken about the origin of the link frame; ``static_torques = Jᵀ W``.

No rclpy here.
"""
from __future__ import annotations

import math
import operator
from dataclasses import dataclass
from functools import partial
from typing import TYPE_CHECKING, Sequence, Union

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from robot_dynamics.exceptions import UnknownLink
from robot_dynamics.model.batch import DEFAULT_THREADS, DynamicsPool

if TYPE_CHECKING:
    from robot_dynamics.model.lagrange import TextbookDynamics
    from robot_dynamics.model.newton_euler import JointLoads

# a link: its name, its 1-based index along the chain, or None for the tool frame
Link = Union[str, int, None]
# Jacobian rows of the singularity measures: 'linear', 'angular', 'all', row indices, or None
Rows = Union[str, Sequence[int], None]

# module-level aliases: a global lookup is cheaper than two attribute lookups on the hot path
_rnea = pin.rnea
_isfinite = math.isfinite

# singularity test threshold (smallest singular value of the selected Jacobian rows)
SINGULAR_TOLERANCE = 1e-6

# jacobian(frame=...): the names of Pinocchio's reference frames (pin.ReferenceFrame)
JACOBIAN_FRAMES = {'local_world_aligned': pin.LOCAL_WORLD_ALIGNED, 'local': pin.LOCAL, 'world': pin.WORLD}
# rows= of the singularity measures: Jacobian rows by name ([v; ω]: 0-2 linear, 3-5 angular)
TASK_ROWS = {'linear': [0, 1, 2], 'angular': [3, 4, 5], 'all': [0, 1, 2, 3, 4, 5]}


def skew(v: ArrayLike) -> np.ndarray:
    """[v]×, so that skew(a) @ b = a × b."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


@dataclass(frozen=True)
class JointLimits:
    """Per-joint limits in joint order; ``inf`` where a limit is not given."""

    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray


class RobotModel:
    """A fixed-base serial manipulator. Build one with :func:`robot_dynamics.load_model`."""

    def __init__(self, pin_model, *, name=None, link_names, tool_frame, limits: JointLimits,
                 source='<model>', dh=None, urdf_xml=None):
        self.model = pin_model
        self.data = pin_model.createData()
        self.name = name or pin_model.name
        self.source = source
        self.dh = dh                  # the DHModel it came from, or None
        self.urdf_xml = urdf_xml      # the URDF text it came from, or None
        self.dof = pin_model.nv
        self.joint_names = tuple(pin_model.names[j] for j in range(1, pin_model.njoints))
        self.link_names = tuple(link_names)
        self.tool_frame = tool_frame
        self.limits = limits
        self._shape = (self.dof,)
        self._zeros = np.zeros(self.dof)
        self._damping = np.array(pin_model.damping, dtype=float)
        self._friction = np.array(pin_model.friction, dtype=float)
        self._has_damping = bool(np.any(self._damping != 0.0))
        self._has_friction = bool(np.any(self._friction != 0.0))
        self._frame_ids = {f.name: i for i, f in enumerate(pin_model.frames)}
        self._tool_id = self._frame_ids[tool_frame]
        self._textbook = None
        # threads of the batch RNEA / ABA / gravity ((N, n) inputs; Pinocchio's OpenMP pool)
        self.batch_threads = DEFAULT_THREADS
        self._bind_hot_paths()

    def _bind_hot_paths(self):
        """Per-instance fast versions of the hot calls (closures over this model's pin.Model/Data:
        no attribute look-ups, no method binding); anything unusual falls back to the checked
        class method, which says what was wrong. Called again whenever ``data`` is replaced."""
        model, data, rnea, isfinite = self.model, self.data, _rnea, _isfinite
        checked = RobotModel.inverse_dynamics.__get__(self)
        if self._has_friction:
            self.__dict__.pop('inverse_dynamics', None)   # rare: the class method does it all
            return
        if self._has_damping:
            damping, buf, mul, add = self._damping, np.empty(self.dof), np.multiply, np.add

            def inverse_dynamics(q, qd=None, qdd=None):
                try:
                    if q.ndim + qd.ndim + qdd.ndim != 3:
                        raise ValueError
                    tau = rnea(model, data, q, qd, qdd)
                    mul(damping, qd, buf)
                    add(tau, buf, tau)
                except Exception:
                    return checked(q, qd, qdd)
                if not isfinite(sum(tau.tolist())):
                    return checked(q, qd, qdd)      # raises, naming the bad input
                return tau
        else:
            def inverse_dynamics(q, qd=None, qdd=None):
                try:
                    if q.ndim + qd.ndim + qdd.ndim != 3:
                        raise ValueError
                    tau = rnea(model, data, q, qd, qdd)
                except Exception:
                    return checked(q, qd, qdd)
                if not isfinite(sum(tau.tolist())):
                    return checked(q, qd, qdd)
                return tau
        inverse_dynamics.__doc__ = RobotModel.inverse_dynamics.__doc__
        self.inverse_dynamics = inverse_dynamics

    # --- description --------------------------------------------------------------------

    def __repr__(self):
        return f'RobotModel({self.name!r}, dof={self.dof}, joints={list(self.joint_names)})'

    def __str__(self):
        """A short table: joints, types, limits, the mass each joint carries, the tool frame."""
        def num(x, fmt='.4g'):
            return '-' if not math.isfinite(x) else format(x, fmt)

        rows = [('#', 'joint', 'type', 'lower', 'upper', 'velocity', 'effort', 'link', 'mass kg')]
        lim = self.limits
        for i, name in enumerate(self.joint_names):
            jid = i + 1
            kind = self.model.joints[jid].shortname()
            kind = 'prismatic' if kind.replace('JointModel', '').startswith('P') else 'revolute'
            rows.append((str(jid), name, kind, num(lim.lower[i]), num(lim.upper[i]), num(lim.velocity[i]),
                         num(lim.effort[i]), self.link_names[i], num(self.model.inertias[jid].mass)))
        widths = [max(len(r[c]) for r in rows) for c in range(len(rows[0]))]
        right = {0, 3, 4, 5, 6, 8}
        lines = [f'RobotModel {self.name!r}: {self.dof} joints, tool frame {self.tool_frame!r}, '
                 f'moving mass {sum(I.mass for I in list(self.model.inertias)[1:]):.4g} kg, gravity '
                 f'{np.round(self.gravity, 4).tolist()} m/s^2, from {self.source}']
        for r in rows:
            lines.append('  '.join(c.rjust(w) if k in right else c.ljust(w)
                                   for k, (c, w) in enumerate(zip(r, widths))).rstrip())
        lines.append('(limits in rad, rad/s, N m; m, m/s, N for prismatic joints; - = none given; '
                     'mass = the body each joint moves)')
        return '\n'.join(lines)

    @property
    def damping(self) -> np.ndarray:
        """Viscous joint damping (N m s/rad or N s/m): τ_damping = damping · q̇."""
        return self._damping.copy()

    @property
    def friction(self) -> np.ndarray:
        """Coulomb joint friction (N m or N): τ_friction = friction · sign(q̇)."""
        return self._friction.copy()

    @property
    def armature(self) -> np.ndarray:
        """Reflected rotor inertia r² J_m per joint, included on the diagonal of D(q)."""
        return np.array(self.model.armature, dtype=float)

    @property
    def gravity(self) -> np.ndarray:
        """Gravitational acceleration in the base frame (m/s²)."""
        return np.array(self.model.gravity.linear)

    @gravity.setter
    def gravity(self, value: ArrayLike) -> None:
        try:
            g = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            g = np.full(1, np.nan)
        if g.shape != (3,) or not np.isfinite(g).all():
            raise ValueError(f'gravity: expected 3 finite numbers (m/s^2, base frame), got {value!r}')
        self.model.gravity = pin.Motion(g, np.zeros(3))

    @property
    def frame_names(self) -> tuple[str, ...]:
        """Every frame a Jacobian or pose can be asked of (links, tool, URDF fixed frames)."""
        return tuple(self._frame_ids)

    def copy(self) -> RobotModel:
        """An independent model (own ``pin.Model`` and ``pin.Data``), e.g. for another thread."""
        new = RobotModel(self.model.copy(), name=self.name, link_names=self.link_names,
                         tool_frame=self.tool_frame, limits=self.limits, source=self.source,
                         dh=self.dh, urdf_xml=self.urdf_xml)
        new.batch_threads = self.batch_threads
        return new

    def scaled(self, mass_scale: float = 1.0, payload_mass: float = 0.0,
               payload_com: ArrayLike = (0.0, 0.0, 0.0)) -> RobotModel:
        """A copy with every link's mass and rotational inertia scaled by ``mass_scale`` and a
        point mass ``payload_mass`` (kg) at ``payload_com`` (m, in the tool frame) added to the
        last link: a deliberately wrong model, for robustness studies."""
        if not (math.isfinite(mass_scale) and mass_scale > 0.0):
            raise ValueError(f'mass_scale must be a finite number > 0, got {mass_scale!r}')
        if not (math.isfinite(payload_mass) and payload_mass >= 0.0):
            raise ValueError(f'payload_mass must be a finite number >= 0 kg, got {payload_mass!r}')
        new = self.copy()
        m = new.model
        for j in range(1, m.njoints):
            I = m.inertias[j]
            m.inertias[j] = pin.Inertia(I.mass * mass_scale, I.lever, I.inertia * mass_scale)
        if payload_mass > 0.0:
            tool = m.frames[new._tool_id]
            c = tool.placement.act(np.asarray(payload_com, dtype=float))
            m.inertias[tool.parentJoint] += pin.Inertia(payload_mass, c, np.zeros((3, 3)))
        new.data = m.createData()
        new._textbook = None
        new._bind_hot_paths()
        return new

    # --- input checks ---------------------------------------------------------------------

    def _bad(self, name, x):
        """The ValueError for an input that failed the fast checks, saying what was expected."""
        try:
            a = np.asarray(x, dtype=float)
        except (TypeError, ValueError):
            return ValueError(f'{name}: expected {self.dof} numbers (joint order {list(self.joint_names)}), '
                              f'or (N, {self.dof}) for N samples, got {x!r}')
        if a.shape == () and self.dof == 1:
            a = a.reshape(1)
        if a.shape != self._shape:
            return ValueError(f'{name}: expected shape ({self.dof},) in joint order '
                              f'{list(self.joint_names)}, or (N, {self.dof}) for N samples, '
                              f'got shape {a.shape}')
        bad = [self.joint_names[i] for i in np.flatnonzero(~np.isfinite(a))]
        if bad:
            return ValueError(f'{name}: non-finite value(s) at joint(s) {", ".join(bad)}: {a.tolist()}')
        return ValueError(f'{name}: values too large to compute with: {a.tolist()}')

    def _vec(self, x, name='q'):
        try:
            a = np.asarray(x, dtype=np.float64)
        except (TypeError, ValueError):
            raise self._bad(name, x) from None
        if a.shape != self._shape or not math.isfinite(sum(a.tolist())):
            if a.shape == () and self.dof == 1 and math.isfinite(a):   # a number for one joint
                return a.reshape(1)
            raise self._bad(name, x)
        return a

    def _vecs(self, **named):
        """The slow path: convert and check every input, raising the first problem found."""
        return [self._vec(x, n) for n, x in named.items()]

    def _samples(self, x, name, N):
        """(N, n) float array of N samples, or a ValueError naming the first bad sample."""
        try:
            a = np.asarray(x, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f'{name}: expected an (N, {self.dof}) array of samples (joint order '
                             f'{list(self.joint_names)}), got {type(x).__name__}') from None
        if a.ndim != 2 or a.shape[1] != self.dof or (N is not None and a.shape[0] != N):
            want = f'({N}, {self.dof})' if N is not None else f'(N, {self.dof})'
            raise ValueError(f'{name}: expected shape ({self.dof},) for one sample or {want} for a batch '
                             f'(joint order {list(self.joint_names)}), got shape {a.shape}')
        bad = ~np.isfinite(a)
        if bad.any():
            k, j = np.argwhere(bad)[0]
            raise ValueError(f'{name}: non-finite value at sample {k}, joint {self.joint_names[j]}: '
                             f'{a[k].tolist()}')
        return a

    def _inputs(self, optional=(), **named):
        """(arrays, batch): every input checked. A 2-D first input (q) means a batch of N samples,
        and every other input must then be (N, n) too; ``None`` for a name in ``optional`` stays
        None (a default of zero)."""
        first = next(iter(named.values()))
        if type(first) is np.ndarray:
            batch = first.ndim == 2
        else:
            try:
                batch = np.ndim(first) == 2
            except ValueError:                    # ragged nested lists
                batch = False
        check = partial(self._samples, N=np.shape(first)[0]) if batch else self._vec
        return [None if x is None and n in optional else check(x, n) for n, x in named.items()], batch

    def _q(self, q):
        """(q, batch) for a method of q alone: the one-sample ndarray case without the general
        path's overhead."""
        if type(q) is np.ndarray and q.ndim == 1:
            return self._vec(q), False
        (q,), batch = self._inputs(q=q)
        return q, batch

    def _pool(self) -> DynamicsPool:
        """The batch machinery of this model (rebuilt when ``model.model`` was replaced or
        ``batch_threads`` changed)."""
        pool = self.__dict__.get('_batch')
        if pool is None or pool.model is not self.model or pool.threads != self.batch_threads:
            pool = self._batch = DynamicsPool(self.model, self.batch_threads)
        return pool

    def _joint_friction(self, qd):
        """damping q̇ + friction sign(q̇) for (n,) or (N, n) velocities (None: at rest)."""
        if qd is None:
            return 0.0
        out = self._damping * qd if self._has_damping else np.zeros_like(qd)
        if self._has_friction:
            out = out + self._friction * np.sign(qd)
        return out

    def _each(self, f, arrays, shape):
        """Stack f(*sample) over the samples of (N, n) arrays into an (N, *shape) array."""
        N = arrays[0].shape[0]
        out = np.empty((N, *shape))
        for k in range(N):
            out[k] = f(*(a[k] for a in arrays))     # copied at once: Pinocchio reuses its buffers
        return out

    # The hot paths below call Pinocchio first and check afterwards: Pinocchio refuses wrong
    # sizes and types itself (then the slow path says what was expected or runs the batch), and a
    # NaN or Inf in any input propagates into the result, so one finiteness test of the result
    # (or of q) covers all inputs. That keeps the overhead of the checks well under a microsecond.
    # Every method also takes (N, n) arrays, N samples (a trajectory), and returns the results
    # stacked along a first axis of length N.

    def mass_matrix(self, q: ArrayLike) -> np.ndarray:
        """D(q), (n, n), symmetric positive definite, armature included on the diagonal;
        (N, n, n) for (N, n) samples."""
        try:
            if q.ndim != 1 or not math.isfinite(sum(q.tolist())):
                raise ValueError
            return pin.crba(self.model, self.data, q)
        except Exception:
            (q,), batch = self._inputs(q=q)
            if batch:
                return self._each(self._crba, [q], (self.dof, self.dof))
            return pin.crba(self.model, self.data, q)

    def _crba(self, q):
        return pin.crba(self.model, self.data, q)

    def gravity_torque(self, q: ArrayLike) -> np.ndarray:
        """g(q) = ∂P/∂q, (n,): the joint torque that holds the arm at rest at q; (N, n) for
        (N, n) samples."""
        try:
            if q.ndim != 1:
                raise ValueError
            g = pin.computeGeneralizedGravity(self.model, self.data, q)
        except Exception:
            (q,), batch = self._inputs(q=q)
            if batch:
                return self._pool().gravity(q)
            g = pin.computeGeneralizedGravity(self.model, self.data, q)
        if not math.isfinite(sum(g.tolist())):
            self._vecs(q=q)
        return g

    def nonlinear_effects(self, q: ArrayLike, qd: ArrayLike) -> np.ndarray:
        """C(q, q̇) q̇ + g(q), (n,) (no damping or friction); (N, n) for (N, n) samples."""
        try:
            if q.ndim + qd.ndim != 2:
                raise ValueError
            h = pin.nonLinearEffects(self.model, self.data, q, qd)
        except Exception:
            (q, qd), batch = self._inputs(q=q, qd=qd)
            if batch:
                return self._pool().rnea(q, qd, None)
            h = pin.nonLinearEffects(self.model, self.data, q, qd)
        if not math.isfinite(sum(h.tolist())):
            self._vecs(q=q, qd=qd)
        return h

    def coriolis_matrix(self, q: ArrayLike, qd: ArrayLike) -> np.ndarray:
        """C(q, q̇), (n, n), in the Christoffel form: C[k, j] = Σ_i c_ijk q̇_i with
        c_ijk = ½(∂D_kj/∂q_i + ∂D_ki/∂q_j − ∂D_ij/∂q_k), so Ḋ − 2C is skew-symmetric;
        (N, n, n) for (N, n) samples.

        Computed exactly as C = ½ ∂(C q̇)/∂q̇ = ½ ∂τ_RNEA(q, q̇, 0)/∂q̇ (C q̇ is quadratic in q̇
        and c_ijk is symmetric in i, j), from Pinocchio's analytical RNEA derivatives.
        """
        (q, qd), batch = self._inputs(q=q, qd=qd)
        if batch:
            return self._each(self._coriolis, [q, qd], (self.dof, self.dof))
        return self._coriolis(q, qd)

    def _coriolis(self, q, qd):
        _, dtau_dv, _ = pin.computeRNEADerivatives(self.model, self.data, q, qd, self._zeros)
        return 0.5 * dtau_dv

    def coriolis_torque(self, q: ArrayLike, qd: ArrayLike) -> np.ndarray:
        """C(q, q̇) q̇, (n,) or (N, n): the Coriolis and centrifugal torque."""
        return self.nonlinear_effects(q, qd) - self.gravity_torque(q)

    def joint_friction_torque(self, qd: ArrayLike) -> np.ndarray:
        """damping · q̇ + friction · sign(q̇), (n,) or (N, n)."""
        (qd,), _ = self._inputs(qd=qd)
        return self._damping * qd + self._friction * np.sign(qd)

    def inverse_dynamics(self, q: ArrayLike, qd: ArrayLike | None = None,
                         qdd: ArrayLike | None = None) -> np.ndarray:
        """τ = D(q) q̈ + C(q, q̇) q̇ + g(q) + damping · q̇ + friction · sign(q̇) (RNEA), (n,):
        the torque the actuators must supply. ``qd`` and ``qdd`` default to zero
        (``inverse_dynamics(q)`` = ``gravity_torque(q)``). (N, n) arrays give (N, n) torques."""
        try:
            if q.ndim + qd.ndim + qdd.ndim != 3:
                raise ValueError
            tau = _rnea(self.model, self.data, q, qd, qdd)
            if self._has_damping:
                tau += self._damping * qd
        except Exception:
            (q, qd, qdd), batch = self._inputs(('qd', 'qdd'), q=q, qd=qd, qdd=qdd)
            if batch:
                tau = self._pool().rnea(q, qd, qdd)
                if qd is not None and (self._has_damping or self._has_friction):
                    tau += self._joint_friction(qd)
                return tau
            qd = self._zeros if qd is None else qd
            qdd = self._zeros if qdd is None else qdd
            tau = pin.rnea(self.model, self.data, q, qd, qdd)
            if self._has_damping:
                tau += self._damping * qd
        if self._has_friction:
            tau += self._friction * np.sign(qd)
        if not _isfinite(sum(tau.tolist())):
            self._vecs(q=q, qd=qd, qdd=qdd)
            raise ValueError(f'inverse_dynamics: result is not finite ({tau.tolist()})')
        return tau

    def forward_dynamics(self, q: ArrayLike, qd: ArrayLike, tau: ArrayLike) -> np.ndarray:
        """q̈ = D(q)⁻¹ (τ − C q̇ − g − damping q̇ − friction sign(q̇)) (ABA), (n,): the exact
        inverse of :meth:`inverse_dynamics`; (N, n) for (N, n) samples."""
        try:
            if q.ndim + qd.ndim + tau.ndim != 3:
                raise ValueError
            if self._has_damping:
                tau = tau - self._damping * qd
            if self._has_friction:
                tau = tau - self._friction * np.sign(qd)
            qdd = pin.aba(self.model, self.data, q, qd, tau)
        except Exception:
            (q, qd, tau), batch = self._inputs(q=q, qd=qd, tau=tau)
            if self._has_damping or self._has_friction:
                tau = tau - self._joint_friction(qd)
            if batch:
                qdd = self._pool().aba(q, qd, tau)
                if not np.isfinite(qdd).all():
                    raise ValueError('forward_dynamics: result is not finite at sample '
                                     f'{int(np.argwhere(~np.isfinite(qdd))[0, 0])}')
                return qdd
            qdd = pin.aba(self.model, self.data, q, qd, tau)
        if not math.isfinite(sum(qdd.tolist())):
            self._vecs(q=q, qd=qd, tau=tau)
            raise ValueError(f'forward_dynamics: result is not finite ({qdd.tolist()})')
        return qdd

    def kinetic_energy(self, q: ArrayLike, qd: ArrayLike) -> float | np.ndarray:
        """K = ½ q̇ᵀ D(q) q̇ (J), armature included; (N,) for (N, n) samples."""
        (q, qd), batch = self._inputs(q=q, qd=qd)
        if batch:
            return 0.5 * np.einsum('ki,kij,kj->k', qd, self.mass_matrix(q), qd)
        return 0.5 * float(qd @ self.mass_matrix(q) @ qd)

    def potential_energy(self, q: ArrayLike) -> float | np.ndarray:
        """P(q) = −Σ m_i gravityᵀ r_ci (J), zero with every COM at the base origin; (N,) for
        (N, n) samples."""
        q, batch = self._q(q)
        if batch:
            return self._each(self._potential, [q], ())
        return self._potential(q)

    def _potential(self, q):
        return float(pin.computePotentialEnergy(self.model, self.data, q))

    def total_energy(self, q: ArrayLike, qd: ArrayLike) -> float | np.ndarray:
        """K + P (J); (N,) for (N, n) samples."""
        return self.kinetic_energy(q, qd) + self.potential_energy(q)

    # --- kinematics -------------------------------------------------------------------------

    def frame_id(self, link: Link = None) -> int:
        """Pinocchio frame index of a link (name, or 1-based index along the chain), of any
        other frame by name, or of the tool frame when ``link`` is None."""
        if link is None:
            return self._tool_id
        if isinstance(link, (int, np.integer)) and not isinstance(link, bool):
            if not 1 <= link <= self.dof:
                raise UnknownLink(f'link index {link} is out of range: links are numbered 1..{self.dof} '
                                  f'({", ".join(self.link_names)})')
            return self._frame_ids[self.link_names[link - 1]]
        try:
            return self._frame_ids[link]
        except (KeyError, TypeError):
            raise UnknownLink(f'unknown link or frame {link!r}; links: {", ".join(self.link_names)}; '
                              f'tool: {self.tool_frame}') from None

    def forward_kinematics(self, q: ArrayLike) -> dict[str, np.ndarray]:
        """Pose (4 × 4 homogeneous, base frame) of every link frame and of the tool frame,
        keyed by name, in chain order; each (N, 4, 4) for (N, n) samples."""
        q, batch = self._q(q)
        names = list(self.link_names) + [self.tool_frame]
        ids = [self._frame_ids[n] for n in names]
        if batch:
            out = {n: np.empty((q.shape[0], 4, 4)) for n in names}
            for k in range(q.shape[0]):
                pin.framesForwardKinematics(self.model, self.data, q[k])
                for n, i in zip(names, ids):
                    out[n][k] = self.data.oMf[i].homogeneous
            return out
        pin.framesForwardKinematics(self.model, self.data, q)
        return {n: self.data.oMf[i].homogeneous.copy() for n, i in zip(names, ids)}

    def link_pose(self, q: ArrayLike, link: Link = None) -> np.ndarray:
        """Pose (4 × 4, base frame) of one link frame (default: the tool); (N, 4, 4) for (N, n)."""
        fid = self.frame_id(link)
        if type(q) is np.ndarray and q.ndim == 1:
            pin.framesForwardKinematics(self.model, self.data, self._vec(q))
            return self.data.oMf[fid].homogeneous.copy()
        q, batch = self._q(q)
        if batch:
            return self._each(lambda qk: self._pose(qk, fid), [q], (4, 4))
        return self._pose(q, fid)

    def _pose(self, q, fid):
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[fid].homogeneous.copy()

    def point_position(self, q: ArrayLike, link: Link = None,
                       point: ArrayLike = (0.0, 0.0, 0.0)) -> np.ndarray:
        """Base-frame position of a point fixed on a link, given in that link's frame; (N, 3)
        for (N, n) samples."""
        T = self.link_pose(q, link)
        return T[..., :3, :3] @ self._point(point) + T[..., :3, 3]

    @staticmethod
    def _point(point):
        try:
            p = np.asarray(point, dtype=float)
        except (TypeError, ValueError):
            p = np.full(1, np.nan)
        if p.shape != (3,) or not np.isfinite(p).all():
            raise ValueError(f'point: expected 3 finite coordinates (m, in the link frame), got {point!r}')
        return p

    def _reference_frame(self, frame, point):
        """Pinocchio's reference frame for ``frame``, checking how ``point`` combines with it."""
        try:
            rf = JACOBIAN_FRAMES[frame]
        except (KeyError, TypeError):
            raise ValueError(f'frame: expected one of {", ".join(map(repr, JACOBIAN_FRAMES))} '
                             f'(Pinocchio\'s reference frames), got {frame!r}') from None
        if rf == pin.WORLD and point is not None:
            raise ValueError("point: frame='world' is the spatial velocity (the velocity of the body "
                             'point at the world origin), which does not depend on a point; use '
                             "frame='local_world_aligned' for the velocity of a point in base axes")
        return rf

    def jacobian(self, q: ArrayLike, link: Link = None, point: ArrayLike | None = None,
                 frame: str = 'local_world_aligned') -> np.ndarray:
        """Geometric Jacobian (6 × n, linear rows first: [v; ω] = J q̇) of a link (name, 1-based
        index, or None for the tool), in one of Pinocchio's reference frames:

        * ``'local_world_aligned'`` (default): v is the velocity of ``point`` (given in the
          link's frame, default its origin) and ω the angular velocity, both in base axes;
        * ``'local'``: the same velocity of ``point`` and ω, in the link frame's axes;
        * ``'world'``: the spatial velocity in base axes (v is the velocity of the body point that
          coincides with the base origin); ``point`` is refused.

        Columns of joints beyond the link are 0. (N, n) samples give (N, 6, n).
        """
        fid = self.frame_id(link)
        if point is None and frame == 'local_world_aligned' and type(q) is np.ndarray and q.ndim == 1:
            # the common case, one call: forward kinematics, data.oMf[fid] and the Jacobian
            return pin.computeFrameJacobian(self.model, self.data, self._vec(q), fid,
                                            pin.LOCAL_WORLD_ALIGNED).reshape(6, self.dof)
        rf = self._reference_frame(frame, point)
        p = None if point is None else self._point(point)
        q, batch = self._q(q)
        if batch:
            return self._each(lambda qk: self._jacobian(qk, fid, p, rf), [q], (6, self.dof))
        return self._jacobian(q, fid, p, rf)

    def _jacobian(self, q, fid, p, rf):
        if rf == pin.WORLD:
            return pin.computeFrameJacobian(self.model, self.data, q, fid, pin.WORLD).reshape(6, self.dof)
        # one call: forward kinematics, the frame's placement (data.oMf[fid]) and its Jacobian
        J = pin.computeFrameJacobian(self.model, self.data, q, fid,
                                     pin.LOCAL_WORLD_ALIGNED).reshape(6, self.dof)
        if p is None and rf == pin.LOCAL_WORLD_ALIGNED:
            return J
        R = self.data.oMf[fid].rotation
        if p is not None:
            J[:3] -= skew(R @ p) @ J[3:]
        if rf == pin.LOCAL:
            J = np.vstack([R.T @ J[:3], R.T @ J[3:]])
        return J

    def jacobian_derivative(self, q: ArrayLike, qd: ArrayLike, link: Link = None,
                            point: ArrayLike | None = None, frame: str = 'local_world_aligned') -> np.ndarray:
        """J̇(q, q̇) = dJ/dt along the motion, 6 × n, of the same Jacobian as :meth:`jacobian`
        (same ``link``, ``point`` and ``frame``): the task-space acceleration is
        [a; α] = J q̈ + J̇ q̇ (a the acceleration of the point). (N, n) samples give (N, 6, n)."""
        fid = self.frame_id(link)
        rf = self._reference_frame(frame, point)
        p = None if point is None else self._point(point)
        (q, qd), batch = self._inputs(q=q, qd=qd)
        if batch:
            return self._each(lambda qk, vk: self._jacobian_dot(qk, vk, fid, p, rf), [q, qd], (6, self.dof))
        return self._jacobian_dot(q, qd, fid, p, rf)

    def _jacobian_dot(self, q, qd, fid, p, rf):
        model, data = self.model, self.data
        pin.computeJointJacobiansTimeVariation(model, data, q, qd)
        pin.updateFramePlacements(model, data)
        dJw = pin.getFrameJacobianTimeVariation(model, data, fid, pin.WORLD).reshape(6, self.dof)
        if rf == pin.WORLD:
            return dJw
        # From the world (spatial) Jacobian, whose derivative Pinocchio gives: the velocity of a
        # point o of the body is v = v_0 + ω × o, so J_o = [Jv − [o]× Jω; Jω] and
        # J̇_o = [J̇v − [ȯ]× Jω − [o]× J̇ω; J̇ω] with ȯ = J_o,linear q̇.
        Jw = pin.getFrameJacobian(model, data, fid, pin.WORLD).reshape(6, self.dof)
        T = data.oMf[fid]
        o = T.translation + (T.rotation @ p if p is not None else 0.0)
        Jv = Jw[:3] - skew(o) @ Jw[3:]
        od = Jv @ qd
        J = np.vstack([Jv, Jw[3:]])
        dJ = np.vstack([dJw[:3] - skew(od) @ Jw[3:] - skew(o) @ dJw[3:], dJw[3:]])
        if rf == pin.LOCAL:
            # J_L = Rᵀ J (each block), Ṙ = [ω]× R, so J̇_L = Rᵀ (J̇ − [ω]× J)
            R = T.rotation
            w = skew(Jw[3:] @ qd)
            dJ = np.vstack([R.T @ (dJ[:3] - w @ J[:3]), R.T @ (dJ[3:] - w @ J[3:])])
        return dJ

    def _task_rows(self, rows):
        """Jacobian rows: None (all 6 for n ≥ 6 joints, else the linear ones), 'linear' (0-2),
        'angular' (3-5), 'all', or a list of distinct row indices 0..5."""
        if rows is None:
            return slice(0, 6) if self.dof >= 6 else slice(0, 3)
        if isinstance(rows, str):
            if rows not in TASK_ROWS:
                raise ValueError(f'rows: expected one of {", ".join(map(repr, TASK_ROWS))} or a list of row '
                                 f'indices 0..5 (0-2 linear, 3-5 angular), got {rows!r}')
            return TASK_ROWS[rows]
        try:
            idx = [operator.index(r) for r in rows]
        except TypeError:
            idx = None
        if not idx or any(not 0 <= i <= 5 for i in idx) or len(set(idx)) != len(idx):
            raise ValueError(f"rows: expected 'linear', 'angular', 'all' or a non-empty list of distinct row "
                             f'indices 0..5 (0-2 linear, 3-5 angular), got {rows!r}')
        return idx

    def singular_values(self, q: ArrayLike, link: Link = None, rows: Rows = None) -> np.ndarray:
        """Singular values (descending) of the Jacobian of ``link``'s origin (default: tool),
        restricted to ``rows`` (default: all 6 rows for n ≥ 6 joints, else the linear rows;
        ``'linear'``, ``'angular'``, ``'all'`` or a list of row indices 0..5); (N, k) for (N, n)."""
        rows = self._task_rows(rows)
        J = self.jacobian(q, link)[..., rows, :]
        return np.linalg.svd(J, compute_uv=False)

    def manipulability(self, q: ArrayLike, link: Link = None, rows: Rows = None) -> float | np.ndarray:
        """Yoshikawa's measure: the product of the singular values of the selected Jacobian
        rows (sqrt(det(J Jᵀ)) for as many rows as joints or fewer). Zero at a singularity.
        (N,) for (N, n) samples."""
        w = np.prod(self.singular_values(q, link, rows), axis=-1)
        return float(w) if w.ndim == 0 else w

    def is_singular(self, q: ArrayLike, link: Link = None, rows: Rows = None,
                    tol: float = SINGULAR_TOLERANCE) -> bool | np.ndarray:
        """True when the selected Jacobian loses rank: its smallest singular value (of
        min(rows, n)) is below ``tol`` (m/rad or rad/rad; default 1e-6). (N,) for (N, n)."""
        rows = self._task_rows(rows)
        J = self.jacobian(q, link)[..., rows, :]
        sv = np.linalg.svd(J, compute_uv=False)
        k = min(J.shape[-2:])
        out = sv[..., k - 1] < tol if sv.shape[-1] >= k else np.ones(sv.shape[:-1], bool)
        return bool(out) if out.ndim == 0 else out

    def static_torques(self, q: ArrayLike, wrench: ArrayLike, link: Link = None) -> np.ndarray:
        """τ = Jᵀ W: the joint torques with which the tool exerts the wrench W = [f; m] on its
        environment (base-frame axes, moment about the origin of ``link``'s frame, default the
        tool). Gravity is not included: add :meth:`gravity_torque` for that. For (N, n) samples
        W is (6,) or (N, 6) and the result (N, n)."""
        try:
            W = np.asarray(wrench, dtype=float)
        except (TypeError, ValueError):
            W = np.full(1, np.nan)
        if W.shape[-1:] != (6,) or W.ndim > 2 or not np.isfinite(W).all():
            raise ValueError(f'wrench: expected 6 finite numbers [fx, fy, fz, mx, my, mz] '
                             f'(N, N m, base axes), got {wrench!r}')
        J = self.jacobian(q, link)
        if J.ndim == 2:
            if W.ndim != 1:
                raise ValueError(f'wrench: expected shape (6,) for one sample, got {W.shape}')
            return J.T @ W
        if W.ndim == 2 and W.shape[0] != J.shape[0]:
            raise ValueError(f'wrench: expected shape (6,) or ({J.shape[0]}, 6), got {W.shape}')
        return np.einsum('kji,kj->ki', J, np.broadcast_to(W, (J.shape[0], 6)))

    # --- the lecture's route ------------------------------------------------------------------

    def newton_euler(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike,
                     tool_wrench: ArrayLike | None = None) -> JointLoads:
        """The lecture's recursive Newton–Euler algorithm in link frames (outward ω, ω̇, v̇ of
        each link frame and COM; inward f_i, n_i, the force and moment link i−1 exerts on link i),
        τ_i = n_iᵀ z_i (revolute) or f_iᵀ z_i (prismatic): see
        :func:`robot_dynamics.model.newton_euler.newton_euler`. Returns a ``JointLoads``;
        ``actuator_tau`` equals :meth:`inverse_dynamics` (+ Jᵀ W with a ``tool_wrench`` W)."""
        from robot_dynamics.model.newton_euler import newton_euler
        return newton_euler(self, q, qd, qdd, tool_wrench=tool_wrench)

    @property
    def textbook(self) -> TextbookDynamics:
        """The Euler–Lagrange terms computed the lecture's way (Jacobians of each COM,
        Christoffel symbols, ∂P/∂q), independent of Pinocchio's algorithms: see
        :class:`robot_dynamics.model.lagrange.TextbookDynamics`."""
        if self._textbook is None:
            from robot_dynamics.model.lagrange import TextbookDynamics
            self._textbook = TextbookDynamics.from_model(self)
        return self._textbook
