"""A bag written by BagWriter reads back message for message: with the package's reader, with the
independent `rosbags` library (as a rosbag2 folder) and with `mcap`'s CRC-validating reader; and it
carries everything rosbag2 writes (metadata.yaml v9, schemas, channel metadata, rosbag2 record).

Messages are compared decoded, never as bytes (rclpy leaves padding bytes uninitialised).
rosbags refuses bytes after a message's last field, which rclpy's serialize_message() leaves after an
empty float64[] (publish(msg) does not): the writer's own serialisation cuts them, pinned with empty
arrays at the end of this file."""
import math

import numpy as np
import pytest
import yaml
from geometry_msgs.msg import WrenchStamped
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from robot_dynamics.bag import msgdefs
from robot_dynamics.bag.check import check_bag
from robot_dynamics.bag.reader import open_bag
from robot_dynamics.bag.writer import BagWriter
from robot_dynamics.cli.bag import main as bag_main
from robot_dynamics.ros.serialization import decoded, write_message

T0 = 1_750_000_000_000_000_000
JOINTS = [f'panda_joint{i}' for i in range(1, 8)]


def joint_state(k, rng):
    m = JointState()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(k * 1_000_000, 10**9)
    m.header.frame_id = 'base' if k % 2 else ''
    m.name = JOINTS
    m.position = rng.normal(size=7).tolist()
    m.velocity = rng.normal(size=7).tolist()
    m.effort = rng.normal(size=7).tolist()
    return m


def float_array(k, rng):
    m = Float64MultiArray()
    m.layout.dim = [MultiArrayDimension(label='joints', size=7, stride=7)]
    m.data = rng.normal(size=7).tolist()
    return m


def wrench(k, rng):
    m = WrenchStamped()
    m.header.frame_id = 'tool0'
    m.header.stamp.sec = k
    w = rng.normal(size=6)
    m.wrench.force.x, m.wrench.force.y, m.wrench.force.z = w[:3]
    m.wrench.torque.x, m.wrench.torque.y, m.wrench.torque.z = w[3:]
    return m


QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                 durability=DurabilityPolicy.VOLATILE)


def write_bag(path, n=600, compression='zstd', chunk_size=16 * 1024):
    rng = np.random.default_rng(7)
    sent = {'/joint_states': [], '/effort_commands': [], '/wrench': []}
    with BagWriter(path, compression=compression, chunk_size=chunk_size) as w:
        w.add_topic('/joint_states', 'sensor_msgs/msg/JointState', qos_profiles=[QOS])
        w.add_topic('/effort_commands', 'std_msgs/msg/Float64MultiArray', qos_profiles=[QOS, QOS])
        w.add_topic('wrench', 'geometry_msgs/WrenchStamped')
        w.add_metadata('robot_dynamics', {'model': 'planar_2r'})
        for k in range(n):
            t = T0 + k * 1_000_000
            for topic, make, dt in (('/joint_states', joint_state, 0), ('/effort_commands', float_array, 300),
                                    ('/wrench', wrench, 600)):
                if topic == '/wrench' and k % 10:
                    continue
                msg = make(k, rng)
                w.write(topic, serialize_message(msg), t + dt, publish_time=t + dt - 50, sequence=k)
                sent[topic].append((t + dt, msg))
    return sent


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    path = tmp_path_factory.mktemp('rt') / 'run1'
    return path, write_bag(path)


def test_folder_layout_and_metadata_yaml(bag):
    path, sent = bag
    assert sorted(p.name for p in path.iterdir()) == ['metadata.yaml', 'run1_0.mcap']
    doc = yaml.safe_load((path / 'metadata.yaml').read_text())
    info = doc['rosbag2_bagfile_information']
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    assert info['relative_file_paths'] == ['run1_0.mcap']
    assert info['message_count'] == sum(len(v) for v in sent.values())
    assert info['starting_time']['nanoseconds_since_epoch'] == T0
    assert info['duration']['nanoseconds'] == max(t for v in sent.values() for t, _ in v) - T0
    assert info['compression_format'] == '' and info['compression_mode'] == ''
    assert info['custom_data'] == {} and info['ros_distro'] == 'jazzy'
    assert info['files'][0]['path'] == 'run1_0.mcap'
    assert info['files'][0]['message_count'] == info['message_count']
    topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    assert set(topics) == set(sent)
    js = topics['/joint_states']
    assert js['message_count'] == len(sent['/joint_states'])
    tm = js['topic_metadata']
    assert tm['type'] == 'sensor_msgs/msg/JointState' and tm['serialization_format'] == 'cdr'
    assert tm['type_description_hash'] == msgdefs.type_hash('sensor_msgs/msg/JointState')
    (q,) = tm['offered_qos_profiles']
    assert q['history'] == 'keep_last' and q['depth'] == 10 and q['reliability'] == 'reliable'
    assert q['durability'] == 'volatile' and q['liveliness'] == 'system_default'
    assert q['deadline'] == {'sec': 0, 'nsec': 0}
    assert len(topics['/effort_commands']['topic_metadata']['offered_qos_profiles']) == 2


def test_mcap_records_are_what_rosbag2_writes(bag):
    path, _ = bag
    with open(path / 'run1_0.mcap', 'rb') as f:
        reader = make_reader(f)
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
        assert summary.statistics.message_count == sum(len(v) for v in bag[1].values())
        assert summary.chunk_indexes and all(ci.message_index_length > 0 for ci in summary.chunk_indexes)
        assert all(ci.compression == 'zstd' for ci in summary.chunk_indexes)
        for schema in summary.schemas.values():
            assert schema.encoding == 'ros2msg'
            assert schema.data.decode() == msgdefs.message_definition(schema.name)
        for ch in summary.channels.values():
            assert ch.message_encoding == 'cdr'
            assert ch.metadata['topic_type_hash'] == msgdefs.type_hash(summary.schemas[ch.schema_id].name)
            profiles = yaml.safe_load(ch.metadata['offered_qos_profiles'])
            assert isinstance(profiles, list)
        records = {m.name: m.metadata for m in reader.iter_metadata()}
    assert records['robot_dynamics'] == {'model': 'planar_2r'}
    inner = yaml.safe_load(records['rosbag2']['serialized_metadata'])
    assert inner == yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']


def test_mcap_crc_validation_passes(bag):
    path, sent = bag
    with open(path / 'run1_0.mcap', 'rb') as f:
        n = sum(1 for _ in make_reader(f, validate_crcs=True).iter_messages())
    assert n == sum(len(v) for v in sent.values())
    with open(path / 'run1_0.mcap', 'rb') as f:          # chunk CRCs and the data-section CRC
        kinds = {type(r).__name__ for r in StreamReader(f, validate_crcs=True).records}
    assert {'DataEnd', 'Footer', 'Statistics', 'ChunkIndex', 'MessageIndex'} <= kinds


def test_own_reader_returns_every_message_equal(bag):
    path, sent = bag
    with open_bag(path) as b:
        assert b.closed and not b.problems
        assert {t: b.topic(t).message_count for t in sent} == {t: len(v) for t, v in sent.items()}
        got = {t: [] for t in sent}
        for m, msg in decoded(b):
            got[m.topic].append((m.log_time, msg))
    for topic in sent:
        assert [t for t, _ in got[topic]] == [t for t, _ in sent[topic]]
        assert all(a == b for (_, a), (_, b) in zip(got[topic], sent[topic]))


def test_log_time_order_and_metadata_access(bag):
    path, sent = bag
    with open_bag(path) as b:
        times = [m.log_time for m in b.messages()]
        assert times == sorted(times)
        assert len(times) == sum(len(v) for v in sent.values())
        first = next(b.messages('/effort_commands'))
        assert (first.publish_time, first.sequence) == (first.log_time - 50, 0)
        assert b.metadata_record('robot_dynamics') == {'model': 'planar_2r'}
        assert b.start_time == T0


def test_rosbags_reads_the_folder(bag):
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore
    path, sent = bag
    store = get_typestore(Stores.ROS2_JAZZY)
    got = {t: [] for t in sent}
    with Reader(path) as r:
        assert r.message_count == sum(len(v) for v in sent.values())
        qos = {c.topic: c.ext.offered_qos_profiles for c in r.connections}
        for conn, t, raw in r.messages():
            got[conn.topic].append((t, store.deserialize_cdr(raw, conn.msgtype)))
    assert len(qos['/effort_commands']) == 2
    for (t1, a), (t2, b) in zip(got['/joint_states'], sent['/joint_states']):
        assert t1 == t2 and list(a.name) == list(b.name) and a.header.frame_id == b.header.frame_id
        assert (a.header.stamp.sec, a.header.stamp.nanosec) == (b.header.stamp.sec, b.header.stamp.nanosec)
        for f in ('position', 'velocity', 'effort'):
            np.testing.assert_array_equal(getattr(a, f), np.array(getattr(b, f)))
    for (t1, a), (t2, b) in zip(got['/effort_commands'], sent['/effort_commands']):
        assert t1 == t2 and a.layout.dim[0].label == 'joints'
        np.testing.assert_array_equal(a.data, np.array(b.data))
    for (t1, a), (t2, b) in zip(got['/wrench'], sent['/wrench']):
        assert math.isclose(a.wrench.torque.z, b.wrench.torque.z, rel_tol=0, abs_tol=0)
    assert [len(v) for v in got.values()] == [len(v) for v in sent.values()]


def test_columns_match_decoded_messages(bag):
    path, sent = bag
    with open_bag(path) as b:
        cols = b.read_columns(['joint_states', 'effort_commands'])
    js = cols['/joint_states']
    order = np.argsort(js.log_time, kind='stable')
    pos = js.column('position')[order]
    np.testing.assert_array_equal(pos, np.array([m.position for _, m in sent['/joint_states']]))
    assert {g.strings['header.frame_id'] for g in js.groups} == {'', 'base'}
    data = cols['/effort_commands'].column('data')
    np.testing.assert_array_equal(data[np.argsort(cols['/effort_commands'].log_time)],
                                  np.array([m.data for _, m in sent['/effort_commands']]))


@pytest.mark.parametrize('compression', ['lz4', 'none'])
def test_other_compressions_round_trip(tmp_path, compression):
    sent = write_bag(tmp_path / 'b', n=120, compression=compression)
    assert check_bag(tmp_path / 'b') == []
    with open_bag(tmp_path / 'b') as b:
        assert {c.compression for f in b.files for c in f.chunks} == {'' if compression == 'none' else 'lz4'}
        got = [msg for m, msg in decoded(b, '/joint_states')]
    assert got == [m for _, m in sent['/joint_states']]


def test_chunk_interval_bounds_chunk_duration(tmp_path):
    with BagWriter(tmp_path / 'b', chunk_interval=0.05, chunk_size=1 << 30) as w:
        w.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
        rng = np.random.default_rng(1)
        for k in range(500):
            w.write('/joint_states', serialize_message(joint_state(k, rng)), T0 + k * 1_000_000)
    with open_bag(tmp_path / 'b') as b:
        chunks = b.files[0].chunks
    assert len(chunks) == 10
    assert all(c.end_time - c.start_time < 50_000_000 for c in chunks)


def test_bare_mcap_file_opens(bag):
    path, sent = bag
    with open_bag(path / 'run1_0.mcap') as b:
        assert b.folder is None and b.closed
        assert b.topic('joint_states').message_count == len(sent['/joint_states'])
    assert check_bag(path / 'run1_0.mcap') == []


def test_check_cli_passes_on_a_written_bag(bag, capsys):
    path, _ = bag
    assert bag_main(['check', str(path)]) == 0
    assert 'OK' in capsys.readouterr().out
    assert bag_main(['info', str(path)]) == 0
    out = capsys.readouterr().out
    assert '/joint_states' in out and 'closed' in out and 'reliable' in out


def _rosbags_messages(path):
    """Every message of the bag decoded by rosbags (AnyReader, the Jazzy typestore)."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    out = {}
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as r:
        for conn, _t, raw in r.messages():
            out.setdefault(conn.topic, []).append(r.deserialize(raw, conn.msgtype))
    return out


def test_empty_arrays_from_write_message_and_write_run_bag_decode_with_rosbags(tmp_path):
    """Messages with empty float64[] (JointState without velocity/effort, the controller_terms
    layout, an empty Float64MultiArray) as the package writes them: no slack bytes, so rosbags
    reads every one and bag check has no finding."""
    from robot_dynamics.analysis.synthetic import write_run_bag
    path = tmp_path / 'empty'
    with BagWriter(path) as w:
        for k in range(5):
            write_message(w, '/joint_states', JointState(name=['a', 'b'], position=[float(k), 1.0]), T0 + k)
            write_message(w, '/empty', JointState(), T0 + k)
            write_message(w, '/effort_commands', Float64MultiArray(), T0 + k)
    got = _rosbags_messages(path)
    assert [list(m.position) for m in got['/joint_states']] == [[float(k), 1.0] for k in range(5)]
    assert all(m.velocity.size == 0 and m.effort.size == 0 for m in got['/joint_states'])
    assert len(got['/empty']) == 5 and all(m.data.size == 0 for m in got['/effort_commands'])
    assert check_bag(path) == []

    n, joints = 50, ['j1', 'j2']
    t = np.arange(n, dtype=np.int64) * 1_000_000 + T0
    q = np.random.default_rng(1).normal(size=(n, 2))
    run = tmp_path / 'run'
    write_run_bag(run, joints=joints, stamp_ns=t, q=q, qd=q, tau=q, q_d=q, qd_d=q, tau_cmd=q,
                  terms={'feedback': q, 'gravity': -q})
    got = _rosbags_messages(run)
    assert len(got['/controller_terms']) == n and got['/controller_terms'][0].position.size == 0
    np.testing.assert_array_equal([m.position for m in got['/joint_states']], q)
    assert check_bag(run) == []
