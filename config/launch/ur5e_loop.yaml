# The demo's closed loop for one control law, as plain processes: the UR5e plant in lock-step,
# the setpoint generator playing the UR5e tour in relay mode (the plant's states reach the
# controller through it, each followed by the setpoint of the next state, so every state is
# answered with the reference at its own stamp), the torque controller, and the recorder writing
# a bag. Stop it with Ctrl-C (or --duration S, wall time).
#
#   robot-dynamics launch config/launch/ur5e_loop.yaml                        # computed torque
#   robot-dynamics launch config/launch/ur5e_loop.yaml law:=pd_gravity \
#       kp:='[423.29, 1036.58, 352.58, 9.3, 2.14, 0.1]' kd:='[42.329, 103.658, 35.258, 0.93, 0.214, 0.01]'
#
# Gains: computed torque K_p = w^2, K_d = 2 w (1/s^2, 1/s) with w = 20 rad/s; for pd_gravity the
# demo uses the same bandwidth, K_p = w^2 D_ii(q0), K_d = 2 w D_ii(q0) in N m/rad and N m s/rad
# (the values above, D(q0) at the tour's start). `robot-dynamics demo` runs this loop once per law
# with the same parameters, starting the nodes in an order that guarantees the bag holds the whole
# trajectory; this file starts them all at once, so the bag may miss the first milliseconds.
# ROS 2 users with a full install: launch/ur5e_loop.launch.py is the same launch for `ros2 launch`.
arguments:
  model: ur5e
  law: computed_torque
  kp: [400.0]
  kd: [40.0]
  dt: 0.001
  bag: ur5e_loop_bag
nodes:
  - name: simulated_plant
    executable: simulated_plant
    parameters:
      model: $(var model)
      mode: lockstep
      dt: $(var dt)
      publish_clock: false                 # nothing needs it: the handshake paces the loop
      initial_positions: [0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0]   # the tour's start
    remaps: {joint_states: joint_states_plant}    # to the generator, which relays them
  - name: setpoint_generator
    executable: setpoint_generator
    parameters:
      model: $(var model)
      trajectory_file: $(find-pkg-share robot_dynamics)/config/trajectories/ur5e_tour.yaml
      relay_states_from: joint_states_plant
      relay_step: $(var dt)
  - name: torque_controller
    executable: torque_controller
    parameters:
      model: $(var model)
      control_law: $(var law)
      kp: $(var kp)
      kd: $(var kd)
      state_timeout: 10.0                  # s (wall) without a state before it stops commanding
  - name: mcap_recorder
    executable: mcap_recorder
    parameters:
      output: $(var bag)
      model: $(var model)
      topics: [joint_states, setpoint, effort_commands, controller_state, controller_terms, trajectory]
