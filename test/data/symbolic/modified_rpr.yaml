# A deliberately general test arm in the modified (Craig) convention: revolute, prismatic,
# revolute; non-zero theta offsets and link twists, COMs off every axis, full inertia tensors
# with products of inertia, damping, Coulomb friction and armature; gravity not along an axis.
# Illustrative numbers (no real robot); physical inertias (checked by the loader).
name: modified_rpr
description: "RPR arm, modified DH, off-axis COMs, full inertia tensors (test case)"
convention: modified
gravity: [0.3, -1.2, -9.7]
links:
  - name: link1
    joint: revolute
    theta: 0.3
    d: 0.25
    a: 0.0
    alpha: 0.0
    mass: 4.0
    com: [0.05, -0.02, 0.12]
    inertia: {ixx: 0.05, iyy: 0.06, izz: 0.04, ixy: 0.004, ixz: -0.003, iyz: 0.002}
    damping: 0.2
    friction: 0.1
    armature: 0.03
  - name: link2
    joint: prismatic
    theta: -1.5707963267948966
    d: 0.1
    a: 0.15
    alpha: -1.5707963267948966
    mass: 2.5
    com: [0.01, 0.03, -0.2]
    inertia: {ixx: 0.03, iyy: 0.035, izz: 0.01, ixy: -0.002, ixz: 0.001, iyz: 0.003}
    damping: 5.0
    armature: 0.2
  - name: link3
    joint: revolute
    theta: 0.7
    d: 0.05
    a: 0.1
    alpha: 1.0
    mass: 1.5
    com: [0.08, 0.01, 0.02]
    inertia: {ixx: 0.004, iyy: 0.012, izz: 0.011, ixy: 0.0005, ixz: -0.001, iyz: 0.0008}
    damping: 0.1
    friction: 0.05
    armature: 0.01
