r"""The Euler–Lagrange terms the way the lecture notes compute them, in plain NumPy.

Independent of Pinocchio's algorithms (it reads only the model's geometry and inertias):

* forward kinematics by chaining the link transforms (for DH models straight from the table);
* the Jacobian of each centre of mass: column j is z_j × (p_ci − o_j) for a revolute joint and
  z_j for a prismatic one, J_ω column z_j (revolute) or 0 (prismatic);
* D(q) = Σ_i m_i J_vciᵀ J_vci + J_ωiᵀ R_i I_i R_iᵀ J_ωi (+ armature on the diagonal);
* the Christoffel symbols c_ijk = ½(∂D_kj/∂q_i + ∂D_ki/∂q_j − ∂D_ij/∂q_k), C_kj = Σ_i c_ijk q̇_i;
* P(q) = −Σ_i m_i gravityᵀ p_ci and g_k = ∂P/∂q_k.

The derivatives ∂D/∂q and ∂P/∂q are taken by complex-step differentiation
(f'(x) = Im f(x + ih)/h with h = 1e-30), which has no cancellation error: the results agree with
the analytic derivatives to machine precision. The code therefore works on complex arrays.
No rclpy here.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robot_dynamics.model import dh as dhmod

STEP = 1e-30


@dataclass(frozen=True)
class ChainLink:
    """One joint + link of a serial chain, in the form the lecture's formulas need."""

    joint_placement: np.ndarray   # (4, 4) pose of the joint frame in the previous link frame
    axis: np.ndarray              # (3,) unit joint axis, in the joint frame
    revolute: bool
    link_offset: np.ndarray       # (4, 4) pose of the link frame in the (moving) joint frame
    mass: float
    com: np.ndarray               # (3,) in the link frame
    inertia: np.ndarray           # (3, 3) about the COM, link-frame axes
    armature: float = 0.0
    damping: float = 0.0
    friction: float = 0.0


def _axis_motion(axis, revolute, q):
    """Homogeneous transform of a joint's motion by q about/along a unit axis (Rodrigues)."""
    T = np.eye(4, dtype=np.result_type(q, float))
    if revolute:
        k = axis
        K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]], dtype=float)
        T[:3, :3] = np.eye(3) + np.sin(q) * K + (1 - np.cos(q)) * (K @ K)
    else:
        T[:3, 3] = axis * q
    return T


class TextbookDynamics:
    """D, C, g, τ, energies and COM Jacobians of a serial chain, by the lecture's route."""

    def __init__(self, links, gravity):
        self.links = tuple(links)
        self.gravity = np.asarray(gravity, dtype=float)
        self.dof = len(self.links)

    @classmethod
    def from_model(cls, model) -> 'TextbookDynamics':
        """From a :class:`RobotModel`: straight from its DH table when it has one, else from
        the Pinocchio model's joint placements and body inertias (URDF)."""
        if model.dh is not None:
            return cls.from_dh(model.dh, gravity=model.gravity)
        return cls.from_pinocchio(model.model)

    @classmethod
    def from_dh(cls, dh, gravity=None) -> 'TextbookDynamics':
        z = np.array([0.0, 0.0, 1.0])
        links = [ChainLink(
            joint_placement=dhmod.joint_placement(lk, dh.convention), axis=z,
            revolute=lk.joint == 'revolute', link_offset=dhmod.link_offset(lk, dh.convention),
            mass=lk.mass, com=np.asarray(lk.com, float), inertia=np.asarray(lk.inertia, float),
            armature=lk.armature, damping=lk.damping, friction=lk.friction) for lk in dh.links]
        return cls(links, dh.gravity if gravity is None else gravity)

    @classmethod
    def from_pinocchio(cls, pm) -> 'TextbookDynamics':
        links = []
        for j in range(1, pm.njoints):
            short = pm.joints[j].shortname()
            if short.startswith('JointModelRevoluteUnaligned') or short.startswith('JointModelPrismaticUnaligned'):
                axis = np.array(pm.joints[j].extract().axis, dtype=float)
            elif short[-1] in 'XYZ' and short[-2] in 'RP':
                axis = np.eye(3)['XYZ'.index(short[-1])]
            else:
                raise ValueError(f'joint {pm.names[j]!r} ({short}) is not a revolute or prismatic joint')
            revolute = 'Revolute' in short or short[-2] == 'R'
            I = pm.inertias[j]
            idx = pm.joints[j].idx_v
            links.append(ChainLink(
                joint_placement=pm.jointPlacements[j].homogeneous, axis=axis, revolute=revolute,
                link_offset=np.eye(4), mass=float(I.mass), com=np.array(I.lever),
                inertia=np.array(I.inertia), armature=float(pm.armature[idx]),
                damping=float(pm.damping[idx]), friction=float(pm.friction[idx])))
        return cls(links, np.array(pm.gravity.linear))

    # --- kinematics (complex-capable) -----------------------------------------------------

    def _check(self, x, name):
        a = np.asarray(x)
        if a.shape != (self.dof,) or not np.isfinite(a).all():
            raise ValueError(f'{name}: expected {self.dof} finite numbers, got {x!r}')
        return a

    def link_frames(self, q):
        """[(T_i, z_i, o_i)]: pose of link frame i, and axis and origin of joint i (base frame)."""
        T = np.eye(4, dtype=np.result_type(np.asarray(q), float))
        out = []
        for lk, qi in zip(self.links, q):
            Tj = T @ lk.joint_placement
            z = Tj[:3, :3] @ lk.axis
            o = Tj[:3, 3]
            T = Tj @ _axis_motion(lk.axis, lk.revolute, qi) @ lk.link_offset
            out.append((T, z, o))
        return out

    def com_positions(self, q):
        """Base-frame position of each link's centre of mass."""
        return [T[:3, :3] @ lk.com + T[:3, 3] for (T, _, _), lk in zip(self.link_frames(q), self.links)]

    def com_jacobians(self, q):
        """[(J_vci, J_ωi)] (each 3 × n): v_ci = J_vci q̇ and ω_i = J_ωi q̇, base axes."""
        frames = self.link_frames(q)
        dtype = np.result_type(np.asarray(q), float)
        result = []
        for i, ((T, _, _), lk) in enumerate(zip(frames, self.links)):
            pc = T[:3, :3] @ lk.com + T[:3, 3]
            Jv = np.zeros((3, self.dof), dtype=dtype)
            Jw = np.zeros((3, self.dof), dtype=dtype)
            for j in range(i + 1):
                _, z, o = frames[j]
                if self.links[j].revolute:
                    Jv[:, j] = np.cross(z, pc - o)
                    Jw[:, j] = z
                else:
                    Jv[:, j] = z
            result.append((Jv, Jw))
        return result

    # --- the Euler–Lagrange terms -----------------------------------------------------------

    def _mass_matrix(self, q):
        frames = self.link_frames(q)
        D = np.diag([lk.armature for lk in self.links]).astype(np.result_type(np.asarray(q), float))
        for (Jv, Jw), (T, _, _), lk in zip(self.com_jacobians(q), frames, self.links):
            R = T[:3, :3]
            D = D + lk.mass * (Jv.T @ Jv) + Jw.T @ (R @ lk.inertia @ R.T) @ Jw
        return D

    def _potential(self, q):
        return -sum(lk.mass * (self.gravity @ pc) for lk, pc in zip(self.links, self.com_positions(q)))

    def mass_matrix(self, q) -> np.ndarray:
        """D(q) = Σ m_i J_vciᵀ J_vci + J_ωiᵀ R_i I_i R_iᵀ J_ωi, armature on the diagonal."""
        return self._mass_matrix(self._check(q, 'q').astype(float))

    def mass_matrix_derivatives(self, q) -> np.ndarray:
        """dD[k] = ∂D/∂q_k, shape (n, n, n), by complex step."""
        q = self._check(q, 'q').astype(float)
        out = np.empty((self.dof, self.dof, self.dof))
        for k in range(self.dof):
            qc = q.astype(complex)
            qc[k] += 1j * STEP
            out[k] = self._mass_matrix(qc).imag / STEP
        return out

    def christoffel(self, q) -> np.ndarray:
        """c[i, j, k] = ½(∂D_kj/∂q_i + ∂D_ki/∂q_j − ∂D_ij/∂q_k)."""
        dD = self.mass_matrix_derivatives(q)        # dD[m, a, b] = ∂D_ab/∂q_m
        # term1[i,j,k] = dD[i,k,j]; term2 = dD[j,k,i]; term3 = dD[k,i,j]
        return 0.5 * (np.einsum('ikj->ijk', dD) + np.einsum('jki->ijk', dD) - np.einsum('kij->ijk', dD))

    def coriolis_matrix(self, q, qd) -> np.ndarray:
        """C[k, j] = Σ_i c_ijk q̇_i."""
        qd = self._check(qd, 'qd').astype(float)
        return np.einsum('ijk,i->kj', self.christoffel(q), qd)

    def potential_energy(self, q) -> float:
        """P(q) = −Σ m_i gravityᵀ p_ci (J)."""
        return float(self._potential(self._check(q, 'q').astype(float)))

    def gravity_torque(self, q) -> np.ndarray:
        """g_k = ∂P/∂q_k, by complex step."""
        q = self._check(q, 'q').astype(float)
        g = np.empty(self.dof)
        for k in range(self.dof):
            qc = q.astype(complex)
            qc[k] += 1j * STEP
            g[k] = np.imag(self._potential(qc)) / STEP
        return g

    def kinetic_energy(self, q, qd) -> float:
        """K = ½ q̇ᵀ D q̇."""
        qd = self._check(qd, 'qd').astype(float)
        return 0.5 * float(qd @ self.mass_matrix(q) @ qd)

    def terms(self, q, qd, qdd) -> dict:
        """Each torque term per joint: ``inertial`` D q̈, ``coriolis`` C q̇, ``gravity`` g,
        ``friction`` damping q̇ + friction sign(q̇), and their sum ``total``."""
        q = self._check(q, 'q').astype(float)
        qd = self._check(qd, 'qd').astype(float)
        qdd = self._check(qdd, 'qdd').astype(float)
        damping = np.array([lk.damping for lk in self.links])
        friction = np.array([lk.friction for lk in self.links])
        out = {
            'inertial': self.mass_matrix(q) @ qdd,
            'coriolis': self.coriolis_matrix(q, qd) @ qd,
            'gravity': self.gravity_torque(q),
            'friction': damping * qd + friction * np.sign(qd),
        }
        out['total'] = out['inertial'] + out['coriolis'] + out['gravity'] + out['friction']
        return out

    def inverse_dynamics(self, q, qd, qdd) -> np.ndarray:
        """τ = D q̈ + C q̇ + g + damping q̇ + friction sign(q̇)."""
        return self.terms(q, qd, qdd)['total']
