r"""Write an identified model in the format of its input: a DH model YAML or a URDF.

* DH input → ``identified.yaml``: the input table with each link's ``mass``, ``com`` and
  ``inertia`` (about the COM, axes of DH frame i, URDF signs) and ``damping`` (viscous),
  ``friction`` (Coulomb) and ``armature`` replaced by the identified values.
* URDF input → ``identified.urdf``: each moving joint's child link gets the identified
  ``<inertial>`` (the whole body Pinocchio attaches to the joint; links fixed to it lose theirs,
  which that body includes), each joint ``<dynamics damping friction>``, and the armature goes
  to the ``<robot_dynamics>`` element that :func:`robot_dynamics.load_model` reads.

``load_model``, the controller and the plant read either file unchanged. No rclpy here.
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import yaml

from robot_dynamics.identification.parameters import IdentificationError

if TYPE_CHECKING:
    from robot_dynamics.model.robot_model import RobotModel


def _f(x) -> float:
    x = float(x)
    return 0.0 if abs(x) < 1e-300 else x


def _body_in(model, k, frame_from_joint):
    """The inertia of joint k+1's body (pin.Inertia) expressed in a frame placed at ``frame_from_joint``
    (pin.SE3: the frame's pose in the joint frame)."""
    return frame_from_joint.actInv(model.model.inertias[k + 1])


def _inertia_fields(I):
    M = np.asarray(I.inertia, float)
    return {'ixx': _f(M[0, 0]), 'iyy': _f(M[1, 1]), 'izz': _f(M[2, 2]), 'ixy': _f(M[0, 1]),
            'ixz': _f(M[0, 2]), 'iyz': _f(M[1, 2])}


def dh_mapping(model: RobotModel) -> dict:
    """The DH model file (a mapping) of a RobotModel built from a DH table, with its current
    inertias, damping, friction and armature."""
    import pinocchio as pin

    from robot_dynamics.model.dh import link_offset
    from robot_dynamics.model.urdf_export import rotation_to_rpy
    dh = model.dh
    if dh is None:
        raise IdentificationError(f'{model.name} was not built from a DH table')
    damping, friction, armature = model.damping, model.friction, model.armature
    links = []
    for k, lk in enumerate(dh.links):
        body = _body_in(model, k, pin.SE3(link_offset(lk, dh.convention)))
        row = {'name': lk.name, 'joint_name': lk.joint_name, 'joint': lk.joint, 'theta': lk.theta, 'd': lk.d,
               'a': lk.a, 'alpha': lk.alpha, 'mass': _f(body.mass), 'com': [_f(x) for x in body.lever],
               'inertia': _inertia_fields(body)}
        lim = {key: getattr(lk, key) for key in ('lower', 'upper', 'velocity', 'effort')
               if math.isfinite(getattr(lk, key))}
        if lim:
            row['limits'] = lim
        row['damping'], row['friction'], row['armature'] = _f(damping[k]), _f(friction[k]), _f(armature[k])
        links.append(row)
    T = np.asarray(dh.tool, float)
    out = {'name': dh.name}
    if dh.description:
        out['description'] = dh.description
    out.update({'convention': dh.convention, 'gravity': [float(x) for x in model.gravity],
                'tool': {'position': [_f(x) for x in T[:3, 3]],
                         'rpy': [_f(x) for x in rotation_to_rpy(T[:3, :3])]},
                'links': links})
    return out


def write_dh(model: RobotModel, path: str | Path, header: str = '') -> Path:
    path = Path(path)
    text = yaml.safe_dump(dh_mapping(model), sort_keys=False, default_flow_style=None, width=110)
    lines = ''.join(f'# {line}\n' if line else '#\n' for line in header.splitlines())
    path.write_text(lines + text)
    return path


def urdf_text(model: RobotModel) -> str:
    """The model's URDF with its current inertias, damping, friction and armature."""
    if model.urdf_xml is None:
        raise IdentificationError(f'{model.name} was not built from a URDF')
    from robot_dynamics.model.urdf import normalise_urdf
    root = ET.fromstring(normalise_urdf(model.urdf_xml, str(model.source)))
    joints = {j.get('name'): j for j in root.findall('joint')}
    children = {}
    for j in joints.values():
        parent, child = j.find('parent'), j.find('child')
        if parent is not None and child is not None:
            children.setdefault(parent.get('link'), []).append((j.get('name'), child.get('link')))
    links = {lk.get('name'): lk for lk in root.findall('link')}
    moving = set(model.joint_names)
    ext = root.find('robot_dynamics')
    if ext is None:
        ext = ET.SubElement(root, 'robot_dynamics')
    ext_joints = {e.get('name'): e for e in ext.findall('joint')}
    import pinocchio as pin
    for k, name in enumerate(model.joint_names):
        j = joints.get(name)
        if j is None:
            raise IdentificationError(f'joint {name!r} is not in the URDF')
        child = j.find('child').get('link')
        body = _body_in(model, k, pin.SE3.Identity())       # the URDF joint frame is the child link frame
        link = links[child]
        # links welded to this body (fixed or locked joints): their inertia is part of it now
        stack = [child]
        while stack:
            for jn, c in children.get(stack.pop(), []):
                if jn not in moving:
                    old = links[c].find('inertial')
                    if old is not None:
                        links[c].remove(old)
                    stack.append(c)
        old = link.find('inertial')
        if old is not None:
            link.remove(old)
        inertial = ET.SubElement(link, 'inertial')
        ET.SubElement(inertial, 'origin', xyz=' '.join(repr(_f(x)) for x in body.lever), rpy='0 0 0')
        ET.SubElement(inertial, 'mass', value=repr(_f(body.mass)))
        ET.SubElement(inertial, 'inertia', **{key: repr(v) for key, v in _inertia_fields(body).items()})
        dyn = j.find('dynamics')
        if dyn is None:
            dyn = ET.SubElement(j, 'dynamics')
        dyn.set('damping', repr(_f(model.damping[k])))
        dyn.set('friction', repr(_f(model.friction[k])))
        e = ext_joints.get(name)
        if e is None:
            e = ET.SubElement(ext, 'joint', name=name, link=model.link_names[k])
        e.set('armature', repr(_f(model.armature[k])))
    if ext.get('gravity') is None:
        ext.set('gravity', ' '.join(repr(float(x)) for x in model.gravity))
    ET.indent(root)
    return ET.tostring(root, encoding='unicode') + '\n'


def write_identified(model: RobotModel, out_dir: str | Path, header: str = '') -> Path:
    """``out_dir/identified.yaml`` (DH) or ``out_dir/identified.urdf`` (URDF): the path."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    if model.dh is not None:
        return write_dh(model, out_dir / 'identified.yaml', header)
    path = out_dir / 'identified.urdf'
    comment = ''.join(f'<!-- {line} -->\n' for line in header.splitlines() if line)
    path.write_text(comment + urdf_text(model))
    return path
