"""Parameters declared from one table, validated as a whole, applied all-or-nothing.

Each node lists its parameters as :class:`ParamSpec` rows (name, type, default, description with
units, optional validator returning a reason). :func:`declare` declares them with descriptors and
refuses bad initial values with a :class:`ParameterError` naming the parameter and the fix;
:class:`ParameterTable` then checks every runtime ``set_parameters`` batch against the per-field
validators plus a cross-field check, so a bad value is refused with a reason and nothing of the
batch is applied.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Optional

from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.parameter import Parameter

from robot_dynamics.exceptions import RobotDynamicsError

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
    from robot_dynamics.exceptions import ModelLoadError

    which = 'model' if values.get('model') else 'robot_description'
    source = values.get(which)
    if not source:
        raise ParameterError(missing)
    joints = list(joints or ())
    try:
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
        return ParameterDescriptor(name=self.name, type=self.type.value, description=self.description,
                                   read_only=self.read_only)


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


def declare(node, specs) -> dict:
    """Declare every spec on ``node``; return {name: value}. Raises ParameterError for a bad
    initial value (wrong type from a YAML/command line, or refused by its validator)."""
    from rclpy.exceptions import ParameterUninitializedException

    values = {}
    for spec in specs:
        # Jazzy infers a parameter's type from its default, and an empty list becomes a BYTE_ARRAY:
        # declare those (and None) by type, so overrides are checked against the right type.
        by_type = spec.default is None or (isinstance(spec.default, (list, tuple)) and not spec.default)
        try:
            node.declare_parameter(spec.name, spec.type if by_type else spec.default, spec.descriptor())
        except Exception as exc:   # InvalidParameterTypeException and friends
            raise ParameterError(f'parameter {spec.name!r}: {exc} (expected {spec.type.name}: '
                                 f'{spec.description})') from exc
        try:
            value = node.get_parameter(spec.name).value
        except ParameterUninitializedException:
            value = list(spec.default) if isinstance(spec.default, (list, tuple)) else spec.default
        if spec.validate is not None:
            reason = spec.validate(value)
            if reason:
                raise ParameterError(f'parameter {spec.name!r} {reason} ({spec.description})')
        values[spec.name] = value
    return values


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
        node.add_on_set_parameters_callback(self._on_set)
        node.add_post_set_parameters_callback(self._post_set)

    def _on_set(self, params):
        candidate = dict(self.values)
        for p in params:
            spec = self.specs.get(p.name)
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
            reason = self.cross_check(candidate)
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


def help_text(title, description, specs, topics=()) -> str:
    """The ``--help`` text of a node: what it does, its topics and its parameters."""
    lines = [title, '', description.strip(), '']
    if topics:
        lines.append('Topics:')
        lines += [f'  {t}' for t in topics]
        lines.append('')
    lines.append('Parameters (--ros-args -p name:=value, or --params-file FILE):')
    for s in specs:
        ro = ', read-only' if s.read_only else ''
        lines.append(f'  {s.name} ({s.type.name.lower()}{ro}, default {s.default!r})')
        lines.append(f'      {s.description}')
    return '\n'.join(lines)
