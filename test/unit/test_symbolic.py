"""The symbolic equations of motion (``robot-dynamics derive``) against the numeric model.

For every textbook case, every bundled DH model of up to 3 joints and the test arms in
test/data/symbolic (a 3R spatial arm with named parameters, a modified-DH RPR arm with
friction), the JSON printout is parsed back with SymPy (plain symbols, as a user would), evaluated
at random states and, for models with ``parameters``, at random parameter values, and compared
with Pinocchio (mass_matrix, coriolis_matrix, gravity_torque, inverse_dynamics of a model loaded
with the same parameter values) to 1e-12 relative: max|a − b| ≤ 1e-12 · max|b| per array.
Simplified printouts are checked for the textbook and bundled cases; the two 3-joint test arms'
simplified forms take 10–50 s and are checked by bench/bench_symbolic.py.
"""
from __future__ import annotations

import copy
import functools
import json
import os
from pathlib import Path

import numpy as np
import pytest
import sympy as sp
import yaml

import robot_dynamics as rd
from robot_dynamics.model.loader import bundled_models
from robot_dynamics.symbolic import derive, to_json

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
SYMBOLIC_DATA = REPO / 'test' / 'data' / 'symbolic'
# same lookup as conftest's textbook_dir (the ids are needed at collection time)
_CANDIDATES = [Path(p) for p in [os.environ.get('ROBOT_DYNAMICS_TEXTBOOK')] if p] + [
    REPO / 'test' / 'data' / 'textbook', REPO.parent / 'shared' / 'textbook']
_TEXTBOOK = next((p for p in _CANDIDATES if (p / 'cases.json').exists()), None)
TEXTBOOK_MODELS = sorted(p.name for p in (_TEXTBOOK / 'models').glob('*.yaml')) if _TEXTBOOK else []
BUNDLED_SMALL = sorted(name for name, path in bundled_models().items()
                       if path.suffix in ('.yaml', '.yml') and rd.load_model(path).dof <= 3)
TEST_ARMS = ['spatial_3r.yaml', 'modified_rpr.yaml']
RTOL = 1e-12
STATES = 4
SEED = 20240607


@functools.lru_cache(maxsize=None)
def derived(path, simplify=False):
    """One derivation per (file, mode) for the whole module."""
    return derive(path, simplify=simplify)


def assert_rel(actual, expected, what):
    a, e = np.asarray(actual, float), np.asarray(expected, float)
    assert a.shape == e.shape, what
    scale = float(np.max(np.abs(e)))
    err = float(np.max(np.abs(a - e)))
    assert err <= RTOL * scale + 1e-300 or (scale == 0.0 and err == 0.0), \
        f'{what}: max|symbolic - pinocchio| = {err:.3e}, scale {scale:.3e} (rtol {RTOL})'


def parse_json(text, dof):
    """The JSON printout parsed the way a user would: parse_expr with plain symbols."""
    obj = json.loads(text)
    names = [f'{p}{i}' for p in ('q', 'qd', 'qdd') for i in range(1, dof + 1)] + list(obj['parameters'])
    local = {n: sp.Symbol(n) for n in names}
    syms = [local[n] for n in names]

    def parse(s):
        return sp.parse_expr(s, local_dict=local)

    def fn(entries):
        if isinstance(entries[0], list):
            mat = sp.Matrix([[parse(s) for s in row] for row in entries])
        else:
            mat = sp.Matrix([parse(s) for s in entries])
        unknown = mat.free_symbols - set(syms)
        assert not unknown, f'unexpected symbols {unknown}'
        return sp.lambdify(syms, mat, 'numpy')

    return obj, {k: fn(obj[k]) for k in ('mass_matrix', 'coriolis_matrix', 'gravity_torque',
                                          'inverse_dynamics')}


def random_parameters(raw, rng):
    """A copy of the model mapping with each parameter scaled by U(0.7, 1.3), redrawn until the
    loader accepts it (inertias must stay physical)."""
    for _ in range(50):
        new = copy.deepcopy(raw)
        new['parameters'] = {k: float(v) * rng.uniform(0.7, 1.3) for k, v in raw['parameters'].items()}
        try:
            return new, rd.load_model(new)
        except rd.InvalidDHTable:
            continue
    raise AssertionError('no physical random parameter set found')


def check_against_pinocchio(path, simplify):
    raw = yaml.safe_load(Path(path).read_text())
    result = derived(str(path), simplify)
    obj, f = parse_json(to_json(result), result.dof)
    assert obj['parameters'] == (raw.get('parameters') or {})
    rng = np.random.default_rng(SEED)
    n = result.dof
    for s in range(STATES):
        if raw.get('parameters'):
            values_raw, model = random_parameters(raw, rng) if s else (raw, rd.load_model(raw))
            values = [values_raw['parameters'][k] for k in obj['parameters']]
        else:
            model, values = rd.load_model(raw), []
        q, qd, qdd = rng.uniform(-2, 2, n), rng.uniform(-2, 2, n), rng.uniform(-3, 3, n)
        args = [*q, *qd, *qdd, *values]
        what = f'{Path(path).name} state {s} ({"simplified" if simplify else "expanded"})'
        assert_rel(f['mass_matrix'](*args), model.mass_matrix(q), f'{what}: D')
        assert_rel(f['coriolis_matrix'](*args), model.coriolis_matrix(q, qd), f'{what}: C')
        assert_rel(np.ravel(f['gravity_torque'](*args)), model.gravity_torque(q), f'{what}: g')
        assert_rel(np.ravel(f['inverse_dynamics'](*args)), model.inverse_dynamics(q, qd, qdd),
                   f'{what}: tau')


@pytest.mark.parametrize('simplify', [False, True], ids=['expanded', 'simplified'])
@pytest.mark.parametrize('name', TEXTBOOK_MODELS)
def test_textbook_case_agrees_with_pinocchio(textbook_dir, name, simplify):
    check_against_pinocchio(textbook_dir / 'models' / name, simplify)


@pytest.mark.parametrize('simplify', [False, True], ids=['expanded', 'simplified'])
@pytest.mark.parametrize('name', BUNDLED_SMALL)
def test_bundled_model_agrees_with_pinocchio(name, simplify):
    check_against_pinocchio(bundled_models()[name], simplify)


@pytest.mark.parametrize('name', TEST_ARMS)
def test_test_arm_agrees_with_pinocchio(name):
    check_against_pinocchio(SYMBOLIC_DATA / name, simplify=False)


def test_the_small_bundled_models_are_covered():
    assert {'planar_2r', 'planar_elbow', 'single_link'} <= set(BUNDLED_SMALL)


# --- the planar elbow, by hand (Spong 7.4.1) ---------------------------------------------------

@pytest.fixture(scope='module')
def elbow():
    return derived(str(bundled_models()['planar_elbow']), True)


def elbow_symbols():
    return sp.symbols('m1 m2 a1 a2 a_c1 a_c2 I1 I2 g', real=True)


def test_planar_elbow_mass_matrix_is_the_textbook_one(elbow):
    m1, m2, a1, a2, ac1, ac2, I1, I2, g = elbow_symbols()
    q1, q2 = elbow.q
    expected = sp.Matrix([
        [m1 * ac1**2 + m2 * (a1**2 + ac2**2 + 2 * a1 * ac2 * sp.cos(q2)) + I1 + I2,
         m2 * (ac2**2 + a1 * ac2 * sp.cos(q2)) + I2],
        [m2 * (ac2**2 + a1 * ac2 * sp.cos(q2)) + I2, m2 * ac2**2 + I2]])
    assert (elbow.mass_matrix - expected).applyfunc(sp.expand) == sp.zeros(2, 2)


def test_planar_elbow_christoffel_symbols_are_h(elbow):
    m1, m2, a1, a2, ac1, ac2, I1, I2, g = elbow_symbols()
    h = -m2 * a1 * ac2 * sp.sin(elbow.q[1])
    nonzero = dict(elbow.nonzero_christoffel())
    assert set(nonzero) == {(1, 1, 2), (1, 2, 1), (2, 1, 1), (2, 2, 1)}
    assert sp.expand(nonzero[(1, 2, 1)] - h) == 0
    assert sp.expand(nonzero[(2, 1, 1)] - h) == 0
    assert sp.expand(nonzero[(2, 2, 1)] - h) == 0
    assert sp.expand(nonzero[(1, 1, 2)] + h) == 0


def test_planar_elbow_gravity_is_the_textbook_one(elbow):
    m1, m2, a1, a2, ac1, ac2, I1, I2, g = elbow_symbols()
    q1, q2 = elbow.q
    phi1 = (m1 * ac1 + m2 * a1) * g * sp.cos(q1) + m2 * ac2 * g * sp.cos(q1 + q2)
    phi2 = m2 * ac2 * g * sp.cos(q1 + q2)
    assert sp.expand(elbow.gravity_torque[0] - phi1) == 0
    assert sp.expand(elbow.gravity_torque[1] - phi2) == 0


def test_planar_elbow_latex_line(elbow):
    from robot_dynamics.symbolic.printers import to_latex
    lines = to_latex(elbow).splitlines()
    assert 'd_{22} = I_{2} + a_{c2}^{2} m_{2}' in lines
    assert r'c_{121} = c_{211} = - a_{1} a_{c2} m_{2} \sin{\left(q_{2} \right)}' in lines


def test_ddot_minus_2c_is_skew_symmetric(elbow):
    """Ḋ − 2C is skew-symmetric for the Christoffel form (symbolically)."""
    D, C = elbow.mass_matrix, elbow.coriolis_matrix
    Ddot = sum((D.diff(qk) * qdk for qk, qdk in zip(elbow.q, elbow.qd)), sp.zeros(2, 2))
    N = Ddot - 2 * C
    assert (N + N.T).applyfunc(lambda e: sp.simplify(e)) == sp.zeros(2, 2)


# --- symbols, damping, armature, friction, prismatic joints -----------------------------------

def test_armature_and_damping_appear_as_parameters():
    result = derived(str(SYMBOLIC_DATA / 'spatial_3r.yaml'))
    J1, b1, qd1 = sp.Symbol('J1', real=True), sp.Symbol('b1', real=True), result.qd[0]
    assert J1 in result.mass_matrix[0, 0].free_symbols
    assert sp.expand(result.mass_matrix[0, 0]).coeff(J1) == 1
    assert sp.expand(result.inverse_dynamics[0]).coeff(qd1).coeff(b1) == 1


def test_friction_appears_as_sign_of_the_velocity():
    result = derived(str(SYMBOLIC_DATA / 'modified_rpr.yaml'))
    qd1 = result.qd[0]
    assert sp.expand(result.inverse_dynamics[0]).coeff(sp.sign(qd1)) == sp.Rational(1, 10)
    assert not result.inverse_dynamics[1].has(sp.sign(result.qd[1]))   # link 2 has no friction


def test_prismatic_joint_variable_enters_polynomially(textbook_dir):
    result = derived(str(textbook_dir / 'models' / 'rrp_dh_fk.yaml'), True)
    q3 = result.q[2]
    assert sp.degree(sp.expand(result.mass_matrix[0, 0]), q3) == 2
    assert result.mass_matrix[2, 2] == 1          # the prismatic link's mass (placeholder 1 kg)


def test_gravity_expression_becomes_a_parameter():
    result = derived(str(bundled_models()['planar_elbow']))
    g = sp.Symbol('g', real=True)
    assert result.model.gravity == sp.Matrix([0, -g, 0])
    assert all(e.has(g) for e in result.gravity_torque)


def test_numeric_angles_are_exact():
    """alpha = 1.5707963267948966 becomes pi/2 (cos = 0 exactly); theta = 0.3 stays 3/10 and its
    sine is not expanded into a decimal until printing."""
    from robot_dynamics.symbolic.simplify import exact
    assert exact(1.5707963267948966, angle=True) == sp.pi / 2
    assert exact(-0.7853981633974483, angle=True) == -sp.pi / 4
    assert exact(0.3, angle=True) == sp.Rational(3, 10)
    assert exact(0.45) == sp.Rational(9, 20)
    assert exact(2.0) == 2 and exact(2.0).is_Integer


def test_zero_detection_is_exact():
    from robot_dynamics.symbolic.simplify import is_zero
    q1, q2, a = sp.symbols('q1 q2 a', real=True)
    assert is_zero(sp.sin(q1 + q2) - sp.sin(q1) * sp.cos(q2) - sp.cos(q1) * sp.sin(q2), [q1, q2])
    assert is_zero(a * (sp.sin(q1)**4 - sp.cos(q1)**4 + sp.cos(2 * q1)), [q1])
    assert not is_zero(sp.sin(q1)**2 - sp.cos(q1)**2, [q1])


def test_urdf_model_is_refused_with_the_reason(tmp_path):
    from robot_dynamics.model.urdf_export import model_to_urdf
    urdf = rd.load_model(model_to_urdf(rd.load_model('planar_2r')))
    with pytest.raises(rd.ModelLoadError, match='needs a DH model'):
        derive(urdf)
    path = tmp_path / 'arm.urdf'
    path.write_text(urdf.urdf_xml)
    with pytest.raises(rd.ModelLoadError, match='needs a DH model'):
        derive(path)


def test_the_derivation_follows_the_lecture_route(elbow):
    """The COM Jacobians of the derivation equal the numeric textbook route's."""
    model = rd.load_model('planar_elbow')
    q = np.array([0.4, -1.1])
    numeric = model.textbook.com_jacobians(q)
    subs = {s: v for s, v in zip(elbow.q, q)}
    subs.update({sp.Symbol(k, real=True): v for k, v in elbow.model.parameters.items()})
    for (Jv, Jw), (nJv, nJw) in zip(elbow.com_jacobians, numeric):
        np.testing.assert_allclose(np.array(Jv.subs(subs), float), nJv, rtol=0, atol=1e-14)
        np.testing.assert_allclose(np.array(Jw.subs(subs), float), nJw, rtol=0, atol=1e-14)


# --- 6 joints (issue 14): the fast polynomial route; the full-size timings are in bench/ ----------

def test_six_joint_arm_agrees_with_pinocchio_with_christoffel_symbols_and_generated_code(tmp_path):
    """puma560: the JSON's D, g, τ and Christoffel symbols (C_kj = Σ_i c_ijk q̇_i from them) against
    Pinocchio and the numeric textbook route, and the generated Python module against Pinocchio
    (1e-12). (Parsing the JSON's 54 kB coriolis_matrix too would double the test's time.)"""
    from robot_dynamics.symbolic import to_python
    path = bundled_models()['puma560']
    result = derived(str(path))
    assert result.dof == 6
    obj = json.loads(to_json(result))
    local = {f'{p}{i}': sp.Symbol(f'{p}{i}') for p in ('q', 'qd', 'qdd') for i in range(1, 7)}
    syms = list(local.values())

    def fn(strings):
        exprs = [sp.parse_expr(s, local_dict=local) for s in strings]
        assert set().union(*[e.free_symbols for e in exprs]) <= set(syms)
        return sp.lambdify(syms, exprs, 'numpy')
    f_D = fn([s for row in obj['mass_matrix'] for s in row])
    f_g = fn(obj['gravity_torque'])
    f_tau = fn(obj['inverse_dynamics'])
    f_c = fn([s for plane in obj['christoffel'] for row in plane for s in row])
    module = tmp_path / 'puma_eom.py'
    module.write_text(to_python(result))
    generated = {}
    exec(compile(module.read_text(), str(module), 'exec'), generated)     # our own generated code
    model = rd.load_model(path)
    rng = np.random.default_rng(SEED)
    for s in range(2):
        q, qd, qdd = rng.uniform(-2, 2, 6), rng.uniform(-2, 2, 6), rng.uniform(-3, 3, 6)
        args = [*q, *qd, *qdd]
        what = f'puma560 state {s}'
        c = np.reshape(np.array(f_c(*args), float), (6, 6, 6))
        assert_rel(np.reshape(f_D(*args), (6, 6)), model.mass_matrix(q), f'{what}: D')
        assert_rel(f_g(*args), model.gravity_torque(q), f'{what}: g')
        assert_rel(f_tau(*args), model.inverse_dynamics(q, qd, qdd), f'{what}: tau')
        assert_rel(c, model.textbook.christoffel(q), f'{what}: c_ijk')
        assert_rel(np.einsum('ijk,i->kj', c, qd), model.coriolis_matrix(q, qd), f'{what}: C from c_ijk')
        assert_rel(generated['mass_matrix'](q), model.mass_matrix(q), f'{what}: generated D')
        assert_rel(generated['coriolis_matrix'](q, qd), model.coriolis_matrix(q, qd), f'{what}: generated C')
        assert_rel(generated['gravity_torque'](q), model.gravity_torque(q), f'{what}: generated g')
        assert_rel(generated['inverse_dynamics'](q, qd, qdd), model.inverse_dynamics(q, qd, qdd),
                   f'{what}: generated tau')


def test_non_polynomial_fields_and_irrational_angles_become_exact_variables(tmp_path):
    """The polynomial engine's extra variables: a field that is not a polynomial in the parameters
    (sqrt(m2**2) = |m2|, 1/I2 inverted), a twist of pi/4 (sin irrational) and theta = 0.3."""
    raw = yaml.safe_load(bundled_models()['planar_elbow'].read_text())
    raw['links'][0]['alpha'] = 'pi/4'
    raw['links'][1]['theta'] = 0.3
    raw['links'][1]['mass'] = 'sqrt(m2**2)'
    raw['links'][1]['inertia']['izz'] = '1/(1/I2)'
    path = tmp_path / 'elbow_variants.yaml'
    path.write_text(yaml.safe_dump(raw))
    result = derived(str(path))
    assert any(e.has(sp.Abs) for e in result.mass_matrix)
    check_against_pinocchio(path, simplify=False)
