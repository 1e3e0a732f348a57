r"""The rigid-body model: τ = D(q) q̈ + C(q, q̇) q̇ + g(q) (+ damping q̇ + friction sign(q̇)).

Every algorithm runs on Pinocchio's C++ core; this class owns one ``pin.Model`` and one
``pin.Data`` (scratch space, so a ``RobotModel`` is not thread-safe: give each thread its own,
see :meth:`RobotModel.copy`). Conventions (``doc/conventions.md``):

* joint vectors are in ``model.joint_names`` order, SI units (rad, m, N m, N);
* ``gravity`` is the gravitational acceleration in the base frame (``[0, 0, -9.81]`` for z up);
  ``gravity_torque(q)`` is the torque that holds the arm at rest, ``g = ∂P/∂q``;
* Jacobians are 6 × n geometric Jacobians in base-frame axes, **linear rows first**;
* a wrench ``W = [f; m]`` is what the tool exerts on its environment, in base-frame axes, the
  moment taken about the origin of the link frame; ``static_torques = Jᵀ W``.

No rclpy here.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from robot_dynamics.exceptions import UnknownLink

# module-level aliases: a global lookup is cheaper than two attribute lookups on the hot path
_rnea = pin.rnea
_isfinite = math.isfinite

# singularity test threshold (smallest singular value of the selected Jacobian rows)
SINGULAR_TOLERANCE = 1e-6


def skew(v) -> np.ndarray:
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

            def inverse_dynamics(q, qd, qdd):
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
            def inverse_dynamics(q, qd, qdd):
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
    def gravity(self, value):
        try:
            g = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            g = np.full(1, np.nan)
        if g.shape != (3,) or not np.isfinite(g).all():
            raise ValueError(f'gravity: expected 3 finite numbers (m/s^2, base frame), got {value!r}')
        self.model.gravity = pin.Motion(g, np.zeros(3))

    @property
    def frame_names(self) -> tuple:
        """Every frame a Jacobian or pose can be asked of (links, tool, URDF fixed frames)."""
        return tuple(self._frame_ids)

    def copy(self) -> 'RobotModel':
        """An independent model (own ``pin.Model`` and ``pin.Data``), e.g. for another thread."""
        return RobotModel(self.model.copy(), name=self.name, link_names=self.link_names,
                          tool_frame=self.tool_frame, limits=self.limits, source=self.source,
                          dh=self.dh, urdf_xml=self.urdf_xml)

    def scaled(self, mass_scale: float = 1.0, payload_mass: float = 0.0,
               payload_com=(0.0, 0.0, 0.0)) -> 'RobotModel':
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
                              f'got {x!r}')
        if a.shape != self._shape:
            return ValueError(f'{name}: expected shape ({self.dof},) in joint order '
                              f'{list(self.joint_names)}, got shape {a.shape}')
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
            raise self._bad(name, x)
        return a

    def _vecs(self, **named):
        """The slow path: convert and check every input, raising the first problem found."""
        return [self._vec(x, n) for n, x in named.items()]

    # The hot paths below call Pinocchio first and check afterwards: Pinocchio refuses wrong
    # sizes and types itself (then the slow path says what was expected), and a NaN or Inf in
    # any input propagates into the result, so one finiteness test of the result (or of q)
    # covers all inputs. That keeps the overhead of the checks well under a microsecond.

    def mass_matrix(self, q) -> np.ndarray:
        """D(q), (n, n), symmetric positive definite, armature included on the diagonal."""
        try:
            if q.ndim != 1 or not math.isfinite(sum(q.tolist())):
                raise ValueError
            return pin.crba(self.model, self.data, q)
        except Exception:
            q, = self._vecs(q=q)
            return pin.crba(self.model, self.data, q)

    def gravity_torque(self, q) -> np.ndarray:
        """g(q) = ∂P/∂q, (n,): the joint torque that holds the arm at rest at q."""
        try:
            if q.ndim != 1:
                raise ValueError
            g = pin.computeGeneralizedGravity(self.model, self.data, q)
        except Exception:
            q, = self._vecs(q=q)
            g = pin.computeGeneralizedGravity(self.model, self.data, q)
        if not math.isfinite(sum(g.tolist())):
            self._vecs(q=q)
        return g

    def nonlinear_effects(self, q, qd) -> np.ndarray:
        """C(q, q̇) q̇ + g(q), (n,) (no damping or friction)."""
        try:
            if q.ndim + qd.ndim != 2:
                raise ValueError
            h = pin.nonLinearEffects(self.model, self.data, q, qd)
        except Exception:
            q, qd = self._vecs(q=q, qd=qd)
            h = pin.nonLinearEffects(self.model, self.data, q, qd)
        if not math.isfinite(sum(h.tolist())):
            self._vecs(q=q, qd=qd)
        return h

    def coriolis_matrix(self, q, qd) -> np.ndarray:
        """C(q, q̇), (n, n), in the Christoffel form: C[k, j] = Σ_i c_ijk q̇_i with
        c_ijk = ½(∂D_kj/∂q_i + ∂D_ki/∂q_j − ∂D_ij/∂q_k), so Ḋ − 2C is skew-symmetric.

        Computed exactly as C = ½ ∂(C q̇)/∂q̇ = ½ ∂τ_RNEA(q, q̇, 0)/∂q̇ (C q̇ is quadratic in q̇
        and c_ijk is symmetric in i, j), from Pinocchio's analytical RNEA derivatives.
        """
        q, qd = self._vecs(q=q, qd=qd)
        _, dtau_dv, _ = pin.computeRNEADerivatives(self.model, self.data, q, qd, self._zeros)
        return 0.5 * dtau_dv

    def coriolis_torque(self, q, qd) -> np.ndarray:
        """C(q, q̇) q̇, (n,): the Coriolis and centrifugal torque."""
        return self.nonlinear_effects(q, qd) - self.gravity_torque(q)

    def joint_friction_torque(self, qd) -> np.ndarray:
        """damping · q̇ + friction · sign(q̇), (n,)."""
        qd = self._vec(qd, 'qd')
        return self._damping * qd + self._friction * np.sign(qd)

    def inverse_dynamics(self, q, qd, qdd) -> np.ndarray:
        """τ = D(q) q̈ + C(q, q̇) q̇ + g(q) + damping · q̇ + friction · sign(q̇) (RNEA), (n,):
        the torque the actuators must supply."""
        try:
            if q.ndim + qd.ndim + qdd.ndim != 3:
                raise ValueError
            tau = _rnea(self.model, self.data, q, qd, qdd)
            if self._has_damping:
                tau += self._damping * qd
        except Exception:
            q, qd, qdd = self._vecs(q=q, qd=qd, qdd=qdd)
            tau = pin.rnea(self.model, self.data, q, qd, qdd)
            if self._has_damping:
                tau += self._damping * qd
        if self._has_friction:
            tau += self._friction * np.sign(qd)
        if not _isfinite(sum(tau.tolist())):
            self._vecs(q=q, qd=qd, qdd=qdd)
            raise ValueError(f'inverse_dynamics: result is not finite ({tau.tolist()})')
        return tau

    def forward_dynamics(self, q, qd, tau) -> np.ndarray:
        """q̈ = D(q)⁻¹ (τ − C q̇ − g − damping q̇ − friction sign(q̇)) (ABA), (n,): the exact
        inverse of :meth:`inverse_dynamics`."""
        try:
            if q.ndim + qd.ndim + tau.ndim != 3:
                raise ValueError
            if self._has_damping:
                tau = tau - self._damping * qd
            if self._has_friction:
                tau = tau - self._friction * np.sign(qd)
            qdd = pin.aba(self.model, self.data, q, qd, tau)
        except Exception:
            q, qd, tau = self._vecs(q=q, qd=qd, tau=tau)
            if self._has_damping:
                tau = tau - self._damping * qd
            if self._has_friction:
                tau = tau - self._friction * np.sign(qd)
            qdd = pin.aba(self.model, self.data, q, qd, tau)
        if not math.isfinite(sum(qdd.tolist())):
            self._vecs(q=q, qd=qd, tau=tau)
            raise ValueError(f'forward_dynamics: result is not finite ({qdd.tolist()})')
        return qdd

    def kinetic_energy(self, q, qd) -> float:
        """K = ½ q̇ᵀ D(q) q̇ (J), armature included."""
        qd = self._vec(qd, 'qd')
        return 0.5 * float(qd @ self.mass_matrix(q) @ qd)

    def potential_energy(self, q) -> float:
        """P(q) = −Σ m_i gravityᵀ r_ci (J), zero with every COM at the base origin."""
        q = self._vec(q)
        return float(pin.computePotentialEnergy(self.model, self.data, q))

    def total_energy(self, q, qd) -> float:
        """K + P (J)."""
        return self.kinetic_energy(q, qd) + self.potential_energy(q)

    # --- kinematics -------------------------------------------------------------------------

    def frame_id(self, link=None) -> int:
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

    def forward_kinematics(self, q) -> dict:
        """Pose (4 × 4 homogeneous, base frame) of every link frame and of the tool frame,
        keyed by name, in chain order."""
        q = self._vec(q)
        pin.framesForwardKinematics(self.model, self.data, q)
        names = list(self.link_names) + [self.tool_frame]
        return {n: self.data.oMf[self._frame_ids[n]].homogeneous.copy() for n in names}

    def link_pose(self, q, link=None) -> np.ndarray:
        """Pose (4 × 4, base frame) of one link frame (default: the tool)."""
        fid = self.frame_id(link)
        q = self._vec(q)
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[fid].homogeneous.copy()

    def point_position(self, q, link=None, point=(0.0, 0.0, 0.0)) -> np.ndarray:
        """Base-frame position of a point fixed on a link, given in that link's frame."""
        T = self.link_pose(q, link)
        return T[:3, :3] @ self._point(point) + T[:3, 3]

    @staticmethod
    def _point(point):
        p = np.asarray(point, dtype=float)
        if p.shape != (3,) or not np.isfinite(p).all():
            raise ValueError(f'point: expected 3 finite coordinates (m, in the link frame), got {point!r}')
        return p

    def jacobian(self, q, link=None, point=None) -> np.ndarray:
        """Geometric Jacobian (6 × n) of a point fixed on a link, base-frame axes, linear rows
        first: [v; ω] = J q̇. ``point`` is in the link's frame (default: its origin); ``link``
        a name, a 1-based index or None for the tool. Columns of joints beyond the link are 0."""
        fid = self.frame_id(link)
        q = self._vec(q)
        # one call: forward kinematics, the frame's placement (data.oMf[fid]) and its Jacobian
        J = pin.computeFrameJacobian(self.model, self.data, q, fid,
                                     pin.LOCAL_WORLD_ALIGNED).reshape(6, self.dof)
        if point is not None:
            r = self.data.oMf[fid].rotation @ self._point(point)
            J[:3] -= skew(r) @ J[3:]
        return J

    def _task_rows(self, rows):
        if rows is None:
            return slice(0, 6) if self.dof >= 6 else slice(0, 3)
        return list(rows)

    def singular_values(self, q, link=None, rows=None) -> np.ndarray:
        """Singular values (descending) of the Jacobian of ``link``'s origin (default: tool),
        restricted to ``rows`` (default: all 6 rows for n ≥ 6 joints, else the linear rows)."""
        J = self.jacobian(q, link)[self._task_rows(rows)]
        return np.linalg.svd(J, compute_uv=False)

    def manipulability(self, q, link=None, rows=None) -> float:
        """Yoshikawa's measure: the product of the singular values of the selected Jacobian
        rows (sqrt(det(J Jᵀ)) for as many rows as joints or fewer). Zero at a singularity."""
        return float(np.prod(self.singular_values(q, link, rows)))

    def is_singular(self, q, link=None, rows=None, tol=SINGULAR_TOLERANCE) -> bool:
        """True when the selected Jacobian loses rank: its smallest singular value (of
        min(rows, n)) is below ``tol`` (m/rad or rad/rad; default 1e-6)."""
        J = self.jacobian(q, link)[self._task_rows(rows)]
        sv = np.linalg.svd(J, compute_uv=False)
        k = min(J.shape)
        return bool(len(sv) < k or sv[k - 1] < tol)

    def static_torques(self, q, wrench, link=None) -> np.ndarray:
        """τ = Jᵀ W: the joint torques with which the tool exerts the wrench W = [f; m] on its
        environment (base-frame axes, moment about the origin of ``link``'s frame, default the
        tool). Gravity is not included: add :meth:`gravity_torque` for that."""
        W = np.asarray(wrench, dtype=float)
        if W.shape != (6,) or not np.isfinite(W).all():
            raise ValueError(f'wrench: expected 6 finite numbers [fx, fy, fz, mx, my, mz] '
                             f'(N, N m, base axes), got {wrench!r}')
        return self.jacobian(q, link).T @ W

    # --- the lecture's route ------------------------------------------------------------------

    def newton_euler(self, q, qd, qdd, tool_wrench=None):
        """The lecture's recursive Newton–Euler algorithm in link frames (outward ω, ω̇, v̇ of
        each link frame and COM; inward f_i, n_i, the force and moment link i−1 exerts on link i),
        τ_i = n_iᵀ z_i (revolute) or f_iᵀ z_i (prismatic): see
        :func:`robot_dynamics.model.newton_euler.newton_euler`. Returns a ``JointLoads``;
        ``actuator_tau`` equals :meth:`inverse_dynamics` (+ Jᵀ W with a ``tool_wrench`` W)."""
        from robot_dynamics.model.newton_euler import newton_euler
        return newton_euler(self, q, qd, qdd, tool_wrench=tool_wrench)


    @property
    def textbook(self):
        """The Euler–Lagrange terms computed the lecture's way (Jacobians of each COM,
        Christoffel symbols, ∂P/∂q), independent of Pinocchio's algorithms: see
        :class:`robot_dynamics.model.lagrange.TextbookDynamics`."""
        if self._textbook is None:
            from robot_dynamics.model.lagrange import TextbookDynamics
            self._textbook = TextbookDynamics.from_model(self)
        return self._textbook
