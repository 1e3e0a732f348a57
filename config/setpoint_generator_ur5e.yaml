# A ROS 2 parameters file for the setpoint_generator node: the UR5e tour, checked against the
# ur5e model's joint limits. The README's closed loop by hand, run from the repository root:
#   setpoint_generator --ros-args --params-file config/setpoint_generator_ur5e.yaml -p use_sim_time:=true
# (trajectory_file is relative to the working directory; after `colcon build` use
# $(ros2 pkg prefix robot_dynamics)/share/robot_dynamics/config/trajectories/ur5e_tour.yaml.)
# Not to be confused with launch/*.launch.yaml, which are ROS 2 launch files (robot-dynamics launch).
setpoint_generator:
  ros__parameters:
    model: ur5e
    trajectory_file: config/trajectories/ur5e_tour.yaml
    rate_hz: 100.0                   # Hz on the node clock (/clock with use_sim_time)
