# The lecture's single-link manipulator driven through a gear (Spong, Hutchinson & Vidyasagar,
# Robot Modeling and Control, "independent joint control": a DC motor with rotor inertia J_m and
# viscous friction B_m drives the link through a reduction r, so that in joint coordinates
#     (r^2 J_m + J_l) qdd + B qd + g(q) = tau,   J = r^2 J_m + J_l,   B = r^2 B_m,
# with J_l = m l_c^2 + I_zz the link's inertia about the joint and g(q) = m g0 l_c cos(q).
# Here r^2 J_m is the model's `armature` and B its `damping`; the link is a uniform bar of
# length l swinging in a vertical plane (gravity along -y0, q = 0 horizontal).
#
# The numbers are ILLUSTRATIVE, not a datasheet: a 1 kg, 0.4 m bar, a rotor of 3.3e-6 kg m^2
# (the order of a small DC motor's) and r = 100 give J = 0.033 + 0.0533 kg m^2, so the reflected
# rotor inertia is comparable with the link's, as the lecture stresses for high gear ratios.
name: single_link
description: "Geared single link (J = r^2 J_m + J_l, damping B = r^2 B_m), vertical plane, illustrative numbers"
convention: standard
parameters:
  m: 1.0          # kg, link mass
  l: 0.4          # m, link length
  l_c: 0.2        # m, joint to COM
  J_m: 3.3e-6     # kg m^2, rotor inertia
  B_m: 1.0e-5     # N m s/rad, motor-side viscous friction
  r: 100          # gear reduction (motor angle = r * joint angle)
  g0: 9.81        # m/s^2
gravity: [0, "-g0", 0]
links:
  - name: link1
    joint_name: joint1
    joint: revolute
    theta: 0
    d: 0
    a: l
    alpha: 0
    mass: m
    com: ["l_c - l", 0, 0]                     # frame 1 sits at the distal end
    # uniform bar along x: izz = iyy = m l^2 / 12 about the COM, ixx small (thin bar)
    inertia: {ixx: "m*l**2/1200", iyy: "m*l**2/12", izz: "m*l**2/12", ixy: 0, ixz: 0, iyz: 0}
    armature: "r**2*J_m"                       # reflected rotor inertia, N m s^2/rad
    damping: "r**2*B_m"                        # joint-side viscous friction B
    limits: {lower: -3.141592653589793, upper: 3.141592653589793, velocity: 10.0, effort: 20.0}
