# The demo's closed loop for one control law, in ROS 2's YAML launch format: the plant in
# lock-step, the setpoint generator playing the tour in relay mode (the plant's states reach the
# controller through it, each followed by the setpoint of the next state, so every state is
# answered with the reference at its own stamp), the torque controller, and the recorder writing
# a bag. The same file runs with either launcher:
#
#   ros2 launch robot_dynamics ur5e_loop.launch.yaml                 # a full ROS 2 install
#   robot-dynamics launch robot_dynamics ur5e_loop.launch.yaml       # without one (--duration S)
#   robot-dynamics launch launch/ur5e_loop.launch.yaml law:=pd_gravity \
#       kp:='[423.29, 1036.58, 352.58, 9.3, 2.14, 0.1]' kd:='[42.329, 103.658, 35.258, 0.93, 0.214, 0.01]'
#
# With plan:=true sim_clock:=true the generator acts as a motion planner instead: it sends the whole
# plan once, as a trajectory_msgs/JointTrajectory on /torque_controller/joint_trajectory, and the
# plant's states go straight to the controller (`robot-dynamics demo --joint-trajectory`).
#
# Gains: computed torque K_p = w^2, K_d = 2 w (1/s^2, 1/s) with w = 20 rad/s; for pd_gravity the
# demo uses the same bandwidth, K_p = w^2 D_ii(q0), K_d = 2 w D_ii(q0) in N m/rad and N m s/rad
# (the values above, D(q0) at the tour's start). `robot-dynamics demo` runs this file too, once per
# law, with record:=false (its recorder runs inside the demo), its own gains, model and trajectory,
# starting the nodes in an order that guarantees the bag holds the whole trajectory; launched
# as a whole, the nodes start at once, so the bag may miss the first milliseconds.
# Launch arguments are strings: numbers and lists are quoted, and each parameter value is read
# with YAML rules after the substitutions ('0.001' is a double, '[400.0]' a double array).
launch:
  - arg: {name: model, default: ur5e, description: 'bundled model name, DH YAML or URDF path'}
  - arg: {name: law, default: computed_torque, description: 'control law: gravity, pd, pd_gravity, computed_torque'}
  - arg: {name: kp, default: '[400.0]', description: 'proportional gains, one or per joint (doubles)'}
  - arg: {name: kd, default: '[40.0]', description: 'derivative gains, one or per joint (doubles)'}
  - arg: {name: dt, default: '0.001', description: 'plant integration step, s'}
  - arg: {name: trajectory_file, default: '$(find-pkg-share robot_dynamics)/config/trajectories/ur5e_tour.yaml',
          description: 'trajectory YAML the setpoint generator plays'}
  - arg: {name: initial_positions, default: '[0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0]',
          description: "the plant's start, rad (the tour's start)"}
  - arg: {name: sim_clock, default: 'false',
          description: 'publish /clock and run the controller on it (the handshake paces the loop without it)'}
  - arg: {name: qos_depth, default: '100', description: "history depth of the loop's publishers"}
  - arg: {name: plan, default: 'false',
          description: "the generator sends its plan once, as a JointTrajectory on the controller's ~/joint_trajectory (as a motion planner does), instead of relaying the states and streaming setpoints; set sim_clock:=true with it"}
  - arg: {name: lockstep_subscribers, default: '1',
          description: "plan:=true: the plant's first state waits for this many joint_states subscribers (2: the controller and a recorder that must not miss the start)"}
  - arg: {name: record, default: 'true', description: 'start the recorder'}
  - arg: {name: bag, default: ur5e_loop_bag, description: 'bag folder the recorder creates'}
  - node:
      unless: $(var plan)
      pkg: robot_dynamics
      exec: simulated_plant
      name: simulated_plant
      output: screen
      param:
        - {name: model, value: $(var model)}
        - {name: mode, value: lockstep}
        - {name: dt, value: $(var dt)}
        - {name: publish_clock, value: $(var sim_clock)}
        - {name: initial_positions, value: $(var initial_positions)}
        - {name: diagnostics_period, value: 0.25}
      remap:
        - {from: joint_states, to: joint_states_plant}      # to the generator, which relays them
  - node:
      unless: $(var plan)
      pkg: robot_dynamics
      exec: setpoint_generator
      name: setpoint_generator
      output: screen
      param:
        - {name: model, value: $(var model)}
        - {name: trajectory_file, value: $(var trajectory_file)}
        - {name: relay_states_from, value: joint_states_plant}
        - {name: relay_step, value: $(var dt)}
        - {name: qos_depth, value: $(var qos_depth)}
  # plan:=true: the plant's states go straight to the controller, which samples the plan (quintic
  # splines where the plan gives accelerations) at each state's stamp: the analytic feed-forward
  - node:
      if: $(var plan)
      pkg: robot_dynamics
      exec: simulated_plant
      name: simulated_plant
      output: screen
      param:
        - {name: model, value: $(var model)}
        - {name: mode, value: lockstep}
        - {name: dt, value: $(var dt)}
        - {name: publish_clock, value: $(var sim_clock)}
        - {name: initial_positions, value: $(var initial_positions)}
        - {name: diagnostics_period, value: 0.25}
        - {name: lockstep_subscribers, value: $(var lockstep_subscribers)}
        - {name: qos_depth, value: $(var qos_depth)}         # its states go to the recorder too
  - node:
      if: $(var plan)
      pkg: robot_dynamics
      exec: setpoint_generator
      name: setpoint_generator
      output: screen
      param:
        - {name: model, value: $(var model)}
        - {name: trajectory_file, value: $(var trajectory_file)}
        - {name: trajectory_to, value: /torque_controller/joint_trajectory}
        - {name: use_sim_time, value: $(var sim_clock)}
        - {name: start_delay, value: 0.5}                    # sim s for the plan to arrive before it starts
  - node:
      pkg: robot_dynamics
      exec: torque_controller
      name: torque_controller
      output: screen
      param:
        - {name: model, value: $(var model)}
        - {name: control_law, value: $(var law)}
        - {name: kp, value: $(var kp)}
        - {name: kd, value: $(var kd)}
        - {name: use_sim_time, value: $(var sim_clock)}
        - {name: state_timeout, value: 10.0}                 # s without a state before it stops commanding
        - {name: command_qos_depth, value: $(var qos_depth)}
        - {name: output_qos_depth, value: $(var qos_depth)}
  - node:
      if: $(var record)
      pkg: robot_dynamics
      exec: mcap_recorder
      name: mcap_recorder
      output: screen
      param:
        - {name: output, value: $(var bag)}
        - {name: model, value: $(var model)}
        - {name: topics, value: [joint_states, setpoint, effort_commands, controller_state, controller_terms, trajectory]}
