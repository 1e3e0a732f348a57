# Example parameters for the simulated_plant node:
#   simulated_plant --ros-args --params-file config/simulated_plant.yaml
# Every double has a decimal point (ROS 2 types parameters strictly: 1 is an integer and is
# refused where a double is expected). Per-joint lists are in the order of `joints`.
# Units: rad, rad/s (m, m/s for prismatic joints); kg; m; s; Hz.
simulated_plant:
  ros__parameters:
    model: planar_2r                 # bundled name, DH YAML or URDF path, or URDF XML
    # robot_description: ""          # URDF XML, used when model is empty
    # joints: [joint1, joint2]       # order of effort_commands / joint_states; default: the model's
    tool_frame: ""                   # frame external_wrench acts on; "" = the model's tool frame
    mode: realtime                   # realtime (wall timer) | lockstep (step on each answer, /clock)
    integrator: semi_implicit_euler  # semi_implicit_euler | rk4
    dt: 0.001                        # s; realtime: the timer period
    publish_rate: 0.0                # Hz, at most 1/dt; 0 = every step
    initial_positions: [0.3, -0.4]   # rad, joints order; [] = zeros (clamped into the limits)
    initial_velocities: []           # rad/s; [] = zeros
    # deliberate model mismatch (the controller keeps the nominal model):
    mass_scale: 1.0                  # every link mass and inertia times this (1.1 = 10 % heavier)
    payload_mass: 0.0                # kg, point mass at payload_com in the tool frame
    payload_com: [0.0, 0.0, 0.0]     # m
    # gravity: [0.0, -9.81, 0.0]     # m/s^2 in the base frame; default: the model's
    command_timeout: 0.1             # s (realtime: wall, lockstep: simulated) a command is held, then:
    on_command_timeout: brake        # brake (joints held, effort = g(q)) | zero_torque (limp) | hold_last
    start_on_first_command: true     # realtime: hold still until the first good command
    publish_clock: true              # /clock in simulated time, with each joint_states
    lockstep_timeout: 0.5            # wall s without an answer before the state is published again
    lockstep_subscribers: 1          # joint_states subscribers to wait for before the first state
    joint_limits: true               # position stops at the model's limits
    stop_tolerance: 0.01             # rad: largest penetration past a limit
    stop_frequency: 500.0            # rad/s: natural frequency of the critically damped stop
    velocity_bound: []               # rad/s per joint (one value: all); [] = max(10 x limit, 100)
    qos_reliability: reliable        # reliable | best_effort (lockstep needs reliable)
    qos_depth: 10
    command_decoder: layout          # layout | rclpy: how effort_commands bytes are read
    diagnostics_period: 1.0          # s
