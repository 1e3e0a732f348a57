"""``load_model(source)``: one entry point for URDF files/strings, DH files and bundled models."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from robot_dynamics.exceptions import ModelLoadError
from robot_dynamics.model import dh as dhmod
from robot_dynamics.model import urdf as urdfmod
from robot_dynamics.model.robot_model import JointLimits, RobotModel
from robot_dynamics.paths import robots_dir

DH_SUFFIXES = ('.yaml', '.yml')
URDF_SUFFIXES = ('.urdf', '.xml')


def bundled_models() -> dict:
    """Bundled model names → files under ``config/robots``."""
    found = {}
    for p in sorted(robots_dir().iterdir()):
        if p.suffix in DH_SUFFIXES + URDF_SUFFIXES:
            found.setdefault(p.stem, p)
    return found


def load_model(source, *, joints=None, tool_frame=None, gravity=None) -> RobotModel:
    """Build a :class:`RobotModel`.

    Args:
        source: a path to a URDF file or a DH model YAML, a URDF XML string, the name of a
            bundled model (see :func:`bundled_models`: ``planar_2r``, ``puma560``, ``ur5e``...),
            a DH model as a mapping, or a ``RobotModel`` (returned as it is).
        joints: URDF only: keep these joints (names) and lock every other one at zero
            (clamped to its limits), e.g. Panda's fingers.
        tool_frame: the frame used as the tool (default: ``tool`` for DH models; for URDF a
            conventional name such as ``tool0`` on the last link, else the last link).
        gravity: override the gravitational acceleration (m/s², base frame).

    Raises:
        ModelLoadError: naming the source, and for DH files the link and the field.
    """
    if isinstance(source, RobotModel):
        model = source
    elif isinstance(source, dict):
        model = _from_dh(dhmod.parse_dh(source))
    else:
        model = _from_string_or_path(source, joints)
    if joints is not None and model.urdf_xml is None and list(joints) != list(model.joint_names):
        raise ModelLoadError(f'joints {list(joints)} do not match the DH model joints '
                             f'{list(model.joint_names)} (joint locking is for URDF models)',
                             source=model.source, field='joints')
    if tool_frame is not None:
        if tool_frame not in model.frame_names:
            raise ModelLoadError(f'unknown tool frame {tool_frame!r}; frames: {", ".join(model.frame_names)}',
                                 source=model.source, field='tool_frame')
        model.tool_frame = tool_frame
        model._tool_id = model.frame_id(tool_frame)
    if gravity is not None:
        model.gravity = gravity
    return model


def _from_string_or_path(source, joints):
    if isinstance(source, str) and urdfmod.looks_like_urdf_xml(source):
        return _from_urdf(source, '<URDF string>', joints)
    if not isinstance(source, (str, Path)):
        raise ModelLoadError(f'expected a path, a URDF string, a bundled model name or a DH mapping, '
                             f'got {type(source).__name__}')
    path = Path(source)
    if path.is_file():
        if path.suffix in DH_SUFFIXES:
            return _from_dh(dhmod.load_dh_file(path))
        text, label = urdfmod.read_urdf_source(path)
        if path.suffix in URDF_SUFFIXES or urdfmod.looks_like_urdf_xml(text):
            return _from_urdf(text, label, joints)
        raise ModelLoadError('unknown model file type; expected a DH model (.yaml) or a URDF (.urdf)',
                             source=str(path))
    bundled = bundled_models()
    if str(source) in bundled:
        return _from_string_or_path(bundled[str(source)], joints)
    raise ModelLoadError(f'no such file, and not a URDF string or a bundled model name; bundled models: '
                         f'{", ".join(bundled)}', source=str(source))


def _from_dh(dh: dhmod.DHModel) -> RobotModel:
    pm = dhmod.build_pinocchio_model(dh)
    limits = JointLimits(
        lower=np.array([lk.lower for lk in dh.links]), upper=np.array([lk.upper for lk in dh.links]),
        velocity=np.array([lk.velocity for lk in dh.links]), effort=np.array([lk.effort for lk in dh.links]))
    return RobotModel(pm, name=dh.name, link_names=[lk.name for lk in dh.links], tool_frame='tool',
                      limits=limits, source=dh.source, dh=dh)


def _unbounded(values, big=1e9):
    """Pinocchio stores 'no limit' as a huge number; report it as inf."""
    return np.array([v if math.isfinite(v) and abs(v) < big else math.copysign(math.inf, v) for v in values])


def _from_urdf(text, label, joints) -> RobotModel:
    pm = urdfmod.build_model_from_urdf(text, label, joints)
    import pinocchio as pin
    # A URDF written by export-urdf carries what URDF cannot hold (armature, gravity, which link
    # is DH link i) in a <robot_dynamics> element: with it the round trip is lossless.
    ext = urdfmod.read_extension(text) or {'gravity': None, 'joints': {}}
    frame_names = {f.name for f in pm.frames}
    link_names = []
    for jid in range(1, pm.njoints):
        info = ext['joints'].get(pm.names[jid])
        if info and info.get('link') in frame_names:
            link_names.append(info['link'])
        else:
            bodies = [f.name for f in pm.frames if f.parentJoint == jid and f.type == pin.FrameType.BODY]
            link_names.append(bodies[0] if bodies else pm.names[jid])
        if info:
            pm.armature[pm.joints[jid].idx_v] = info['armature']
    if ext['gravity'] is not None:
        pm.gravity = pin.Motion(np.asarray(ext['gravity'], dtype=float), np.zeros(3))
    limits = JointLimits(lower=_unbounded(pm.lowerPositionLimit), upper=_unbounded(pm.upperPositionLimit),
                         velocity=_unbounded(pm.velocityLimit), effort=_unbounded(pm.effortLimit))
    # an effort/velocity limit of 0 in a URDF means "not given"
    limits = JointLimits(limits.lower, limits.upper,
                         np.where(limits.velocity > 0, limits.velocity, math.inf),
                         np.where(limits.effort > 0, limits.effort, math.inf))
    return RobotModel(pm, name=pm.name, link_names=link_names, tool_frame=urdfmod.default_tool_frame(pm),
                      limits=limits, source=label, urdf_xml=text)
