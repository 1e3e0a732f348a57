"""Hostile files at the commands that read them: a YAML alias bomb ("billion laughs") as a DH model
(`robot-dynamics inspect`, `simulated_plant -p model:=`) and as a bag's metadata.yaml (`bag check`,
`analyze`, `play`) is refused in about a second with one line naming the file and the limit. Each
command runs as a process under a memory cap and a generous timeout, so old code fails instead of
hanging the suite (it ran for minutes, to gigabytes)."""
import os
import resource
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from rclpy.serialization import serialize_message

from sensor_msgs.msg import JointState

from robot_dynamics.bag.writer import BagWriter

REPO = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent
TIMEOUT = 30.0                   # s; a refusal takes ~1 s, the old code ran past 60 s
MEMORY_CAP = 3 << 30             # address space of each command: old code went to 8 GB


def laughs(indent):
    lines = [f'{indent}x0: &a0 [' + ','.join(['"lol"'] * 9) + ']']
    lines += [f'{indent}x{i}: &a{i} [' + ','.join([f'*a{i - 1}'] * 9) + ']' for i in range(1, 9)]
    return '\n'.join(lines) + '\n'


def run(cmd, cwd):
    def cap():
        resource.setrlimit(resource.RLIMIT_AS, (MEMORY_CAP, MEMORY_CAP))
    try:
        return subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=TIMEOUT,
                              preexec_fn=cap, env=dict(os.environ))
    except subprocess.TimeoutExpired:
        pytest.fail(f'{" ".join(map(str, cmd))} still running after {TIMEOUT} s')


def refusal_line(result, path):
    """The one line naming ``path`` and the limit; every line of the output is short."""
    out = result.stdout + result.stderr
    assert 'Traceback' not in out, out[-3000:]
    assert all(len(line) < 400 for line in out.splitlines()), max(out.splitlines(), key=len)[:400]
    lines = [line for line in out.splitlines() if 'max_nodes' in line]
    assert len(lines) == 1 and str(path) in lines[0], out[-3000:]
    return lines[0]


@pytest.fixture(scope='module')
def dh_bomb(tmp_path_factory):
    """A DH file that is valid but for `description`, an alias of 9^8 strings."""
    base = (REPO / 'config' / 'robots' / 'planar_2r.yaml').read_text()
    base = '\n'.join(line for line in base.splitlines() if not line.startswith('description'))
    path = tmp_path_factory.mktemp('bomb') / 'bomb.yaml'
    path.write_text('notes:\n' + laughs('  ') + 'description: *a8\n' + base + '\n')
    return path


@pytest.fixture(scope='module')
def bag_bomb(tmp_path_factory):
    """A closed bag whose metadata.yaml has `storage_identifier` = an alias of 9^8 strings."""
    path = tmp_path_factory.mktemp('bagbomb') / 'run'
    with BagWriter(path, chunk_size=4096) as w:
        w.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
        for k in range(50):
            m = JointState(name=['a', 'b'], position=[0.01 * k, 1.0], velocity=[0.5, 0.5], effort=[1.0, 2.0])
            m.header.stamp.sec = 1_700_000_000
            m.header.stamp.nanosec = k * 1_000_000
            w.write('/joint_states', serialize_message(m), 1_700_000_000_000_000_000 + k * 1_000_000)
    meta = path / 'metadata.yaml'
    lines = meta.read_text().splitlines()
    assert lines[0] == 'rosbag2_bagfile_information:' and lines[2].startswith('  storage_identifier:')
    lines[2] = '  storage_identifier: *a8'
    meta.write_text('\n'.join([lines[0], '  custom_data:', laughs('    ').rstrip('\n'), *lines[1:]]
                              ).replace('  custom_data: {}\n', '') + '\n')
    return path


def test_inspect_refuses_dh_alias_bomb(dh_bomb, tmp_path):
    r = run([BIN / 'robot-dynamics', 'inspect', dh_bomb], tmp_path)
    assert r.returncode == 1, r
    refusal_line(r, dh_bomb)


def test_simulated_plant_refuses_dh_alias_bomb(dh_bomb, tmp_path):
    r = run([BIN / 'simulated_plant', '--ros-args', '-p', f'model:={dh_bomb}'], tmp_path)
    assert r.returncode != 0, r
    assert 'parameter model' in refusal_line(r, dh_bomb)


@pytest.mark.parametrize('command', [['bag', 'check'], ['analyze'], ['play', '--rate', '50']])
def test_bag_commands_refuse_metadata_alias_bomb(bag_bomb, tmp_path, command):
    work = tmp_path / 'bag'
    shutil.copytree(bag_bomb, work)
    r = run([BIN / 'robot-dynamics', *command, work], tmp_path)
    line = refusal_line(r, 'metadata.yaml')
    assert 'cannot be parsed' in line
    if command == ['bag', 'check']:
        assert r.returncode == 1                      # a finding
    else:                                             # the messages are still read from the .mcap
        assert r.returncode == 0, r.stdout + r.stderr
