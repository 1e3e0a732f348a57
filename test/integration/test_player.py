"""The bag_player node as a process: every message of the bag arrives, equal and in order, on its
topic or its remapped name; /clock carries the bag time; topic selection, unclosed bags, and
errors that name the problem. Replaying into the recorder gives the same messages back."""
import shutil

import pytest
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from robot_dynamics.bag.reader import open_bag
from robot_dynamics.bag.writer import BagWriter
from robot_dynamics.ros.serialization import decoded

T0 = 1_700_000_000_000_000_000
DEEP = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=2000, reliability=ReliabilityPolicy.RELIABLE)
RELIABLE = {'history': 'keep_last', 'depth': 10, 'reliability': 'reliable', 'durability': 'volatile',
            'deadline': {'sec': 0, 'nsec': 0}, 'lifespan': {'sec': 0, 'nsec': 0}, 'liveliness': 'automatic',
            'liveliness_lease_duration': {'sec': 0, 'nsec': 0}, 'avoid_ros_namespace_conventions': False}


def js(k, names=('a', 'b', 'c')):
    m = JointState(name=list(names), position=[k * 0.01, 1.0, 2.0], velocity=[0.1, 0.2, 0.3],
                   effort=[1.0, -1.0, float(k)])
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(T0 + k * 10_000_000, 10**9)
    return m


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    path = tmp_path_factory.mktemp('play') / 'run'
    sent = {'/joint_states': [], '/effort_commands': [], '/setpoint': []}
    with BagWriter(path, chunk_size=4096) as w:
        for topic, typ in (('/joint_states', 'sensor_msgs/msg/JointState'),
                           ('/effort_commands', 'std_msgs/msg/Float64MultiArray'),
                           ('/setpoint', 'sensor_msgs/msg/JointState')):
            w.add_topic(topic, typ, qos_profiles=[RELIABLE])
        for k in range(300):                          # 3 s of bag time at 100 Hz
            t = T0 + k * 10_000_000
            for topic, msg, dt in (('/joint_states', js(k), 0),
                                   ('/effort_commands', Float64MultiArray(data=[k * 1.0, 2.0, 3.0]), 1_000_000),
                                   ('/setpoint', js(k, ('a', 'b', 'c')), 2_000_000)):
                if topic == '/setpoint' and k % 3:
                    continue
                w.write(topic, serialize_message(msg), t + dt)
                sent[topic].append(msg)
    return path, sent


def subscribe(probe, cls, topic):
    bucket = []
    sub = probe.node.create_subscription(cls, topic, bucket.append, DEEP)
    return sub, bucket


def start_when_matched(probe, player, subs, node='/bag_player', timeout=30.0):
    """A volatile reader misses what a writer sent before *the reader* matched it: wait until every
    subscription has matched the player (reader side; the player waits for the writer side with
    --wait-for-subscribers), then start the paused player through its ~/resume service."""
    assert probe.wait_until(lambda: all(s.get_publisher_count() >= 1 for s in subs), timeout), player.output()
    from std_srvs.srv import Trigger
    client = probe.node.create_client(Trigger, f'{node}/resume')
    assert probe.wait_until(client.service_is_ready, timeout), player.output()
    future = client.call_async(Trigger.Request())
    assert probe.wait_until(future.done, timeout)
    assert future.result().success


PAUSED = ['--wait-for-subscribers', '30', '--start-paused']


def test_plays_everything_in_order_with_remap_and_clock(launch, probe, bag):
    path, sent = bag
    s1, got_js = subscribe(probe, JointState, 'joint_states')
    s2, got_cmd = subscribe(probe, Float64MultiArray, '/replay/effort_commands')
    s3, got_sp = subscribe(probe, JointState, 'setpoint')
    s4, clock = subscribe(probe, Clock, '/clock')
    player = launch('bag_player', args=[str(path), '--rate', '4', '--clock', '200', '--remap',
                                        'effort_commands:=/replay/effort_commands', *PAUSED])
    start_when_matched(probe, player, [s1, s2, s3, s4])
    done = probe.wait_until(lambda: (len(got_js), len(got_cmd), len(got_sp)) ==
                            tuple(len(sent[t]) for t in ('/joint_states', '/effort_commands', '/setpoint')), 60)
    assert done, (len(got_js), len(got_cmd), len(got_sp), player.output())
    assert got_js == sent['/joint_states']
    assert got_cmd == sent['/effort_commands']
    assert got_sp == sent['/setpoint']
    assert player.proc.wait(30) == 0
    out = player.log_path.read_text()
    assert 'played' in out and '700 messages' in out and 'rate 4x' in out
    stamps = [c.clock.sec * 10**9 + c.clock.nanosec for c in clock]
    assert len(stamps) > 10
    assert stamps == sorted(stamps)
    assert T0 <= stamps[0] and stamps[-1] <= T0 + 300 * 10_000_000


def test_topic_selection(launch, probe, bag):
    path, sent = bag
    sub, got_sp = subscribe(probe, JointState, 'setpoint')
    _s, got_js = subscribe(probe, JointState, 'joint_states')
    player = launch('bag_player', args=[str(path), '--topics', 'setpoint', '--rate', '10', '--quiet', *PAUSED])
    start_when_matched(probe, player, [sub])
    assert probe.wait_until(lambda: len(got_sp) == len(sent['/setpoint']), 60), (len(got_sp), player.output())
    assert player.proc.wait(30) == 0
    assert got_sp == sent['/setpoint'] and got_js == []


def test_unclosed_bag_plays_its_complete_chunks(launch, probe, bag, tmp_path):
    path, sent = bag
    cut = tmp_path / 'cut'
    shutil.copytree(path, cut)
    (cut / 'metadata.yaml').unlink()
    mcap = cut / 'run_0.mcap'
    mcap.rename(cut / 'cut_0.mcap')
    with open(cut / 'cut_0.mcap', 'r+b') as f:
        f.truncate(f.seek(0, 2) * 2 // 3)
    with open_bag(cut) as b:
        expect = b.topic('joint_states').message_count
    assert 0 < expect < len(sent['/joint_states'])
    sub, got = subscribe(probe, JointState, 'joint_states')
    player = launch('bag_player', args=[str(cut), '--topics', 'joint_states', '--rate', '10', *PAUSED])
    start_when_matched(probe, player, [sub])
    assert probe.wait_until(lambda: len(got) == expect, 60), (len(got), expect, player.output())
    assert player.proc.wait(30) == 0
    assert got == sent['/joint_states'][:expect]
    assert 'not closed' in player.log_path.read_text()


def test_errors_name_the_problem(launch, bag, tmp_path):
    path, _ = bag
    p1 = launch('bag_player', args=[str(tmp_path / 'nope')], node_name='p1')
    p2 = launch('bag_player', args=[str(path), '--topics', 'wrench'], node_name='p2')
    p3 = launch('bag_player', args=[str(path), '--remap', 'effort_commands'], node_name='p3')
    for p in (p1, p2, p3):
        assert p.proc.wait(30) == 1
    assert 'does not exist' in p1.log_path.read_text()
    text = p2.log_path.read_text()
    assert 'missing topic(s) wrench' in text and '/joint_states (sensor_msgs/msg/JointState, 300)' in text
    assert 'expected from:=to' in p3.log_path.read_text()


def test_replay_into_the_recorder_gives_the_same_messages(launch, probe, bag, tmp_path):
    """The recorder subscribes once it sees the player's publishers; the player waits for that
    subscriber (the only one) before it starts, so nothing is missed."""
    path, sent = bag
    out = tmp_path / 'again'
    rec = launch('mcap_recorder', args=['-o', str(out), 'joint_states', 'effort_commands',
                                        '--chunk-interval', '0.2'], node_name='rec_again')
    player = launch('bag_player', args=[str(path), '--topics', 'joint_states', 'effort_commands', '--rate', '5',
                                        '--wait-for-subscribers', '60', '--quiet'])
    assert player.proc.wait(90) == 0

    def recorded():
        try:
            with open_bag(out) as b:
                return b.message_count
        except Exception:
            return 0
    assert probe.wait_until(lambda: recorded() == 600, 30), (recorded(), rec.output())
    assert rec.stop(20) == 0
    with open_bag(out) as b:
        assert [m for _x, m in decoded(b, 'joint_states')] == sent['/joint_states']
        assert [m for _x, m in decoded(b, 'effort_commands')] == sent['/effort_commands']
