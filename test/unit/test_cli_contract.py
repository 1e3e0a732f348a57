"""The error contract of every ``robot-dynamics`` subcommand (robot_dynamics/cli/errors.py):
a usage mistake is one line on stderr and exit status 2, a runtime failure one line and 1, and
output into a pipe that closes early ends without a BrokenPipeError."""
from __future__ import annotations

import subprocess
import sys

import pytest

from robot_dynamics.cli.main import main as dispatcher


def status_of(argv):
    try:
        return dispatcher(argv)
    except SystemExit as exc:           # argparse's exit, as the console script would see it
        return exc.code


USAGE_MISTAKES = [
    ['derive'], ['derive', 'planar_elbow', '--bogus'], ['derive', 'planar_elbow', '--latex', '--json'],
    ['analyze'], ['analyze', 'a', 'b', '--labels', 'x'], ['analyze', 'a', 'b', '--compare'],
    ['analyze', 'a', '--qdd-window', 'many'], ['bag'], ['bag', 'check'], ['bag', 'frobnicate', 'x'],
    ['launch', 'x.yaml', '--duration', 'long'], ['launch', 'x.yaml', '--domain-id', '999'],
    ['demo', '--laws', 'telepathy'], ['demo', '--duration', '-1'], ['demo', '--bogus'],
    ['play', '--bogus'], ['play', '/no/such/bag', '--ros-args', '--bogus'], ['record', '--bogus'],
    ['record', '-o', 'x', '--ros-args', '--bogus'],
    ['identify'], ['identify', 'b', '--model', 'ur5e'], ['identify', 'b', '--model', 'ur5e', '-o', 'd', '--bogus'],
    ['identify', 'b', '--model', 'ur5e', '-o', 'd', '--every', '0'],
    ['excite'], ['excite', 'ur5e', '--harmonics', 'many'], ['excite', 'ur5e', '--harmonics', '1'],
    ['excite', 'ur5e', '--center', '0,x'], ['excite', 'ur5e', '--max-seconds', '0'],
    ['no-such-command'],
]


@pytest.mark.parametrize('argv', USAGE_MISTAKES, ids=[' '.join(a) for a in USAGE_MISTAKES])
def test_a_usage_mistake_is_one_line_and_exit_2(capsys, argv):
    status = status_of(argv)
    out, err = capsys.readouterr()
    assert status == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and 'error:' in lines[0] and '--help' in lines[0], err
    assert out == ''


RUNTIME_FAILURES = [
    (['derive', 'no_such_robot', '-q'], 'no such file'),
    (['derive', 'planar_elbow', '-q', '-o', '/no/such/dir/eom.txt'], 'cannot write'),
    (['analyze', '/no/such/bag', '-q'], 'does not exist'),
    (['bag', 'info', '/no/such/bag'], 'does not exist'),
    (['bag', 'repair', '/no/such/bag'], 'does not exist'),
    (['launch', '/no/such/launch.yaml'], 'cannot read the launch file'),
    (['demo', '--model', '/no/such/model.yaml'], 'no such file'),
    (['play', '/no/such/bag'], 'does not exist'),
    (['record', '-o', '/no/such/bag.mcap'], 'give the bag folder name'),
    (['identify', '/no/such/bag', '--model', 'planar_2r', '-o', '/no/such/out'], 'does not exist'),
    (['identify', '/no/such/bag', '--model', '/no/such/model.yaml', '-o', '/no/such/out'], 'no such file'),
    (['excite', '/no/such/model.yaml', '-o', '/no/such/exc.yaml'], 'no such file'),
]


@pytest.mark.parametrize('argv, reason', RUNTIME_FAILURES, ids=[' '.join(a) for a, _ in RUNTIME_FAILURES])
def test_a_runtime_failure_is_one_line_and_exit_1(capsys, argv, reason):
    status = status_of(argv)
    out, err = capsys.readouterr()
    assert status == 1, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f'robot-dynamics {argv[0]}') and reason in lines[0], err
    assert 'Traceback' not in err


def test_every_subcommand_has_its_usage_and_runtime_cases():
    """Both parametrizations above cover every subcommand of the dispatcher that takes arguments
    (the model tools terms/inspect/export-urdf/models have theirs in test_model_cli.py)."""
    from robot_dynamics.cli.main import SUBCOMMANDS
    covered_elsewhere = {'terms', 'inspect', 'export-urdf', 'models', 'dds-profile'}
    wanted = set(SUBCOMMANDS) - covered_elsewhere
    assert wanted <= {argv[0] for argv in USAGE_MISTAKES}
    assert wanted <= {argv[0] for argv, _ in RUNTIME_FAILURES}


def test_the_node_scripts_keep_their_own_name_on_error_lines(capsys):
    """`bag_player BAG` (the console script, as launch files start it) still says bag_player."""
    from robot_dynamics.nodes import bag_player, mcap_recorder
    assert bag_player.main(['/no/such/bag']) == 1
    assert capsys.readouterr().err.strip().startswith('bag_player: error: /no/such/bag does not exist')
    assert mcap_recorder.main(['-o', '/no/such/bag.mcap']) == 1
    assert capsys.readouterr().err.strip().startswith('mcap_recorder: error: output ')


def test_a_multi_line_reason_is_folded_into_one_line(capsys, monkeypatch):
    from robot_dynamics.cli import derive as cli
    from robot_dynamics.exceptions import RobotDynamicsError

    def fail(*args, **kwargs):
        raise RobotDynamicsError('first line\nsecond line')
    monkeypatch.setattr('robot_dynamics.symbolic.derivation.derive', fail)
    assert cli.main(['planar_elbow', '-q']) == 1
    assert capsys.readouterr().err == 'robot-dynamics derive: error: first line; second line\n'


def test_help_into_a_pipe_closed_early_ends_quietly():
    """`robot-dynamics -h | head -0`: the reader is gone before anything is written."""
    code = 'import sys; from robot_dynamics.cli.main import main; sys.exit(main(sys.argv[1:]))'
    for argv in (['-h'], ['derive', 'planar_elbow', '-q']):
        proc = subprocess.Popen([sys.executable, '-c', code, *argv], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE)
        proc.stdout.close()
        err = proc.stderr.read().decode()
        status = proc.wait(120)
        assert 'BrokenPipeError' not in err and 'Traceback' not in err and err == '', err
        assert status == 141
