r"""``robot-dynamics terms | inspect | models | export-urdf`` (robot_dynamics.cli.model_cli).

The command functions run in-process (they return the exit status and never call sys.exit); one
test runs the installed console script as a subprocess and compares its JSON with the API.
Exit statuses (module docstring): 0 ok, 2 bad arguments, 1 a model file that fails to load.
"""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

import robot_dynamics as rd
from robot_dynamics.cli.model_cli import export_urdf_main, inspect_main, models_main, terms_main
from robot_dynamics.paths import example_robot_data_dir

ERD = example_robot_data_dir()


def run(main, argv, capsys):
    status = main(argv)
    out, err = capsys.readouterr()
    return status, out, err


def one_line_error(err, *fragments):
    lines = err.strip().splitlines()
    assert len(lines) == 1, f'expected a one-line error, got {err!r}'
    for frag in fragments:
        assert frag in lines[0], f'{frag!r} not in {lines[0]!r}'
    return lines[0]


# --- terms ------------------------------------------------------------------------------------

def test_terms_json_matches_the_api(capsys):
    status, out, err = run(terms_main, ['puma560', '--q', '0,pi/4,pi,0,pi/4,0', '--qd', '1,2,3,1,2,3',
                                        '--qdd', '0.5,-1,0,2,0,1', '--json'], capsys)
    assert status == 0, err
    r = json.loads(out)
    m = rd.load_model('puma560')
    q = np.array([0, math.pi / 4, math.pi, 0, math.pi / 4, 0])
    qd = np.array([1.0, 2, 3, 1, 2, 3])
    qdd = np.array([0.5, -1, 0, 2, 0, 1])
    assert r['joint_names'] == list(m.joint_names)
    np.testing.assert_array_equal(r['q'], q)
    np.testing.assert_array_equal(r['mass_matrix'], m.mass_matrix(q))
    np.testing.assert_array_equal(r['coriolis_matrix'], m.coriolis_matrix(q, qd))
    np.testing.assert_array_equal(r['coriolis_torque'], m.coriolis_torque(q, qd))
    np.testing.assert_array_equal(r['gravity_torque'], m.gravity_torque(q))
    np.testing.assert_array_equal(r['inverse_dynamics'], m.inverse_dynamics(q, qd, qdd))
    assert r['kinetic_energy'] == m.kinetic_energy(q, qd)
    assert r['units']['torque'] == 'N m'


def test_terms_defaults_qd_qdd_to_zero(capsys):
    status, out, _ = run(terms_main, ['planar_2r', '--q', '0.3,-0.5', '--json'], capsys)
    assert status == 0
    r = json.loads(out)
    assert r['qd'] == [0.0, 0.0] and r['qdd'] == [0.0, 0.0]
    np.testing.assert_allclose(r['inverse_dynamics'], r['gravity_torque'], rtol=0, atol=1e-14)


@pytest.mark.parametrize('argv', [['--q=-0.5,1'], ['--q', '-0.5,1'], ['--q', '-1/2,1']])
def test_terms_accepts_negative_numbers(argv, capsys):
    status, out, err = run(terms_main, ['planar_2r', *argv, '--qd', '-1,-0.25', '--json'], capsys)
    assert status == 0, err
    r = json.loads(out)
    assert r['q'] == [-0.5, 1.0] and r['qd'] == [-1.0, -0.25]


def test_terms_human_output_has_every_term(capsys):
    status, out, _ = run(terms_main, ['ur5e', '--q', '0,-1,1,0,0.5,0', '--qd', '0.2,0,0,0,0,0'], capsys)
    assert status == 0
    for heading in ('D(q)', 'C(q, qd)', 'g(q)', 'tau', 'shoulder_pan_joint', 'wrist_3_joint'):
        assert heading in out
    m = rd.load_model('ur5e')
    g = m.gravity_torque(np.array([0, -1, 1, 0, 0.5, 0.0]))
    g_row = next(line for line in out.splitlines() if line.strip().startswith('g(q)'))
    np.testing.assert_allclose([float(x) for x in g_row.split()[1:]], g, rtol=1e-5, atol=1e-9)


def test_terms_explain_sums_to_inverse_dynamics(capsys):
    status, out, err = run(terms_main, ['puma560', '--q', '0.1,0.7,-0.4,0.3,1.0,-0.2', '--qd', '1,-0.5,0.3,0,0.2,1',
                                        '--qdd', '0.2,0.1,-1,0.5,0,0', '--explain'], capsys)
    assert status == 0, err
    assert 'agree' in out and 'DISAGREE' not in out
    for k in range(1, 7):
        assert f'joint{k} (k = {k})' in out
        assert f'sum_ij c_ij{k} qd_i qd_j' in out and f'g_{k} = dP/dq_{k}' in out
    # Christoffel products in the textbook's notation: c_112 = -1/2 dD_11/dq_2 (centrifugal),
    # 2 c_232 qd_2 qd_3 (Coriolis); c_111 = 1/2 dD_11/dq_1 = 0 is not listed (D is free of q_1)
    assert 'c_112 qd_1^2 = ' in out and '2 c_232 qd_2 qd_3 = ' in out and 'c_111 qd_1^2' not in out


def test_terms_explain_json_has_the_textbook_terms(capsys):
    status, out, _ = run(terms_main, ['planar_2r', '--q', '0.3,-0.5', '--qd', '1,0.5', '--qdd', '0.2,-1',
                                      '--explain', '--json'], capsys)
    assert status == 0
    r = json.loads(out)
    t = r['textbook_terms']
    total = np.add.reduce([np.array(t[k]) for k in ('inertial', 'coriolis', 'gravity', 'friction')])
    np.testing.assert_allclose(total, t['total'], rtol=0, atol=1e-14)
    np.testing.assert_allclose(t['total'], r['inverse_dynamics'], rtol=0, atol=1e-12)
    assert r['textbook_max_abs_difference'] < 1e-12


def test_terms_wrong_count_names_the_joints(capsys):
    status, _, err = run(terms_main, ['puma560', '--q', '1,2'], capsys)
    assert status == 2
    one_line_error(err, 'expected 6 values', 'joint1, joint2, joint3, joint4, joint5, joint6', 'got 2')


@pytest.mark.parametrize('argv, fragment', [
    (['planar_2r'], '--q'),                                         # missing required option
    (['planar_2r', '--q', '1,abc'], "'abc'"),                       # not a number
    (['planar_2r', '--q', '1,,2'], 'empty entry'),
    (['planar_2r', '--q', '1e999,0'], 'finite'),
    (['planar_2r', '--q', '0,0', '--frobnicate'], '--frobnicate'),
    (['planar_2r', '--q', '0,0', '--gravity', '0,1'], '--gravity'),
    (['no_such_model', '--q', '0'], 'no_such_model'),
])
def test_terms_bad_arguments_exit_2_with_one_line(argv, fragment, capsys):
    status, out, err = run(terms_main, argv, capsys)
    assert status == 2 and out == ''
    one_line_error(err, 'robot-dynamics terms: error:', fragment)


def test_a_model_file_that_fails_to_load_exits_1_naming_file_link_field(tmp_path, capsys):
    bad = tmp_path / 'bad_arm.yaml'
    bad.write_text(rd.bundled_models()['planar_2r'].read_text().replace('mass: 1.2', 'mass: -1.2'))
    status, _, err = run(terms_main, [str(bad), '--q', '0,0'], capsys)
    assert status == 1
    one_line_error(err, str(bad), "link 'link2'", "field 'mass'")
    status, _, err = run(inspect_main, [str(bad)], capsys)
    assert status == 1
    broken = tmp_path / 'broken.yaml'
    broken.write_text('name: x\nlinks: [\n  - {a: 1\n')      # YAML error messages are multi-line
    status, _, err = run(export_urdf_main, [str(broken)], capsys)
    assert status == 1
    one_line_error(err, str(broken), 'YAML')


@pytest.mark.parametrize('main', [terms_main, inspect_main, models_main, export_urdf_main])
def test_every_command_has_help(main, capsys):
    status, out, _ = run(main, ['--help'], capsys)
    assert status == 0 and out.startswith('usage: robot-dynamics ')
    assert 'exit status' in out


def test_export_help_says_armature_is_not_in_urdf(capsys):
    _, out, _ = run(export_urdf_main, ['--help'], capsys)
    assert 'armature' in out and 'gravity' in out


# --- inspect, models ------------------------------------------------------------------------

def test_inspect_dh_model(capsys):
    status, out, _ = run(inspect_main, ['puma560'], capsys)
    assert status == 0
    for text in ('DH table (standard', 'joint1', 'link6', '0.67183', 'mass [kg]', '17.4', 'armature',
                 '2.32481', 'lower', "tool frame 'tool'", 'com [m]'):
        assert text in out, text


@pytest.mark.skipif(ERD is None, reason='example-robot-data not installed')
def test_inspect_urdf_model_shows_the_chain(capsys):
    status, out, err = run(inspect_main, [str(ERD / 'ur_description/urdf/ur5_robot.urdf')], capsys)
    assert status == 0, err
    assert 'URDF chain' in out and 'shoulder_pan_joint' in out and 'base_link -> shoulder_link' in out
    assert 'wrist_3_joint' in out and 'total moving mass' in out
    status, out, err = run(inspect_main, [str(ERD / 'panda_description/urdf/panda.urdf'), '--joints',
                                          ','.join(f'panda_joint{i}' for i in range(1, 8))], capsys)
    assert status == 0, err
    assert 'joints (7)' in out and 'panda_joint8' in out and 'fixed' in out


def test_models_lists_bundled_models_with_descriptions(capsys):
    status, out, _ = run(models_main, [], capsys)
    assert status == 0
    for name, path in rd.bundled_models().items():
        line = next(line for line in out.splitlines() if line.startswith(name + ' '))
        assert rd.load_model(path).dh.description in line
    status, out, _ = run(models_main, ['--json'], capsys)
    entries = {e['name']: e for e in json.loads(out)}
    assert entries['puma560']['dof'] == 6 and entries['ur5e']['joints'][0] == 'shoulder_pan_joint'


# --- export-urdf --------------------------------------------------------------------------------

def test_export_urdf_to_file_loads_back(tmp_path, capsys):
    out_file = tmp_path / 'puma.urdf'
    status, out, err = run(export_urdf_main, ['puma560', '-o', str(out_file)], capsys)
    assert status == 0 and out == ''
    assert 'wrote' in err and 'armature' in err         # other tools' armature loss is announced
    m = rd.load_model('puma560')
    u = rd.load_model(out_file)
    q = np.array([0.1, 0.7, -0.4, 0.3, 1.0, -0.2])
    np.testing.assert_allclose(u.mass_matrix(q), m.mass_matrix(q), rtol=0, atol=1e-12)   # armature kept


def test_export_urdf_to_stdout_and_gravity_note(capsys):
    status, out, err = run(export_urdf_main, ['planar_2r'], capsys)
    assert status == 0
    ET.fromstring(out)
    assert 'gravity' in err and 'armature' not in err     # planar_2r has no armature, gravity -y0


@pytest.mark.skipif(ERD is None, reason='example-robot-data not installed')
def test_export_urdf_refuses_a_urdf_model(capsys):
    status, out, err = run(export_urdf_main, [str(ERD / 'ur_description/urdf/ur5_robot.urdf')], capsys)
    assert status == 2 and out == ''
    one_line_error(err, 'already', 'DH')


# --- the installed console script ---------------------------------------------------------------

def test_console_script_terms_json_subprocess():
    exe = Path(sys.executable).parent / 'robot-dynamics'
    if not exe.exists():
        pytest.skip(f'console script not installed next to {sys.executable}')
    proc = subprocess.run([str(exe), 'terms', 'ur5e', '--q=-0.5,-1.2,1,0,0.4,0', '--qd', '0.1,0.2,0,0,0,0',
                           '--qdd', '1,0,0,0,0,0', '--json'], capture_output=True, text=True, timeout=120,
                          env={**os.environ, 'PYTHONWARNINGS': 'ignore'})
    assert proc.returncode == 0, proc.stderr
    r = json.loads(proc.stdout)
    m = rd.load_model('ur5e')
    q, qd, qdd = np.array([-0.5, -1.2, 1, 0, 0.4, 0]), np.array([0.1, 0.2, 0, 0, 0, 0]), np.eye(6)[0]
    np.testing.assert_array_equal(r['mass_matrix'], m.mass_matrix(q))
    np.testing.assert_array_equal(r['gravity_torque'], m.gravity_torque(q))
    np.testing.assert_array_equal(r['inverse_dynamics'], m.inverse_dynamics(q, qd, qdd))
    bad = subprocess.run([str(exe), 'terms', 'ur5e', '--q', '1,2,3'], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1


def test_terms_loads_prints_newton_euler_joint_loads(capsys):
    status, out, _ = run(terms_main, ['planar_2r', '--q', '0.3,0.5', '--qd', '1,-0.5', '--qdd', '0.2,0.1',
                                      '--loads', '--json'], capsys)
    assert status == 0
    r = json.loads(out)
    loads = r['joint_loads']
    assert [entry['link'] for entry in loads] == ['link1', 'link2']
    np.testing.assert_allclose([entry['actuator_tau'] for entry in loads], r['inverse_dynamics'],
                               rtol=0, atol=1e-10)
    status, out, _ = run(terms_main, ['planar_2r', '--q', '0.3,0.5', '--loads'], capsys)
    assert status == 0 and 'joint loads (Newton-Euler)' in out and 'link2' in out.split('joint loads')[1]
