"""The mcap_recorder node as a process, fed by plain publishers: what it records reads back message
for message (own reader, rosbags, mcap CRC validation, bag check), SIGINT and SIGTERM close the bag,
after SIGKILL every message but those of the last, unfinished chunk is readable, and a full disk
stops it with one line, leaving a readable bag.

The recorder stores the bytes as received (publish(msg) sends no slack after empty arrays; the
controller's own outputs are checked with rosbags in test_demo). Messages are compared decoded,
never as bytes."""
import os
import signal
import subprocess
import time

import numpy as np
import pytest
from geometry_msgs.msg import WrenchStamped
from mcap.reader import make_reader
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from robot_dynamics.bag.check import check_bag
from robot_dynamics.bag.errors import BagError
from robot_dynamics.bag.reader import open_bag
from robot_dynamics.ros.serialization import decoded

JOINTS = [f'j{i}' for i in range(1, 8)]
# deep publisher queues: a burst must not overwrite samples the recorder has not acknowledged yet
BURST_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=2000, reliability=ReliabilityPolicy.RELIABLE)


def joint_state(k, frame=''):
    m = JointState()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(k * 1_000_000, 10**9)
    m.header.frame_id = frame
    m.name = JOINTS
    m.position = [k + 0.1 * i for i in range(7)]
    m.velocity = [-k + 0.2 * i for i in range(7)]
    m.effort = [0.5 * k + i for i in range(7)]
    return m


def command(k):
    return Float64MultiArray(data=[k * 0.25 + i for i in range(7)])


def wrench(k):
    m = WrenchStamped()
    m.header.frame_id = 'tool0'
    m.wrench.force.x = float(k)
    m.wrench.torque.z = -float(k)
    return m


def readable_count(path):
    """Messages in the complete chunks of a bag being written (0 while there is no file yet)."""
    try:
        with open_bag(path) as b:
            return b.message_count
    except BagError:
        return 0


def start_recorder(launch, out, *args):
    return launch('mcap_recorder', args=['-o', str(out), *args])


def publish_all(probe, recorder, pubs, n):
    for pub in pubs.values():
        assert probe.wait_for_subscribers(pub[0], timeout=30), recorder.output()
    sent = {topic: [] for topic in pubs}
    for k in range(n):
        for topic, (pub, make, every) in pubs.items():
            if k % every == 0:
                msg = make(k)
                pub.publish(msg)
                sent[topic].append(msg)
    for pub, _make, _every in pubs.values():
        assert pub.wait_for_all_acked(timeout=pytest_timeout(20))
    return sent


def pytest_timeout(seconds):
    from rclpy.duration import Duration
    return Duration(seconds=seconds)


def wait_readable(probe, path, count, timeout=30.0):
    return probe.wait_until(lambda: readable_count(path) >= count, timeout)


def test_recorded_messages_read_back_equal(launch, probe, tmp_path):
    out = tmp_path / 'run'
    rec = start_recorder(launch, out, 'joint_states', 'effort_commands', 'controller_state', 'tool/wrench',
                         '--chunk-interval', '0.2', '--model', 'planar_2r')
    pubs = {'/joint_states': (probe.publisher(JointState, 'joint_states', BURST_QOS), joint_state, 1),
            '/effort_commands': (probe.publisher(Float64MultiArray, 'effort_commands', BURST_QOS), command, 1),
            '/controller_state': (probe.publisher(JointState, 'controller_state', BURST_QOS),
                                  lambda k: joint_state(k, 'base'), 2),
            '/tool/wrench': (probe.publisher(WrenchStamped, 'tool/wrench', BURST_QOS), wrench, 5)}
    sent = publish_all(probe, rec, pubs, 400)
    total = sum(len(v) for v in sent.values())
    assert wait_readable(probe, out, total), (readable_count(out), total, rec.output())
    assert rec.stop(timeout=20) == 0
    assert f'wrote {out}: {total} messages' in rec.log_path.read_text()   # output() is closed after stop()

    assert check_bag(out) == []
    with open_bag(out) as bag:
        assert bag.closed
        got = {t: [] for t in sent}
        for m, msg in decoded(bag):
            got[m.topic].append(msg)
        assert {t: i.type for t, i in bag.topics.items()} == {
            '/joint_states': 'sensor_msgs/msg/JointState', '/effort_commands': 'std_msgs/msg/Float64MultiArray',
            '/controller_state': 'sensor_msgs/msg/JointState', '/tool/wrench': 'geometry_msgs/msg/WrenchStamped'}
        js = bag.topic('/joint_states')
        assert js.qos_profiles[0]['reliability'] == 'reliable' and js.type_hash.startswith('RIHS01_')
        record = bag.metadata_record('robot_dynamics')
        assert record['model'] == 'planar_2r' and 'link1' in record['model_text']
        times = [m.log_time for m in bag.messages('/joint_states')]
        assert times == sorted(times) and abs(times[0] / 1e9 - time.time()) < 600   # receive time, epoch ns
    for topic in sent:
        assert got[topic] == sent[topic], topic

    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    seen = {t: [] for t in sent}
    with Reader(out) as r:
        for conn, _t, raw in r.messages():
            seen[conn.topic].append(store.deserialize_cdr(raw, conn.msgtype))
    for a, b in zip(seen['/joint_states'], sent['/joint_states']):
        assert list(a.name) == b.name
        np.testing.assert_array_equal(a.position, b.position)
        np.testing.assert_array_equal(a.effort, b.effort)
    for a, b in zip(seen['/effort_commands'], sent['/effort_commands']):
        np.testing.assert_array_equal(a.data, b.data)
    assert [a.wrench.force.x for a in seen['/tool/wrench']] == [b.wrench.force.x for b in sent['/tool/wrench']]
    assert {t: len(v) for t, v in seen.items()} == {t: len(v) for t, v in sent.items()}

    with open(out / 'run_0.mcap', 'rb') as f:
        assert sum(1 for _ in make_reader(f, validate_crcs=True).iter_messages()) == total


def test_sigterm_closes_the_bag(launch, probe, tmp_path):
    out = tmp_path / 'term'
    rec = start_recorder(launch, out, 'joint_states', '--chunk-interval', '0.2')
    pubs = {'/joint_states': (probe.publisher(JointState, 'joint_states', BURST_QOS), joint_state, 1)}
    sent = publish_all(probe, rec, pubs, 150)
    assert wait_readable(probe, out, 150)
    os.killpg(rec.proc.pid, signal.SIGTERM)
    assert rec.proc.wait(20) == 0
    assert check_bag(out) == []
    with open_bag(out) as bag:
        assert [msg for _m, msg in decoded(bag)] == sent['/joint_states']


def test_sigkill_loses_at_most_the_unfinished_chunk(launch, probe, tmp_path):
    out = tmp_path / 'killed'
    chunk_size = 8192
    rec = start_recorder(launch, out, 'joint_states', '--chunk-size', str(chunk_size), '--chunk-interval', '0')
    pubs = {'/joint_states': (probe.publisher(JointState, 'joint_states', BURST_QOS), joint_state, 1)}
    n = 600
    sent = publish_all(probe, rec, pubs, n)
    from rclpy.serialization import serialize_message
    record = 31 + len(serialize_message(sent['/joint_states'][-1]))
    per_chunk = chunk_size // record + 1          # the writer closes a chunk once it exceeds chunk_size
    assert wait_readable(probe, out, n - per_chunk), (readable_count(out), rec.output())
    os.killpg(rec.proc.pid, signal.SIGKILL)
    rec.proc.wait(20)
    assert not (out / 'metadata.yaml').exists()

    with open_bag(out) as bag:
        assert not bag.closed
        assert any('not closed' in p for p in bag.problems)
        got = [msg for _m, msg in decoded(bag)]
        chunks = bag.files[0].chunks
    assert len(chunks) >= 5
    assert got == sent['/joint_states'][:len(got)]          # a prefix, every message intact
    assert n - len(got) <= per_chunk, (n, len(got), per_chunk)
    findings = check_bag(out)
    assert any('not closed' in f for f in findings) and any('metadata.yaml: missing' in f for f in findings)


def test_in_process_recorder(probe, tmp_path):
    from robot_dynamics.nodes.mcap_recorder import Recorder
    out = tmp_path / 'inproc'
    pub = probe.publisher(JointState, 'joint_states', BURST_QOS)
    with Recorder(out, topics=['joint_states'], model='planar_2r', chunk_interval=0.2) as rec:
        assert rec.wait_for_topics(timeout=30)
        assert probe.wait_for_subscribers(pub, timeout=30)
        sent = [joint_state(k) for k in range(100)]
        for m in sent:
            pub.publish(m)
        assert pub.wait_for_all_acked(timeout=pytest_timeout(20))
        assert probe.wait_until(lambda: rec.message_count >= 100, 30)
    assert rec.written.message_count == 100
    assert check_bag(out) == []
    with open_bag(out) as bag:
        assert [msg for _m, msg in decoded(bag)] == sent
        assert bag.metadata_record('robot_dynamics')['model'] == 'planar_2r'


def test_bad_output_is_one_line_error(launch, tmp_path):
    (tmp_path / 'taken').mkdir()
    (tmp_path / 'taken' / 'x').write_text('x')
    rec = start_recorder(launch, tmp_path / 'taken')
    assert rec.proc.wait(30) == 1
    assert 'already exists and is not empty' in rec.output()


@pytest.mark.parametrize('model', ['/no/such/model.yaml', 'ur5x'])
def test_a_model_the_analysis_could_not_load_is_refused_at_start(launch, tmp_path, model):
    # a mistyped model used to be stored in the bag and found only by `analyze`
    rec = start_recorder(launch, tmp_path / 'bag', '--model', model)
    assert rec.proc.wait(30) == 1
    lines = rec.output().strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mcap_recorder: error: parameter 'model'"), lines
    assert 'no such file, and not a bundled model name' in lines[0] and not (tmp_path / 'bag').exists()


def test_model_sources_the_analysis_can_load_are_accepted(tmp_path):
    from robot_dynamics.bag.writer import model_source_problem
    dh = tmp_path / 'arm.yaml'
    dh.write_text('name: arm\n')
    for ok in ('', 'ur5e', 'planar_2r', str(dh), 'example-robot-data:panda', '<robot name="r"/>'):
        assert model_source_problem(ok) is None, ok
    assert 'is not a file' in model_source_problem(str(tmp_path))
    assert 'no such file' in model_source_problem(str(tmp_path / 'missing.urdf'))


@pytest.fixture
def small_disk(tmp_path):
    """A 2 MiB tmpfs (root only); unmounted afterwards."""
    mnt = tmp_path / 'small_disk'
    mnt.mkdir()
    if os.geteuid() != 0:
        pytest.skip('mounting a tmpfs needs root')
    r = subprocess.run(['mount', '-t', 'tmpfs', '-o', 'size=2m', 'tmpfs', str(mnt)],
                       capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f'cannot mount a tmpfs here: {r.stderr.strip()}')
    try:
        yield mnt
    finally:
        subprocess.run(['umount', '-l', str(mnt)], check=False)


def test_disk_full_stops_with_one_line_and_a_readable_bag(launch, probe, small_disk, tmp_path):
    """The disk fills while recording: exit status 1 with one error line, no traceback; the MCAP
    keeps every complete chunk (a prefix of what was sent, every message intact), metadata.yaml
    describes it, and `bag repair` writes a closed copy elsewhere that rosbags reads."""
    from rosbags.rosbag2 import Reader as RosbagsReader
    from rosbags.typesys import Stores, get_typestore

    from robot_dynamics.cli.bag import main as bag_main
    out = small_disk / 'run'
    rec = start_recorder(launch, out, 'effort_commands', '--compression', 'none',
                         '--chunk-size', '65536', '--chunk-interval', '0')
    pub = probe.publisher(Float64MultiArray, 'effort_commands', BURST_QOS)
    assert probe.wait_for_subscribers(pub, timeout=30), rec.output()
    sent = []
    deadline = time.monotonic() + 60
    while rec.proc.poll() is None and time.monotonic() < deadline:     # 16 kB each: 2 MiB in ~130
        msg = Float64MultiArray(data=[float(len(sent))] + [0.5] * 2047)
        pub.publish(msg)
        sent.append(msg)
        if len(sent) % 20 == 0:
            probe.spin_for(0.005)
    assert rec.proc.wait(30) == 1, rec.output()
    log = rec.output()
    lines = [line for line in log.splitlines() if line.strip()]
    assert 'Traceback' not in log, log[-3000:]
    last = lines[-1]
    assert last.startswith('mcap_recorder: error: ') and 'No space left on device' in last, log[-3000:]
    assert 'metadata.yaml written' in last and 'bag repair' in last, last

    assert (out / 'metadata.yaml').exists()
    with open_bag(out) as bag:
        got = [msg for _m, msg in decoded(bag)]
        assert bag.metadata['message_count'] == len(got) == bag.message_count
        assert len(bag.files[0].chunks) >= 5
    assert 0 < len(got) < len(sent)
    assert [m.data[0] for m in got] == [float(k) for k in range(len(got))]     # a prefix, none lost inside
    assert all(np.array_equal(m.data, s.data) for m, s in zip(got, sent))

    findings = check_bag(out)            # unfinished MCAP, as after SIGKILL, but with its metadata.yaml
    assert any('not closed' in f for f in findings), findings
    assert not any('metadata.yaml' in f for f in findings), findings

    repaired = tmp_path / 'repaired'     # rosbags wants a finished MCAP: the repaired copy
    assert bag_main(['repair', str(out), '-o', str(repaired)]) == 0
    assert check_bag(repaired) == []
    store = get_typestore(Stores.ROS2_JAZZY)
    with RosbagsReader(repaired) as reader:
        data0 = [store.deserialize_cdr(raw, conn.msgtype).data[0] for conn, _t, raw in reader.messages()]
    assert data0 == [m.data[0] for m in got]
