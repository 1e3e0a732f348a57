# The setpoint generator alone, playing the UR5e tour on the system clock (looping), for a look at
# the setpoints with your own tools or to drive your own controller (ROS 2's YAML launch format):
#   ros2 launch robot_dynamics setpoints_ur5e.launch.yaml [rate:=250.0]
#   robot-dynamics launch robot_dynamics setpoints_ur5e.launch.yaml [rate:=250.0]
launch:
  - arg: {name: rate, default: '100.0', description: 'setpoint rate, Hz'}
  - node:
      pkg: robot_dynamics
      exec: setpoint_generator
      name: setpoint_generator
      output: screen
      param:
        - {name: model, value: ur5e}
        - {name: trajectory_file, value: $(find-pkg-share robot_dynamics)/config/trajectories/ur5e_tour.yaml}
        - {name: rate_hz, value: $(var rate)}
        - {name: loop, value: true}
