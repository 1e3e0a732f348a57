# The lecture's planar elbow manipulator with named parameters (Spong, Hutchinson & Vidyasagar,
# Robot Modeling and Control, 7.4.1; MTRN4230 L9): two revolute joints about parallel z axes,
# link lengths a1, a2, centres of mass at a_c1, a_c2 from the joints (on the link axes), link
# inertias I1, I2 about the COM (about z), gravity g along -y0 (y0 points up; q = 0 is the arm
# stretched out along x0).
#
# Every field may be an expression over `parameters` (see doc/textbook.md): numeric loading
# uses the nominal values below, `robot-dynamics derive planar_elbow` keeps the symbols and prints
# d11 = m1 a_c1^2 + m2 (a1^2 + a_c2^2 + 2 a1 a_c2 cos q2) + I1 + I2, ...
# Nominal values: those of the textbook reference case spong_planar_elbow (illustrative
# numbers, not a real arm). SI units: m, rad, kg, kg m^2, m/s^2.
name: planar_elbow
description: "Planar elbow (2R) with symbolic parameters m1, m2, a1, a2, a_c1, a_c2, I1, I2, g"
convention: standard
parameters:
  m1: 1.3        # kg
  m2: 0.8        # kg
  a1: 0.9        # m, length of link 1
  a2: 0.7        # m, length of link 2
  a_c1: 0.45     # m, joint 1 to the COM of link 1
  a_c2: 0.35     # m, joint 2 to the COM of link 2
  I1: 0.09       # kg m^2, link 1 about its COM (z)
  I2: 0.033      # kg m^2, link 2 about its COM (z)
  g: 9.81        # m/s^2
gravity: [0, "-g", 0]
links:
  - name: link1
    joint: revolute
    theta: 0
    d: 0
    a: a1
    alpha: 0
    mass: m1
    com: ["a_c1 - a1", 0, 0]      # frame 1 sits at the distal end of link 1
    # planar: only izz enters the dynamics; ixx, iyy as for a bar along x (physical tensor)
    inertia: {ixx: "I1/10", iyy: I1, izz: I1, ixy: 0, ixz: 0, iyz: 0}
  - name: link2
    joint: revolute
    theta: 0
    d: 0
    a: a2
    alpha: 0
    mass: m2
    com: ["a_c2 - a2", 0, 0]
    inertia: {ixx: "I2/10", iyy: I2, izz: I2, ixy: 0, ixz: 0, iyz: 0}
