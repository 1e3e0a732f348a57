"""A file whose writer never closed it (killed recorder) opens: every complete chunk is read, the
bag says it was not closed and where it ends, and `bag repair` turns it into a closed bag."""
import shutil

import numpy as np
import pytest
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from robot_dynamics.bag.check import check_bag
from robot_dynamics.bag.errors import NotABagError
from robot_dynamics.bag.reader import open_bag
from robot_dynamics.bag.writer import BagWriter
from robot_dynamics.cli.bag import main as bag_main

T0 = 1_700_000_000_000_000_000


@pytest.fixture(scope='module')
def closed_bag(tmp_path_factory):
    path = tmp_path_factory.mktemp('tr') / 'run'
    with BagWriter(path, chunk_size=8 * 1024) as w:
        w.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
        for k in range(2000):
            m = JointState(name=['a', 'b'], position=[k * 1.0, 0.5], velocity=[0.0, 1.0], effort=[2.0, 3.0])
            m.header.stamp.sec, m.header.stamp.nanosec = divmod(k * 1_000_000, 10**9)
            w.write('/joint_states', serialize_message(m), T0 + k * 1_000_000)
    with open_bag(path) as b:
        chunks = [(c.offset, c.offset + c.length, c.index[1][0].size) for c in b.files[0].chunks]
    return path, chunks


def truncated_copy(src, dst, size):
    shutil.copytree(src, dst)
    (dst / 'metadata.yaml').unlink()
    mcap = dst / 'run_0.mcap'
    mcap.rename(dst / f'{dst.name}_0.mcap')
    with open(dst / f'{dst.name}_0.mcap', 'r+b') as f:
        f.truncate(size)
    return dst


def test_every_complete_chunk_is_read(closed_bag, tmp_path):
    path, chunks = closed_bag
    assert len(chunks) > 10
    for i, cut in enumerate([chunks[3][1] + 5, (chunks[7][0] + chunks[7][1]) // 2, chunks[-1][1] - 1]):
        bag_dir = truncated_copy(path, tmp_path / f'cut{i}', cut)
        complete = sum(n for start, end, n in chunks if end <= cut)
        with open_bag(bag_dir) as b:
            assert not b.closed
            assert any('metadata.yaml is missing' in p for p in b.problems)
            assert any('not closed' in p for p in b.problems)
            positions = [float(msg.position[0]) for _m, msg in b.decoded()]
            cols = b.read_columns(['joint_states'])['/joint_states']
        assert positions == [float(k) for k in range(complete)]       # all messages of complete chunks
        np.testing.assert_array_equal(cols.column('position')[:, 0], np.arange(complete, dtype=float))
        findings = check_bag(bag_dir)
        assert any('metadata.yaml: missing' in f for f in findings)
        assert any('not closed' in f for f in findings)


def test_repair_writes_a_closed_bag(closed_bag, tmp_path, capsys):
    path, chunks = closed_bag
    cut = (chunks[5][0] + chunks[5][1]) // 2
    broken = truncated_copy(path, tmp_path / 'broken', cut)
    assert bag_main(['repair', str(broken), '-o', str(tmp_path / 'fixed')]) == 0
    assert 'wrote' in capsys.readouterr().out
    assert check_bag(tmp_path / 'fixed') == []
    with open_bag(tmp_path / 'fixed') as b:
        assert b.closed
        assert b.message_count == sum(n for s, e, n in chunks if e <= cut)


def test_file_cut_before_the_first_chunk(closed_bag, tmp_path):
    path, chunks = closed_bag
    bag_dir = truncated_copy(path, tmp_path / 'h', chunks[0][0] + 20)
    with open_bag(bag_dir) as b:
        assert b.message_count == 0 and not b.closed
        assert list(b.messages()) == []


def test_not_a_bag_messages(tmp_path):
    with pytest.raises(NotABagError, match='does not exist'):
        open_bag(tmp_path / 'nothing')
    (tmp_path / 'empty').mkdir()
    with pytest.raises(NotABagError, match='no metadata.yaml and no .mcap'):
        open_bag(tmp_path / 'empty')
    (tmp_path / 'text.mcap').write_text('hello, not mcap')
    with pytest.raises(NotABagError, match='not an MCAP file'):
        open_bag(tmp_path / 'text.mcap')
    (tmp_path / 'sq').mkdir()
    (tmp_path / 'sq' / 'sq_0.db3').write_bytes(b'SQLite format 3\x00' + bytes(100))
    with pytest.raises(NotABagError, match='sqlite3'):
        open_bag(tmp_path / 'sq')
    assert check_bag(tmp_path / 'empty')[0].endswith('(found: an empty folder)')
