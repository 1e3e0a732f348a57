"""`bag check` passes a bag as rosbag2 writes it and names every defect it plants: corrupt chunks,
metadata.yaml that disagrees with the file or lacks fields, files from writers that skip what
rosbag2 needs (channel metadata, the rosbag2 record, statistics, indexes)."""
import shutil

import pytest
import yaml
from mcap.writer import IndexType, Writer
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from robot_dynamics.bag import msgdefs
from robot_dynamics.bag.check import check_bag
from robot_dynamics.bag.reader import open_bag
from robot_dynamics.bag.writer import BagWriter
from robot_dynamics.cli.bag import main as bag_main

T0 = 1_700_000_000_000_000_000
JS = 'sensor_msgs/msg/JointState'


def js(k):
    m = JointState(name=['a', 'b'], position=[float(k), 1.0], velocity=[0.5, 0.5], effort=[1.0, 2.0])
    m.header.stamp.sec = k
    return m


@pytest.fixture(scope='module')
def good(tmp_path_factory):
    path = tmp_path_factory.mktemp('chk') / 'good'
    with BagWriter(path, chunk_size=4096) as w:
        w.add_topic('/joint_states', JS)
        for k in range(300):
            w.write('/joint_states', serialize_message(js(k)), T0 + k * 1_000_000)
    return path


def copy(good, tmp_path, name='good'):
    dst = tmp_path / name
    shutil.copytree(good, dst)
    if name != 'good':
        (dst / 'good_0.mcap').rename(dst / f'{name}_0.mcap')
        meta = yaml.safe_load((dst / 'metadata.yaml').read_text())
        info = meta['rosbag2_bagfile_information']
        info['relative_file_paths'] = [f'{name}_0.mcap']
        info['files'][0]['path'] = f'{name}_0.mcap'
        (dst / 'metadata.yaml').write_text(yaml.safe_dump(meta))
    return dst


def edit_metadata(path, change):
    meta = yaml.safe_load((path / 'metadata.yaml').read_text())
    change(meta['rosbag2_bagfile_information'])
    (path / 'metadata.yaml').write_text(yaml.safe_dump(meta))


def test_good_bag_has_no_findings(good, capsys):
    assert check_bag(good) == []
    assert bag_main(['check', str(good)]) == 0


def test_corrupt_chunk_is_found(good, tmp_path):
    bad = copy(good, tmp_path, 'bad')
    with open_bag(bad) as b:
        c = b.files[0].chunks[4]
    with open(bad / 'bad_0.mcap', 'r+b') as f:
        f.seek(c.data_offset + c.data_length // 2)
        byte = f.read(1)
        f.seek(-1, 1)
        f.write(bytes([byte[0] ^ 0xFF]))
    findings = check_bag(bad)
    assert any(f'chunk at byte {c.offset}' in x for x in findings), findings
    assert any('data section CRC mismatch' in x for x in findings)
    assert bag_main(['check', str(bad)]) == 1


def test_chunk_that_does_not_decompress_is_a_finding_not_a_crash(good, tmp_path, capsys):
    """64 flipped bytes in a zstd chunk: zstd itself refuses the data (not only the CRC)."""
    import zstandard

    from robot_dynamics.bag.errors import BagError
    from robot_dynamics.cli.analyze import main as analyze_main
    bad = copy(good, tmp_path, 'zbad')
    with open_bag(bad) as b:
        c = b.files[0].chunks[4]
    assert c.compression == 'zstd'
    data = bytearray((bad / 'zbad_0.mcap').read_bytes())
    for start in range(c.data_offset + 16, c.data_offset + c.data_length - 64, 8):   # where zstd sees it
        flipped = bytearray(data)
        flipped[start:start + 64] = bytes(x ^ 0xFF for x in flipped[start:start + 64])
        try:
            zstandard.ZstdDecompressor().decompress(
                bytes(flipped[c.data_offset:c.data_offset + c.data_length]),
                max_output_size=c.uncompressed_size)
        except zstandard.ZstdError:
            break
    else:
        raise AssertionError('no 64-byte flip that zstd detects')
    (bad / 'zbad_0.mcap').write_bytes(flipped)
    findings = check_bag(bad)
    hits = [x for x in findings if f'chunk at byte {c.offset} does not decompress' in x]
    assert hits and 'corrupt' in hits[0] and 'zstd' in hits[0], findings
    assert bag_main(['check', str(bad)]) == 1
    with open_bag(bad) as b, pytest.raises(BagError, match=f'chunk at byte {c.offset}.*corrupt'):
        list(b.messages())
    capsys.readouterr()
    assert analyze_main([str(bad), '-q']) != 0            # -q: no progress lines, only the error
    err = capsys.readouterr().err
    assert f'chunk at byte {c.offset}' in err and 'Traceback' not in err and len(err.splitlines()) == 1, err


@pytest.mark.parametrize('change, expect', [
    (lambda m: m.update(message_count=7), 'message_count 7 but the files hold 300'),
    (lambda m: m.pop('ros_distro'), 'missing ros_distro'),
    (lambda m: m.update(custom_data=[]), 'custom_data must be a mapping or null'),
    (lambda m: m.update(compression_mode='file', compression_format='zstd'), "compression_mode is 'file'"),
    (lambda m: m['topics_with_message_count'][0]['topic_metadata'].update(offered_qos_profiles='- history: 1'),
     'offered_qos_profiles must be a YAML list in version 9'),
    (lambda m: m['topics_with_message_count'][0]['topic_metadata'].pop('type_description_hash'),
     'lacks type_description_hash'),
    (lambda m: m['topics_with_message_count'][0]['topic_metadata'].update(type='std_msgs/msg/String'),
     'has type std_msgs/msg/String, the MCAP schema says sensor_msgs/msg/JointState'),
    (lambda m: m.update(relative_file_paths=['other_0.mcap']), "relative_file_paths[0] = 'other_0.mcap' does not exist"),
    (lambda m: m['starting_time'].update(nanoseconds_since_epoch=5), 'starting_time 5 but the first message'),
])
def test_metadata_yaml_defects(good, tmp_path, change, expect):
    path = copy(good, tmp_path)
    edit_metadata(path, change)
    findings = check_bag(path)
    assert any(expect in x for x in findings), findings


def test_missing_metadata_yaml(good, tmp_path):
    path = copy(good, tmp_path)
    (path / 'metadata.yaml').unlink()
    assert any(x.startswith('metadata.yaml: missing') for x in check_bag(path))


def test_mcap_ros2_writer_output_lacks_what_rosbag2_needs(tmp_path):
    from mcap_ros2.writer import Writer as Ros2Writer
    d = tmp_path / 'other'
    d.mkdir()
    with open(d / 'other_0.mcap', 'wb') as f:
        w = Ros2Writer(f)
        schema = w.register_msgdef(JS, msgdefs.message_definition(JS))
        for k in range(5):
            w.write_message('/joint_states', schema, {'name': ['a'], 'position': [1.0], 'velocity': [0.0],
                                                      'effort': [0.0]}, log_time=T0 + k)
        w.finish()
    findings = check_bag(d)
    text = '\n'.join(findings)
    assert 'metadata.yaml: missing' in text
    assert 'channel /joint_states: metadata lacks offered_qos_profiles' in text
    assert 'channel /joint_states: metadata lacks topic_type_hash' in text
    assert 'no rosbag2 Metadata record' in text
    with open_bag(d) as b:          # still readable
        assert [m.position[0] for _, m in b.decoded()] == [1.0] * 5


def test_file_without_statistics_and_indexes(tmp_path):
    d = tmp_path / 'noidx'
    d.mkdir()
    with open(d / 'noidx_0.mcap', 'wb') as f:
        w = Writer(f, chunk_size=2048, index_types=IndexType.NONE, use_statistics=False)
        w.start(profile='ros1', library='test')
        sid = w.register_schema('JointState', 'ros1msg', b'float64[] position')
        cid = w.register_channel('joint_states', 'ros1', sid, {})
        for k in range(100):
            w.add_message(cid, T0 + k, b'\x00' * 20, T0 + k)
        w.finish()
    text = '\n'.join(check_bag(d / 'noidx_0.mcap'))
    for expect in ["header profile is 'ros1', expected ros2", 'no Statistics record', 'no chunk indexes',
                   'have no message index records', "encoding 'ros1msg', expected ros2msg",
                   'not a pkg/msg/Type name', 'topic name is not absolute', "message encoding 'ros1'"]:
        assert expect in text, (expect, text)


def test_bytes_past_the_last_field_are_reported(tmp_path):
    """rclpy's serialize_message leaves slack after an empty float64[] (here 8 bytes: velocity and
    effort empty); rosbags refuses such a message ("CDR message size mismatch"), so check says
    which topic, how many messages and how many bytes. A message cut to its fields, or padded to a
    multiple of 4 bytes (CDR's alignment, which rosbags accepts), is no finding."""
    path = tmp_path / 'slack'
    slack = serialize_message(JointState(name=['a', 'b'], position=[1.0, 2.0]))
    exact = slack[:68]        # 4 header + 8 stamp + 5 frame_id + 3 pad + 4 + 8 + 8 names + 4 + 16 + 4 + 4
    with BagWriter(path) as w:
        w.add_topic('/joint_states', JS)
        w.add_topic('/controller_terms', JS)
        w.add_topic('/note', 'std_msgs/msg/String')
        for k in range(20):
            w.write('/joint_states', serialize_message(js(k)), T0 + k * 1_000_000)     # arrays filled: exact
            w.write('/controller_terms', slack if k % 2 else exact, T0 + k * 1_000_000 + 1)
            w.write('/note', serialize_message(String(data='ab')) + b'\x00', T0 + k * 1_000_000 + 2)  # 11+1
    findings = check_bag(path)
    assert len(findings) == 1, findings
    assert findings[0] == ('slack_0.mcap: topic /controller_terms: 10 of 20 messages have 8 bytes after the '
                           'end of their last field (76 bytes, the fields end at 68); strict readers (rosbags: '
                           '"CDR message size mismatch") refuse them; publish(msg) sends the exact size, '
                           'rclpy.serialization.serialize_message() may not'), findings
    assert bag_main(['check', str(path)]) == 1
