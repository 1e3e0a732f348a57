"""Message definitions and QoS profiles in the form rosbag2 (Jazzy) writes them."""
import pytest
import yaml
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy

from robot_dynamics.bag import msgdefs, qos
from robot_dynamics.bag.errors import UnknownMessageType


def test_joint_state_definition_is_rosbag2s_concatenation():
    text = msgdefs.message_definition('sensor_msgs/msg/JointState')
    own = msgdefs.interface_file('sensor_msgs/msg/JointState').read_text()
    header = msgdefs.interface_file('std_msgs/msg/Header').read_text()
    time = msgdefs.interface_file('builtin_interfaces/msg/Time').read_text()
    d = '=' * 80
    assert text == f'{own}\n{d}\nMSG: std_msgs/Header\n{header}\n{d}\nMSG: builtin_interfaces/Time\n{time}'


def test_dependencies_sorted_relative_names_and_each_once():
    text = msgdefs.message_definition('geometry_msgs/msg/WrenchStamped')
    heads = [line for line in text.splitlines() if line.startswith('MSG: ')]
    # sorted per level, depth first, Vector3 (used twice by Wrench) once
    assert heads == ['MSG: geometry_msgs/Wrench', 'MSG: geometry_msgs/Vector3', 'MSG: std_msgs/Header',
                     'MSG: builtin_interfaces/Time']
    deps = msgdefs.msg_dependencies('MultiArrayLayout layout\nfloat64[] data\nstring<=5 s\n# c\n', 'std_msgs')
    assert deps == ['std_msgs/MultiArrayLayout']


def test_type_hash_and_names():
    assert msgdefs.type_hash('sensor_msgs/JointState') == (
        'RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e')
    assert msgdefs.HASH_PATTERN.match(msgdefs.type_hash('std_msgs/msg/Float64MultiArray'))
    assert msgdefs.normalize_type('std_msgs/Header') == 'std_msgs/msg/Header'
    from sensor_msgs.msg import JointState

    from robot_dynamics.ros.serialization import message_class
    assert message_class('sensor_msgs/msg/JointState') is JointState
    assert msgdefs.type_name_of(JointState()) == 'sensor_msgs/msg/JointState'
    with pytest.raises(UnknownMessageType, match='not a ROS message type'):
        msgdefs.split_type('JointState')
    with pytest.raises(UnknownMessageType, match='not installed'):
        msgdefs.message_definition('no_such_msgs/msg/Thing')


def test_qos_profile_dict_from_rclpy():
    p = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=7, reliability=ReliabilityPolicy.BEST_EFFORT,
                   durability=DurabilityPolicy.TRANSIENT_LOCAL, deadline=Duration(seconds=1, nanoseconds=5),
                   liveliness=LivelinessPolicy.AUTOMATIC)
    d = qos.profile_dict(p)
    assert d == {'history': 'keep_last', 'depth': 7, 'reliability': 'best_effort',
                 'durability': 'transient_local', 'deadline': {'sec': 1, 'nsec': 5},
                 'lifespan': {'sec': 0, 'nsec': 0}, 'liveliness': 'automatic',
                 'liveliness_lease_duration': {'sec': 0, 'nsec': 0}, 'avoid_ros_namespace_conventions': False}
    infinite = qos.profile_dict({**d, 'deadline': Duration(nanoseconds=2**63 - 1)})
    assert infinite['deadline'] == {'sec': 9223372036, 'nsec': 854775807}
    text = qos.dump_profiles([p, infinite])
    assert qos.parse_profiles(text) == [d, infinite]
    assert yaml.safe_load(qos.dump_profiles([])) == []
    assert qos.parse_profiles([{**d, 'history': 1, 'reliability': 2}])[0]['reliability'] == 'best_effort'


def test_qos_parse_errors_and_adaptation():
    good = qos.profile_dict(QoSProfile(depth=10))
    with pytest.raises(ValueError, match='must be a YAML list'):
        qos.parse_profiles('history: keep_last')
    with pytest.raises(ValueError, match='lacks depth'):
        qos.parse_profiles([{k: v for k, v in good.items() if k != 'depth'}])
    with pytest.raises(ValueError, match="unknown value 'sometimes'"):
        qos.parse_profiles([{**good, 'reliability': 'sometimes'}])
    best = {**good, 'reliability': 'best_effort'}
    assert qos.adapted_request([good, good]) == {'reliability': 'reliable', 'durability': 'volatile'}
    assert qos.adapted_request([good, best])['reliability'] == 'best_effort'
    assert qos.adapted_request([{**good, 'durability': 'transient_local'}])['durability'] == 'transient_local'
    assert qos.adapted_request([]) == {'reliability': 'reliable', 'durability': 'volatile'}
