# The lecture's planar elbow manipulator (Spong, Hutchinson & Vidyasagar, Robot Modeling and
# Control, 7.4.1): two revolute joints about parallel z axes, uniform bars, gravity along -y0
# (y0 points up; q = 0 is the arm stretched out horizontally along x0).
# SI units: m, rad, kg, kg m^2, N m. COM and inertia in DH frame i (distal end of link i).
name: planar_2r
description: "Planar elbow (2R), uniform 1 m / 0.8 m bars, gravity along -y0"
convention: standard
gravity: [0.0, -9.81, 0.0]
links:
  - name: link1
    joint: revolute
    theta: 0.0
    d: 0.0
    a: 1.0
    alpha: 0.0
    mass: 2.0
    com: [-0.5, 0.0, 0.0]                 # mid-link
    # uniform bar of length a about its COM: izz = iyy = m a^2 / 12; ixx small (thin bar)
    inertia: {ixx: 0.01, iyy: 0.16666666666666666, izz: 0.16666666666666666, ixy: 0.0, ixz: 0.0, iyz: 0.0}
    limits: {lower: -3.141592653589793, upper: 3.141592653589793, velocity: 6.0, effort: 80.0}
    damping: 0.0
    friction: 0.0
    armature: 0.0
  - name: link2
    joint: revolute
    theta: 0.0
    d: 0.0
    a: 0.8
    alpha: 0.0
    mass: 1.2
    com: [-0.4, 0.0, 0.0]
    inertia: {ixx: 0.005, iyy: 0.064, izz: 0.064, ixy: 0.0, ixz: 0.0, iyz: 0.0}
    limits: {lower: -2.8, upper: 2.8, velocity: 6.0, effort: 40.0}
    damping: 0.0
    friction: 0.0
    armature: 0.0
