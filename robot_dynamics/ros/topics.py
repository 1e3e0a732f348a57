"""Topic names and QoS shared by the nodes, in one place (``robot_dynamics.ros.topics``). Topic names are relative, so a
namespace (``-r __ns:=/arm``) or a remap (``-r effort_commands:=/effort_controller/commands``)
moves them."""
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

JOINT_STATES = 'joint_states'          # sensor_msgs/JointState, measured (plant -> controller)
SETPOINT = 'setpoint'                  # sensor_msgs/JointState, reference (generator -> controller)
EFFORT_COMMANDS = 'effort_commands'    # std_msgs/Float64MultiArray, joint order of `joints`
CONTROLLER_STATE = 'controller_state'  # sensor_msgs/JointState: q_d, qd_d, tau; stamp = answered state
CONTROLLER_TERMS = 'controller_terms'  # sensor_msgs/JointState: name "<term>/<joint>", effort = value
TRAJECTORY = 'trajectory'              # trajectory_msgs/JointTrajectory, the whole plan, once
WRENCH = 'wrench'                      # geometry_msgs/WrenchStamped, tool wrench to exert
POSE_SETPOINT = 'pose_setpoint'        # geometry_msgs/PoseStamped, tool pose (cartesian_impedance)
TWIST_SETPOINT = 'twist_setpoint'      # geometry_msgs/TwistStamped, tool twist (cartesian_impedance)
EXTERNAL_WRENCH = 'external_wrench'    # geometry_msgs/WrenchStamped, environment on the tool (plant)
DIAGNOSTICS = '/diagnostics'           # diagnostic_msgs/DiagnosticArray
CLOCK = '/clock'                       # rosgraph_msgs/Clock

RELIABILITY = {'reliable': ReliabilityPolicy.RELIABLE, 'best_effort': ReliabilityPolicy.BEST_EFFORT}


DURABILITY = {'volatile': DurabilityPolicy.VOLATILE, 'transient_local': DurabilityPolicy.TRANSIENT_LOCAL}


def qos_profile(reliability: str = 'reliable', depth: int = 10, durability: str = 'volatile') -> QoSProfile:
    """Keep-last QoS with the given reliability ('reliable' | 'best_effort'), depth and durability
    ('volatile' | 'transient_local')."""
    if reliability not in RELIABILITY:
        raise ValueError(f"reliability must be one of {', '.join(RELIABILITY)}, got {reliability!r}")
    if durability not in DURABILITY:
        raise ValueError(f"durability must be one of {', '.join(DURABILITY)}, got {durability!r}")
    if depth < 1:
        raise ValueError(f'depth must be >= 1, got {depth}')
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=int(depth), reliability=RELIABILITY[reliability],
                      durability=DURABILITY[durability])


def qos_for(offered, depth: int) -> QoSProfile:
    """The keep-last QoS (``depth``) to match publishers offering the profiles ``offered`` (rclpy
    profiles or rosbag2 mappings), as rosbag2 chooses it: reliable only if every one offers
    reliable, transient-local only if every one does (:func:`robot_dynamics.bag.qos.adapted_request`).
    The recorder subscribes with it; the player publishes a recorded topic with it."""
    from robot_dynamics.bag.qos import adapted_request
    req = adapted_request(offered)
    return qos_profile(req['reliability'], depth, req['durability'])


# Default for the control loop topics: reliable (lockstep mode must not lose a message).
DEFAULT_QOS = qos_profile('reliable', 10)
