"""`robot-dynamics demo` end to end: both laws on the UR5e for a short duration (covering the fast
swing of the tour), then the bags, the report and the figures the demo is about."""
import json
import subprocess

import pytest

from robot_dynamics.apps import demo
from robot_dynamics.bag.reader import open_bag
from robot_dynamics.testing import executable

DURATION = 2.6     # s simulated: the tour's reach_out and its fast swing (1.6 - 2.4 s)


@pytest.fixture(scope='module')
def demo_run(tmp_path_factory):
    out = tmp_path_factory.mktemp('demo') / 'demo_output'
    proc = subprocess.run([executable('robot-dynamics'), 'demo', '--duration', str(DURATION), '--output', str(out)],
                          capture_output=True, text=True, timeout=600)
    return out, proc


def test_the_demo_runs_and_writes_both_bags_and_the_report(demo_run):
    out, proc = demo_run
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert 'tracking RMS [rad]' in proc.stdout and 'computed torque tracks' in proc.stdout
    for law in ('pd_gravity', 'computed_torque'):
        bag = out / 'bags' / law
        assert (bag / 'metadata.yaml').is_file() and (bag / f'{law}_0.mcap').is_file()
        with open_bag(bag) as b:
            assert b.closed and not b.problems
            counts = {t.name: t.message_count for t in b.topics.values()}
        # the whole run is in the bag: at least DURATION / dt states, each answered
        assert counts['/joint_states'] >= DURATION / 0.001 * 0.99
        assert counts['/controller_state'] >= DURATION / 0.001 * 0.99
        assert counts['/trajectory'] == 1
        assert (out / 'report' / law / 'report.md').is_file()
        assert (out / 'report' / law / 'summary.json').is_file()
    assert (out / 'report.md').is_file() and (out / 'report' / 'comparison.md').is_file()
    assert list((out / 'report').glob('compare_*.png'))
    assert (out / 'trajectory.yaml').is_file()


def test_every_message_of_both_bags_decodes_with_rosbags(demo_run):
    """Every topic of the loop (plant's joint_states, the generator's setpoint and trajectory, the
    controller's pre-serialized effort_commands, controller_state, controller_terms) as recorded:
    rosbags' AnyReader with the Jazzy typestore decodes every message (no slack bytes after the
    terms' empty position/velocity), and bag check finds nothing."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    from robot_dynamics.bag.check import check_bag
    out, proc = demo_run
    assert proc.returncode == 0, proc.stderr[-3000:]
    for law in ('pd_gravity', 'computed_torque'):
        bag = out / 'bags' / law
        with open_bag(bag) as b:
            counts = {t.name: t.message_count for t in b.topics.values()}
        decoded = dict.fromkeys(counts, 0)
        with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as r:
            for conn, _t, raw in r.messages():
                msg = r.deserialize(raw, conn.msgtype)
                decoded[conn.topic] += 1
                if conn.topic == '/controller_terms' and decoded[conn.topic] == 1:
                    assert msg.position.size == 0 and msg.effort.size == len(msg.name) > 0
        assert decoded == counts
        assert {'/joint_states', '/effort_commands', '/controller_state', '/controller_terms'} <= set(counts)
        assert check_bag(bag) == []


def _figures(out, law):
    return json.loads((out / 'report' / law / 'summary.json').read_text())


def test_computed_torque_tracks_below_a_milliradian_and_5x_better_than_pd_gravity(demo_run):
    out, proc = demo_run
    assert proc.returncode == 0, proc.stderr[-3000:]
    ct = _figures(out, 'computed_torque')['tracking']['overall_rms']
    pd = _figures(out, 'pd_gravity')['tracking']['overall_rms']
    assert ct < 1e-3, f'computed torque RMS tracking error {ct} rad'
    assert pd >= 5 * ct, f'PD + gravity {pd} rad is not 5x computed torque {ct} rad'


def test_no_negative_latency_in_either_bag(demo_run):
    """The stamps are simulated time, so the latency is taken between the publishers' send times
    (a state is answered after it was sent); the recorder's receive times can be out of order."""
    out, proc = demo_run
    assert proc.returncode == 0, proc.stderr[-3000:]
    for law in ('pd_gravity', 'computed_torque'):
        lat = _figures(out, law)['latency']
        assert 'send time' in lat['method'], lat
        assert lat['count'] > 1000 and lat['min_ms'] >= 0.0, (law, lat)


def test_no_command_saturated_unless_the_report_says_so(demo_run):
    out, proc = demo_run
    assert proc.returncode == 0, proc.stderr[-3000:]
    report = (out / 'report.md').read_text()
    for law in ('pd_gravity', 'computed_torque'):
        share = (_figures(out, law).get('saturation') or {}).get('any')
        assert share is not None, f'{law}: the analysis found no saturation figure'
        if share > 0:
            assert f'**{law}: commands saturated in' in report
        else:
            assert f'- {law}: no command saturated.' in report


def test_bad_options_are_refused(capsys):
    with pytest.raises(SystemExit) as exc:
        demo.main(['--laws', 'pd_gravity,telepathy'])
    assert exc.value.code == 2 and "unknown ['telepathy']" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        demo.main(['--duration', '-1'])
    assert '--duration must be a number > 0' in capsys.readouterr().err
    with pytest.raises(SystemExit):
        demo.main(['--lesson', 'astrology'])
    assert "unknown lesson 'astrology'" in capsys.readouterr().err
    assert demo.main(['--model', '/no/such/model.urdf', '--output', '/tmp/never']) == 1
    assert '/no/such/model.urdf' in capsys.readouterr().err


def test_help_names_every_option():
    out = subprocess.run([executable('robot-dynamics'), 'demo', '--help'], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0
    for opt in ('--model', '--laws', '--duration', '--output', '--trajectory', '--lesson'):
        assert opt in out.stdout


def test_the_gravity_lesson_is_delegated(tmp_path):
    out = subprocess.run([executable('robot-dynamics'), 'demo', '--lesson', 'gravity', '--output', str(tmp_path)],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert (tmp_path / 'lesson_gravity.png').is_file()


def test_joint_trajectory_mode_sends_the_plan_once_and_the_controller_follows_it(tmp_path):
    """``--joint-trajectory``: the generator as a motion planner. Its plan goes once, as a
    JointTrajectory, to the controller's ~/joint_trajectory; no setpoint stream; the plant's states
    go straight to the controller, which samples the splines at each state's stamp."""
    out = tmp_path / 'demo_jt'
    proc = subprocess.run([executable('robot-dynamics'), 'demo', '--joint-trajectory', '--laws', 'computed_torque',
                           '--duration', str(DURATION), '--output', str(out)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert 'sent once as a JointTrajectory' in proc.stdout
    with open_bag(out / 'bags' / 'computed_torque') as b:
        assert b.closed and not b.problems
        counts = {t.name: t.message_count for t in b.topics.values()}
        seq = [m.sequence for m in b.messages(['/joint_states'])]
    assert '/setpoint' not in counts and counts['/trajectory'] == 1, counts
    assert counts['/joint_states'] >= DURATION / 0.001 * 0.99, counts
    assert seq == list(range(seq[0], seq[0] + len(seq))), 'the bag misses plant states'
    log = (out / 'logs' / 'computed_torque' / 'torque_controller.log').read_text()
    assert 'joint_trajectory: trajectory of' in log and 'accepted' in log, log[-2000:]
    assert 'joint_trajectory started at t =' in log, log[-2000:]
    ct = _figures(out, 'computed_torque')['tracking']['overall_rms']
    assert ct < 1e-3, f'computed torque RMS tracking error {ct} rad following the JointTrajectory'


def test_the_identify_demo_tracks_5x_better_and_within_2x_of_the_true_model(tmp_path):
    """`robot-dynamics demo --identify` as the README runs it (ur5e, a payload and friction the
    controller's model lacks): issue 15's bars on its own summary, and the identified model
    written in the input's format."""
    proc = subprocess.run([executable('robot-dynamics'), 'demo', '--identify', '--output', str(tmp_path)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    summary = json.loads((tmp_path / 'identify' / 'summary.json').read_text())
    rms = summary['tracking_rms']
    assert rms['nominal model'] >= 5 * rms['identified model'], rms
    assert rms['identified model'] <= 2 * rms['true plant model'], rms
    assert summary['ratio_nominal_to_identified'] >= 5 and summary['identified_over_true'] <= 2
    assert (tmp_path / 'identify' / 'identification' / 'identified.yaml').is_file()
    assert (tmp_path / 'identify' / 'report.md').is_file()
