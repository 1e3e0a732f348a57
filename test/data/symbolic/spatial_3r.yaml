# A 3R spatial arm: the articulated (elbow) manipulator of Spong, Hutchinson & Vidyasagar,
# Robot Modeling and Control, 3.3 (standard DH: alpha1 = pi/2, a2, a3), with named parameters,
# diagonal link inertias, joint damping and reflected rotor inertia (armature). The nominal values
# are illustrative (a small arm of 0.5 m + 0.4 m links), chosen physical (triangle inequality).
name: spatial_3r
description: "Articulated 3R arm (Spong 3.3) with symbolic masses, lengths, COMs, inertias, damping, armature"
convention: standard
parameters:
  m1: 5.0
  m2: 3.0
  m3: 2.0
  d1: 0.4        # m, height of joint 2 above the base
  l_c1: 0.2      # m, height of the COM of link 1
  a2: 0.5
  a3: 0.4
  a_c2: 0.25
  a_c3: 0.2
  Ixx1: 0.07
  Iyy1: 0.01
  Izz1: 0.07
  Ixx2: 0.005
  Iyy2: 0.0625
  Izz2: 0.0625
  Ixx3: 0.003
  Iyy3: 0.027
  Izz3: 0.027
  b1: 0.5        # N m s/rad
  b2: 0.4
  b3: 0.3
  J1: 0.02       # kg m^2, r^2 J_m
  J2: 0.02
  J3: 0.01
  g: 9.81
gravity: [0, 0, "-g"]
links:
  - name: link1
    joint: revolute
    theta: 0
    d: d1
    a: 0
    alpha: "pi/2"
    mass: m1
    com: [0, "l_c1 - d1", 0]       # z0 is y1 after alpha1 = pi/2
    inertia: {ixx: Ixx1, iyy: Iyy1, izz: Izz1, ixy: 0, ixz: 0, iyz: 0}
    damping: b1
    armature: J1
  - name: link2
    joint: revolute
    theta: 0
    d: 0
    a: a2
    alpha: 0
    mass: m2
    com: ["a_c2 - a2", 0, 0]
    inertia: {ixx: Ixx2, iyy: Iyy2, izz: Izz2, ixy: 0, ixz: 0, iyz: 0}
    damping: b2
    armature: J2
  - name: link3
    joint: revolute
    theta: 0
    d: 0
    a: a3
    alpha: 0
    mass: m3
    com: ["a_c3 - a3", 0, 0]
    inertia: {ixx: Ixx3, iyy: Iyy3, izz: Izz3, ixy: 0, ixz: 0, iyz: 0}
    damping: b3
    armature: J3
