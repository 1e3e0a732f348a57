"""``robot-dynamics derive``: formats, options, errors, and the generated Python module."""
from __future__ import annotations

import json

import numpy as np
import pytest

import robot_dynamics as rd
from robot_dynamics.cli.derive import main
from robot_dynamics.cli.main import main as dispatcher


def run(capsys, *argv):
    status = main(list(argv))
    out, err = capsys.readouterr()
    return status, out, err


def test_latex_of_the_planar_elbow(capsys):
    status, out, err = run(capsys, 'planar_elbow', '--latex', '--simplify', '-q')
    assert status == 0 and err == ''
    lines = out.splitlines()
    assert 'd_{22} = I_{2} + a_{c2}^{2} m_{2}' in lines
    assert r'g_{2} = a_{c2} g m_{2} \cos{\left(q_{1} + q_{2} \right)}' in lines
    assert any(line.startswith(r'\tau_{1} = ') and r'\ddot{q}_{1}' in line for line in lines)
    assert all(line.startswith('%') for line in lines[:5])


def test_progress_goes_to_stderr(capsys):
    status, out, err = run(capsys, 'planar_elbow')
    assert status == 0
    assert 'Christoffel' in err and 'done' in err
    assert 'd22 = ' in out and 'derive [' not in out


def test_json_has_exactly_the_issue_keys(capsys):
    status, out, _ = run(capsys, 'single_link', '--json', '-q')
    obj = json.loads(out)
    assert set(obj) == {'mass_matrix', 'coriolis_matrix', 'gravity_torque', 'christoffel', 'inverse_dynamics',
                        'parameters'}
    assert obj['parameters'] == {'m': 1.0, 'l': 0.4, 'l_c': 0.2, 'J_m': 3.3e-6, 'B_m': 1e-5, 'r': 100.0,
                                 'g0': 9.81}
    assert obj['mass_matrix'] == [['J_m*r**2 + l**2*m/12 + l_c**2*m']]
    assert 'B_m*qd1*r**2' in obj['inverse_dynamics'][0]


@pytest.mark.parametrize('name', ['planar_elbow', 'single_link'])
def test_generated_python_module_computes_the_model(capsys, tmp_path, name):
    target = tmp_path / 'eom.py'
    status, out, _ = run(capsys, name, '--python', '--simplify', '-q', '-o', str(target))
    assert status == 0 and out == ''
    namespace = {}
    exec(compile(target.read_text(), str(target), 'exec'), namespace)   # our own generated code
    model = rd.load_model(name)
    rng = np.random.default_rng(5)
    for _ in range(3):
        q, qd, qdd = rng.uniform(-2, 2, (3, model.dof))
        np.testing.assert_allclose(namespace['mass_matrix'](q), model.mass_matrix(q), rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(namespace['coriolis_matrix'](q, qd), model.coriolis_matrix(q, qd),
                                   rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(namespace['gravity_torque'](q), model.gravity_torque(q), rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(namespace['inverse_dynamics'](q, qd, qdd), model.inverse_dynamics(q, qd, qdd),
                                   rtol=1e-12, atol=1e-14)
    # params override the nominal values: a heavier link changes g(q) accordingly
    params = dict(namespace['PARAMETERS'])
    key = 'm2' if name == 'planar_elbow' else 'm'
    heavier = namespace['gravity_torque'](np.zeros(model.dof), params={key: 2 * params[key]})
    assert not np.allclose(heavier, namespace['gravity_torque'](np.zeros(model.dof)))


def test_json_carries_the_christoffel_symbols(capsys):
    status, out, _ = run(capsys, 'planar_elbow', '--json', '--simplify', '-q')
    obj = json.loads(out)
    c = obj['christoffel']
    assert status == 0 and len(c) == 2 and all(len(row) == 2 and len(row[0]) == 2 for row in c)
    assert c[0][1][0] == c[1][0][0] == '-a1*a_c2*m2*sin(q2)'          # c121 = c211 = -h
    assert c[0][0][1] == 'a1*a_c2*m2*sin(q2)' and c[1][1][1] == '0'     # c112 = h, c222 = 0


def test_text_lines_share_symmetric_entries(capsys):
    _, out, _ = run(capsys, 'planar_elbow', '--simplify', '-q')
    assert 'd12 = d21 = I2 + a1*a_c2*m2*cos(q2) + a_c2**2*m2' in out.splitlines()
    assert 'c121 = c211 = -a1*a_c2*m2*sin(q2)' in out.splitlines()


def test_unknown_model_is_an_error_with_the_bundled_names(capsys):
    status, out, err = run(capsys, 'no_such_robot', '-q')
    assert status == 1 and out == ''
    assert 'no_such_robot' in err and 'planar_elbow' in err


def test_urdf_file_is_refused(capsys, tmp_path):
    from robot_dynamics.model.urdf_export import model_to_urdf
    path = tmp_path / 'arm.urdf'
    path.write_text(model_to_urdf(rd.load_model('planar_2r')))
    status, _, err = run(capsys, str(path), '-q')
    assert status == 1 and 'DH model' in err


def test_bad_expression_is_reported_with_file_link_and_field(capsys, tmp_path):
    path = tmp_path / 'bad.yaml'
    path.write_text((rd.paths.robots_dir() / 'planar_elbow.yaml').read_text().replace('mass: m2', 'mass: m3'))
    status, _, err = run(capsys, str(path), '-q')
    assert status == 1
    assert str(path) in err and "link 'link2'" in err and "field 'mass'" in err and "'m3'" in err


def test_help_and_usage_errors(capsys):
    with pytest.raises(SystemExit) as info:
        main(['--help'])
    assert info.value.code == 0
    assert '--simplify' in capsys.readouterr().out
    with pytest.raises(SystemExit) as info:
        main(['planar_elbow', '--latex', '--json'])
    assert info.value.code == 2


def test_dispatcher_runs_derive(capsys):
    assert dispatcher(['derive', 'single_link', '-q']) == 0
    assert 'g1 = g0*l_c*m*cos(q1)' in capsys.readouterr().out.splitlines()
