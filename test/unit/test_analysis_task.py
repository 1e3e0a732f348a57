"""Task-space tracking figures of a cartesian_impedance run: bags written in the test with
``pose_setpoint`` messages built from the model's own tool pose T(q) offset by a known
translation and a known rotation, so that ‖p_d − p‖ and the angle of R_d Rᵀ are known at every
state. Plus the pose held between messages (by stamp and by receive time), the frames the
controller accepts (the base frame, frames fixed to it: converted) and refuses (skipped), a run
without a model, the report files, the CLI option and the comparison rows."""
import json
import math

import erd_models
import numpy as np
import pinocchio as pin
import pytest

from robot_dynamics import load_model
from robot_dynamics.analysis import analyze_bag, compare_reports, write_run_bag
from robot_dynamics.cli.analyze import main as analyze_main

DT_NS = 1_000_000
EPOCH = 1_750_000_000_000_000_000
OFFSET = np.array([0.006, 0.0, -0.008])          # |OFFSET| = 0.01 m
AXIS = np.array([1.0, 2.0, 2.0]) / 3.0           # a unit axis (base axes)
ANGLE = 0.05                                     # rad


@pytest.fixture(scope='module')
def ur5e():
    return load_model('ur5e')


def path(model, N):
    """States along a smooth joint path (1 kHz, stamps on the wall clock)."""
    t = np.arange(N) * 1e-3
    q0 = np.array([0.2, -1.2, 1.4, -1.6, -1.5, 0.3])
    q = q0 + 0.3 * np.sin(2 * np.pi * 0.8 * t)[:, None] * np.linspace(1.0, 0.5, model.dof)
    return EPOCH + np.arange(N) * DT_NS, q


def offset_pose(T, offset=OFFSET, axis=AXIS, angle=ANGLE):
    """(position, quaternion x y z w) of T moved by ``offset`` (base axes) and turned by ``angle``
    about ``axis`` (base axes): p_d − p = offset, R_d Rᵀ = exp(angle axis)."""
    R_d = pin.exp3(angle * np.asarray(axis)) @ T[:3, :3]
    return T[:3, 3] + offset, pin.Quaternion(R_d).coeffs().copy()


def poses(model, q, rows, **kw):
    pos, quat = zip(*(offset_pose(model.link_pose(q[k]), **kw) for k in rows))
    return np.array(pos), np.array(quat)


def cartesian_bag(path_, model, stamp, q, pose_setpoint, with_model=True, log_ns=None):
    tau = np.ones_like(q)
    log = stamp if log_ns is None else log_ns
    write_run_bag(path_, joints=list(model.joint_names), stamp_ns=stamp, q=q, qd=np.zeros_like(q), tau=tau,
                  log_ns=log_ns, q_d=q, tau_cmd=tau, cs_log_ns=log + 200_000, joint_reference=False,
                  pose_setpoint=pose_setpoint, model='ur5e' if with_model else None,
                  model_joints=model.joint_names if with_model else ())


def test_a_pose_offset_by_1_cm_and_0_05_rad_at_every_state_gives_exactly_those_errors(tmp_path, ur5e):
    """One pose message per state (same stamp): T_d = T(q) moved by 0.01 m and turned by 0.05 rad,
    along a moving path; the model comes from the bag's record."""
    N = 400
    stamp, q = path(ur5e, N)
    pos, quat = poses(ur5e, q, range(N))
    cartesian_bag(tmp_path / 'ci', ur5e, stamp, q, {'stamp_ns': stamp, 'position': pos, 'orientation': quat})
    f = analyze_bag(tmp_path / 'ci').figures
    tt = f['task_tracking']
    assert f['tracking'] is None and tt['reference'] == 'pose_setpoint (by stamp)'
    assert tt['tool_frame'] == 'tool' and tt['samples'] == N and tt['messages_used'] == N
    for key in ('rms', 'max', 'final'):
        assert tt[f'position_{key}_m'] == pytest.approx(0.01, abs=1e-12)
        assert tt[f'orientation_{key}_rad'] == pytest.approx(ANGLE, abs=1e-9)


@pytest.mark.parametrize('clock', ['stamp', 'receive time', 'unstamped'])
def test_a_pose_is_held_between_messages_by_stamp_or_by_receive_time(tmp_path, ur5e, clock):
    """The arm stands still; pose A (1 cm off, no rotation) from state 100, pose B (3 cm off, turned
    0.1 rad) from state 300 of 500. States 0..99 have no pose (note); the figures over 400 states:
    position RMS sqrt((200 (0.01)^2 + 200 (0.03)^2) / 400), orientation RMS 0.1 / sqrt(2).
    With pose stamps on another clock the receive times place them; also with zero stamps (a pose
    published unstamped) in a simulated-time run whose states start at stamp 0 (by stamp, both
    poses would be in force from the first state, B over A)."""
    N = 500
    stamp = EPOCH + np.arange(N) * DT_NS
    log = None
    if clock == 'unstamped':
        stamp, log = np.arange(N) * DT_NS, EPOCH + np.arange(N) * DT_NS + 50_000
    q = np.tile(path(ur5e, 1)[1], (N, 1))
    T = ur5e.link_pose(q[0])
    A = offset_pose(T, offset=np.array([0.01, 0.0, 0.0]), angle=0.0)
    B = offset_pose(T, offset=np.array([0.0, 0.0, 0.03]), axis=[0.0, 0.0, 1.0], angle=0.1)
    at = np.array([100, 300])
    sp = {'stamp_ns': stamp[at], 'position': [A[0], B[0]], 'orientation': [A[1], B[1]]}
    if clock == 'receive time':
        sp = {**sp, 'stamp_ns': np.array([5, 7]) * 10**9, 'log_ns': stamp[at] - 10_000}
    elif clock == 'unstamped':
        sp = {**sp, 'stamp_ns': np.zeros(2, np.int64), 'log_ns': log[at] - 10_000}
    cartesian_bag(tmp_path / 'held', ur5e, stamp, q, sp, log_ns=log)
    f = analyze_bag(tmp_path / 'held').figures
    tt = f['task_tracking']
    assert tt['reference'] == f'pose_setpoint (by {"stamp" if clock == "stamp" else "receive time"})'
    assert tt['samples'] == 400 and tt['messages_used'] == 2
    assert tt['position_rms_m'] == pytest.approx(math.sqrt((0.01**2 + 0.03**2) / 2), abs=1e-12)
    assert tt['position_max_m'] == pytest.approx(0.03, abs=1e-12)
    assert tt['position_final_m'] == pytest.approx(0.03, abs=1e-12)
    assert tt['orientation_rms_rad'] == pytest.approx(0.1 / math.sqrt(2), abs=1e-9)
    assert tt['orientation_max_rad'] == pytest.approx(0.1, abs=1e-9)
    assert any('100 of 500 states have no pose_setpoint in force' in n for n in f['notes'])


def test_a_pose_in_an_unknown_frame_is_skipped_with_a_note_and_the_base_frames_count(tmp_path, ur5e):
    """As the controller: a pose in 'camera' (not fixed to the base) is refused and the pose
    before it stays in force; 'base' (the model's root frame) is the base frame."""
    N = 300
    stamp = EPOCH + np.arange(N) * DT_NS
    q = np.tile(path(ur5e, 1)[1], (N, 1))          # standing still: a held pose keeps its error
    pos, quat = poses(ur5e, q, [0, 150, 200])
    far = pos[1] + [0.5, 0.0, 0.0]          # would be a 0.5 m error if it were taken
    sp = {'stamp_ns': stamp[[0, 150, 200]], 'position': [pos[0], far, pos[2]], 'orientation': quat,
          'frame_id': ['', 'camera', 'base']}
    cartesian_bag(tmp_path / 'frames', ur5e, stamp, q, sp)
    f = analyze_bag(tmp_path / 'frames').figures
    tt = f['task_tracking']
    assert tt['messages'] == 3 and tt['messages_used'] == 2 and tt['samples'] == N
    assert tt['position_max_m'] == pytest.approx(0.01, abs=1e-12)     # the 'camera' pose (0.5 m) not used
    assert tt['orientation_max_rad'] == pytest.approx(ANGLE, abs=1e-9)
    assert any('1 pose_setpoint message(s) in frame(s) "camera"' in n and 'skipped' in n for n in f['notes'])


def test_a_pose_in_a_frame_fixed_to_the_base_is_converted_into_the_base_frame(tmp_path):
    """ur_description's `base` frame is turned by pi about z from the root `base_link`: the pose
    given in `base` is T_base⁻¹ T_d; converted back, the errors are the known ones."""
    ur5 = erd_models.load_ur5()
    N = 200
    stamp, q = path(ur5, N)
    T_base = ur5.link_pose(q[0], 'base')
    assert not np.allclose(T_base, np.eye(4))
    rows = range(0, N, 10)
    msgs = []
    for k in rows:
        p, x = offset_pose(ur5.link_pose(q[k]))
        T_d = np.eye(4)
        T_d[:3, :3], T_d[:3, 3] = pin.Quaternion(x[3], *x[:3]).toRotationMatrix(), p
        T_in_base = np.linalg.inv(T_base) @ T_d
        msgs.append((T_in_base[:3, 3], pin.Quaternion(T_in_base[:3, :3]).coeffs().copy()))
    sp = {'stamp_ns': stamp[list(rows)], 'position': [m[0] for m in msgs],
          'orientation': [m[1] for m in msgs], 'frame_id': 'base'}
    cartesian_bag(tmp_path / 'base', ur5, stamp, q, sp, with_model=False)
    f = analyze_bag(tmp_path / 'base', model=ur5).figures
    tt = f['task_tracking']
    assert tt['samples'] == N
    # held for 10 states while the arm moves: at least the offset, exactly it where a message lands
    assert tt['position_final_m'] > 0.0 and tt['position_max_m'] < 0.02
    assert any('in frame(s) "base" (fixed to the base): converted' in n for n in f['notes'])
    s = analyze_bag(tmp_path / 'base', model=ur5)
    e = s.derived['task_error'][list(rows)]
    np.testing.assert_allclose(np.linalg.norm(e[:, :3], axis=1), 0.01, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(e[:, 3:], axis=1), ANGLE, atol=1e-9)


def test_without_a_model_a_pose_setpoint_gives_no_task_figures_and_a_note(tmp_path, ur5e):
    N = 100
    stamp, q = path(ur5e, N)
    pos, quat = poses(ur5e, q, [0])
    cartesian_bag(tmp_path / 'nomodel', ur5e, stamp, q,
                  {'stamp_ns': stamp[:1], 'position': pos, 'orientation': quat}, with_model=False)
    f = analyze_bag(tmp_path / 'nomodel').figures
    assert f['task_tracking'] is None
    assert any('pose_setpoint recorded (1 messages) but no model' in n for n in f['notes'])


def test_the_report_table_plot_csv_cli_option_and_comparison_show_the_task_figures(tmp_path, ur5e, capsys):
    N = 300
    stamp, q = path(ur5e, N)
    pos, quat = poses(ur5e, q, range(N))
    cartesian_bag(tmp_path / 'ci', ur5e, stamp, q, {'stamp_ns': stamp, 'position': pos, 'orientation': quat})
    out = tmp_path / 'report'
    s = analyze_bag(tmp_path / 'ci', out_dir=out)
    assert (out / 'task_errors.png').stat().st_size > 10_000
    md = (out / 'report.md').read_text()
    assert '## Task-space tracking' in md and 'task position error RMS / max / final [m] | 0.01 / 0.01 / 0.01' in md
    assert 'task orientation error RMS / max / final [rad] | 0.05 / 0.05 / 0.05' in md
    assert json.loads((out / 'summary.json').read_text())['task_tracking']['samples'] == N
    head = (out / 'series.csv').read_text().splitlines()
    col = head[0].split(',').index('task_position_error_m')
    assert float(head[1].split(',')[col]) == pytest.approx(0.01, abs=1e-9)
    assert 'task position error RMS' in s.table()
    # another frame of the model: a different (non-zero) error; an unknown one: refused with the frames
    assert analyze_main([str(tmp_path / 'ci'), '--tool-frame', 'wrist_2_link', '--json', '-q']) == 0
    other = json.loads(capsys.readouterr().out)['task_tracking']
    assert other['tool_frame'] == 'wrist_2_link' and other['position_rms_m'] > 0.011
    assert analyze_main([str(tmp_path / 'ci'), '--tool-frame', 'flange', '-q']) != 0
    err = capsys.readouterr().err
    assert "'flange' is not a frame of the model" in err and 'wrist_3_link' in err
    comp = compare_reports([s, s], tmp_path / 'cmp', labels=['a', 'b'], plots=False).read_text()
    assert '| task position error RMS [m] | 0.01 | 0.01 |' in comp
