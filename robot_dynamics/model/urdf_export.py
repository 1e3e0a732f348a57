r"""A DH model as URDF text, with the same dynamics when loaded back.

Frames. Every DH link ``name`` becomes a URDF link ``name`` whose frame **is DH frame i**, so its
``<inertial>`` is the DH data unchanged: ``origin xyz = com``, ``rpy = 0``, the tensor about the
COM in frame-i axes (the DH schema already uses URDF's signs, ixy = −∫xy dm). A URDF joint moves
its child link about (along) an axis through the child's origin, written in the child's frame:

* ``A_i(q) = P_i · M(q) · L_i`` with ``P_i`` = :func:`~robot_dynamics.model.dh.joint_placement`,
  ``M`` = Rz(q) or Tz(q), ``L_i`` = :func:`~robot_dynamics.model.dh.link_offset`
  (standard: Tx(a) Rx(α); modified: identity). Since ``L⁻¹ M(q) L`` is the same motion about
  (along) the axis ``u = R_Lᵀ z``, ``A_i = (P_i L_i) · M_u(q)``: joint origin ``P_i L_i``,
  axis ``u`` = (0, sin α, cos α) for standard DH, (0, 0, 1) for modified DH.
* That needs the axis to pass through the child's origin, which fails for a **revolute** joint of
  a standard-DH row with ``a ≠ 0`` (frame i is a away from the joint axis). Then the joint moves
  an auxiliary massless link ``<name>_axis`` (the joint frame P_i · Rz(q), axis z) and a fixed
  joint ``<name>_offset`` (origin L_i) carries the link ``name`` at DH frame i.
* A fixed link ``tool`` (joint ``tool_joint``) sits at the DH model's tool pose in the last link
  frame; the root link is ``base`` (the DH base frame).

What URDF cannot hold, and where it goes instead:

* **armature** (reflected rotor inertia, on the diagonal of D) has no URDF field, and **gravity**
  is a property of the world, not of a URDF. Both (and which URDF link is DH link i) are written
  in the extension element ``<robot_dynamics>``, which other URDF parsers ignore and
  :func:`robot_dynamics.load_model` reads: loaded back with robot_dynamics the model is the same,
  armature and gravity included. Another tool (RViz, Pinocchio alone, a simulator) sees D(q)
  without ``diag(armature)`` and its own gravity (values also in the header comment).
* Limits: the DH model's limits where it has them. A revolute joint without position limits is
  written ``continuous``; a prismatic one gets ``±1e10``. URDF requires ``effort`` and
  ``velocity`` in every ``<limit>``, and other tools (Pinocchio, ros2_control, MoveIt) read a 0
  there as a real zero limit; so a limit the DH model does not give is written as
  ``1e10`` (``UNBOUNDED``, i.e. none), marked with an XML comment on the joint, and
  ``load_model`` reads any ``|limit| >= 1e9`` back as "not given". Give real limits in the DH
  file (``limits: {velocity: .., effort: ..}``) for a URDF other tools can enforce.

Visual geometry (``<visual>``, no ``<collision>``), so that RViz shows the arm: a cylinder
along every DH ``a`` and ``d`` offset and a sphere at every joint, drawn in the link that holds
them (standard DH: row i's ``d`` along z_{i-1} in link i-1, its ``a`` along x_i in link i;
modified DH: row i's ``a`` along x_{i-1} in link i-1, its ``d`` along z_i in link i). The
sliding length of a prismatic joint is drawn at q = 0.

Damping and Coulomb friction go to ``<dynamics damping= friction=>``, which Pinocchio reads.
Numbers are written with 17 significant digits, so a round trip is exact to ~1e-16.
No rclpy here.
"""
from __future__ import annotations

import math
from xml.sax.saxutils import escape, quoteattr

import numpy as np

from robot_dynamics.exceptions import ModelLoadError
from robot_dynamics.model import dh as dhmod

BIG_LIMIT = 1e10          # |limit| >= 1e9 is read back by load_model as "no limit"
UNBOUNDED = BIG_LIMIT     # written for an effort/velocity limit the DH model does not give
VISUAL_RGBA = '0.6 0.65 0.7 1'
DEFAULT_URDF_GRAVITY = (0.0, 0.0, -9.81)


def _num(x: float) -> str:
    """Shortest repr that round-trips, with -0.0 and tiny round-off written as 0."""
    x = float(x)
    if abs(x) < 1e-300:
        return '0'
    return repr(x)


def _vec(v) -> str:
    return ' '.join(_num(x) for x in v)


def rotation_to_rpy(R) -> np.ndarray:
    """URDF roll-pitch-yaw (R = Rz(yaw) Ry(pitch) Rx(roll)) of a rotation matrix; at pitch = ±π/2
    (gimbal lock) yaw is set to 0 and roll takes the whole rotation about the vertical."""
    R = np.asarray(R, dtype=float)
    sp = -R[2, 0]
    cp = math.hypot(R[0, 0], R[1, 0])
    pitch = math.atan2(sp, cp)
    if cp > 1e-12:
        roll = math.atan2(R[2, 1], R[2, 2])
        yaw = math.atan2(R[1, 0], R[0, 0])
    else:                         # gimbal lock: R = Ry(±π/2) Rx(roll - ±yaw); choose yaw = 0
        yaw = 0.0
        roll = math.atan2(-R[1, 2], R[1, 1])
    return np.array([roll, pitch, yaw])


def _origin(T) -> str:
    return f'<origin xyz="{_vec(T[:3, 3])}" rpy="{_vec(rotation_to_rpy(T[:3, :3]))}"/>'


def _unique(name: str, taken: set) -> str:
    candidate, k = name, 1
    while candidate in taken:
        candidate = f'{name}_{k}'
        k += 1
    taken.add(candidate)
    return candidate


def _limit(link: dhmod.DHLink, continuous: bool) -> tuple[str, list]:
    """The ``<limit>`` element, and the names of the effort/velocity limits written as UNBOUNDED."""
    missing = [k for k in ('effort', 'velocity') if not math.isfinite(getattr(link, k))]
    effort = link.effort if math.isfinite(link.effort) else UNBOUNDED
    velocity = link.velocity if math.isfinite(link.velocity) else UNBOUNDED
    attrs = f'effort="{_num(effort)}" velocity="{_num(velocity)}"'
    if not continuous:
        lower = link.lower if math.isfinite(link.lower) else -BIG_LIMIT
        upper = link.upper if math.isfinite(link.upper) else BIG_LIMIT
        attrs = f'lower="{_num(lower)}" upper="{_num(upper)}" ' + attrs
    return f'<limit {attrs}/>', missing


def _segment(p0, p1, radius) -> list:
    """A ``<visual>`` cylinder from p0 to p1 (link-frame coordinates), or nothing if too short."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    length = float(np.linalg.norm(p1 - p0))
    if length < 1e-9:
        return []
    z = (p1 - p0) / length
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    R = np.column_stack([x, np.cross(z, x), z])
    return ['    <visual>',
            f'      <origin xyz="{_vec((p0 + p1) / 2)}" rpy="{_vec(rotation_to_rpy(R))}"/>',
            f'      <geometry><cylinder radius="{_num(radius)}" length="{_num(length)}"/></geometry>',
            '      <material name="robot_dynamics_grey"/>',
            '    </visual>']


def _sphere(p, radius) -> list:
    return ['    <visual>',
            f'      <origin xyz="{_vec(p)}" rpy="0 0 0"/>',
            f'      <geometry><sphere radius="{_num(radius)}"/></geometry>',
            '      <material name="robot_dynamics_grey"/>',
            '    </visual>']


def _visuals(dh: dhmod.DHModel) -> dict:
    """{URDF link name: [visual lines]}: cylinders along a and d, spheres at the joints (see the
    module docstring for which link holds which)."""
    links = dh.links
    size = sum(abs(lk.a) + abs(lk.d) for lk in links) or 1.0
    r = round(min(max(0.03 * size, 0.005), 0.05), 4)
    holders = ['base'] + [lk.name for lk in links]
    out = {name: [] for name in holders}
    for i, lk in enumerate(links):
        parent, own = holders[i], holders[i + 1]
        if dh.convention == 'standard':
            # frame i = frame i-1 · Rz(θ) Tz(d) Tx(a) Rx(α): joint i on z_{i-1} at O_{i-1}
            out[parent] += _sphere([0.0, 0.0, 0.0], 1.5 * r) + _segment([0, 0, 0], [0, 0, lk.d], r)
            out[own] += _segment([-lk.a, 0.0, 0.0], [0.0, 0.0, 0.0], r)
        else:
            # frame i = frame i-1 · Rx(α) Tx(a) Rz(θ) Tz(d): joint i on z_i at O_i
            out[parent] += _segment([0, 0, 0], [lk.a, 0, 0], r)
            out[own] += _segment([0.0, 0.0, -lk.d], [0.0, 0.0, 0.0], r) + _sphere([0.0, 0.0, 0.0], 1.5 * r)
    return out

def _inertial(link: dhmod.DHLink) -> list:
    I = np.asarray(link.inertia, dtype=float)
    return [
        '    <inertial>',
        f'      <origin xyz="{_vec(link.com)}" rpy="0 0 0"/>',
        f'      <mass value="{_num(link.mass)}"/>',
        f'      <inertia ixx="{_num(I[0, 0])}" iyy="{_num(I[1, 1])}" izz="{_num(I[2, 2])}" '
        f'ixy="{_num(I[0, 1])}" ixz="{_num(I[0, 2])}" iyz="{_num(I[1, 2])}"/>',
        '    </inertial>']


def _link(name, visual_lines) -> list:
    if not visual_lines:
        return [f'  <link name={quoteattr(name)}/>']
    return [f'  <link name={quoteattr(name)}>', *visual_lines, '  </link>']


def dh_to_urdf(dh: dhmod.DHModel) -> str:
    """URDF XML of a :class:`~robot_dynamics.model.dh.DHModel` (see the module docstring for
    the frames and for what URDF cannot hold: armature and gravity)."""
    if not isinstance(dh, dhmod.DHModel):
        raise TypeError(f'dh_to_urdf expects a DHModel, got {type(dh).__name__}')
    link_names = {'base', *(lk.name for lk in dh.links)}
    joint_names = {lk.joint_name for lk in dh.links}
    if len(link_names) != len(dh.links) + 1:
        raise ModelLoadError("a DH link may not be called 'base' (the URDF root link)",
                             source=dh.source, field='name')
    taken_links, taken_joints = set(link_names), set(joint_names)
    # Pinocchio puts links and joints into one frame namespace: keep the new names apart from both
    taken = taken_links | taken_joints

    armature = [lk.armature for lk in dh.links]
    gravity = np.asarray(dh.gravity, dtype=float)
    out = [
        '<?xml version="1.0"?>',
        f'<!-- Generated by robot_dynamics (robot-dynamics export-urdf) from the DH model '
        f'{escape(str(dh.source))}',
        f'     ({dh.convention} DH). Every link named in the DH table has its URDF frame at DH '
        'frame i;',
        '     links named *_axis are massless joint frames (revolute rows with a != 0).',
        f'     gravity (m/s^2, base frame): [{", ".join(_num(g) for g in gravity)}]: URDF has no '
        'gravity;',
        '       robot_dynamics reads it from the <robot_dynamics> element below; other tools do not.',
        f'     armature (kg m^2, per joint): [{", ".join(_num(a) for a in armature)}]: URDF has no '
        'armature',
        '       field: robot_dynamics reads it from <robot_dynamics>; other tools see D(q) without '
        'diag(armature).',
        '-->',
        f'<robot name={quoteattr(dh.name)}>',
        '  <!-- robot_dynamics extension (ignored by URDF parsers): what URDF cannot hold -->',
        f'  <robot_dynamics convention="{dh.convention}" gravity="{_vec(gravity)}">',
    ]
    out += [f'    <joint name={quoteattr(lk.joint_name)} link={quoteattr(lk.name)} '
            f'armature="{_num(lk.armature)}"/>' for lk in dh.links]
    visuals = _visuals(dh)
    out += ['  </robot_dynamics>',
            f'  <material name="robot_dynamics_grey"><color rgba="{VISUAL_RGBA}"/></material>',
            *_link('base', visuals['base'])]

    parent = 'base'
    for lk in dh.links:
        P = dhmod.joint_placement(lk, dh.convention)
        L = dhmod.link_offset(lk, dh.convention)
        revolute = lk.joint == 'revolute'
        continuous = revolute and not (math.isfinite(lk.lower) or math.isfinite(lk.upper))
        jtype = 'continuous' if continuous else lk.joint
        needs_aux = revolute and np.linalg.norm(L[:3, 3]) > 0.0
        if needs_aux:
            aux = _unique(f'{lk.name}_axis', taken)
            origin, axis, child = P, np.array([0.0, 0.0, 1.0]), aux
        else:
            origin, axis, child = P @ L, L[:3, :3].T @ np.array([0.0, 0.0, 1.0]), lk.name
        limit, missing = _limit(lk, continuous)
        if missing:
            out.append(f'  <!-- {escape(lk.joint_name)}: no {" and no ".join(missing)} limit in the DH '
                       f'model: written as {_num(UNBOUNDED)} (= none; robot_dynamics reads it back as '
                       'not given) -->')
        out += [
            f'  <joint name={quoteattr(lk.joint_name)} type="{jtype}">',
            f'    <parent link={quoteattr(parent)}/>',
            f'    <child link={quoteattr(child)}/>',
            f'    {_origin(origin)}',
            f'    <axis xyz="{_vec(axis)}"/>',
            f'    {limit}',
            f'    <dynamics damping="{_num(lk.damping)}" friction="{_num(lk.friction)}"/>']
        if lk.armature != 0.0:
            out.append(f'    <!-- armature {_num(lk.armature)} kg m^2: no URDF field (not loaded back) -->')
        out.append('  </joint>')
        if needs_aux:
            offset = _unique(f'{lk.name}_offset', taken)
            out += [
                f'  <link name={quoteattr(aux)}/>',
                f'  <joint name={quoteattr(offset)} type="fixed">',
                f'    <parent link={quoteattr(aux)}/>',
                f'    <child link={quoteattr(lk.name)}/>',
                f'    {_origin(L)}',
                '  </joint>']
        out += [f'  <link name={quoteattr(lk.name)}>', *_inertial(lk), *visuals[lk.name], '  </link>']
        parent = lk.name

    tool = _unique('tool', taken)
    tool_joint = _unique('tool_joint', taken)
    out += [
        f'  <joint name={quoteattr(tool_joint)} type="fixed">',
        f'    <parent link={quoteattr(parent)}/>',
        f'    <child link={quoteattr(tool)}/>',
        f'    {_origin(dh.tool)}',
        '  </joint>',
        f'  <link name={quoteattr(tool)}/>',
        '</robot>',
        '']
    return '\n'.join(out)


def model_to_urdf(model) -> str:
    """URDF of a :class:`~robot_dynamics.model.robot_model.RobotModel` built from a DH table
    (``model.dh``). A URDF model is returned as the text it was loaded from."""
    if model.dh is None:
        if model.urdf_xml is not None:
            return model.urdf_xml
        raise ModelLoadError('the model has neither a DH table nor URDF text', source=model.source)
    return dh_to_urdf(model.dh)
