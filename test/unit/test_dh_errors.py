"""Bad DH model files are refused with InvalidDHTable naming the file, the link and the field;
bad inputs to every public method raise a ValueError that says what was expected; bad link
names/indices raise UnknownLink."""
from __future__ import annotations

import copy
import math
import re

import numpy as np
import pytest
import yaml

import robot_dynamics as rd
from robot_dynamics import InvalidDHTable, ModelLoadError, UnknownLink

GOOD = {
    'name': 'two_link',
    'convention': 'standard',
    'gravity': [0.0, -9.81, 0.0],
    'links': [
        {'name': 'upper', 'joint': 'revolute', 'theta': 0.0, 'd': 0.0, 'a': 1.0, 'alpha': 0.0,
         'mass': 1.0, 'com': [-0.5, 0.0, 0.0],
         'inertia': {'ixx': 0.01, 'iyy': 0.08, 'izz': 0.08, 'ixy': 0.0, 'ixz': 0.0, 'iyz': 0.0}},
        {'name': 'fore', 'joint': 'revolute', 'theta': 0.0, 'd': 0.0, 'a': 0.8, 'alpha': 0.0,
         'mass': 0.7, 'com': [-0.4, 0.0, 0.0],
         'inertia': {'ixx': 0.005, 'iyy': 0.04, 'izz': 0.04, 'ixy': 0.0, 'ixz': 0.0, 'iyz': 0.0},
         'limits': {'lower': -2.0, 'upper': 2.0, 'velocity': 3.0, 'effort': 50.0}},
    ],
}


def write(tmp_path, raw, name='model.yaml'):
    path = tmp_path / name
    path.write_text(raw if isinstance(raw, str) else yaml.safe_dump(raw, sort_keys=False))
    return path


def broken(**changes):
    """GOOD with changes: ``fore__mass=value`` sets a field of link 'fore' (``DELETE`` removes
    it); a plain key sets (or, with ``DELETE``, removes) a top-level field."""
    raw = copy.deepcopy(GOOD)
    for key, value in changes.items():
        if '__' in key:
            link, fld = key.split('__', 1)
            row = next(r for r in raw['links'] if r['name'] == link)
            if value is DELETE:
                del row[fld]
            else:
                row[fld] = value
        elif value is DELETE:
            del raw[key]
        else:
            raw[key] = value
    return raw


DELETE = object()


def test_good_model_loads(tmp_path):
    m = rd.load_model(write(tmp_path, GOOD))
    assert m.dof == 2 and m.link_names == ('upper', 'fore')
    # a zero tensor (a point mass) is valid
    m = rd.load_model(write(tmp_path, broken(fore__inertia={k: 0.0 for k in
                                                            ('ixx', 'iyy', 'izz', 'ixy', 'ixz', 'iyz')})))
    assert m.mass_matrix([0.1, 0.2])[1, 1] == pytest.approx(0.7 * 0.4 ** 2, rel=1e-12)


FIELD_CASES = {
    # id: (changes, link named in the error, field named in the error)
    'missing_field': (dict(fore__a=DELETE), 'fore', 'a'),
    'missing_inertia_key': (dict(upper__inertia={'ixx': 0.01, 'iyy': 0.08, 'izz': 0.08}), 'upper', 'inertia'),
    'zero_mass': (dict(fore__mass=0.0), 'fore', 'mass'),
    'negative_mass': (dict(upper__mass=-2.0), 'upper', 'mass'),
    'word_mass': (dict(upper__mass='heavy'), 'upper', 'mass'),
    'list_mass': (dict(upper__mass=[1.0]), 'upper', 'mass'),
    'bool_d': (dict(fore__d=True), 'fore', 'd'),
    'infinite_expression': (dict(fore__theta='1/0'), 'fore', 'theta'),
    'non_symmetric_inertia': (dict(fore__inertia=[[0.04, 0.001, 0.0], [0.0, 0.04, 0.0], [0.0, 0.0, 0.005]]),
                              'fore', 'inertia'),
    'triangle_inequality': (dict(fore__inertia={'ixx': 0.01, 'iyy': 0.01, 'izz': 0.05,
                                                'ixy': 0.0, 'ixz': 0.0, 'iyz': 0.0}), 'fore', 'inertia'),
    'negative_principal_moment': (dict(upper__inertia={'ixx': -0.01, 'iyy': 0.08, 'izz': 0.08,
                                                       'ixy': 0.0, 'ixz': 0.0, 'iyz': 0.0}), 'upper', 'inertia'),
    # positive diagonal, but the products make an eigenvalue negative
    'indefinite_by_products': (dict(upper__inertia={'ixx': 0.05, 'iyy': 0.05, 'izz': 0.08,
                                                    'ixy': 0.2, 'ixz': 0.0, 'iyz': 0.0}), 'upper', 'inertia'),
    'unknown_joint_type': (dict(fore__joint='spherical'), 'fore', 'joint'),
    'nan_theta': (dict(fore__theta=float('nan')), 'fore', 'theta'),
    'inf_com': (dict(upper__com=[-0.5, float('inf'), 0.0]), 'upper', 'com[1]'),
    'inf_inertia': (dict(fore__inertia={'ixx': 0.005, 'iyy': float('inf'), 'izz': 0.04,
                                        'ixy': 0.0, 'ixz': 0.0, 'iyz': 0.0}), 'fore', 'inertia.iyy'),
    'com_wrong_length': (dict(fore__com=[0.0, 0.0]), 'fore', 'com'),
    'unknown_field': (dict(fore__masss=1.0), 'fore', 'masss'),
    'negative_damping': (dict(fore__damping=-0.1), 'fore', 'damping'),
    'bad_limits': (dict(fore__limits={'lower': 1.0, 'upper': -1.0}), 'fore', 'limits'),
}


@pytest.mark.parametrize('case', list(FIELD_CASES))
def test_bad_link_field_is_refused(tmp_path, case):
    changes, link, fld = FIELD_CASES[case]
    path = write(tmp_path, broken(**changes))
    with pytest.raises(InvalidDHTable) as info:
        rd.load_model(path)
    err = info.value
    msg = str(err)
    assert err.source == str(path) and str(path) in msg, msg
    assert err.link == link and repr(link) in msg, msg
    assert err.field == fld and repr(fld) in msg, msg
    assert isinstance(err, ModelLoadError) and isinstance(err, ValueError)


def test_non_finite_yaml_spellings(tmp_path):
    """YAML's own .nan / .inf spellings are refused too."""
    text = yaml.safe_dump(GOOD, sort_keys=False).replace('alpha: 0.0', 'alpha: .inf', 1)
    path = write(tmp_path, text)
    with pytest.raises(InvalidDHTable, match=r"link 'upper'.*field 'alpha'.*finite") as info:
        rd.load_model(path)
    assert str(path) in str(info.value)
    path = write(tmp_path, yaml.safe_dump(GOOD, sort_keys=False).replace('d: 0.0', 'd: .nan', 2), 'b.yaml')
    with pytest.raises(InvalidDHTable, match=r"link 'upper'.*field 'd'"):
        rd.load_model(path)


TOP_CASES = {
    'bad_convention': (dict(convention='craig'), 'convention'),
    'missing_gravity': (dict(gravity=DELETE), 'gravity'),
    'gravity_nan': (dict(gravity=[0.0, float('nan'), 0.0]), 'gravity[1]'),
    'unknown_top_field': (dict(gravty=[0.0, 0.0, -9.81]), 'gravty'),
    'empty_links': (dict(links=[]), 'links'),
}


@pytest.mark.parametrize('case', list(TOP_CASES))
def test_bad_top_level_field_is_refused(tmp_path, case):
    changes, fld = TOP_CASES[case]
    path = write(tmp_path, broken(**changes))
    with pytest.raises(InvalidDHTable) as info:
        rd.load_model(path)
    err = info.value
    assert err.source == str(path) and str(path) in str(err)
    assert err.field == fld and repr(fld) in str(err), str(err)


def test_duplicate_name_is_refused(tmp_path):
    raw = copy.deepcopy(GOOD)
    raw['links'][1]['name'] = 'upper'
    path = write(tmp_path, raw)
    with pytest.raises(InvalidDHTable) as info:
        rd.load_model(path)
    msg = str(info.value)
    assert str(path) in msg and "'name'" in msg and 'upper' in msg and 'duplicate' in msg, msg


def test_unreadable_sources(tmp_path):
    path = write(tmp_path, 'name: [unclosed', 'bad.yaml')
    with pytest.raises(InvalidDHTable, match='not valid YAML') as info:
        rd.load_model(path)
    assert str(path) in str(info.value)
    path = write(tmp_path, '- just\n- a list\n', 'list.yaml')
    with pytest.raises(InvalidDHTable, match='mapping'):
        rd.load_model(path)
    # dict sources report the link and field too
    with pytest.raises(InvalidDHTable, match=r"link 'fore'.*field 'mass'"):
        rd.load_model(broken(fore__mass=0.0))


# --- inputs of the public methods ------------------------------------------------------------------

@pytest.fixture(scope='module')
def model():
    return rd.load_model(GOOD)


N = 2
Q, QD, QDD = np.array([0.3, -0.4]), np.array([0.5, 0.1]), np.array([-1.0, 2.0])
# method: the joint-vector arguments (name, valid value) in order; extra keyword args
METHODS = {
    'mass_matrix': ([('q', Q)], {}),
    'gravity_torque': ([('q', Q)], {}),
    'potential_energy': ([('q', Q)], {}),
    'forward_kinematics': ([('q', Q)], {}),
    'link_pose': ([('q', Q)], {'link': 'fore'}),
    'point_position': ([('q', Q)], {'link': 1, 'point': [0.1, 0.0, 0.0]}),
    'jacobian': ([('q', Q)], {'link': 'upper'}),
    'singular_values': ([('q', Q)], {}),
    'manipulability': ([('q', Q)], {}),
    'is_singular': ([('q', Q)], {}),
    'static_torques': ([('q', Q)], {'wrench': [1.0, 0, 0, 0, 0, 0]}),
    'coriolis_matrix': ([('q', Q), ('qd', QD)], {}),
    'coriolis_torque': ([('q', Q), ('qd', QD)], {}),
    'nonlinear_effects': ([('q', Q), ('qd', QD)], {}),
    'kinetic_energy': ([('q', Q), ('qd', QD)], {}),
    'total_energy': ([('q', Q), ('qd', QD)], {}),
    'joint_friction_torque': ([('qd', QD)], {}),
    'inverse_dynamics': ([('q', Q), ('qd', QD), ('qdd', QDD)], {}),
    'forward_dynamics': ([('q', Q), ('qd', QD), ('tau', QDD)], {}),
}
BAD_INPUTS = {
    'too_short': (np.array([0.1]), r'expected .*\(2,\)|expected 2'),
    'too_long': ([0.1, 0.2, 0.3], r'expected .*\(2,\)|expected 2'),
    'column': (np.array([[0.1], [0.2]]), r'expected shape \(2,\).*got shape \(2, 1\)'),
    # (N, n) is a batch of N samples; a batch of the wrong width is refused
    'row_matrix': (np.array([[0.1, 0.2, 0.3]]), r'expected shape \(2,\).*got shape \(1, 3\)'),
    'scalar': (0.5, r'expected .*\(2,\)|expected 2'),
    'nan': (np.array([0.1, np.nan]), r'non-finite.*fore_joint'),
    'inf': ([np.inf, 0.0], r'non-finite.*upper_joint'),
    'text': (['a', 'b'], r'expected 2 numbers'),
    'none': (None, r'expected'),
}
# inverse_dynamics(q, qd=None, qdd=None) means q̇ = q̈ = 0 (test_model_api.py), not a bad input
DEFAULTS_TO_ZERO = {('inverse_dynamics', 'qd', 'none'), ('inverse_dynamics', 'qdd', 'none')}
ARG_CASES = [pytest.param(meth, i, bad,
                          id=f'{meth}-{args[i][0]}-{bad}')
             for meth, (args, _) in METHODS.items() for i in range(len(args)) for bad in BAD_INPUTS
             if (meth, args[i][0], bad) not in DEFAULTS_TO_ZERO]


def call(model, method, args, kwargs):
    return getattr(model, method)(*args, **kwargs)


@pytest.mark.parametrize('method,index,bad', ARG_CASES)
def test_bad_joint_vector_raises_value_error(model, method, index, bad):
    args, kwargs = METHODS[method]
    values = [v for _, v in args]
    name = args[index][0]
    values[index], pattern = BAD_INPUTS[bad]
    with pytest.raises(ValueError) as info:
        call(model, method, values, kwargs)
    msg = str(info.value)
    assert msg.startswith(f'{name}:'), f'{method}: the message should name {name!r}: {msg}'
    assert re.search(pattern, msg), f'{method}({bad}): {msg!r} does not match {pattern!r}'
    assert not isinstance(info.value, UnknownLink)


CONVERSIONS = {'list': lambda v: v.tolist(), 'int': lambda v: np.round(v).astype(int),
               'float32': lambda v: v.astype(np.float32), 'readonly': lambda v: readonly(v),
               'strided': lambda v: np.repeat(v, 2)[::2]}


def readonly(v):
    v = v.copy()
    v.flags.writeable = False
    return v


@pytest.mark.parametrize('conversion', list(CONVERSIONS))
@pytest.mark.parametrize('method', list(METHODS))
def test_other_array_likes_are_accepted(model, method, conversion):
    """A plain list, an integer or float32 array, a read-only or strided view: the same result
    as the float64 array of the same values."""
    args, kwargs = METHODS[method]
    converted = [CONVERSIONS[conversion](v) for _, v in args]
    expected = call(model, method, [np.asarray(v, dtype=float) for v in converted], kwargs)
    got = call(model, method, converted, kwargs)
    if isinstance(expected, dict):
        assert list(got) == list(expected)
        for k in expected:
            np.testing.assert_array_equal(got[k], expected[k])
    else:
        np.testing.assert_array_equal(np.asarray(got), np.asarray(expected))


def test_mixed_dimensions_do_not_slip_through(model):
    """q 0-d and qd (n, 1): the dimension sum is right, the shapes are not."""
    with pytest.raises(ValueError, match=r'^q:'):
        model.inverse_dynamics(np.float64(0.1), QD.reshape(2, 1), QDD)
    with pytest.raises(ValueError, match=r'^q:'):
        model.forward_dynamics(np.float64(0.1), QD.reshape(2, 1), QDD)
    with pytest.raises(ValueError, match=r'^q:'):
        model.nonlinear_effects(np.float64(0.1), np.zeros((2, 2)))


def test_overflowing_result_raises(model):
    """A result that overflows (C q̇ with q̇ = 1e200) is an error, never an inf returned."""
    with pytest.raises(ValueError, match='not finite|too large'):
        model.inverse_dynamics(Q, np.array([1e200, 1e200]), QDD)
    with pytest.raises(ValueError, match='not finite|too large'):
        model.forward_dynamics(Q, np.array([1e200, 1e200]), QDD)


def test_inputs_are_not_modified(model):
    q, qd, qdd = Q.copy(), QD.copy(), QDD.copy()
    model.inverse_dynamics(q, qd, qdd)
    model.forward_dynamics(q, qd, qdd)
    np.testing.assert_array_equal(q, Q)
    np.testing.assert_array_equal(qd, QD)
    np.testing.assert_array_equal(qdd, QDD)


def test_results_are_not_shared_between_calls(model):
    """A returned array is the caller's: the next call does not overwrite it."""
    for method in ('mass_matrix', 'gravity_torque'):
        first = getattr(model, method)(Q)
        kept = np.array(first, copy=True)
        getattr(model, method)(Q + 0.5)
        np.testing.assert_array_equal(first, kept, err_msg=method)
    for method, args in (('inverse_dynamics', (Q, QD, QDD)), ('forward_dynamics', (Q, QD, QDD)),
                         ('nonlinear_effects', (Q, QD))):
        first = getattr(model, method)(*args)
        kept = np.array(first, copy=True)
        getattr(model, method)(*[a + 0.5 for a in args])
        np.testing.assert_array_equal(first, kept, err_msg=method)


@pytest.mark.parametrize('kw,value,pattern', [
    ('point', [0.1, 0.2], 'point'), ('point', [0.1, np.nan, 0.0], 'point')])
def test_bad_point(model, kw, value, pattern):
    for method in ('point_position', 'jacobian'):
        with pytest.raises(ValueError, match=pattern):
            getattr(model, method)(Q, 'fore', **{kw: value})


@pytest.mark.parametrize('wrench', [[1.0, 0.0, 0.0], [0, 0, 0, 0, 0, np.inf], np.zeros((6, 1))])
def test_bad_wrench(model, wrench):
    with pytest.raises(ValueError, match=r'^wrench: expected 6 finite numbers'):
        model.static_torques(Q, wrench)


LINK_METHODS = {
    'link_pose': {}, 'point_position': {'point': [0, 0, 0]}, 'jacobian': {},
    'singular_values': {}, 'manipulability': {}, 'is_singular': {},
    'static_torques': {'wrench': [1.0, 0, 0, 0, 0, 0]},
}


@pytest.mark.parametrize('link', ['forearm', 0, 3, -1, True, 1.0, ''])
@pytest.mark.parametrize('method', list(LINK_METHODS))
def test_unknown_link(model, method, link):
    with pytest.raises(UnknownLink) as info:
        getattr(model, method)(Q, link=link, **LINK_METHODS[method])
    msg = str(info.value)
    assert 'upper' in msg and 'fore' in msg, f'the message should list the links: {msg}'


def test_link_by_name_index_and_tool(model):
    np.testing.assert_array_equal(model.link_pose(Q, 'fore'), model.link_pose(Q, 2))
    np.testing.assert_array_equal(model.link_pose(Q, np.int64(1)), model.link_pose(Q, 'upper'))
    np.testing.assert_array_equal(model.link_pose(Q), model.link_pose(Q, model.tool_frame))
    assert model.frame_id(None) == model.frame_id(model.tool_frame)


@pytest.mark.parametrize('value', [[0.0, -9.81], [0.0, float('nan'), 0.0], np.zeros((3, 1)),
                                   'down'])
def test_bad_gravity(model, value):
    m = model.copy()
    with pytest.raises(ValueError, match='gravity: expected 3 finite numbers'):
        m.gravity = value
    np.testing.assert_array_equal(m.gravity, [0.0, -9.81, 0.0])


@pytest.mark.parametrize('kwargs,pattern', [
    (dict(mass_scale=0.0), 'mass_scale'), (dict(mass_scale=math.nan), 'mass_scale'),
    (dict(payload_mass=-1.0), 'payload_mass')])
def test_bad_scaled(model, kwargs, pattern):
    with pytest.raises(ValueError, match=pattern):
        model.scaled(**kwargs)
