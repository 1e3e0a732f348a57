"""URDF sources: files or XML strings, read by Pinocchio's parser.

Fixed-base serial chains only. ``continuous`` joints are read as unbounded revolute joints, so
that every joint has one coordinate (nq == nv) and joint vectors are plain angles. Joints not in
a requested ``joints`` list are locked at a reference position (zero, clamped to the limits).

Physical checks, as for DH tables (:func:`check_inertials`, :func:`check_moves_mass`): every
number of an ``<inertial>`` and of a joint ``<origin>`` / ``<axis>`` is finite; a mass is >= 0
(0 only with a zero tensor: a massless link, the same as no ``<inertial>``); an inertia tensor
is positive semi-definite and obeys the triangle inequality; and every movable joint moves some
inertia (else D(q) is singular and a simulation fails on its first step). Errors name the
source, the link (or joint) and the field. No rclpy here.
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from robot_dynamics.exceptions import ModelLoadError
from robot_dynamics.model.dh import check_physical_inertia

SUPPORTED_JOINTS = ('revolute', 'prismatic', 'continuous', 'fixed')
# preferred tool frames, first match wins; otherwise the last link of the chain
TOOL_FRAME_NAMES = ('tool0', 'panda_hand_tcp', 'tcp', 'tool', 'flange', 'ee_link')


def looks_like_urdf_xml(text: str) -> bool:
    return '<robot' in text[:4096]


def normalise_urdf(xml_text: str, source: str) -> str:
    """Check the joint types and rewrite ``continuous`` joints as unbounded ``revolute`` ones."""
    try:
        root = ET.fromstring(xml_text)
    except ET.ParseError as exc:
        raise ModelLoadError(f'not valid URDF XML: {exc}', source=source) from exc
    if root.tag != 'robot':
        raise ModelLoadError(f'the root element is <{root.tag}>, expected <robot>', source=source)
    check_inertials(root, source)
    changed = False
    for joint in root.findall('joint'):   # top level only (<transmission> has <joint> too)
        jtype = joint.get('type')
        name = joint.get('name')
        if jtype not in SUPPORTED_JOINTS:
            raise ModelLoadError(
                f'joint {name!r} has type {jtype!r}; supported: {", ".join(SUPPORTED_JOINTS)} '
                '(fixed-base serial chains)', source=source, field='joint.type')
        if jtype == 'continuous':
            joint.set('type', 'revolute')
            limit = joint.find('limit')
            if limit is None:
                limit = ET.SubElement(joint, 'limit')
            limit.set('lower', '-1e10')   # unbounded: Pinocchio reads -1e10..1e10 as no bound
            limit.set('upper', '1e10')
            limit.set('effort', limit.get('effort', '1e10'))
            limit.set('velocity', limit.get('velocity', '1e10'))
            changed = True
    return ET.tostring(root, encoding='unicode') if changed else xml_text


def read_urdf_source(source) -> tuple[str, str]:
    """(xml_text, label) from a path or an XML string."""
    if isinstance(source, str) and looks_like_urdf_xml(source):
        return source, '<URDF string>'
    path = Path(source)
    try:
        return path.read_text(), str(path)
    except OSError as exc:
        raise ModelLoadError(f'cannot read the file: {exc.strerror}', source=str(path)) from exc


def build_model_from_urdf(xml_text: str, label: str, joints=None):
    """A Pinocchio model from URDF text; ``joints`` (names) keeps only those, locking the rest."""
    import pinocchio as pin

    xml_text = normalise_urdf(xml_text, label)
    try:
        model = pin.buildModelFromXML(xml_text)
    except (RuntimeError, ValueError) as exc:
        raise ModelLoadError(f'Pinocchio could not build a model: {exc}', source=label) from exc
    for jid in range(1, model.njoints):
        if model.joints[jid].nq != model.joints[jid].nv or model.joints[jid].nv != 1:
            raise ModelLoadError(f'joint {model.names[jid]!r} is not a one-coordinate joint',
                                 source=label)
    if joints is not None:
        joints = list(joints)
        known = [model.names[j] for j in range(1, model.njoints)]
        unknown = [j for j in joints if j not in known]
        if unknown:
            raise ModelLoadError(f'unknown joint(s) {", ".join(unknown)}; the URDF has {", ".join(known)}',
                                 source=label, field='joints')
        lock = [model.getJointId(n) for n in known if n not in joints]
        if lock:
            q_ref = np.clip(np.zeros(model.nq), model.lowerPositionLimit, model.upperPositionLimit)
            try:
                model = pin.buildReducedModel(model, lock, q_ref)
            except (RuntimeError, ValueError) as exc:
                raise ModelLoadError(f'Pinocchio could not lock joint(s) '
                                     f'{", ".join(n for n in known if n not in joints)}: {exc}',
                                     source=label, field='joints') from exc
    if model.nv == 0:
        raise ModelLoadError('the URDF has no movable joint', source=label)
    check_moves_mass(model, label)
    return model


INERTIA_KEYS = ('ixx', 'ixy', 'ixz', 'iyy', 'iyz', 'izz')


def _numbers(element, attr, count, source, link, field, default=None, joint=None):
    """``count`` finite floats from an attribute (space separated), or a ModelLoadError."""
    text = element.get(attr, default)
    if text is None:
        raise ModelLoadError(f'missing attribute {attr!r}', source=source, link=link, field=field,
                             joint=joint)
    try:
        values = [float(v) for v in text.split()]
    except ValueError:
        values = None
    if values is None or len(values) != count or not all(math.isfinite(v) for v in values):
        raise ModelLoadError(f'{attr}={text!r}: expected {count} finite number{"s" if count > 1 else ""}',
                             source=source, link=link, field=field, joint=joint)
    return values


def check_inertials(root, source) -> None:
    """The DH path's physical checks on every ``<link><inertial>`` and the finite numbers of
    every joint ``<origin>`` and ``<axis>`` of a parsed URDF (raises ModelLoadError)."""
    for link in root.findall('link'):
        name = link.get('name')
        inertial = link.find('inertial')
        if inertial is None:
            continue                      # a massless link
        origin = inertial.find('origin')
        if origin is not None:
            _numbers(origin, 'xyz', 3, source, name, 'inertial/origin', '0 0 0')
            _numbers(origin, 'rpy', 3, source, name, 'inertial/origin', '0 0 0')
        mass_el = inertial.find('mass')
        if mass_el is None:
            raise ModelLoadError('<inertial> without <mass value=...>', source=source, link=name,
                                 field='inertial/mass')
        mass, = _numbers(mass_el, 'value', 1, source, name, 'inertial/mass')
        if mass < 0.0:
            raise ModelLoadError(f'mass must be >= 0 kg, got {mass}', source=source, link=name,
                                 field='inertial/mass')
        inertia_el = inertial.find('inertia')
        if inertia_el is None:
            raise ModelLoadError('<inertial> without <inertia ixx= ixy= ixz= iyy= iyz= izz=>', source=source,
                                 link=name, field='inertial/inertia')
        v = {k: _numbers(inertia_el, k, 1, source, name, f'inertial/inertia/{k}')[0] for k in INERTIA_KEYS}
        I = np.array([[v['ixx'], v['ixy'], v['ixz']], [v['ixy'], v['iyy'], v['iyz']],
                      [v['ixz'], v['iyz'], v['izz']]])
        check_physical_inertia(I, lambda msg: ModelLoadError(msg, source=source, link=name,
                                                             field='inertial/inertia'))
        if mass == 0.0 and np.any(I != 0.0):
            raise ModelLoadError(f'mass 0 with a non-zero inertia tensor {I.tolist()}: no rigid body has '
                                 'this; give the mass, or zeros for a massless link', source=source,
                                 link=name, field='inertial/mass')
    for joint in root.findall('joint'):
        name = joint.get('name')
        for tag, attrs in (('origin', ('xyz', 'rpy')), ('axis', ('xyz',))):
            el = joint.find(tag)
            if el is not None:
                for a in attrs:
                    values = _numbers(el, a, 3, source, None, f'{tag}/{a}',
                                      '1 0 0' if tag == 'axis' else '0 0 0', joint=name)
                    if tag == 'axis' and not any(values):
                        raise ModelLoadError('the axis is the zero vector', source=source, joint=name,
                                             field='axis/xyz')


def check_moves_mass(model, source) -> None:
    """Refuse a model in which a movable joint moves no inertia: D(q) would be singular (the
    first simulated step fails). Checked at the reference posture q = 0 clamped to the limits:
    the joint's subtree has zero mass and inertia, or (a point mass on its axis) none about it."""
    import pinocchio as pin

    q = np.clip(np.zeros(model.nq), model.lowerPositionLimit, model.upperPositionLimit)
    D = pin.crba(model, model.createData(), q)
    for jid in range(1, model.njoints):
        k = model.joints[jid].idx_v
        if D[k, k] > 1e-12 * max(float(np.trace(D)), 1e-300) and D[k, k] > 0.0:
            continue
        name = model.names[jid]
        bodies = [f.name for f in model.frames if f.type == pin.FrameType.BODY and f.parentJoint in
                  set(model.subtrees[jid])]
        mass = sum(model.inertias[j].mass for j in model.subtrees[jid])
        why = ('the links it moves have no <inertial> (or zero mass)' if mass == 0.0 else
               f'the links it moves ({mass:.4g} kg) have no inertia about its axis')
        raise ModelLoadError(
            f'moves no inertia: {why}: {", ".join(bodies)}; the mass matrix would be singular. Give a '
            f'link an <inertial> with mass and inertia, or lock the joint (load_model(..., joints=[...]) '
            f'without {name!r}; nodes: the `joints` parameter)', source=source, joint=name)


def default_tool_frame(model) -> str:
    """The tool frame of a URDF model: a conventional name attached to the last joint, else the
    last BODY frame attached to it."""
    import pinocchio as pin

    last = model.njoints - 1
    on_last = [f for f in model.frames if f.parentJoint == last]
    for name in TOOL_FRAME_NAMES:
        for f in on_last:
            if f.name == name:
                return name
    bodies = [f for f in on_last if f.type == pin.FrameType.BODY]
    return (bodies or on_last)[-1].name


def read_extension(xml_text: str):
    """The ``<robot_dynamics>`` element that :mod:`robot_dynamics.model.urdf_export` writes
    (ignored by other URDF parsers): ``{'gravity': [gx, gy, gz] or None, 'joints': {name: {'link':
    str, 'armature': float}}}``, or None when the URDF has none."""
    try:
        root = ET.fromstring(xml_text)
    except ET.ParseError:
        return None
    ext = root.find('robot_dynamics')
    if ext is None:
        return None
    gravity = ext.get('gravity')
    joints = {}
    for j in ext.findall('joint'):
        if j.get('name'):
            joints[j.get('name')] = {'link': j.get('link'), 'armature': float(j.get('armature', '0') or 0.0)}
    return {'gravity': [float(v) for v in gravity.split()] if gravity else None, 'joints': joints}
