# Example parameters for the torque_controller node:
#   torque_controller --ros-args --params-file config/torque_controller.yaml
# Every double has a decimal point (ROS 2 types parameters strictly: 100 is an integer and is
# refused where a double is expected). Per-joint lists take one value (all joints) or one per
# joint, in the order of `joints`.
torque_controller:
  ros__parameters:
    # Units: gains pd/pd_gravity N m/rad and N m s/rad; computed_torque 1/s^2 and 1/s;
    # efforts N m (N for prismatic joints); gravity m/s^2 (base frame); times s; rates Hz.
    model: planar_2r                 # bundled name, DH YAML or URDF path, or URDF XML
    # robot_description: ""          # URDF XML, used when model is empty
    # joints: [joint1, joint2]       # default: the model's joint order
    # tool_frame: ""                 # default: the model's tool frame
    control_law: pd_gravity          # gravity | pd | pd_gravity | computed_torque | cartesian_impedance
    kp: [100.0]                      # one value: every joint
    kd: [20.0]
    # effort_limits: [80.0, 40.0]    # default: the model's effort limits (.inf = none)
    # gravity: [0.0, -9.81, 0.0]     # default: the model's gravity
    reference_acceleration: differentiate   # differentiate | zero (computed_torque's qdd_d)
    state_timeout: 0.5               # no joint_states for this long: zero effort once, stop (0 = off)
    setpoint_timeout: 0.0            # setpoint older than this: hold the measured position (0 = off)
    wrench_timeout: 0.0              # wrench older than this: dropped (0 = off)
    rate_hz: 0.0                     # also command on a timer at this rate (0 = only per joint_states)
    publish_terms: true
    singularity_threshold: 0.01      # diagnostics WARN below this smallest singular value
    # cartesian_impedance (task space, tracks pose_setpoint):
    cartesian_stiffness: [1000.0, 1000.0, 1000.0, 10.0, 10.0, 10.0]   # N/m x3, N m/rad x3
    cartesian_damping_ratio: 1.0     # zeta of Dx = 2 zeta (Lambda # Kx)
    nullspace_stiffness: 10.0        # N m/rad, posture PD in the null space
    manipulability_threshold: 0.01   # diagnostics WARN below this sqrt(det(J J^T))
    diagnostics_period: 1.0
    state_decoder: layout            # layout | rclpy: how joint_states bytes are read
    state_qos_reliability: reliable  # reliable | best_effort
    state_qos_depth: 10
    setpoint_qos_reliability: reliable
    setpoint_qos_depth: 10
    command_qos_reliability: reliable
    command_qos_depth: 10
    output_qos_depth: 10             # controller_state / controller_terms (raise for recording under load)
