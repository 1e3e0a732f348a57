"""URDF sources: files or XML strings, read by Pinocchio's parser.

Fixed-base serial chains only. ``continuous`` joints are read as unbounded revolute joints, so
that every joint has one coordinate (nq == nv) and joint vectors are plain angles. Joints not in
a requested ``joints`` list are locked at a reference position (zero, clamped to the limits).
No rclpy here.
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from robot_dynamics.exceptions import ModelLoadError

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
            model = pin.buildReducedModel(model, lock, q_ref)
    if model.nv == 0:
        raise ModelLoadError('the URDF has no movable joint', source=label)
    return model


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
