"""The torque_controller's parameter table, its example params file and its documentation agree
(no node is started: the table and the file are plain data)."""
from pathlib import Path

import pytest
import yaml

from robot_dynamics.control.controller import DEFAULTS
from robot_dynamics.nodes.torque_controller import SPECS, make_help
from robot_dynamics.ros.params import Type

REPO = Path(__file__).resolve().parents[2]
PY_TYPES = {Type.STRING: str, Type.BOOL: bool, Type.INTEGER: int, Type.DOUBLE: float}


def spec(name):
    return next(s for s in SPECS if s.name == name)


def test_example_params_file_matches_the_declared_types():
    data = yaml.safe_load((REPO / 'config' / 'torque_controller.yaml').read_text())
    params = data['torque_controller']['ros__parameters']
    for name, value in params.items():
        s = spec(name)
        if s.type in PY_TYPES:
            assert type(value) is PY_TYPES[s.type], (name, value)    # 100 is not 100.0
        elif s.type == Type.DOUBLE_ARRAY:
            assert all(type(x) is float for x in value), (name, value)
        if s.validate is not None:
            assert s.validate(value) is None, (name, value)


def test_defaults_are_valid_and_shared_with_the_core():
    for s in SPECS:
        if s.validate is not None:
            assert s.validate(s.default) is None, s.name
        if s.type in PY_TYPES:
            assert type(s.default) is PY_TYPES[s.type], s.name
    for name, value in DEFAULTS.items():
        assert spec(name).default == value, name
    assert all(s.description for s in SPECS)


@pytest.mark.parametrize('name, value', [('kp', [-1.0]), ('bandwidth', 0.0), ('kd', [float('nan')]),
                                         ('damping_ratio', -1.0), ('bandwidth', float('inf')),
                                         ('effort_limits', [0.0]), ('gravity', [0.0, 1.0]),
                                         ('control_law', 'pid'), ('state_timeout', -0.1),
                                         ('state_qos_reliability', 'fast'), ('state_qos_depth', 0),
                                         ('cartesian_stiffness', [1000.0] * 5),
                                         ('cartesian_stiffness', [1000.0, 1000.0, 0.0, 10.0, 10.0, 10.0]),
                                         ('cartesian_damping_ratio', 0.0), ('nullspace_stiffness', -1.0),
                                         ('manipulability_threshold', float('nan'))])
def test_validators_refuse_with_a_reason(name, value):
    reason = spec(name).validate(value)
    assert isinstance(reason, str) and reason


def test_help_and_readme_list_every_parameter():
    text = make_help()
    doc = (REPO / 'doc' / 'torque_controller.md').read_text()
    for s in SPECS:
        assert f'  {s.name} (' in text, s.name
        assert f'`{s.name}`' in doc, f'{s.name} missing from doc/torque_controller.md'
