"""Every textbook reference case (test/data/textbook/cases.json) through the public API and
through the textbook (Euler–Lagrange) decomposition.

One test id per case / state / expected key (points and link frames split per point/frame and
per sub-key), for each route:

* ``api``: ``RobotModel`` methods (mass_matrix, coriolis_matrix, coriolis_torque,
  gravity_torque, inverse_dynamics, kinetic_energy, potential_energy differences,
  point_position, jacobian(q, link, point), link_pose, the determinant of Jacobian rows,
  static_torques);
* ``textbook``: ``model.textbook`` (mass_matrix, coriolis_matrix, gravity_torque,
  inverse_dynamics, kinetic_energy, potential_energy, link_frames, and com_jacobians for points
  that are a link's centre of mass).

Tolerance (cases.json): ``max|actual − expected| ≤ atol + rtol · max|expected|`` per array.
The checks are enumerated generically from each state's ``expected`` tree; a key this file does
not know fails (it is never skipped), and :func:`test_every_expected_value_is_checked` counts
the expected arrays of cases.json independently of the enumeration.
"""
from __future__ import annotations

import functools
import json
import os
from pathlib import Path

import numpy as np
import pytest
import yaml

import robot_dynamics as rd

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
# Same lookup order as test/conftest.py's textbook_dir fixture (collection needs the data before
# fixtures run, to make one test id per check).
_CANDIDATES = [Path(p) for p in [os.environ.get('ROBOT_DYNAMICS_TEXTBOOK')] if p] + [
    REPO / 'test' / 'data' / 'textbook', REPO.parent / 'shared' / 'textbook']
TEXTBOOK = next((p for p in _CANDIDATES if (p / 'cases.json').exists()), None)
DATA = json.loads((TEXTBOOK / 'cases.json').read_text()) if TEXTBOOK else {'cases': []}
CASES = {c['name']: c for c in DATA['cases']}
RTOL = DATA.get('tolerance', {}).get('rtol', 1e-9)
ATOL = DATA.get('tolerance', {}).get('atol', 1e-12)

# keys of the expected tree that are inputs of a check, not values to compare
INPUT_FIELDS = {'link', 'rows', 'point', 'wrench'}
# keys with a textbook-decomposition route (points: position always, jacobian for COMs only)
TEXTBOOK_KEYS = {'mass_matrix', 'coriolis_matrix', 'coriolis_torque', 'gravity_torque',
                 'inverse_dynamics', 'kinetic_energy', 'potential_energy_difference',
                 'points', 'link_frames'}


def assert_close(actual, expected, what):
    """cases.json's rule: max|actual − expected| ≤ atol + rtol · max|expected| (whole array)."""
    a = np.asarray(actual, dtype=float)
    e = np.asarray(expected, dtype=float)
    assert a.shape == e.shape, f'{what}: shape {a.shape}, expected {e.shape}'
    err = float(np.max(np.abs(a - e))) if e.size else 0.0
    bound = ATOL + RTOL * (float(np.max(np.abs(e))) if e.size else 0.0)
    assert err <= bound, (f'{what}: max|actual - expected| = {err:.3e} > {bound:.3e}\n'
                          f'actual   = {a.tolist()}\nexpected = {e.tolist()}')


@functools.lru_cache(maxsize=None)
def model_file_links(case_name):
    """The link rows of a case's model file (to know which points are centres of mass)."""
    return yaml.safe_load((TEXTBOOK / CASES[case_name]['model']).read_text())['links']


@functools.lru_cache(maxsize=None)
def load(case_name):
    return rd.load_model(TEXTBOOK / CASES[case_name]['model'])


def point_is_com(case_name, point_spec):
    link = model_file_links(case_name)[point_spec['link'] - 1]
    return np.allclose(point_spec['point'], link['com'], rtol=0.0, atol=0.0)


# --- enumeration of the checks ----------------------------------------------------------------

def enumerate_checks():
    """[(route, case, state_index, path)] where path is a tuple into state['expected']:
    ('mass_matrix',), ('points', NAME, 'jacobian'), ('link_frames', k, 'rotation'), ..."""
    checks = []
    for name, case in CASES.items():
        points = {p['name']: p for p in case.get('points', [])}
        for si, state in enumerate(case['states']):
            for key, value in state['expected'].items():
                if key == 'points':
                    paths = [(key, pn, sub) for pn, entry in value.items() for sub in entry]
                elif key == 'link_frames':
                    paths = [(key, k, sub) for k, entry in enumerate(value)
                             for sub in entry if sub not in INPUT_FIELDS]
                else:
                    paths = [(key,)]
                for path in paths:
                    checks.append(('api', name, si, path))
                    if key not in TEXTBOOK_KEYS:
                        continue
                    if key == 'points' and path[2] == 'jacobian' and not (
                            path[1] in points and point_is_com(name, points[path[1]])):
                        continue   # textbook.com_jacobians covers centres of mass only
                    checks.append(('textbook', name, si, path))
    return checks


def check_id(check):
    route, case, si, path = check
    return f'{route}-{case}-s{si}-' + '.'.join(str(p) for p in path)


CHECKS = enumerate_checks()


def count_expected_arrays(node, key=None):
    """Number of numeric values/arrays in an expected tree, inputs of checks excluded: the number
    of comparisons cases.json implies for one route. Independent of :func:`enumerate_checks`."""
    if key in INPUT_FIELDS:
        return 0
    if isinstance(node, dict):
        return sum(count_expected_arrays(v, k) for k, v in node.items())
    if isinstance(node, list) and node and isinstance(node[0], dict):
        return sum(count_expected_arrays(v) for v in node)
    if isinstance(node, (int, float, list)) and not isinstance(node, bool):
        return 1
    return 0


# --- one check --------------------------------------------------------------------------------

def api_value(model, case, state, path):
    """The API's value for one expected entry, and the expected value."""
    q = np.array(state['q'], float)
    qd = np.array(state['qd'], float)
    qdd = np.array(state['qdd'], float)
    exp = state['expected']
    key = path[0]
    names = case['link_names']
    if key == 'mass_matrix':
        return model.mass_matrix(q), exp[key]
    if key == 'coriolis_matrix':
        return model.coriolis_matrix(q, qd), exp[key]
    if key == 'coriolis_torque':
        return model.coriolis_torque(q, qd), exp[key]
    if key == 'gravity_torque':
        return model.gravity_torque(q), exp[key]
    if key == 'inverse_dynamics':
        return model.inverse_dynamics(q, qd, qdd), exp[key]
    if key == 'kinetic_energy':
        return model.kinetic_energy(q, qd), exp[key]
    if key == 'potential_energy_difference':
        q_ref = np.array(case['potential_reference_q'], float)
        return model.potential_energy(q) - model.potential_energy(q_ref), exp[key]
    if key == 'points':
        _, pname, sub = path
        spec = {p['name']: p for p in case['points']}[pname]
        link = names[spec['link'] - 1]
        if sub == 'position':
            return model.point_position(q, link, spec['point']), exp[key][pname][sub]
        if sub == 'jacobian':
            J = model.jacobian(q, link, spec['point'])
            # the 1-based index names the same link
            np.testing.assert_array_equal(model.jacobian(q, spec['link'], spec['point']), J)
            return J, exp[key][pname][sub]
    if key == 'link_frames':
        _, k, sub = path
        entry = exp[key][k]
        T = model.link_pose(q, names[entry['link'] - 1])
        np.testing.assert_array_equal(model.link_pose(q, entry['link']), T)
        if sub == 'position':
            return T[:3, 3], entry[sub]
        if sub == 'rotation':
            return T[:3, :3], entry[sub]
    if key == 'jacobian_det':
        entry = exp[key]
        spec = {p['name']: p for p in case['points']}[entry['point']]
        J = model.jacobian(q, names[spec['link'] - 1], spec['point'])
        return np.linalg.det(J[entry['rows']]), entry['value']
    if key == 'static_torques':
        entry = exp[key]
        return model.static_torques(q, entry['wrench'], names[entry['link'] - 1]), entry['value']
    raise AssertionError(f'{case["name"]}: expected key {path} has no API check in this file')


def textbook_value(model, case, state, path):
    """The textbook decomposition's value for one expected entry, and the expected value."""
    tb = model.textbook
    q = np.array(state['q'], float)
    qd = np.array(state['qd'], float)
    qdd = np.array(state['qdd'], float)
    exp = state['expected']
    key = path[0]
    if key == 'mass_matrix':
        return tb.mass_matrix(q), exp[key]
    if key == 'coriolis_matrix':
        return tb.coriolis_matrix(q, qd), exp[key]
    if key == 'coriolis_torque':
        return tb.coriolis_matrix(q, qd) @ qd, exp[key]
    if key == 'gravity_torque':
        return tb.gravity_torque(q), exp[key]
    if key == 'inverse_dynamics':
        return tb.inverse_dynamics(q, qd, qdd), exp[key]
    if key == 'kinetic_energy':
        return tb.kinetic_energy(q, qd), exp[key]
    if key == 'potential_energy_difference':
        q_ref = np.array(case['potential_reference_q'], float)
        return tb.potential_energy(q) - tb.potential_energy(q_ref), exp[key]
    if key == 'points':
        _, pname, sub = path
        spec = {p['name']: p for p in case['points']}[pname]
        i = spec['link'] - 1
        if sub == 'position':
            T = tb.link_frames(q)[i][0]
            return T[:3, :3] @ np.array(spec['point']) + T[:3, 3], exp[key][pname][sub]
        if sub == 'jacobian':
            assert point_is_com(case['name'], spec)
            Jv, Jw = tb.com_jacobians(q)[i]
            return np.vstack([Jv, Jw]), exp[key][pname][sub]
    if key == 'link_frames':
        _, k, sub = path
        entry = exp[key][k]
        T = tb.link_frames(q)[entry['link'] - 1][0]
        return (T[:3, 3] if sub == 'position' else T[:3, :3]), entry[sub]
    raise AssertionError(f'{case["name"]}: expected key {path} has no textbook check in this file')


@pytest.mark.parametrize('check', CHECKS, ids=[check_id(c) for c in CHECKS])
def test_textbook_case(check, textbook_dir):
    route, case_name, si, path = check
    case = CASES[case_name]
    state = case['states'][si]
    model = load(case_name)
    actual, expected = (api_value if route == 'api' else textbook_value)(model, case, state, path)
    assert_close(actual, expected, f'{route}: {case_name} state {si} {".".join(map(str, path))} '
                                   f'(q={state["q"]}, qd={state["qd"]}, qdd={state["qdd"]})')


@pytest.mark.parametrize('case_name', list(CASES))
def test_case_model_matches_description(case_name, textbook_dir):
    """dof, link names and joint coordinates of the loaded model are those of cases.json."""
    case = CASES[case_name]
    model = load(case_name)
    assert model.dof == case['dof']
    assert list(model.link_names) == case['link_names']
    # gravity comes from the file unchanged
    assert_close(model.gravity, yaml.safe_load((TEXTBOOK / case['model']).read_text())['gravity'],
                 f'{case_name} gravity')


def test_every_expected_value_is_checked(textbook_dir):
    """The enumeration covers every expected array of every state (no key skipped by a typo):
    the API route compares each one once, the textbook route each one it has a formula for."""
    assert CASES, 'cases.json has no cases'
    implied_api = 0
    implied_textbook = 0
    for name, case in CASES.items():
        points = {p['name']: p for p in case.get('points', [])}
        for state in case['states']:
            assert state['expected'], f'{name}: a state with nothing expected'
            implied_api += count_expected_arrays(state['expected'])
            for key, value in state['expected'].items():
                if key not in TEXTBOOK_KEYS:
                    continue
                n = count_expected_arrays(value, None)
                if key == 'points':
                    n -= sum(1 for pn, e in value.items()
                             if 'jacobian' in e and not point_is_com(name, points[pn]))
                implied_textbook += n
    api = [c for c in CHECKS if c[0] == 'api']
    textbook = [c for c in CHECKS if c[0] == 'textbook']
    assert len(api) == implied_api, (len(api), implied_api)
    assert len(textbook) == implied_textbook, (len(textbook), implied_textbook)
    # every key of the format is exercised at least once
    keys = {c[3][0] for c in api}
    assert keys == {'mass_matrix', 'coriolis_matrix', 'coriolis_torque', 'gravity_torque',
                    'inverse_dynamics', 'kinetic_energy', 'potential_energy_difference',
                    'points', 'link_frames', 'jacobian_det', 'static_torques'}, keys
    # the textbook's COM Jacobians are exercised
    assert any(c[3][0] == 'points' and c[3][2] == 'jacobian' for c in textbook)
    # every case and every state appears
    assert {(c[1], c[2]) for c in api} == {(n, i) for n, c in CASES.items()
                                           for i in range(len(c['states']))}


def test_project_copy_matches_shared():
    """test/data/textbook is a copy of ../shared/textbook: refresh it when the shared data change
    (``cp -r ../shared/textbook test/data/``)."""
    shared = REPO.parent / 'shared' / 'textbook'
    copy = REPO / 'test' / 'data' / 'textbook'
    if not (shared / 'cases.json').exists():
        pytest.skip(f'{shared} is absent: nothing to compare the project copy with')
    assert (copy / 'cases.json').exists(), f'{copy} is missing: cp -r {shared} {copy.parent}/'
    files = sorted(p.relative_to(shared) for p in shared.rglob('*') if p.is_file())
    assert files == sorted(p.relative_to(copy) for p in copy.rglob('*') if p.is_file())
    for rel in files:
        assert (shared / rel).read_bytes() == (copy / rel).read_bytes(), \
            f'{copy / rel} differs from {shared / rel}: cp -r {shared} {copy.parent}/'
