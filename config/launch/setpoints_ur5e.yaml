# The setpoint generator alone, playing the UR5e tour on the system clock (looping), for a look at
# the setpoints with your own tools or to drive your own controller:
#   robot-dynamics launch config/launch/setpoints_ur5e.yaml [rate:=250.0]
arguments:
  rate: 100.0                                    # Hz
nodes:
  - name: setpoint_generator
    executable: setpoint_generator
    parameters:
      model: ur5e
      trajectory_file: $(find-pkg-share robot_dynamics)/config/trajectories/ur5e_tour.yaml
      rate_hz: $(var rate)
      loop: true
