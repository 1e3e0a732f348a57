"""The plain-PD lesson on the geared single link (J = r²J_m + J_l, damping B).

The closed loop of the pure simulator with the controller's ``pd`` law settles where
K_p (q_d − q) = g(q) — checked against g(q) = m g₀ l_c cos q from the model file's parameters,
solved independently of the package — and with ``pd_gravity`` at q_d.
"""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.optimize import brentq

import robot_dynamics as rd
from robot_dynamics.apps.lessons.gravity import main, pd_equilibrium, run_lesson


@pytest.fixture(scope='module')
def link():
    return rd.load_model('single_link')


@pytest.fixture(scope='module')
def lesson(link):
    return run_lesson(link, q_d=math.radians(45.0), kp=20.0, kd=2.0, duration=3.0)


def textbook_rest(link, q_d, kp):
    """Solve K_p (q_d − q) = m g₀ l_c cos q for the single link by bisection."""
    p = link.dh.parameters
    mgl = p['m'] * p['g0'] * p['l_c']
    return brentq(lambda q: kp * (q_d - q) - mgl * math.cos(q), -math.pi / 2, q_d)


def test_the_geared_link_is_the_lecture_one(link):
    """D = J = r² J_m + J_l (armature + link inertia about the joint), damping B = r² B_m."""
    p = link.dh.parameters
    J_l = p['m'] * p['l_c'] ** 2 + p['m'] * p['l'] ** 2 / 12
    assert link.mass_matrix(np.zeros(1))[0, 0] == pytest.approx(p['r'] ** 2 * p['J_m'] + J_l, rel=1e-14)
    assert link.damping[0] == pytest.approx(p['r'] ** 2 * p['B_m'], rel=1e-14)


def test_pd_settles_where_kp_error_balances_gravity(link, lesson):
    tr = lesson.traces['pd']
    q_end, qd_end = tr.q_final[0], tr.qd[-1, 0]
    q_d, kp = lesson.q_d[0], lesson.kp[0]
    assert abs(qd_end) < 1e-9
    assert abs(kp * (q_d - q_end) - link.gravity_torque(tr.q_final)[0]) < 1e-9
    assert q_end == pytest.approx(textbook_rest(link, q_d, kp), abs=1e-10)
    assert q_d - q_end > math.radians(2.0)          # the lesson's point: a visible sag
    assert lesson.q_ss_predicted['pd'][0] == pytest.approx(q_end, abs=1e-10)


def test_pd_gravity_settles_at_the_setpoint(lesson):
    tr = lesson.traces['pd_gravity']
    assert abs(tr.q_final[0] - lesson.q_d[0]) < 1e-10
    assert abs(tr.qd[-1, 0]) < 1e-9


def test_the_error_shrinks_as_kp_grows(link):
    q_d = math.radians(45.0)
    errors = []
    for kp in (20.0, 80.0):
        result = run_lesson(link, q_d=q_d, kp=kp, kd=2.0, duration=3.0)
        q_end = result.traces['pd'].q_final[0]
        assert q_end == pytest.approx(textbook_rest(link, q_d, kp), abs=1e-9)
        errors.append(q_d - q_end)
    assert 0.0 < errors[1] < errors[0] / 3.0


def test_the_commanded_torque_at_rest_is_g_of_q(link, lesson):
    for law in ('pd', 'pd_gravity'):
        tr = lesson.traces[law]
        assert tr.tau[-1, 0] == pytest.approx(link.gravity_torque(tr.q_final)[0], abs=1e-9)


def test_pd_equilibrium_on_a_two_joint_arm():
    model = rd.load_model('planar_2r')
    q_d, kp = np.array([0.4, -0.3]), np.array([150.0, 60.0])
    q = pd_equilibrium(model, q_d, kp)
    np.testing.assert_allclose(kp * (q_d - q), model.gravity_torque(q), atol=1e-10)


def test_main_writes_the_plot_and_the_summary(tmp_path, capsys):
    assert main(['--output', str(tmp_path), '--duration', '2.0']) == 0
    out = capsys.readouterr().out
    assert 'K_p e_ss = g(q_ss)' in out and 'pd_gravity' in out
    png = tmp_path / 'lesson_gravity.png'
    assert png.stat().st_size > 20_000 and png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    summary = json.loads((tmp_path / 'lesson_gravity.json').read_text())
    pd = summary['laws']['pd']
    assert pd['kp_times_error_Nm'][0] == pytest.approx(pd['gravity_at_final_Nm'][0], abs=1e-6)
    assert abs(summary['laws']['pd_gravity']['steady_state_error_deg'][0]) < 1e-6


def test_main_help_and_bad_model(capsys):
    with pytest.raises(SystemExit) as info:
        main(['--help'])
    assert info.value.code == 0 and '--kp' in capsys.readouterr().out
    assert main(['--model', 'no_such_model', '--output', '/tmp/unused_lesson_dir']) == 1
    assert 'no_such_model' in capsys.readouterr().err
