"""Hostile files at the commands that read them: a YAML alias bomb ("billion laughs") as a DH model
(`robot-dynamics inspect`, `simulated_plant -p model:=`) and as a bag's metadata.yaml (`bag check`,
`analyze`, `play`) is refused in about a second with one line naming the file and the limit. Each
command runs as a process under a memory cap and a generous timeout, so old code fails instead of
hanging the suite (it ran for minutes, to gigabytes). Also: the model text a bag stores, and a
chunk that zstd cannot decompress (one line, no traceback)."""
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


@pytest.fixture(scope='module')
def zstd_corrupt(tmp_path_factory):
    """A closed bag with 64 flipped bytes inside its second zstd chunk (zstd refuses it)."""
    from robot_dynamics.bag.reader import open_bag
    path = tmp_path_factory.mktemp('zbad') / 'run'
    with BagWriter(path, chunk_size=4096) as w:
        w.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
        for k in range(600):
            m = JointState(name=['a', 'b'], position=[0.001 * k, 1.0], velocity=[0.5, 0.5], effort=[1.0, 2.0])
            w.write('/joint_states', serialize_message(m), 1_700_000_000_000_000_000 + k * 1_000_000)
    with open_bag(path) as b:
        c = b.files[0].chunks[1]
    assert c.compression == 'zstd'
    flip_64_bytes_zstd_refuses(path / 'run_0.mcap', c)
    return path, c.offset


def flip_64_bytes_zstd_refuses(mcap, chunk):
    """Flip 64 bytes of the chunk's compressed data where zstd detects it (not only the CRC)."""
    import zstandard
    data = bytearray(mcap.read_bytes())
    for start in range(chunk.data_offset + 16, chunk.data_offset + chunk.data_length - 64, 8):
        bad = bytearray(data)
        bad[start:start + 64] = bytes(x ^ 0xFF for x in bad[start:start + 64])
        try:
            zstandard.ZstdDecompressor().decompress(bytes(bad[chunk.data_offset:chunk.data_offset
                                                              + chunk.data_length]),
                                                    max_output_size=chunk.uncompressed_size)
        except zstandard.ZstdError:
            mcap.write_bytes(bad)
            return
    raise AssertionError('no 64-byte flip that zstd detects')


@pytest.mark.parametrize('command', [['bag', 'check'], ['analyze'], ['play', '--rate', '50']])
def test_corrupt_zstd_chunk_is_one_line_not_a_traceback(zstd_corrupt, tmp_path, command):
    path, offset = zstd_corrupt
    r = run([BIN / 'robot-dynamics', *command, path], tmp_path)
    out = r.stdout + r.stderr
    assert r.returncode == 1 and 'Traceback' not in out, out[-3000:]
    lines = [line for line in out.splitlines() if f'chunk at byte {offset} does not decompress' in line]
    assert len(lines) == 1 and 'corrupt' in lines[0] and len(lines[0]) < 400, out[-3000:]


def test_analyze_refuses_a_bomb_stored_as_the_model_text(dh_bomb, tmp_path):
    """The recorder stores the model file's text in the bag; `analyze` reads it back bounded."""
    path = tmp_path / 'run'
    with BagWriter(path) as w:
        w.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
        w.add_metadata('robot_dynamics', {'model': str(dh_bomb), 'model_format': 'dh_yaml',
                                          'model_text': dh_bomb.read_text(), 'model_joints': '[]'})
        for k in range(50):
            m = JointState(name=['a', 'b'], position=[0.01 * k, 1.0], velocity=[0.5, 0.5], effort=[1.0, 2.0])
            w.write('/joint_states', serialize_message(m), 1_700_000_000_000_000_000 + k * 1_000_000)
    r = run([BIN / 'robot-dynamics', 'analyze', path], tmp_path)
    assert r.returncode == 1, r
    assert 'model text in the robot_dynamics metadata record' in refusal_line(r, path)
