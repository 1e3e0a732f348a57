"""`ros2 launch robot_dynamics ur5e_loop.launch.py [law:=pd_gravity kp:='[...]' kd:='[...]']`

A direct translation of config/launch/ur5e_loop.yaml (the file `robot-dynamics launch` runs) for
users with a full ROS 2 Jazzy install (launch and launch_ros are not on PyPI, so this file is not
tested here; keep it in step with the YAML file by hand). It starts the UR5e plant in lock-step
mode, the setpoint generator playing the UR5e tour in relay mode (the plant's joint_states are
remapped to joint_states_plant; the generator relays each to the controller, followed by the
setpoint of the next state), the torque controller and the recorder. Unlike `robot-dynamics launch`, `ros2 launch` does not isolate DDS:
set ROS_DOMAIN_ID (and ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) yourself if the machine is shared.
Gains: see the YAML file (the pd_gravity values the demo uses are listed there).
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

ARGUMENTS = [
    ('model', 'ur5e', 'bundled model name, DH YAML or URDF path'),
    ('law', 'computed_torque', 'control law: gravity, pd_gravity, computed_torque'),
    ('kp', '[400.0]', 'proportional gains, one or per joint (doubles, YAML list)'),
    ('kd', '[40.0]', 'derivative gains, one or per joint (doubles, YAML list)'),
    ('dt', '0.001', 'plant integration step, s'),
    ('bag', 'ur5e_loop_bag', 'bag folder the recorder creates'),
]


def generate_launch_description():
    model = LaunchConfiguration('model')
    tour = PathJoinSubstitution([FindPackageShare('robot_dynamics'), 'config', 'trajectories', 'ur5e_tour.yaml'])
    return LaunchDescription([
        *[DeclareLaunchArgument(name, default_value=default, description=text) for name, default, text in ARGUMENTS],
        Node(package='robot_dynamics', executable='simulated_plant', name='simulated_plant', output='screen',
             parameters=[{'model': model, 'mode': 'lockstep', 'dt': LaunchConfiguration('dt'),
                          'publish_clock': False,
                          'initial_positions': [0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0]}],
             remappings=[('joint_states', 'joint_states_plant')]),
        Node(package='robot_dynamics', executable='setpoint_generator', name='setpoint_generator', output='screen',
             parameters=[{'model': model, 'trajectory_file': tour, 'relay_states_from': 'joint_states_plant',
                          'relay_step': LaunchConfiguration('dt')}]),
        Node(package='robot_dynamics', executable='torque_controller', name='torque_controller', output='screen',
             parameters=[{'model': model, 'control_law': LaunchConfiguration('law'),
                          'kp': LaunchConfiguration('kp'), 'kd': LaunchConfiguration('kd'),
                          'state_timeout': 10.0}]),
        Node(package='robot_dynamics', executable='mcap_recorder', name='mcap_recorder', output='screen',
             parameters=[{'output': LaunchConfiguration('bag'), 'model': model,
                          'topics': ['joint_states', 'setpoint', 'effort_commands', 'controller_state',
                                     'controller_terms', 'trajectory']}]),
    ])
