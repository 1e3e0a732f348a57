# Universal Robots UR5e, standard DH.
#
# Sources
#   [UR-DH]  Universal Robots, "DH Parameters for calculations of kinematics and dynamics"
#            (universal-robots.com/articles/ur/application-installation/dh-parameters-for-
#            calculations-of-kinematics-and-dynamics/): theta, a, d, alpha, link masses and
#            centres of mass, read as positions in DH frame i (the reading UR's ROS 2
#            description makes when it maps them to its link frames, e.g. upper arm
#            x_ros = x_DH - 0.425; and the one that puts the upper-arm COM mid-link).
#   [UR-ROS] UniversalRobots/Universal_Robots_ROS2_Description, config/ur5e/physical_parameters.yaml
#            (inertia_parameters.tensor) and config/ur5e/joint_limits.yaml (from the UR5e User
#            Manual and UR's "Max. joint torques" article).
#
# Units (SI): theta, alpha, limits.lower/upper in rad; d, a, com in m; mass in kg; inertia in
# kg m^2; limits.velocity in rad/s; limits.effort in N m.
#
# Frames: standard DH, A_i = Rz(theta + q_i) Tz(d_i) Tx(a_i) Rx(alpha_i); frame i at the distal end
# of link i; com and inertia in frame i. The base frame is UR's controller "Base" frame (z up;
# ROS's base_link is this frame turned by pi about z). At q = 0 the arm is stretched out along -x0
# and the flange (frame 6) is at
#   x = a2 + a3 = -0.8172, y = -(d4 + d6) = -0.2329, z = d1 - d5 = 0.0628  (m),
# its z axis along -y0 (checked in test/unit/test_bundled_models.py).
#
# Inertias: [UR-DH] gives none ("negligible" for the UR3e/UR5e, in UR's words). The tensors below
# are an APPROXIMATION taken from [UR-ROS] (the tensors UR's own ROS 2 description uses, about
# each COM). That file gives them in an inertial frame placed at the COM and rotated by
# inertia_parameters.rotation relative to the ROS link frame; working through the ROS joint
# origins (shoulder_lift roll pi/2, wrist_1 roll 0, wrist_2 roll pi/2, wrist_3 rpy (pi/2, pi, pi))
# that rotation makes the inertial axes exactly the DH frame i axes (shoulder: roll pi/2 = Rx(alpha1);
# wrist_1: roll pi/2 = Rx(alpha4); wrist_2: roll -pi/2 = Rx(alpha5); the others identity), so the
# values are copied unchanged into frame i (URDF sign convention, ixy = -integral x y dm). Each is
# a physical tensor (triangle inequality holds). They are CAD-level estimates, not identified
# values: expect joint-torque errors of the order of the product of these inertias and the
# accelerations (small next to the gravity terms for typical motions).
#
# Limits [UR-ROS / UR5e manual]: position +-2 pi (+-360 deg) on every joint (the elbow is physically
# limited to about +-pi by self-collision; ur_description limits it there for planning, this file
# keeps the published +-2 pi); velocity pi rad/s (180 deg/s) on every joint; effort 150 N m on
# joints 1-3 (size 3 joints) and 28 N m on joints 4-6 (size 1).
#
# Not published, so zero: armature (gear/rotor inertia), damping, Coulomb friction.
#
# Tool: the flange, frame 6 (= ROS's tool0 axes up to ROS's base rotation): identity offset.
name: ur5e
description: "Universal Robots UR5e (UR's DH table, masses and COMs; inertias from UR's ROS 2 description, approximate)"
convention: standard
gravity: [0.0, 0.0, -9.81]                 # m/s^2, base frame, z up
references: "Universal Robots DH parameters page; UniversalRobots/Universal_Robots_ROS2_Description config/ur5e"
tool: {position: [0.0, 0.0, 0.0], rpy: [0.0, 0.0, 0.0]}   # flange = frame 6
links:
  - name: shoulder_link
    joint_name: shoulder_pan_joint
    joint: revolute
    theta: 0.0                              # rad
    d: 0.1625                               # m, d1
    a: 0.0                                  # m
    alpha: 1.5707963267948966               # rad, pi/2
    mass: 3.761                             # kg
    com: [0.0, -0.02561, 0.00193]           # m, frame 1
    inertia: {ixx: 0.00700210, iyy: 0.00648091, izz: 0.00657286, ixy: 0.00000073, ixz: -0.00001053, iyz: 0.00049994}   # kg m^2
    limits: {lower: -6.283185307179586, upper: 6.283185307179586, velocity: 3.141592653589793, effort: 150.0}
    damping: 0.0
    friction: 0.0
    armature: 0.0
  - name: upper_arm_link
    joint_name: shoulder_lift_joint
    joint: revolute
    theta: 0.0
    d: 0.0
    a: -0.425                               # m, a2
    alpha: 0.0
    mass: 8.058
    com: [0.2125, 0.0, 0.11336]             # mid-way along the upper arm (frame 2 sits at the elbow)
    inertia: {ixx: 0.01505885, iyy: 0.33388086, izz: 0.33247207, ixy: -0.00005400, ixz: 0.00000563, iyz: -0.00000181}
    limits: {lower: -6.283185307179586, upper: 6.283185307179586, velocity: 3.141592653589793, effort: 150.0}
    damping: 0.0
    friction: 0.0
    armature: 0.0
  - name: forearm_link
    joint_name: elbow_joint
    joint: revolute
    theta: 0.0
    d: 0.0
    a: -0.3922                              # m, a3
    alpha: 0.0
    mass: 2.846
    com: [0.15, 0.0, 0.0265]
    inertia: {ixx: 0.00399632, iyy: 0.07879254, izz: 0.07848510, ixy: -0.00001365, ixz: 0.00137272, iyz: -0.00000660}
    limits: {lower: -6.283185307179586, upper: 6.283185307179586, velocity: 3.141592653589793, effort: 150.0}
    damping: 0.0
    friction: 0.0
    armature: 0.0
  - name: wrist_1_link
    joint_name: wrist_1_joint
    joint: revolute
    theta: 0.0
    d: 0.1333                               # m, d4
    a: 0.0
    alpha: 1.5707963267948966
    mass: 1.37
    com: [0.0, -0.0018, 0.01634]
    inertia: {ixx: 0.00165491, iyy: 0.00135962, izz: 0.00126279, ixy: -0.00000282, ixz: -0.00000438, iyz: 0.00010157}
    limits: {lower: -6.283185307179586, upper: 6.283185307179586, velocity: 3.141592653589793, effort: 28.0}
    damping: 0.0
    friction: 0.0
    armature: 0.0
  - name: wrist_2_link
    joint_name: wrist_2_joint
    joint: revolute
    theta: 0.0
    d: 0.0997                               # m, d5
    a: 0.0
    alpha: -1.5707963267948966
    mass: 1.3
    com: [0.0, 0.0018, 0.01634]
    inertia: {ixx: 0.00135617, iyy: 0.00127827, izz: 0.00096614, ixy: -0.00000274, ixz: 0.00000444, iyz: -0.00005048}
    limits: {lower: -6.283185307179586, upper: 6.283185307179586, velocity: 3.141592653589793, effort: 28.0}
    damping: 0.0
    friction: 0.0
    armature: 0.0
  - name: wrist_3_link
    joint_name: wrist_3_joint
    joint: revolute
    theta: 0.0
    d: 0.0996                               # m, d6
    a: 0.0
    alpha: 0.0
    mass: 0.365
    com: [0.0, 0.0, -0.001159]
    inertia: {ixx: 0.00018694, iyy: 0.00018908, izz: 0.00025756, ixy: 0.00000006, ixz: -0.00000017, iyz: -0.00000092}
    limits: {lower: -6.283185307179586, upper: 6.283185307179586, velocity: 3.141592653589793, effort: 28.0}
    damping: 0.0
    friction: 0.0
    armature: 0.0
