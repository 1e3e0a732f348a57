"""Expressions over named parameters in DH model files (``parameters:`` + string fields).

Numeric loading substitutes the nominal values, so a file written with expressions gives the same
model as the same file written with numbers; the expressions are kept for ``derive``; unknown
names, unsafe constructs and bad parameter names are refused with the file, link and field;
every existing model file still loads exactly as before (and without importing SymPy)."""
from __future__ import annotations

import copy
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import sympy as sp
import yaml

import robot_dynamics as rd
from robot_dynamics import InvalidDHTable
from robot_dynamics.model.dh import load_dh_file, parse_dh
from robot_dynamics.model.expressions import ExpressionError, nominal_value, parse_expression
from robot_dynamics.model.loader import bundled_models

REPO = Path(__file__).resolve().parents[2]

NUMERIC = {
    'name': 'elbow',
    'convention': 'standard',
    'gravity': [0.0, -9.81, 0.0],
    'links': [
        {'name': 'upper', 'joint': 'revolute', 'theta': 0.0, 'd': 0.0, 'a': 1.0, 'alpha': 0.0,
         'mass': 2.0, 'com': [-0.5, 0.0, 0.0],
         'inertia': {'ixx': 0.01, 'iyy': 0.16666666666666666, 'izz': 0.16666666666666666,
                     'ixy': 0.0, 'ixz': 0.0, 'iyz': 0.0}},
        {'name': 'fore', 'joint': 'revolute', 'theta': 0.0, 'd': 0.0, 'a': 0.8,
         'alpha': 1.5707963267948966, 'mass': 1.2, 'com': [-0.4, 0.0, 0.0],
         'inertia': {'ixx': 0.005, 'iyy': 0.064, 'izz': 0.064, 'ixy': 0.0, 'ixz': 0.0, 'iyz': 0.0},
         'armature': 0.02, 'damping': 0.3},
    ],
}

SYMBOLIC = {
    'name': 'elbow',
    'convention': 'standard',
    'parameters': {'m1': 2.0, 'm2': 1.2, 'l1': 1.0, 'l2': 0.8, 'g': 9.81, 'Jm': 2e-6, 'r': 100,
                   'b': 0.3, 'twist': 'pi/2'},
    'gravity': [0, '-g', 0],
    'links': [
        {'name': 'upper', 'joint': 'revolute', 'theta': 0, 'd': 0, 'a': 'l1', 'alpha': 0,
         'mass': 'm1', 'com': ['-l1/2', 0, 0],
         'inertia': {'ixx': 0.01, 'iyy': 'm1*l1**2/12', 'izz': 'm1*l1^2/12',
                     'ixy': 0, 'ixz': 0, 'iyz': 0}},
        {'name': 'fore', 'joint': 'revolute', 'theta': 0, 'd': 0, 'a': 'l2', 'alpha': 'twist',
         'mass': 'm2', 'com': ['-l2/2', 0, 0],
         'inertia': {'ixx': 0.005, 'iyy': 'm2*l2**2/12', 'izz': 'm2 * l2 ** 2 / 12',
                     'ixy': 0, 'ixz': 0, 'iyz': 0},
         'armature': 'r**2*Jm', 'damping': 'b'},
    ],
}


def write(tmp_path, raw, name='arm.yaml'):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    return path


def with_field(link, field, value, raw=SYMBOLIC):
    new = copy.deepcopy(raw)
    if link is None:
        new[field] = value
    else:
        new['links'][link][field] = value
    return new


def test_expressions_load_to_the_nominal_model():
    a, b = rd.load_model(NUMERIC), rd.load_model(SYMBOLIC)
    rng = np.random.default_rng(1)
    for _ in range(3):
        q, qd, qdd = rng.uniform(-2, 2, (3, 2))
        np.testing.assert_allclose(b.mass_matrix(q), a.mass_matrix(q), rtol=1e-15, atol=1e-15)
        np.testing.assert_allclose(b.inverse_dynamics(q, qd, qdd), a.inverse_dynamics(q, qd, qdd),
                                   rtol=1e-14, atol=1e-14)
    assert b.gravity.tolist() == [0.0, -9.81, 0.0]
    fore = b.dh.links[1]
    assert fore.alpha == math.pi / 2 and fore.armature == pytest.approx(0.02, rel=1e-15)


def test_parameters_and_expressions_are_kept():
    dh = parse_dh(SYMBOLIC)
    assert dh.parameters == {'m1': 2.0, 'm2': 1.2, 'l1': 1.0, 'l2': 0.8, 'g': 9.81, 'Jm': 2e-6,
                             'r': 100.0, 'b': 0.3, 'twist': math.pi / 2}
    m1, l1, g = (sp.Symbol(n, real=True) for n in ('m1', 'l1', 'g'))
    e = dh.expressions
    assert e[(0, 'mass')] == m1
    assert e[(0, 'com[0]')] == -l1 / 2
    assert e[(0, 'inertia.izz')] == m1 * l1 ** 2 / 12          # ^ is a power, as in the lecture
    assert e[(None, 'gravity[1]')] == -g
    assert (0, 'theta') not in e                                 # plain numbers are not recorded
    assert not parse_dh(NUMERIC).expressions and not parse_dh(NUMERIC).parameters


def test_inertia_matrix_form_takes_expressions():
    raw = with_field(0, 'inertia', [['0.01', 0, 0], [0, 'm1*l1**2/12', 0], [0, 0, 'm1*l1**2/12']])
    dh = parse_dh(raw)
    assert dh.links[0].inertia[2, 2] == pytest.approx(2.0 / 12, rel=1e-15)
    assert (0, 'inertia[2][2]') in dh.expressions


@pytest.mark.parametrize('link, field, value, where', [
    (0, 'mass', 'm3', "link 'upper': field 'mass'"),
    (1, 'com', ['-l2/2', 'y0', 0], "link 'fore': field 'com[1]'"),
    (None, 'gravity', [0, '-G', 0], "field 'gravity[1]'"),
    (0, 'inertia', {'ixx': 0.01, 'iyy': 'Iyy', 'izz': 0.1, 'ixy': 0, 'ixz': 0, 'iyz': 0},
     "link 'upper': field 'inertia.iyy'"),
])
def test_unknown_name_is_refused_with_file_link_and_field(tmp_path, link, field, value, where):
    path = write(tmp_path, with_field(link, field, value))
    with pytest.raises(InvalidDHTable) as info:
        load_dh_file(path)
    msg = str(info.value)
    assert str(path) in msg and where in msg and 'unknown name' in msg and 'parameters' in msg


MARKER = Path('/tmp/robot_dynamics_expression_was_executed')


@pytest.mark.parametrize('text', [
    "__import__('os').system('touch /tmp/robot_dynamics_expression_was_executed')",
    "().__class__.__bases__[0].__subclasses__()",
    'm1.func', 'l1[0]', 'lambda: 1', '[m1]', '"m1"', 'm1 if l1 else l2', 'eval("1")',
    'open("/etc/passwd")', 'Symbol("x")', 'm1 == 1', 'm1 and l1', '2**3**4', '10**100', 'sin',
    'sin(m1, l1)', 'sqrt(-1)', '1/0', '', '   ', 'm1 +', 'x = 1', '1e400',
])
def test_unsafe_or_invalid_expressions_are_refused(text):
    MARKER.unlink(missing_ok=True)
    with pytest.raises(InvalidDHTable, match="link 'upper': field 'a'"):
        parse_dh(with_field(0, 'a', text))
    assert not MARKER.exists()


@pytest.mark.parametrize('text, value', [
    ('pi/2', math.pi / 2), ('-(l1 - 0.25)', -0.75), ('sqrt(l1**2 + l2^2)', math.hypot(1.0, 0.8)),
    ('atan2(l2, l1)', math.atan2(0.8, 1.0)), ('2*cos(pi/3)', 1.0), ('+l1', 1.0), ('3', 3.0),
    ('exp(log(l2))', 0.8),
])
def test_allowed_expressions_evaluate(text, value):
    assert parse_dh(with_field(0, 'a', text)).links[0].a == pytest.approx(value, rel=1e-15)


@pytest.mark.parametrize('name, reason', [
    ('q1', 'joint symbols'), ('qd2', 'joint symbols'), ('qdd3', 'joint symbols'), ('I', 'reserved'),
    ('pi', 'reserved'), ('sin', 'reserved'), ('lambda', 'keyword'), ('1a', 'identifier'),
    ('_x', 'identifier'), ('a-b', 'identifier'), ('q', 'reserved'),
])
def test_bad_parameter_names_are_refused(name, reason):
    raw = copy.deepcopy(SYMBOLIC)
    raw['parameters'][name] = 1.0
    with pytest.raises(InvalidDHTable, match=f"field 'parameters.{name}'.*{reason}"):
        parse_dh(raw)


@pytest.mark.parametrize('value', ['m2 * 2', 'nan_value', [1.0], None, True, float('inf')])
def test_bad_parameter_values_are_refused(value):
    raw = copy.deepcopy(SYMBOLIC)
    raw['parameters']['m1'] = value
    with pytest.raises(InvalidDHTable, match="field 'parameters.m1'"):
        parse_dh(raw)


def test_parameters_must_be_a_mapping():
    with pytest.raises(InvalidDHTable, match="field 'parameters'.*mapping"):
        parse_dh(with_field(None, 'parameters', [1, 2]))


def test_the_physical_checks_apply_to_the_nominal_values():
    with pytest.raises(InvalidDHTable, match="link 'upper': field 'mass'.*> 0"):
        parse_dh(with_field(0, 'mass', '-m1'))
    bad = {'ixx': 0.01, 'iyy': 'm1', 'izz': '5*m1', 'ixy': 0, 'ixz': 0, 'iyz': 0}
    with pytest.raises(InvalidDHTable, match="link 'upper': field 'inertia'.*triangle"):
        parse_dh(with_field(0, 'inertia', bad))


def existing_model_files():
    files = [p for p in bundled_models().values() if p.suffix in ('.yaml', '.yml')]
    for folder in (REPO / 'test' / 'data' / 'textbook' / 'models', REPO.parent / 'shared' / 'textbook' / 'models'):
        if folder.is_dir():
            files += sorted(folder.glob('*.yaml'))
            break
    return files


@pytest.mark.parametrize('path', existing_model_files(), ids=lambda p: p.name)
def test_every_existing_file_loads_its_numbers_unchanged(path):
    raw = yaml.safe_load(path.read_text())
    dh = load_dh_file(path)
    if not raw.get('parameters'):
        assert dh.expressions == {} and dh.parameters == {}
        for lk, row in zip(dh.links, raw['links']):
            for field in ('theta', 'd', 'a', 'alpha', 'mass'):
                assert getattr(lk, field) == float(row[field])
            assert lk.com.tolist() == [float(v) for v in row['com']]
    else:
        assert set(dh.parameters) == set(raw['parameters']) and dh.expressions


def test_plain_files_do_not_import_sympy():
    code = ('import sys, robot_dynamics as rd; rd.load_model("planar_2r"); '
            'print("sympy" in sys.modules)')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == 'False'


# --- the cost of an expression is bounded (issue 16, item 6) -----------------------------------

HOSTILE = ['(((9**64)**64)**64)**64', '((((9**64)**64)**64)**64)**64', 'exp(exp(exp(100)))',
           'exp(exp(100))', '(2**64)**64 / 3']


@pytest.mark.parametrize('text', HOSTILE)
def test_inspect_refuses_a_costly_expression_quickly_naming_the_field(capsys, tmp_path, text):
    import time

    from robot_dynamics.cli.main import main as dispatcher
    from robot_dynamics.paths import robots_dir
    path = tmp_path / 'hostile.yaml'
    raw = yaml.safe_load((robots_dir() / 'planar_2r.yaml').read_text())
    raw['links'][1]['mass'] = text
    path.write_text(yaml.safe_dump(raw))
    t0 = time.process_time()
    status = dispatcher(['inspect', str(path)])
    cpu = time.process_time() - t0
    out, err = capsys.readouterr()
    assert status == 1 and out == ''
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "field 'mass'" in lines[0] and 'exceeds 1e300' in lines[0], err
    assert cpu < 20, f'{cpu:.1f} s of CPU to refuse {text}'   # generous: the old code spent 50 s to minutes


def test_ordinary_powers_and_exponentials_are_accepted():
    names = {'m1': 2.0, 'l1': 0.5}
    for text, want in (('m1**2 + (l1/2)**3', 4.015625),
                       ('exp(3)*sqrt(2)/pi', math.exp(3) * math.sqrt(2) / math.pi),
                       ('9**64', 9.0 ** 64), ('1/(l1**10)', 1024.0)):
        assert math.isclose(nominal_value(parse_expression(text, names), names), want, rel_tol=1e-12)


def test_deep_nesting_is_refused():
    with pytest.raises(ExpressionError, match='nested deeper'):
        parse_expression('(' * 40 + '1' + '+1)' * 40, {})
