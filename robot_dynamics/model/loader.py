"""``load_model(source)``: one entry point for URDF files/strings, DH files, bundled models, the
robots of example-robot-data and ``pinocchio.Model`` objects."""
from __future__ import annotations

import math
import re
import warnings
from pathlib import Path
from typing import Sequence

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from robot_dynamics.exceptions import GripperJointsWarning, ModelLoadError
from robot_dynamics.model import dh as dhmod
from robot_dynamics.model import urdf as urdfmod
from robot_dynamics.model.robot_model import JointLimits, RobotModel
from robot_dynamics.paths import example_robot_data_dir, robots_dir

# load_model('example-robot-data:NAME'): NAME -> the arm's URDF in example-robot-data's robots/
# folder; its gripper/finger joints are locked, the tool frame is the usual one (urdf.TOOL_FRAME_NAMES)
EXAMPLE_ROBOT_PREFIX = 'example-robot-data:'
EXAMPLE_ROBOTS = {
    'panda': 'panda_description/urdf/panda.urdf',
    'ur3': 'ur_description/urdf/ur3_robot.urdf',
    'ur5': 'ur_description/urdf/ur5_robot.urdf',
    'ur10': 'ur_description/urdf/ur10_robot.urdf',
    'xarm7': 'xarm_description/urdf/xarm7.urdf',
    'double_pendulum': 'double_pendulum_description/urdf/double_pendulum.urdf',
}
# a joint whose name (or child link's name) matches is taken for a gripper/finger joint
GRIPPER_JOINT = re.compile(r'finger|gripper|jaw|claw|knuckle', re.IGNORECASE)

DH_SUFFIXES = ('.yaml', '.yml')
URDF_SUFFIXES = ('.urdf', '.xml')


def bundled_models() -> dict[str, Path]:
    """Bundled model names → files under ``config/robots``."""
    found = {}
    for p in sorted(robots_dir().iterdir()):
        if p.suffix in DH_SUFFIXES + URDF_SUFFIXES:
            found.setdefault(p.stem, p)
    return found


def load_model(source: str | Path | dict | pin.Model | RobotModel, *, joints: Sequence[str] | None = None,
               tool_frame: str | None = None, gravity: ArrayLike | None = None) -> RobotModel:
    """Build a :class:`RobotModel`.

    Args:
        source: a path to a URDF file or a DH model YAML, a URDF XML string, the name of a
            bundled model (see :func:`bundled_models`: ``planar_2r``, ``puma560``, ``ur5e``...),
            a DH model as a mapping, ``'example-robot-data:NAME'`` (a robot of the
            example-robot-data package: ``panda``, ``ur3``, ``ur5``, ``ur10``, ``xarm7``,
            ``double_pendulum``; the arm alone, gripper joints locked), a
            ``pinocchio.Model`` (copied; joints with one coordinate each), or a ``RobotModel``
            (returned as it is).
        joints: URDF only: keep these joints (names) and lock every other one at zero
            (clamped to its limits), e.g. Panda's fingers.
        tool_frame: the frame used as the tool (default: ``tool`` for DH models; for URDF a
            conventional name such as ``tool0`` on the last link, else the last link).
        gravity: override the gravitational acceleration (m/s², base frame).

    Raises:
        ModelLoadError: naming the source, and for DH files and URDFs the link and the field.

    Warns:
        GripperJointsWarning: a URDF loaded without ``joints`` whose movable joints include
            gripper or finger joints (named in the warning, with the ``joints=`` that locks them).
    """
    if isinstance(source, RobotModel):
        model = source
    elif isinstance(source, dict):
        model = _from_dh(dhmod.parse_dh(source))
    elif isinstance(source, pin.Model):
        model = _from_pinocchio(source, joints)
    elif isinstance(source, str) and source.startswith(EXAMPLE_ROBOT_PREFIX):
        model = _from_example_robot_data(source[len(EXAMPLE_ROBOT_PREFIX):], joints)
    else:
        model = _from_string_or_path(source, joints)
    lockable = model.urdf_xml is not None or isinstance(source, pin.Model)
    if joints is not None and not lockable and list(joints) != list(model.joint_names):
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


def model_and_source(source: str) -> tuple[RobotModel, str]:
    """(RobotModel, the source string to hand to the nodes): a bundled name stays a name, a file
    becomes an absolute path."""
    path = Path(source).expanduser()
    if path.exists():
        source = str(path.resolve())
    return load_model(source), source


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


def gripper_joints(pm) -> list:
    """Names of the joints of a Pinocchio model that look like gripper/finger joints."""
    found = []
    for jid in range(1, pm.njoints):
        children = [f.name for f in pm.frames if f.parentJoint == jid and f.type == pin.FrameType.BODY]
        if GRIPPER_JOINT.search(pm.names[jid]) or any(GRIPPER_JOINT.search(c) for c in children[:1]):
            found.append(pm.names[jid])
    return found


def _from_example_robot_data(name, joints) -> RobotModel:
    root = example_robot_data_dir()
    known = ', '.join(EXAMPLE_ROBOTS)
    if name not in EXAMPLE_ROBOTS:
        raise ModelLoadError(f'unknown robot {name!r}; known: {known}', source=EXAMPLE_ROBOT_PREFIX + name)
    if root is None or not (root / EXAMPLE_ROBOTS[name]).is_file():
        raise ModelLoadError('example-robot-data is not installed (pip install example-robot-data, '
                             'or pip install -r requirements.txt)', source=EXAMPLE_ROBOT_PREFIX + name)
    text, label = urdfmod.read_urdf_source(root / EXAMPLE_ROBOTS[name])
    if joints is None:
        pm = urdfmod.build_model_from_urdf(text, label)
        locked = set(gripper_joints(pm))
        joints = [pm.names[j] for j in range(1, pm.njoints) if pm.names[j] not in locked]
    model = _from_urdf(text, label, joints)
    model.name = name
    return model


def _from_pinocchio(pm, joints) -> RobotModel:
    label = f'<pinocchio.Model {pm.name!r}>'
    pm = pm.copy()
    for jid in range(1, pm.njoints):
        if pm.joints[jid].nq != 1 or pm.joints[jid].nv != 1:
            raise ModelLoadError(f'joint {pm.names[jid]!r} ({pm.joints[jid].shortname()}) has nq = '
                                 f'{pm.joints[jid].nq}, nv = {pm.joints[jid].nv}; one coordinate per joint '
                                 'expected (fixed-base chains of revolute/prismatic joints)', source=label)
    for jid in range(1, pm.njoints):
        I = pm.inertias[jid]
        tensor = np.asarray(I.inertia, float)
        if not (math.isfinite(I.mass) and I.mass >= 0.0 and np.isfinite(tensor).all()
                and np.isfinite(I.lever).all()):
            raise ModelLoadError(f'body of joint {pm.names[jid]!r}: mass {I.mass} and inertia must be finite '
                                 'and the mass >= 0', source=label, field='inertias')
        dhmod.check_physical_inertia(tensor, lambda msg, j=jid: ModelLoadError(
            msg, source=label, field=f'inertias[{j}] ({pm.names[j]})'))
    if joints is not None:
        known = [pm.names[j] for j in range(1, pm.njoints)]
        unknown = [j for j in joints if j not in known]
        if unknown:
            raise ModelLoadError(f'unknown joint(s) {", ".join(unknown)}; the model has {", ".join(known)}',
                                 source=label, field='joints')
        lock = [pm.getJointId(n) for n in known if n not in joints]
        if lock:
            q_ref = np.clip(np.zeros(pm.nq), pm.lowerPositionLimit, pm.upperPositionLimit)
            pm = pin.buildReducedModel(pm, lock, q_ref)
    if pm.nv == 0:
        raise ModelLoadError('the model has no movable joint', source=label)
    urdfmod.check_moves_mass(pm, label)
    return _wrap_pinocchio(pm, label, None, {'gravity': None, 'joints': {}})


def _from_urdf(text, label, joints) -> RobotModel:
    pm = urdfmod.build_model_from_urdf(text, label, joints)
    if joints is None:
        grippers = gripper_joints(pm)
        if grippers:
            arm = [pm.names[j] for j in range(1, pm.njoints) if pm.names[j] not in grippers]
            warnings.warn(
                f'{label}: joint(s) {", ".join(grippers)} look like gripper/finger joints and are '
                f'movable joints of this {pm.nv}-joint model (tool frame '
                f'{urdfmod.default_tool_frame(pm)!r}). To model the arm alone, lock them: '
                f'load_model(..., joints={arm!r}) (nodes: the `joints` parameter)',
                GripperJointsWarning, stacklevel=4)
    # A URDF written by export-urdf carries what URDF cannot hold (armature, gravity, which link
    # is DH link i) in a <robot_dynamics> element: with it the round trip is lossless.
    ext = urdfmod.read_extension(text) or {'gravity': None, 'joints': {}}
    return _wrap_pinocchio(pm, label, text, ext)


def _wrap_pinocchio(pm, label, text, ext) -> RobotModel:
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
