# Unimation Puma 560, standard DH, as in Peter Corke's Robotics Toolbox for Python
# (roboticstoolbox/models/DH/Puma560.py, class Puma560, petercorke/robotics-toolbox-python):
# kinematics of Paul & Zhang, inertial parameters of Armstrong, Khatib & Burdick (1986) as
# collected in P. Corke and B. Armstrong-Helouvry, "A search for consensus among model parameters
# reported for the PUMA 560 robot", ICRA 1994; joint limits from Wang & Chen, IEEE T-RA 7(4) 1991
# (the values RTB uses today, its older ones in the comments).
#
# Units (SI throughout): theta, alpha, limits.lower/upper in rad; d, a, com in m; mass in kg;
# inertia in kg m^2; armature in kg m^2 (reflected to the joint); damping in N m s/rad;
# friction in N m.
#
# Frames: standard DH, A_i = Rz(theta + q_i) Tz(d_i) Tx(a_i) Rx(alpha_i); frame i is at the distal
# end of link i; com and inertia are in frame i, exactly RTB's link frame (RTB's `r` and `I`).
# The base frame has z up (gravity [0, 0, -9.81]); d1 = 26.45 in = 0.67183 m is RTB's pedestal
# height from the mounting surface to the shoulder axis (RTB's MATLAB model used d1 = 0; d1 does
# not change D, C or g because it only shifts the chain along the joint-1 axis).
#
# Inertia order: RTB writes I = [Ixx, Iyy, Izz, Ixy, Iyz, Ixz] about the COM in frame i; every
# Puma product of inertia is zero, so the conversion to our named keys is
#   ixx = I[0], iyy = I[1], izz = I[2], ixy = I[3] = 0, iyz = I[4] = 0, ixz = I[5] = 0.
#
# Motor inertia and gears: RTB gives the motor inertia Jm (kg m^2, motor side) and the gear ratio
# G (motor turns per joint turn; negative for joints 1 and 3, a sign only). The rotor inertia seen
# at the joint is armature = Jm * G^2, which RTB's rne/inertia/itorque also add to the diagonal of
# D. Values below are Jm * G^2 computed in double precision from RTB's numbers.
#
# Friction: NOT included (damping: 0, friction: 0). RTB's friction is measured at the motor and is
# asymmetric (a different Coulomb level for each direction), which this schema's symmetric
# friction * sign(qd) cannot hold. RTB's link-side friction torque opposing motion is
#   tau_f = |G| * (B |G| qd + Tc+)  for qd > 0,   |G| * (B |G| qd + Tc-)  for qd < 0   (Tc- < 0),
# i.e. viscous B G^2 (N m s/rad), Coulomb |G| Tc+ for qd > 0 and |G| |Tc-| for qd < 0 (N m),
# listed per joint below as "RTB friction". To use a symmetric approximation, set damping to
# B G^2 and friction to, e.g., the mean of the two Coulomb levels.
#
# Link 1: RTB has m = 0 and I = [0, 0.35, 0] (Armstrong found no mass for link 1; the 0.35 kg m^2
# is its inertia about the joint-1 axis). Our schema needs mass > 0 and a physical inertia, so:
#   * mass 0.001 kg with its COM at the base origin, com = [0, -d1, 0] in frame 1 (frame 1's y
#     axis is the joint-1 axis, z0): a point on the fixed joint-1 axis never moves, so it adds
#     nothing to D, C or g, and its potential energy is zero (as with RTB's m = 0);
#   * iyy = 0.35 is the moment about the joint-1 axis (frame 1's y axis). Link 1 only ever rotates
#     about that axis (omega_1 = qd_1 y1), so ixx and izz never enter D; they are set to 0.175,
#     a thin disc perpendicular to y1 (iyy = ixx + izz: the triangle inequality holds).
#
# Links 2 and 3: RTB's link-3 inertia [0.066, 0.086, 0.0125] breaks the triangle inequality
# (0.066 + 0.0125 < 0.086: no rigid body has it). It is made physical without changing the
# dynamics by moving the tensor 0.005 * (1 - u u^T), u = the joint-3 axis, from link 2 to link 3:
# a tensor symmetric about joint 3's axis gives the same kinetic energy 1/2 a |omega_perp|^2
# whichever of the two bodies it is attached to, because joint 3 only adds angular velocity along
# u (the part along u, b (u.omega)^2, is the one that differs, and it is not moved). The joint-3
# axis is z2 = (0, 0, 1) in frame 2 and -y3 = (0, -1, 0) in frame 3, so link 2 loses 0.005 on
# ixx and iyy, link 3 gains 0.005 on ixx and izz (masses and COMs unchanged).
#
#   With these, D, C, g and tau are exactly RTB's (tested in test/unit/test_bundled_models.py
#   against RTB's published expectations at its pose qn).
#
# Effort and velocity limits: RTB's model gives none, so none are set here (inf).
#
# Named poses of RTB (rad): qz = [0, 0, 0, 0, 0, 0] ('L' shape); qr = [0, pi/2, -pi/2, 0, 0, 0]
# (ready, arm up); qs = [0, 0, -pi/2, 0, 0, 0] (stretched along x0);
# qn = [0, pi/4, pi, 0, pi/4, 0] (nominal table-top pose).
name: puma560
description: "Unimation Puma 560 (standard DH, Corke's RTB model; Armstrong et al. inertias, armature Jm G^2, no friction)"
convention: standard
gravity: [0.0, 0.0, -9.81]              # m/s^2, base frame, z up
references: "petercorke/robotics-toolbox-python roboticstoolbox/models/DH/Puma560.py"
links:
  - name: link1
    joint: revolute
    theta: 0.0                           # rad
    d: 0.67183                           # m, 26.45 in
    a: 0.0                               # m
    alpha: 1.5707963267948966            # rad, pi/2
    mass: 0.001                          # kg (RTB: 0; see the header: on the joint-1 axis, inert)
    com: [0.0, -0.67183, 0.0]            # m, frame 1: the base origin, on the joint-1 axis
    # RTB I = [0, 0.35, 0, 0, 0, 0]; ixx, izz made physical (do not enter D, see header)
    inertia: {ixx: 0.175, iyy: 0.35, izz: 0.175, ixy: 0.0, ixz: 0.0, iyz: 0.0}   # kg m^2
    limits: {lower: -2.792526803190927, upper: 2.792526803190927}   # rad, +-160 deg
    armature: 0.784029968642             # kg m^2 = Jm G^2, Jm = 200e-6 kg m^2, G = -62.6111
    damping: 0.0                         # RTB friction: B = 1.48e-3 (motor) -> B G^2 = 5.8018 N m s/rad
    friction: 0.0                        # RTB friction: Tc = [0.395, -0.435] (motor) -> 24.731 (qd>0) / 27.236 (qd<0) N m
  - name: link2
    joint: revolute
    theta: 0.0
    d: 0.0
    a: 0.4318
    alpha: 0.0
    mass: 17.4
    com: [-0.3638, 0.006, 0.2275]
    # RTB I = [0.13, 0.524, 0.539, 0, 0, 0]; ixx, iyy lowered by 0.005, moved to link 3 (see header)
    inertia: {ixx: 0.125, iyy: 0.519, izz: 0.539, ixy: 0.0, ixz: 0.0, iyz: 0.0}
    limits: {lower: -1.9198621771937625, upper: 1.9198621771937625}   # +-110 deg (older RTB: -45..225 deg)
    armature: 2.324814845                # Jm = 200e-6, G = 107.815
    damping: 0.0                         # RTB friction: B = 0.817e-3 -> 9.4969 N m s/rad
    friction: 0.0                        # RTB friction: Tc = [0.126, -0.071] -> 13.585 (qd>0) / 7.655 (qd<0) N m
  - name: link3
    joint: revolute
    theta: 0.0
    d: 0.15005
    a: 0.0203
    alpha: -1.5707963267948966
    mass: 4.8
    com: [-0.0203, -0.0141, 0.070]
    # RTB I = [0.066, 0.086, 0.0125, 0, 0, 0] is not physical (0.066 + 0.0125 < 0.086);
    # ixx, izz raised by 0.005, taken from link 2 (see header): same D, C, g
    inertia: {ixx: 0.071, iyy: 0.086, izz: 0.0175, ixy: 0.0, ixz: 0.0, iyz: 0.0}
    limits: {lower: -2.356194490192345, upper: 2.356194490192345}   # +-135 deg (older RTB: -225..45 deg)
    armature: 0.5768733319380001         # Jm = 200e-6, G = -53.7063
    damping: 0.0                         # RTB friction: B = 1.38e-3 -> 3.9804 N m s/rad
    friction: 0.0                        # RTB friction: Tc = [0.132, -0.105] -> 7.089 (qd>0) / 5.639 (qd<0) N m
  - name: link4
    joint: revolute
    theta: 0.0
    d: 0.4318
    a: 0.0
    alpha: 1.5707963267948966
    mass: 0.82
    com: [0.0, 0.019, 0.0]
    inertia: {ixx: 1.8e-3, iyy: 1.3e-3, izz: 1.8e-3, ixy: 0.0, ixz: 0.0, iyz: 0.0}   # RTB I = [1.8e-3, 1.3e-3, 1.8e-3, 0, 0, 0]
    limits: {lower: -4.642575810304916, upper: 4.642575810304916}   # +-266 deg (older RTB: -110..170 deg)
    armature: 0.19079062612368           # Jm = 33e-6, G = 76.0364
    damping: 0.0                         # RTB friction: B = 71.2e-6 -> 0.41165 N m s/rad
    friction: 0.0                        # RTB friction: Tc = [11.2e-3, -16.9e-3] -> 0.8516 (qd>0) / 1.2850 (qd<0) N m
  - name: link5
    joint: revolute
    theta: 0.0
    d: 0.0
    a: 0.0
    alpha: -1.5707963267948966
    mass: 0.34
    com: [0.0, 0.0, 0.0]
    inertia: {ixx: 0.3e-3, iyy: 0.4e-3, izz: 0.3e-3, ixy: 0.0, ixz: 0.0, iyz: 0.0}   # RTB I = [0.3e-3, 0.4e-3, 0.3e-3, 0, 0, 0]
    limits: {lower: -1.7453292519943295, upper: 1.7453292519943295}   # +-100 deg
    armature: 0.17070629165700002        # Jm = 33e-6, G = 71.923
    damping: 0.0                         # RTB friction: B = 82.6e-6 -> 0.42728 N m s/rad
    friction: 0.0                        # RTB friction: Tc = [9.26e-3, -14.5e-3] -> 0.6660 (qd>0) / 1.0429 (qd<0) N m
  - name: link6
    joint: revolute
    theta: 0.0
    d: 0.0
    a: 0.0
    alpha: 0.0
    mass: 0.09
    com: [0.0, 0.0, 0.032]
    inertia: {ixx: 0.15e-3, iyy: 0.15e-3, izz: 0.04e-3, ixy: 0.0, ixz: 0.0, iyz: 0.0}   # RTB I = [0.15e-3, 0.15e-3, 0.04e-3, 0, 0, 0]
    limits: {lower: -4.642575810304916, upper: 4.642575810304916}   # +-266 deg
    armature: 0.19406450566800004        # Jm = 33e-6, G = 76.686
    damping: 0.0                         # RTB friction: B = 36.7e-6 -> 0.21582 N m s/rad
    friction: 0.0                        # RTB friction: Tc = [3.96e-3, -10.5e-3] -> 0.3037 (qd>0) / 0.8052 (qd<0) N m
# tool: none (RTB's tool transform is the identity): the tool frame is frame 6.
