r"""The recursive Newton–Euler algorithm as the lecture notes write it, with the joint loads.

Plain NumPy, independent of Pinocchio's algorithms (it reads only the chain's geometry and
inertias). Every vector of link i is expressed in **link frame i** (the DH frame i of a DH model,
where ``com`` and ``inertia`` live; the child link frame of a URDF joint). With R = ⁱ⁻¹R_i and
p = ⁱ⁻¹p_i the rotation and origin of frame i in frame i−1 at q_i, z the joint axis and s a point
on it (both in frame i−1), r_ci the COM of link i (frame i):

**Outward** (i = 1..n; ω_0 = ω̇_0 = 0, v̇_0 = −gravity so that gravity is included):

* revolute: ω_i = Rᵀ(ω_{i−1} + q̇_i z),  ω̇_i = Rᵀ(ω̇_{i−1} + q̈_i z + ω_{i−1} × q̇_i z),
  v̇_i = Rᵀ(v̇_s + ω̇'_i × (p − s) + ω'_i × (ω'_i × (p − s))), with v̇_s = v̇_{i−1} + ω̇_{i−1} × s
  + ω_{i−1} × (ω_{i−1} × s) the acceleration of the axis point s and ω'_i = Rω_i, ω̇'_i = Rω̇_i.
  (Modified DH / URDF: p = s and this is Craig's v̇_i = Rᵀ(ω̇_{i−1} × p + ω_{i−1} × (ω_{i−1} × p)
  + v̇_{i−1}); standard DH: it equals Spong's v̇_i = Rᵀv̇_{i−1} + ω̇_i × r + ω_i × (ω_i × r).)
* prismatic: ω_i = Rᵀω_{i−1},  ω̇_i = Rᵀω̇_{i−1},
  v̇_i = Rᵀ(ω̇_{i−1} × p + ω_{i−1} × (ω_{i−1} × p) + v̇_{i−1} + 2 ω_{i−1} × q̇_i z + q̈_i z).
* COM: v̇_ci = v̇_i + ω̇_i × r_ci + ω_i × (ω_i × r_ci);  F_i = m_i v̇_ci,
  N_i = I_i ω̇_i + ω_i × I_i ω_i (I_i about the COM, frame-i axes).

**Inward** (i = n..1; f_{n+1}, n_{n+1} from the tool wrench, zero without one):

* f_i = R_{i+1} f_{i+1} + F_i,
* n̂_i = N_i + r_ci × F_i + R_{i+1} n̂_{i+1} + p_{i+1} × R_{i+1} f_{i+1}   (moments about o_i),
* f_i, n_i are the force and moment that link i−1 exerts on link i, in frame i; ``moment`` n_i
  is taken about the point of joint i's axis the lecture uses: o_{i−1} for standard DH (Spong),
  o_i for modified DH (Craig) and URDF (the two coincide for modified/URDF: n_i = n̂_i; standard:
  n_i = n̂_i − r_J × f_i with r_J the position of o_{i−1} in frame i).
* τ_i = n_iᵀ ẑ_i (revolute) or f_iᵀ ẑ_i (prismatic), ẑ_i the joint axis in frame i
  (z_{i−1} for standard DH, z_i for modified DH).

τ is the rigid-body torque transmitted to the link; the actuator torque (what
``RobotModel.inverse_dynamics`` returns) adds armature q̈ + damping q̇ + friction sign(q̇).
SI units: rad, m, N, N m. No rclpy here.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robot_dynamics.model import dh as dhmod
from robot_dynamics.model.lagrange import _axis_motion  # the joint's own motion (Rodrigues)


@dataclass(frozen=True)
class ChainFrame:
    """Link i of the chain in the form the recursion needs (link-frame quantities)."""

    joint_placement: np.ndarray    # (4, 4) joint frame in link frame i−1 (the axis point s is its origin)
    axis: np.ndarray               # (3,) unit axis in the joint frame
    revolute: bool
    link_offset: np.ndarray        # (4, 4) link frame i in the (moving) joint frame
    mass: float
    com: np.ndarray                # (3,) r_ci, frame i
    inertia: np.ndarray            # (3, 3) about the COM, frame-i axes
    armature: float
    damping: float
    friction: float
    moment_at_previous_origin: bool   # True: n_i about o_{i−1} (standard DH), else about o_i


@dataclass(frozen=True)
class JointLoads:
    """The Newton–Euler quantities per link (row i = link i+1), each in link frame i.

    ``force``/``moment``: f_i, n_i that link i−1 exerts on link i (``moment`` about
    ``moment_point``, a point of joint i's axis, frame-i coordinates); ``moment_about_origin``:
    n̂_i about o_i. ``tau``: n_iᵀẑ_i or f_iᵀẑ_i (rigid body); ``actuator_tau`` adds armature q̈,
    damping q̇ and friction sign(q̇) (= ``RobotModel.inverse_dynamics``)."""

    link_names: tuple
    joint_names: tuple
    revolute: np.ndarray            # (n,) bool
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    omega: np.ndarray               # (n, 3) rad/s
    omega_dot: np.ndarray           # (n, 3) rad/s^2
    accel: np.ndarray               # (n, 3) m/s^2, origin of frame i (gravity included)
    com_accel: np.ndarray           # (n, 3) m/s^2, COM of link i (gravity included)
    inertial_force: np.ndarray      # (n, 3) F_i = m v̇_ci
    inertial_moment: np.ndarray     # (n, 3) N_i
    force: np.ndarray               # (n, 3) f_i, N
    moment: np.ndarray              # (n, 3) n_i about moment_point, N m
    moment_about_origin: np.ndarray  # (n, 3) n̂_i about o_i, N m
    moment_point: np.ndarray        # (n, 3) m, frame i
    axis: np.ndarray                # (n, 3) joint axis ẑ_i in frame i
    tau: np.ndarray                 # (n,) N m or N
    actuator_tau: np.ndarray        # (n,)
    convention: str                 # 'standard' | 'modified' | 'urdf'

    @property
    def dof(self) -> int:
        return len(self.tau)

    def per_link(self) -> list:
        """[{name, joint, f, n, tau, ...}] one dict per link, for printing or JSON."""
        keys = ('omega', 'omega_dot', 'accel', 'com_accel', 'force', 'moment', 'moment_point', 'axis')
        return [dict({'link': self.link_names[i], 'joint': self.joint_names[i],
                      'type': 'revolute' if self.revolute[i] else 'prismatic',
                      'tau': float(self.tau[i]), 'actuator_tau': float(self.actuator_tau[i])},
                     **{k: getattr(self, k)[i].tolist() for k in keys}) for i in range(self.dof)]


def chain_frames(model) -> tuple:
    """The chain of a :class:`RobotModel` in link frames: DH frames for a DH model, URDF link
    frames otherwise. Masses and inertias come from the Pinocchio model (so ``scaled`` copies
    are honoured), re-expressed in the link frame."""
    import pinocchio as pin

    from robot_dynamics.model.lagrange import TextbookDynamics

    pm = model.model
    joints = TextbookDynamics.from_pinocchio(pm).links     # axis, joint type, URDF placements
    frames = []
    for j, jl in enumerate(joints, start=1):
        if model.dh is not None:
            link = model.dh.links[j - 1]
            placement = dhmod.joint_placement(link, model.dh.convention)
            offset = dhmod.link_offset(link, model.dh.convention)
            previous_origin = model.dh.convention == 'standard'
        else:
            placement, offset, previous_origin = jl.joint_placement, np.eye(4), False
        body = pin.SE3(offset).actInv(pm.inertias[j])       # inertia in link frame i
        idx = pm.joints[j].idx_v
        frames.append(ChainFrame(
            joint_placement=np.asarray(placement, float), axis=np.asarray(jl.axis, float),
            revolute=bool(jl.revolute), link_offset=np.asarray(offset, float), mass=float(body.mass),
            com=np.array(body.lever), inertia=np.array(body.inertia),
            armature=float(pm.armature[idx]), damping=float(pm.damping[idx]),
            friction=float(pm.friction[idx]), moment_at_previous_origin=previous_origin))
    return tuple(frames)


def newton_euler(model, q, qd, qdd, tool_wrench=None) -> JointLoads:
    """Run the recursion (module docstring) on a :class:`RobotModel` at (q, q̇, q̈).

    Args:
        model: the robot (its ``gravity`` is used).
        q, qd, qdd: joint positions, velocities, accelerations, (n,) in joint order.
        tool_wrench: optional W = [f; m] (6,) that the last link exerts on its environment,
            base-frame axes, moment about the origin of the last link frame (the convention of
            ``static_torques``): then τ gains Jᵀ W.

    Returns:
        :class:`JointLoads`.
    """
    q, qd, qdd = model._vecs(q=q, qd=qd, qdd=qdd)
    chain = chain_frames(model)
    n = len(chain)
    gravity = model.gravity

    A = []            # pose of frame i in frame i−1
    for c, qi in zip(chain, q):
        A.append(c.joint_placement @ _axis_motion(c.axis, c.revolute, qi) @ c.link_offset)

    omega = np.zeros((n, 3))
    omega_dot = np.zeros((n, 3))
    accel = np.zeros((n, 3))
    com_accel = np.zeros((n, 3))
    F = np.zeros((n, 3))
    N = np.zeros((n, 3))
    axis = np.zeros((n, 3))
    w, wd, vd = np.zeros(3), np.zeros(3), -np.asarray(gravity, float)   # frame 0
    for i, c in enumerate(chain):
        R, p = A[i][:3, :3], A[i][:3, 3]
        z = c.joint_placement[:3, :3] @ c.axis             # joint axis in frame i−1
        s = c.joint_placement[:3, 3]                         # a point on it, fixed in link i−1
        if c.revolute:
            w_new = w + qd[i] * z
            wd_new = wd + qdd[i] * z + np.cross(w, qd[i] * z)
            vd_s = vd + np.cross(wd, s) + np.cross(w, np.cross(w, s))
            r = p - s
            vd_new = vd_s + np.cross(wd_new, r) + np.cross(w_new, np.cross(w_new, r))
        else:
            w_new, wd_new = w, wd
            vd_new = (vd + np.cross(wd, p) + np.cross(w, np.cross(w, p))
                      + 2.0 * np.cross(w, qd[i] * z) + qdd[i] * z)
        w, wd, vd = R.T @ w_new, R.T @ wd_new, R.T @ vd_new
        omega[i], omega_dot[i], accel[i], axis[i] = w, wd, vd, R.T @ z
        com_accel[i] = vd + np.cross(wd, c.com) + np.cross(w, np.cross(w, c.com))
        F[i] = c.mass * com_accel[i]
        N[i] = c.inertia @ wd + np.cross(w, c.inertia @ w)

    force = np.zeros((n, 3))
    moment_o = np.zeros((n, 3))
    f_next, n_next = np.zeros(3), np.zeros(3)
    R_next, p_next = np.eye(3), np.zeros(3)
    if tool_wrench is not None:
        W = np.asarray(tool_wrench, dtype=float)
        if W.shape != (6,) or not np.isfinite(W).all():
            raise ValueError(f'tool_wrench: expected 6 finite numbers [fx, fy, fz, mx, my, mz] '
                             f'(N, N m, base axes), got {tool_wrench!r}')
        T0n = np.eye(4)
        for Ai in A:
            T0n = T0n @ Ai
        f_next, n_next = T0n[:3, :3].T @ W[:3], T0n[:3, :3].T @ W[3:]
    for i in range(n - 1, -1, -1):
        c = chain[i]
        Rf = R_next @ f_next
        force[i] = Rf + F[i]
        moment_o[i] = N[i] + np.cross(c.com, F[i]) + R_next @ n_next + np.cross(p_next, Rf)
        f_next, n_next = force[i], moment_o[i]
        R_next, p_next = A[i][:3, :3], A[i][:3, 3]

    point = np.zeros((n, 3))
    for i, c in enumerate(chain):
        if c.moment_at_previous_origin:
            point[i] = -A[i][:3, :3].T @ A[i][:3, 3]        # o_{i−1} in frame i
    moment = moment_o - np.cross(point, force)
    revolute = np.array([c.revolute for c in chain])
    tau = np.where(revolute, np.einsum('ij,ij->i', moment, axis), np.einsum('ij,ij->i', force, axis))
    armature = np.array([c.armature for c in chain])
    damping = np.array([c.damping for c in chain])
    friction = np.array([c.friction for c in chain])
    actuator = tau + armature * qdd + damping * qd + friction * np.sign(qd)
    convention = model.dh.convention if model.dh is not None else 'urdf'
    return JointLoads(
        link_names=tuple(model.link_names), joint_names=tuple(model.joint_names), revolute=revolute,
        q=q.copy(), qd=qd.copy(), qdd=qdd.copy(), omega=omega, omega_dot=omega_dot, accel=accel,
        com_accel=com_accel, inertial_force=F, inertial_moment=N, force=force, moment=moment,
        moment_about_origin=moment_o, moment_point=point, axis=axis, tau=tau, actuator_tau=actuator,
        convention=convention)


# --- printing ------------------------------------------------------------------------------

_POINT = {'standard': 'about o_(i-1), the origin of DH frame i-1 on joint i\'s axis (Spong)',
          'modified': 'about o_i, the origin of DH frame i on joint i\'s axis (Craig)',
          'urdf': 'about the origin of the link frame (on the joint axis)'}


# printed values below this fraction of the largest load are rounding noise: shown as 0
NOISE = 1e-12


def _vec(v, width):
    return ' '.join(f'{x:{width}.4g}' for x in v)


def format_joint_loads(loads: JointLoads, title: str | None = None) -> str:
    """A text report of the joint reaction loads (for ``robot-dynamics terms --loads``).

    Per link: f_i and n_i (frame i), their magnitudes, and what a bearing of joint i carries:
    the axial force f·ẑ, the radial force |f − (f·ẑ)ẑ|, the torque about the axis n·ẑ and the
    bending (tilting) moment |n − (n·ẑ)ẑ|; then τ (rigid body) and the actuator torque. Values
    below 1e-12 of the largest load are printed as 0 (rounding noise).
    """
    w = 9
    scale = max(1.0, float(np.max(np.abs(loads.force))), float(np.max(np.abs(loads.moment))))

    def clean(x):
        x = np.asarray(x, dtype=float)
        return np.where(np.abs(x) <= NOISE * scale, 0.0, x)

    lines = []
    if title:
        lines.append(title)
    lines += [
        'joint loads (Newton-Euler): f_i, n_i = force and moment that link i-1 exerts on link i,',
        f'in link frame i; n_i {_POINT[loads.convention]}.',
        f'q = {np.array2string(loads.q, precision=4)}, qd = {np.array2string(loads.qd, precision=4)}, '
        f'qdd = {np.array2string(loads.qdd, precision=4)}',
        '',
    ]
    name_w = max(4, *(len(n) for n in loads.link_names))
    head = (f'{"link".ljust(name_w)}  {"f_x":>{w}} {"f_y":>{w}} {"f_z":>{w}} {"|f| N":>{w}}   '
            f'{"n_x":>{w}} {"n_y":>{w}} {"n_z":>{w}} {"|n| N m":>{w}}')
    lines += [head, '-' * len(head)]
    for i, name in enumerate(loads.link_names):
        f, m = clean(loads.force[i]), clean(loads.moment[i])
        lines.append(f'{name.ljust(name_w)}  {_vec(f, w)} {np.linalg.norm(f):{w}.4g}   '
                     f'{_vec(m, w)} {np.linalg.norm(m):{w}.4g}')
    lines += ['']
    head2 = (f'{"joint".ljust(name_w)}  {"type":>9} {"axial N":>{w}} {"radial N":>{w}} '
             f'{"axis N m":>{w}} {"bend N m":>{w}} {"tau":>{w}} {"actuator":>{w}}')
    lines += [head2, '-' * len(head2)]
    for i, joint in enumerate(loads.joint_names):
        z, f, m = loads.axis[i], loads.force[i], loads.moment[i]
        fa, ma = float(f @ z), float(m @ z)
        fr, mb = np.linalg.norm(f - fa * z), np.linalg.norm(m - ma * z)
        fa, fr, ma, mb, tau, act = clean([fa, fr, ma, mb, loads.tau[i], loads.actuator_tau[i]])
        kind = 'revolute' if loads.revolute[i] else 'prismatic'
        lines.append(f'{joint.ljust(name_w)}  {kind:>9} {fa:{w}.4g} {fr:{w}.4g} {ma:{w}.4g} {mb:{w}.4g} '
                     f'{tau:{w}.4g} {act:{w}.4g}')
    lines += ['',
              'axial/radial: force along/across the joint axis; axis: moment about it (= tau for a '
              'revolute joint);',
              'bend: moment across the axis (what tilts the bearing). tau: n.z (revolute) or f.z '
              '(prismatic), rigid body;',
              'actuator = tau + armature qdd + damping qd + friction sign(qd) (N m or N).']
    return '\n'.join(lines) + '\n'
