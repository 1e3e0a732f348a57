"""Denavit–Hartenberg model files: parsing, validation, and the Pinocchio model they become.

The schema (see ``doc/conventions.md`` and the bundled files under ``config/robots``)::

    name: planar_elbow
    description: one line                # optional
    parameters: {m1: 1.0, l1: 1.0}       # optional: named parameters (name -> nominal value)
    convention: standard                 # standard: A_i = Rz(theta) Tz(d) Tx(a) Rx(alpha)
                                         # modified (Craig): A_i = Rx(alpha) Tx(a) Rz(theta) Tz(d)
    gravity: [0.0, -9.81, 0.0]           # m/s^2, gravitational acceleration in the base frame
    tool: {position: [0, 0, 0.1], rpy: [0, 0, 0]}   # optional, tool frame in the last link frame
    links:
      - name: link1                      # joint i moves link i
        joint_name: joint1               # optional (default: link1 -> joint1, foo -> foo_joint)
        joint: revolute                  # revolute: q adds to theta; prismatic: q adds to d
        theta: 0.0                       # rad
        d: 0.0                           # m
        a: 1.0                           # m
        alpha: 0.0                       # rad
        mass: 1.0                        # kg, > 0
        com: [-0.5, 0.0, 0.0]            # m, in frame i
        inertia: {ixx: .., iyy: .., izz: .., ixy: .., ixz: .., iyz: ..}  # kg m^2 about the COM,
                                         # axes of frame i, URDF signs (ixy = -∫xy dm); or a 3x3 list
        limits: {lower: -3.14, upper: 3.14, velocity: 3.0, effort: 100.0}   # optional
        damping: 0.0                     # optional, N m s/rad (N s/m): tau = damping * qd
        friction: 0.0                    # optional, Coulomb: tau = friction * sign(qd)
        armature: 0.0                    # optional, reflected rotor inertia r^2 J_m (kg m^2)

Any numeric field may instead be a string expression over the named ``parameters``, the constant
``pi`` and the functions sin cos tan asin acos atan atan2 sqrt exp log, e.g. ``a: l1``,
``com: ["-l1/2", 0, 0]``, ``alpha: "pi/2"``, ``gravity: [0, "-g", 0]``. Numeric loading uses the
nominal values (the ``DHModel`` holds floats, as for a plain file); the parsed expressions are kept
in ``DHModel.expressions`` (keyed by link index and field, see :meth:`DHParser.number`) for the
symbolic derivation (``robot-dynamics derive``). Expressions are parsed safely by
:mod:`robot_dynamics.model.expressions` (an AST whitelist, then SymPy's parser; never ``eval``).

Frame i is the DH frame that link i is attached to: in the standard convention it sits at the
link's distal end (at joint i+1), in the modified convention at its proximal end (at joint i).
``com`` and ``inertia`` are expressed in frame i in both conventions.

No rclpy here.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from robot_dynamics.exceptions import InvalidDHTable
from robot_dynamics.model.expressions import (
    ExpressionError,
    check_parameter_name,
    nominal_value,
    parse_expression,
)
from robot_dynamics.yaml_io import YAMLInputError, load_yaml_file

CONVENTIONS = ('standard', 'modified')
JOINT_TYPES = ('revolute', 'prismatic')
INERTIA_KEYS = ('ixx', 'iyy', 'izz', 'ixy', 'ixz', 'iyz')
LIMIT_KEYS = ('lower', 'upper', 'velocity', 'effort')
REQUIRED_TOP = ('name', 'convention', 'gravity', 'links')
REQUIRED_LINK = ('joint', 'theta', 'd', 'a', 'alpha', 'mass', 'com', 'inertia')
OPTIONAL_LINK = ('name', 'joint_name', 'limits', 'damping', 'friction', 'armature', 'description')
OPTIONAL_TOP = ('description', 'tool', 'parameters', 'source', 'notes', 'references')
# relative tolerance of the physical-inertia checks (symmetry, eigenvalues, triangle inequality)
INERTIA_RTOL = 1e-9


@dataclass(frozen=True)
class DHLink:
    """One row of a DH table with the link's inertial data. SI units throughout."""

    name: str
    joint_name: str
    joint: str                 # 'revolute' | 'prismatic'
    theta: float               # rad (offset, for a revolute joint q adds to it)
    d: float                   # m   (offset, for a prismatic joint q adds to it)
    a: float                   # m
    alpha: float               # rad
    mass: float                # kg
    com: np.ndarray            # (3,) m, in frame i
    inertia: np.ndarray        # (3, 3) kg m^2 about the COM, axes of frame i
    lower: float = -math.inf
    upper: float = math.inf
    velocity: float = math.inf
    effort: float = math.inf
    damping: float = 0.0
    friction: float = 0.0
    armature: float = 0.0


@dataclass(frozen=True)
class DHModel:
    """A parsed, validated DH model file."""

    name: str
    convention: str
    gravity: np.ndarray        # (3,) m/s^2 in the base frame
    links: tuple
    description: str = ''
    tool: np.ndarray = field(default_factory=lambda: np.eye(4))   # tool frame in the last link frame
    source: str = '<dict>'
    # named parameters of the file (name -> nominal value), in file order
    parameters: dict = field(default_factory=dict)
    # SymPy expressions of the fields the file gave as strings: (link index 0..n-1, or None for a
    # top-level field such as gravity; field name as in error messages, e.g. 'a', 'com[0]',
    # 'inertia.izz', 'inertia[0][1]', 'gravity[1]') -> sympy.Expr over the parameter symbols
    expressions: dict = field(default_factory=dict)

    @property
    def dof(self) -> int:
        return len(self.links)


# --- homogeneous transforms (work on float and complex arguments alike) -------------------

def rot_x(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1]],
                    dtype=np.result_type(angle, float))


def rot_z(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]],
                    dtype=np.result_type(angle, float))


def trans(x, y, z):
    T = np.eye(4, dtype=np.result_type(x, y, z, float))
    T[0, 3], T[1, 3], T[2, 3] = x, y, z
    return T


def rpy_matrix(rpy):
    """Rotation of URDF roll-pitch-yaw: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr]])


def joint_placement(link: DHLink, convention: str) -> np.ndarray:
    """Pose of joint i's frame in frame i-1 at q_i = 0 (the joint moves about/along its z axis).

    standard: A_i(q) = [Rz(theta) Tz(d)] * Motion(q) * [Tx(a) Rx(alpha)]
    modified: A_i(q) = [Rx(alpha) Tx(a) Rz(theta) Tz(d)] * Motion(q)
    Rz and Tz about one axis commute, so the joint's motion can be factored out this way.
    """
    if convention == 'standard':
        return rot_z(link.theta) @ trans(0.0, 0.0, link.d)
    return rot_x(link.alpha) @ trans(link.a, 0.0, 0.0) @ rot_z(link.theta) @ trans(0.0, 0.0, link.d)


def link_offset(link: DHLink, convention: str) -> np.ndarray:
    """Pose of DH frame i in joint i's (moving) frame."""
    if convention == 'standard':
        return trans(link.a, 0.0, 0.0) @ rot_x(link.alpha)
    return np.eye(4)


def joint_motion(link: DHLink, q):
    """The joint's own motion: Rz(q) for a revolute joint, Tz(q) for a prismatic one."""
    return rot_z(q) if link.joint == 'revolute' else trans(0.0, 0.0, q)


def dh_transform(link: DHLink, convention: str, q):
    """A_i(q): pose of frame i in frame i-1."""
    return joint_placement(link, convention) @ joint_motion(link, q) @ link_offset(link, convention)


# --- parsing ------------------------------------------------------------------------------

class DHParser:
    """Reads a DH model mapping into a :class:`DHModel`, naming file, link and field on error.

    ``number`` is the one place a scalar is read: a number, or a string expression over the
    file's ``parameters`` (read first by :meth:`model`), which yields its nominal value and is
    recorded in ``self.expressions``.
    """

    def __init__(self, source: str = '<dict>'):
        self.source = source
        self.parameters = {}       # name -> nominal value
        self.expressions = {}      # (link index or None, field name) -> sympy.Expr
        self._link_index = None    # index of the link being read (None: a top-level field)

    def error(self, message, link=None, field_name=None):
        return InvalidDHTable(message, source=self.source, link=link, field=field_name)

    def number(self, value, link=None, field_name=None) -> float:
        if isinstance(value, str):
            return self.expression(value, link, field_name)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.error(f'expected a number, got {value!r}', link, field_name)
        value = float(value)
        if not math.isfinite(value):
            raise self.error(f'expected a finite number, got {value!r}', link, field_name)
        return value

    def expression(self, text, link=None, field_name=None) -> float:
        """Parse a string field as an expression over the parameters; record it and return its
        nominal value."""
        try:
            expr = parse_expression(text, self.parameters)
            value = nominal_value(expr, self.parameters)
        except ExpressionError as exc:
            raise self.error(f'expression {text!r}: {exc}', link, field_name) from None
        self.expressions[(self._link_index, field_name)] = expr
        return value

    def named_parameters(self, raw) -> dict:
        """The top-level ``parameters:`` map: identifier -> nominal value (a number, or a
        constant expression such as "pi/2")."""
        if raw is None:
            return {}
        if not isinstance(raw, dict):
            raise self.error('expected a mapping of parameter names to nominal values, e.g. '
                             '{m1: 1.0, l1: 0.5}', field_name='parameters')
        values = {}
        for name, value in raw.items():
            where = f'parameters.{name}'
            reason = check_parameter_name(name)
            if reason:
                raise self.error(reason, field_name=where)
            if isinstance(value, str):
                try:
                    values[name] = nominal_value(parse_expression(value, ()), {})
                except ExpressionError as exc:
                    raise self.error(f'expression {value!r}: {exc} (a nominal value is a number or an '
                                     'expression of constants only)', field_name=where) from None
            else:
                values[name] = self.number(value, None, where)
        return values

    def vector(self, value, n, link=None, field_name=None) -> np.ndarray:
        if not isinstance(value, (list, tuple)) or len(value) != n:
            raise self.error(f'expected a list of {n} numbers, got {value!r}', link, field_name)
        return np.array([self.number(v, link, f'{field_name}[{i}]') for i, v in enumerate(value)])

    def inertia(self, value, link) -> np.ndarray:
        if isinstance(value, dict):
            missing = [k for k in INERTIA_KEYS if k not in value]
            if missing:
                raise self.error(f'missing {", ".join(missing)} (give all of {", ".join(INERTIA_KEYS)})',
                                 link, 'inertia')
            unknown = sorted(set(value) - set(INERTIA_KEYS))
            if unknown:
                raise self.error(f'unknown key(s) {", ".join(unknown)}; expected {", ".join(INERTIA_KEYS)}',
                                 link, 'inertia')
            v = {k: self.number(value[k], link, f'inertia.{k}') for k in INERTIA_KEYS}
            I = np.array([[v['ixx'], v['ixy'], v['ixz']],
                          [v['ixy'], v['iyy'], v['iyz']],
                          [v['ixz'], v['iyz'], v['izz']]])
        elif isinstance(value, (list, tuple)) and len(value) == 3:
            I = np.array([self.vector(row, 3, link, f'inertia[{r}]') for r, row in enumerate(value)])
        else:
            raise self.error('expected {ixx, iyy, izz, ixy, ixz, iyz} or a 3x3 list', link, 'inertia')
        check_physical_inertia(I, lambda msg: self.error(msg, link, 'inertia'))
        return I

    def link(self, raw, index) -> DHLink:
        self._link_index = index
        try:
            return self._link(raw, index)
        finally:
            self._link_index = None

    def _link(self, raw, index) -> DHLink:
        label = raw.get('name', f'#{index + 1}') if isinstance(raw, dict) else f'#{index + 1}'
        if not isinstance(raw, dict):
            raise self.error('expected a mapping of link fields', label)
        missing = [k for k in REQUIRED_LINK if k not in raw]
        if missing:
            raise self.error(f'missing required field(s): {", ".join(missing)}', label, missing[0])
        unknown = sorted(set(raw) - set(REQUIRED_LINK) - set(OPTIONAL_LINK))
        if unknown:
            raise self.error(f'unknown field(s) {", ".join(unknown)}; allowed: '
                             f'{", ".join(REQUIRED_LINK + OPTIONAL_LINK)}', label, unknown[0])
        name = str(raw.get('name', f'link{index + 1}'))
        joint = raw['joint']
        if joint not in JOINT_TYPES:
            raise self.error(f'unknown joint type {joint!r}; expected one of {", ".join(JOINT_TYPES)}',
                             label, 'joint')
        mass = self.number(raw['mass'], label, 'mass')
        if mass <= 0.0:
            raise self.error(f'mass must be > 0 kg, got {mass}', label, 'mass')
        limits = {}
        if raw.get('limits') is not None:
            lim = raw['limits']
            if not isinstance(lim, dict):
                raise self.error('expected {lower, upper, velocity, effort}', label, 'limits')
            unknown = sorted(set(lim) - set(LIMIT_KEYS))
            if unknown:
                raise self.error(f'unknown key(s) {", ".join(unknown)}; expected {", ".join(LIMIT_KEYS)}',
                                 label, 'limits')
            limits = {k: self.number(lim[k], label, f'limits.{k}') for k in LIMIT_KEYS if k in lim}
            if limits.get('lower', -math.inf) >= limits.get('upper', math.inf):
                raise self.error('lower must be < upper', label, 'limits')
            for k in ('velocity', 'effort'):
                if k in limits and limits[k] <= 0.0:
                    raise self.error(f'{k} limit must be > 0', label, f'limits.{k}')
        extra = {}
        for k in ('damping', 'friction', 'armature'):
            if raw.get(k) is not None:
                extra[k] = self.number(raw[k], label, k)
                if extra[k] < 0.0:
                    raise self.error(f'{k} must be >= 0, got {extra[k]}', label, k)
        joint_name = raw.get('joint_name') or default_joint_name(name)
        return DHLink(
            name=name, joint_name=str(joint_name), joint=joint,
            theta=self.number(raw['theta'], label, 'theta'),
            d=self.number(raw['d'], label, 'd'),
            a=self.number(raw['a'], label, 'a'),
            alpha=self.number(raw['alpha'], label, 'alpha'),
            mass=mass, com=self.vector(raw['com'], 3, label, 'com'),
            inertia=self.inertia(raw['inertia'], label), **limits, **extra)

    def model(self, raw) -> DHModel:
        if not isinstance(raw, dict):
            raise self.error('expected a YAML mapping with keys ' + ', '.join(REQUIRED_TOP))
        missing = [k for k in REQUIRED_TOP if k not in raw]
        if missing:
            raise self.error(f'missing required field(s): {", ".join(missing)}', field_name=missing[0])
        unknown = sorted(set(raw) - set(REQUIRED_TOP) - set(OPTIONAL_TOP))
        if unknown:
            raise self.error(f'unknown top-level field(s) {", ".join(unknown)}; allowed: '
                             f'{", ".join(REQUIRED_TOP + OPTIONAL_TOP)}', field_name=unknown[0])
        convention = raw['convention']
        if convention not in CONVENTIONS:
            raise self.error(f'unknown convention {convention!r}; expected standard (Spong) or '
                             'modified (Craig)', field_name='convention')
        if not isinstance(raw['links'], list) or not raw['links']:
            raise self.error('expected a non-empty list of links', field_name='links')
        self.parameters = self.named_parameters(raw.get('parameters'))
        self.expressions = {}
        links = tuple(self.link(r, i) for i, r in enumerate(raw['links']))
        names = [lk.name for lk in links] + [lk.joint_name for lk in links]
        dupes = sorted({n for n in names if names.count(n) > 1})
        if dupes:
            raise self.error(f'duplicate link/joint name(s): {", ".join(dupes)}', field_name='name')
        tool = np.eye(4)
        if raw.get('tool') is not None:
            t = raw['tool']
            if not isinstance(t, dict) or set(t) - {'position', 'rpy'}:
                raise self.error('expected {position: [x, y, z], rpy: [r, p, y]}', field_name='tool')
            tool[:3, 3] = self.vector(t.get('position', [0.0, 0.0, 0.0]), 3, None, 'tool.position')
            tool[:3, :3] = rpy_matrix(self.vector(t.get('rpy', [0.0, 0.0, 0.0]), 3, None, 'tool.rpy'))
        gravity = self.vector(raw['gravity'], 3, None, 'gravity')
        return DHModel(
            name=str(raw['name']), convention=convention, gravity=gravity, links=links,
            description=str(raw.get('description', '') or ''), tool=tool, source=self.source,
            parameters=dict(self.parameters), expressions=dict(self.expressions))


def default_joint_name(link_name: str) -> str:
    """link1 -> joint1, link_2 -> joint_2, anything else -> <name>_joint."""
    if link_name.startswith('link') and link_name[4:] and link_name[4:].lstrip('_').isdigit():
        return 'joint' + link_name[4:]
    return link_name + '_joint'


def check_physical_inertia(I: np.ndarray, make_error) -> None:
    """Raise ``make_error(msg)`` unless I is symmetric, positive semi-definite and its principal
    moments satisfy the triangle inequality (a zero tensor, a point mass, is accepted)."""
    scale = max(float(np.max(np.abs(I))), 1e-300)
    if not np.allclose(I, I.T, rtol=0.0, atol=INERTIA_RTOL * scale):
        raise make_error(f'inertia tensor is not symmetric: {I.tolist()}')
    if np.max(np.abs(I)) == 0.0:
        return
    lam = np.linalg.eigvalsh(I)
    tol = INERTIA_RTOL * scale
    if lam[0] < -tol:
        raise make_error(f'inertia tensor is not positive semi-definite (principal moments {lam.tolist()})')
    a, b, c = lam
    if a + b < c - tol:
        raise make_error(f'principal moments {lam.tolist()} violate the triangle inequality '
                         '(I1 + I2 >= I3): no rigid body has this inertia')


def parse_dh(raw, source='<dict>') -> DHModel:
    """Parse a DH model from an already-loaded mapping."""
    return DHParser(source).model(raw)


def load_dh_file(path) -> DHModel:
    """Read and validate a DH model YAML file."""
    path = Path(path)
    try:
        raw = load_yaml_file(path)
    except OSError as exc:
        raise InvalidDHTable(f'cannot read the file: {exc.strerror}', source=str(path)) from exc
    except YAMLInputError as exc:   # its message already starts with the file name
        raise InvalidDHTable(str(exc).removeprefix(f'{path}: '), source=str(path)) from None
    return parse_dh(raw, source=str(path))


def build_pinocchio_model(dh: DHModel):
    """The Pinocchio model of a DH table: joint i rotates/translates about z of its joint frame,
    placed at :func:`joint_placement` in frame i-1; a BODY frame named after each link sits at DH
    frame i; a frame ``tool`` at the tool pose; a frame ``base`` at the base.

    Returns the ``pin.Model``.
    """
    import pinocchio as pin

    model = pin.Model()
    model.name = dh.name
    model.gravity = pin.Motion(np.asarray(dh.gravity, dtype=float), np.zeros(3))
    model.addFrame(pin.Frame('base', 0, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    parent_joint, parent_frame = 0, model.getFrameId('base')
    prev_offset = np.eye(4)   # pose of DH frame i-1 in the frame of joint i-1 (base: identity)
    for link in dh.links:
        jm = pin.JointModelRZ() if link.joint == 'revolute' else pin.JointModelPZ()
        Xj = pin.SE3(prev_offset @ joint_placement(link, dh.convention))
        big = 1e10   # Pinocchio wants finite bounds for velocity/effort when none is given
        jid = model.addJoint(
            parent_joint, jm, Xj, link.joint_name,
            np.array([link.effort if math.isfinite(link.effort) else big]),
            np.array([link.velocity if math.isfinite(link.velocity) else big]),
            np.array([link.lower]), np.array([link.upper]))
        jframe = model.addJointFrame(jid, parent_frame)
        Xl = pin.SE3(link_offset(link, dh.convention))
        body = pin.Inertia(link.mass, np.asarray(link.com, float), np.asarray(link.inertia, float))
        model.appendBodyToJoint(jid, Xl.act(body), pin.SE3.Identity())
        parent_frame = model.addFrame(pin.Frame(link.name, jid, jframe, Xl, pin.FrameType.BODY))
        idx = model.joints[jid].idx_v
        model.armature[idx] = link.armature
        model.damping[idx] = link.damping
        model.friction[idx] = link.friction
        parent_joint = jid
        prev_offset = link_offset(link, dh.convention)
    last = dh.links[-1]
    tool = pin.SE3(link_offset(last, dh.convention) @ dh.tool)
    model.addFrame(pin.Frame('tool', parent_joint, parent_frame, tool, pin.FrameType.OP_FRAME))
    return model
