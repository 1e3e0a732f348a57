"""Parameters declared from one table, validated, refused with a reason.

Each node lists its parameters as :class:`ParamSpec` rows (name, type, default, description with
units, optional validator returning a reason). :func:`declare` declares them with descriptors (a
scalar's :class:`Range` becomes the descriptor's ``floating_point_range`` / ``integer_range``, so
``ros2 param describe`` shows it) and gives every one a value of its declared type, empty lists
included (so ``ros2 param get`` / ``dump`` answer for all of them); a bad initial value raises a
:class:`ParameterError` naming the parameter and the fix. :class:`ParameterTable` then checks
every runtime change against the per-field validators plus a cross-field check. rclpy's
``set_parameters`` service applies a request parameter by parameter (each one accepted or
refused with its reason); ``set_parameters_atomically`` applies all of them or none.
"""
from __future__ import annotations

import difflib
import math
import re
import warnings
from dataclasses import dataclass
from typing import Any, Callable, Optional

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.parameter import Parameter

from robot_dynamics.exceptions import RobotDynamicsError
from robot_dynamics.yaml_io import YAMLInputError, load_yaml_file

Type = Parameter.Type


class ParameterError(RobotDynamicsError, ValueError):
    """A parameter value that the node refuses (at start: the node exits with status 1)."""


def model_from_parameters(values: dict, missing: str, joints=(), tool_frame=None):
    """The RobotModel a node's ``model`` / ``robot_description`` parameters name (``model`` wins).

    For a URDF, ``joints`` (when given and not all of the URDF's) are the movable ones, the others
    locked at zero. Raises ParameterError(``missing``) when neither parameter is set, and
    ModelLoadError naming the parameter when the model does not load.
    """
    from robot_dynamics import load_model
    from robot_dynamics.exceptions import GripperJointsWarning, ModelLoadError

    which = 'model' if values.get('model') else 'robot_description'
    source = values.get(which)
    if not source:
        raise ParameterError(missing)
    joints = list(joints or ())
    try:
        with warnings.catch_warnings():
            if joints:     # the gripper-joints warning is for a URDF loaded without `joints`
                warnings.simplefilter('ignore', GripperJointsWarning)
            model = load_model(source, tool_frame=tool_frame)
        if joints and model.urdf_xml is not None and set(joints) != set(model.joint_names):
            model = load_model(source, joints=joints, tool_frame=tool_frame)
    except ModelLoadError as exc:
        raise ModelLoadError(f'{exc} (parameter {which})') from exc
    return model


@dataclass(frozen=True)
class ParamSpec:
    name: str
    type: Any                      # rclpy Parameter.Type
    default: Any
    description: str
    read_only: bool = False
    validate: Optional[Callable[[Any], Optional[str]]] = None   # value -> reason, or None if fine

    def descriptor(self) -> ParameterDescriptor:
        d = ParameterDescriptor(name=self.name, type=self.type.value, description=self.description,
                                read_only=self.read_only)
        if isinstance(self.validate, Range):
            lo, hi = self.validate.descriptor_bounds
            if self.type == Type.INTEGER:
                d.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]
            elif self.type == Type.DOUBLE:
                d.floating_point_range = [FloatingPointRange(from_value=float(lo), to_value=float(hi),
                                                             step=0.0)]
        return d


# --- ranges of scalar parameters --------------------------------------------------------------

MAX_SECONDS = 1e6          # the longest time any parameter takes (11.6 days); also bounds periods
MAX_DEPTH = 100_000        # the deepest QoS history / queue a parameter takes


class Range:
    """Validator of a scalar in [lo, hi] (``lo_open``: lo itself excluded; ``off``: 0 is also
    accepted and means "off"); it is also the descriptor's range: [lo, hi], [0, hi] with ``off``."""

    def __init__(self, lo, hi, unit='', lo_open=False, off=False, what=None):
        self.lo, self.hi, self.unit, self.lo_open, self.off, self.what = lo, hi, unit, lo_open, off, what

    @property
    def descriptor_bounds(self):
        return (0 if self.off else self.lo), self.hi

    def phrase(self) -> str:
        unit = f' {self.unit}' if self.unit else ''
        if self.what:
            return f'{self.what} between {self.lo:g} and {self.hi:g}'
        if self.off:
            return (f'a finite number >= 0 and at most {self.hi:g}{unit} (0 = off, else at least '
                    f'{self.lo:g}{unit})')
        if isinstance(self.lo, int) and isinstance(self.hi, int):
            text = f'an integer from {self.lo} to {self.hi}{unit}'
        elif self.lo_open and self.lo == 0:
            text = f'a finite number > 0 and at most {self.hi:g}{unit}'
        elif self.lo == 0:
            text = f'a finite number >= 0 and at most {self.hi:g}{unit}'
        elif self.lo > 0:
            text = f'a finite number > 0 (from {self.lo:g} to {self.hi:g}{unit})'
        else:
            text = f'a finite number from {self.lo:g} to {self.hi:g}{unit}'
        return text

    def __call__(self, value):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return f'must be {self.phrase()}, got {value!r}'
        if isinstance(self.lo, int) and isinstance(self.hi, int) and not isinstance(value, int):
            return f'must be {self.phrase()}, got {value!r}'
        if self.off and value == 0:
            return None
        above = value > self.lo if self.lo_open else value >= self.lo
        if math.isfinite(value) and above and value <= self.hi:
            return None
        return f'must be {self.phrase()}, got {value}'

    def brief(self) -> str:
        """The range as the docs' tables write it: ``0 or [1e-06, 1e+06] s``, ``(0, 10]``."""
        if isinstance(self.lo, int) and isinstance(self.hi, int):
            text = f'[{self.lo}, {self.hi}]'
        else:
            text = f'{"(" if self.lo_open else "["}{self.lo:g}, {self.hi:g}]'
        return ('0 or ' if self.off else '') + text + (f' {self.unit}' if self.unit else '')

    def __repr__(self):
        return f'Range({self.lo!r}, {self.hi!r})'


MODEL_SOURCES = 'a bundled name (planar_2r, ur5e, puma560, ...: `robot-dynamics models`), a DH model YAML or URDF path, or URDF XML'


def model_specs(what: str, joints: str, when_empty: str = '') -> list:
    """The ``model``, ``robot_description`` and ``joints`` parameters every model-based node
    declares, in one wording: ``what`` the model is for, ``joints`` what the joint list means for
    this node, ``when_empty`` what happens with neither model parameter set."""
    return [
        ParamSpec('model', Type.STRING, '', f'{what}: {MODEL_SOURCES}; takes precedence over robot_description',
                  read_only=True),
        ParamSpec('robot_description', Type.STRING, '',
                  'URDF XML (the ROS convention); used when model is empty'
                  + (f'; both empty: {when_empty}' if when_empty else ''), read_only=True),
        ParamSpec('joints', Type.STRING_ARRAY, [], joints, read_only=True),
    ]


def in_range(lo, hi, unit='', lo_open=False):
    return Range(lo, hi, unit, lo_open=lo_open)


def seconds(lo=0.0, hi=MAX_SECONDS, off=False, what=None):
    """A time in seconds from ``lo`` to ``hi`` (with ``off``: or 0, meaning off)."""
    return Range(lo, hi, 's', off=off, what=what)


def depth(hi=MAX_DEPTH):
    """A QoS history depth / queue length: an integer from 1 to ``hi``."""
    return Range(1, hi)


# --- reusable validators (value -> reason or None) -------------------------------------------

def finite_list(min_value=None, allow_empty=True):
    def check(v):
        v = list(v)
        if not v and not allow_empty:
            return 'must not be empty'
        for x in v:
            if not math.isfinite(x):
                return f'every entry must be finite, got {v}'
            if min_value is not None and x < min_value:
                return f'every entry must be >= {min_value}, got {v}'
        return None
    return check


def positive(value):
    return None if math.isfinite(value) and value > 0 else f'must be a finite number > 0, got {value}'


def non_negative(value):
    return None if math.isfinite(value) and value >= 0 else f'must be a finite number >= 0, got {value}'


def one_of(*choices):
    def check(value):
        return None if value in choices else f'must be one of {", ".join(choices)}, got {value!r}'
    return check


DECODERS = ('layout', 'rclpy')


def decoder_spec(name: str, topic: str) -> 'ParamSpec':
    """The read-only parameter choosing how a node reads the bytes of ``topic``
    (:class:`robot_dynamics.ros.raw.LayoutDecoder` or rclpy's deserialize_message)."""
    return ParamSpec(name, Type.STRING, 'layout',
                     f'How {topic} bytes are read: layout (rclpy reads a message and its byte layout is '
                     'kept; the next ones with that same layout are read at its offsets, no Python message '
                     'built) or rclpy (deserialize_message for each). Both accept exactly the same bytes.',
                     read_only=True, validate=one_of(*DECODERS))


_ARRAYS = (Type.BYTE_ARRAY, Type.BOOL_ARRAY, Type.INTEGER_ARRAY, Type.DOUBLE_ARRAY, Type.STRING_ARRAY)
_TYPE_WORDS = {Type.BOOL: 'a bool (true/false)', Type.INTEGER: 'an integer', Type.STRING: 'a string',
               Type.DOUBLE: 'a double (with a decimal point: 1.0, not 1)',
               Type.DOUBLE_ARRAY: 'a list of doubles (with decimal points: [1.0, 2.0])',
               Type.STRING_ARRAY: 'a list of strings', Type.INTEGER_ARRAY: 'a list of integers',
               Type.BOOL_ARRAY: 'a list of bools'}


def declare(node, specs) -> dict:
    """Declare every spec on ``node``; return {name: value}. Raises ParameterError for a bad
    initial value (wrong type from a YAML/command line, or refused by its validator).

    Every parameter ends up with a value of its declared type, its default if no override names
    it, an empty list too (rclpy's ``get_parameters`` service answers nothing at all for a request
    that names a parameter without a value, and ``ros2 param dump`` asks for every name). Jazzy
    infers a declared type from the default, and ``[]`` would be a byte array; so each parameter is
    declared without a type first, its override (if any) checked here, and then given its typed
    descriptor and value with ``Node.set_descriptor``.
    """
    values = {}
    for spec in specs:
        try:
            node.declare_parameter(spec.name, None, ParameterDescriptor(dynamic_typing=True,
                                                                        description=spec.description))
        except Exception as exc:   # an invalid name, or declared twice: a bug of the node
            raise ParameterError(f'parameter {spec.name!r}: {exc}') from exc
        given = node.get_parameter(spec.name)
        if given.type_ == Type.NOT_SET:
            value = list(spec.default) if isinstance(spec.default, (list, tuple)) else spec.default
        elif given.type_ == spec.type or (spec.type in _ARRAYS and given.type_ in _ARRAYS
                                          and len(given.value) == 0):
            value = given.value if given.type_ == spec.type else []
        else:
            word = _TYPE_WORDS.get(spec.type, spec.type.name)
            raise ParameterError(f'parameter {spec.name!r} must be {word}, got {given.type_.name.lower()} '
                                 f'{given.value!r} ({spec.description})')
        if spec.validate is not None:
            reason = spec.validate(value)
            if reason:
                raise ParameterError(f'parameter {spec.name!r} {reason} ({spec.description})')
        typed = Parameter(spec.name, spec.type, list(value) if spec.type in _ARRAYS else value)
        try:
            node.set_descriptor(spec.name, spec.descriptor(), typed.get_parameter_value())
        except Exception as exc:   # InvalidParameterValueException: outside the descriptor's range
            raise ParameterError(f'parameter {spec.name!r}: {exc} ({spec.description})') from exc
        values[spec.name] = value
    if _command_line is not None:
        for text in unused_overrides(node, _command_line):
            node.get_logger().warning(text)
    return values


_command_line = None


def report_unused_overrides(argv):
    """Make :func:`declare` warn about the overrides of ``argv`` (the process's command line) that
    set no parameter of the node (see :func:`unused_overrides`); None: no check (in-process use)."""
    global _command_line
    _command_line = None if argv is None else list(argv)


class ParameterTable:
    """Validates runtime parameter changes as one batch and applies them only if all pass.

    Args:
        node: the rclpy node (parameters already declared with :func:`declare`).
        specs: the node's ParamSpec rows.
        cross_check: candidate {name: value} (all parameters, the batch applied) -> reason or None.
        apply: called with (candidate, changed_names) after a batch was accepted.
    """

    def __init__(self, node, specs, values, cross_check=None, apply=None):
        self.node = node
        self.specs = {s.name: s for s in specs}
        self.values = dict(values)
        self.cross_check = cross_check
        self.apply = apply
        self._pending = None
        self._refusal = None
        node.add_pre_set_parameters_callback(self._pre_set)
        node.add_on_set_parameters_callback(self._on_set)
        node.add_post_set_parameters_callback(self._post_set)

    def _pre_set(self, params):
        """rclpy checks a value against the descriptor's range before any on-set callback, and its
        reason is generic; so a value of the right type that a validator refuses is swapped here for
        the current value and the validator's reason is returned by :meth:`_on_set` (nothing of the
        request is applied)."""
        self._refusal = None
        out = []
        for p in params:
            spec = self.specs.get(p.name)
            if (spec is not None and not spec.read_only and p.type_ == spec.type and spec.validate is not None
                    and p.name in self.values):
                reason = spec.validate(p.value)
                if reason:
                    self._refusal = self._refusal or f'{p.name} {reason}'
                    p = Parameter(p.name, spec.type, self.values[p.name])
            out.append(p)
        return out

    def _on_set(self, params):
        if self._refusal is not None:
            reason, self._refusal = self._refusal, None
            return SetParametersResult(successful=False, reason=reason)
        candidate = dict(self.values)
        for p in params:
            spec = self.specs.get(p.name)
            if not p.name:     # rclpy's undeclared-parameter check lets the name '' through
                return SetParametersResult(successful=False, reason='a parameter name must not be empty')
            if spec is None:
                continue   # e.g. use_sim_time: not ours
            if spec.read_only:
                return SetParametersResult(successful=False, reason=f'{p.name} is read-only (set it at start)')
            if p.type_ != spec.type:
                return SetParametersResult(successful=False,
                                           reason=f'{p.name} must be {spec.type.name}, got {p.type_.name}')
            if spec.validate is not None:
                reason = spec.validate(p.value)
                if reason:
                    return SetParametersResult(successful=False, reason=f'{p.name} {reason}')
            candidate[p.name] = p.value
        if self.cross_check is not None:
            try:
                reason = self.cross_check(candidate)
            except Exception as exc:     # a bug must refuse the request, never end the node
                self.node.get_logger().error(f'set_parameters: checking {[p.name for p in params]} failed: '
                                             f'{type(exc).__name__}: {exc}')
                reason = f'the values could not be checked ({type(exc).__name__}: {exc}): nothing applied'
            if reason:
                return SetParametersResult(successful=False, reason=reason)
        self._pending = candidate
        return SetParametersResult(successful=True)

    def _post_set(self, params):
        candidate, self._pending = self._pending, None
        if candidate is None:
            return
        changed = [p.name for p in params if p.name in self.specs]
        self.values = candidate
        if self.apply is not None and changed:
            self.apply(candidate, changed)


_ROLE = re.compile(r':(?:class|mod|func|meth|attr|data|exc|obj|ref):`(~?)([^`]+)`')


def plain(text: str) -> str:
    """Docstring text without its Sphinx markup (roles, double backquotes) for a terminal."""
    text = _ROLE.sub(lambda m: m.group(2).rsplit('.', 1)[-1] if m.group(1) else m.group(2), text)
    return text.replace('``', '')


def help_text(title, description, specs, topics=()) -> str:
    """The ``--help`` text of a node: what it does, its topics and its parameters (plain text)."""
    lines = [title, '', description.strip(), '']
    if topics:
        lines.append('Topics:')
        lines += [f'  {t}' for t in topics]
        lines.append('')
    lines.append('Parameters (--ros-args -p name:=value, or --params-file FILE):')
    for s in specs:
        ro = ', read-only' if s.read_only else ''
        rng = f', {s.validate.phrase()}' if isinstance(s.validate, Range) else ''
        lines.append(f'  {s.name} ({s.type.name.lower()}{ro}, default {s.default!r}{rng})')
        lines.append(f'      {s.description}')
    lines += ['', 'Arguments other than --help go after --ros-args (a ROS 2 argument list); anything else '
              'is refused (exit status 2). A parameter override that names no parameter of this node, or a '
              'params file without a section for it, is reported as a warning.']
    return plain('\n'.join(lines))


# --- overrides that reach no parameter -------------------------------------------------------

def _ros_argument_values(argv):
    """The ``-p``/``--param`` rules and ``--params-file`` paths of the ``--ros-args`` sections."""
    rules, files = [], []
    in_ros, args = False, list(argv[1:])
    i = 0
    while i < len(args):
        tok = args[i]
        if tok == '--ros-args':
            in_ros = True
        elif tok == '--':
            in_ros = False
        elif in_ros and tok in ('-p', '--param', '--params-file') and i + 1 < len(args):
            (rules if tok != '--params-file' else files).append(args[i + 1])
            i += 1
        i += 1
    return rules, files


def _node_pattern(key: str):
    """The regular expression of a params-file node key (``/**``, ``/*/name``, ``ns/name``)."""
    parts = [p for p in key.split('/') if p]
    rx = ''
    for p in parts:
        rx += '(/[^/]+)*' if p == '**' else '/[^/]+' if p == '*' else '/' + re.escape(p)
    return re.compile(rx + r'\Z')


def _sections(data, prefix=''):
    """(node key, ros__parameters) of every section of a params file (nested keys joined)."""
    if not isinstance(data, dict):
        return
    for key, value in data.items():
        if key == 'ros__parameters':
            yield prefix or '/', value
        elif isinstance(value, dict):
            yield from _sections(value, f'{prefix}/{str(key).strip("/")}')


def _flat_names(params, prefix=''):
    for key, value in (params or {}).items():
        if isinstance(value, dict):
            yield from _flat_names(value, f'{prefix}{key}.')
        else:
            yield f'{prefix}{key}'


def unused_overrides(node, argv) -> list:
    """Warnings for the overrides in ``argv`` that set nothing on ``node``: a ``-p name:=value``
    or a params-file entry for this node naming a parameter it does not declare, and a params file
    without a section for this node (rclpy ignores both without a word)."""
    rules, files = _ros_argument_values(argv)
    fqn = node.get_fully_qualified_name()
    declared = list(node.list_parameters([], 0).names)
    unknown = []                              # (name, where)
    for rule in rules:
        lhs = rule.split(':=', 1)[0]
        target, _, name = lhs.rpartition(':')
        if target and target not in (node.get_name(), fqn):
            continue                          # -p other_node:name:=value
        if name and not node.has_parameter(name):
            unknown.append((name, f'-p {rule}'))
    warnings = []
    for path in files:
        try:
            data = load_yaml_file(path)
        except (OSError, YAMLInputError):
            continue                          # rcl has accepted it: nothing to add
        sections = list(_sections(data))
        mine = [(key, params) for key, params in sections if _node_pattern(key).match(fqn)]
        if not mine:
            keys = ', '.join(key for key, _ in sections) or 'none'
            warnings.append(f'params file {path} has no section for {fqn} (its sections: {keys}): nothing '
                            f'in it applies to this node; key its parameters by {fqn} or /**')
        for _, params in mine:
            unknown += [(n, f'params file {path}') for n in _flat_names(params) if not node.has_parameter(n)]
    for name, where in unknown:
        close = difflib.get_close_matches(name, declared, n=1)
        hint = f' (did you mean {close[0]}?)' if close else f'; see {node.get_name()} --help'
        warnings.append(f'parameter {name!r} ({where}) is not a parameter of {fqn}: ignored{hint}')
    return warnings
