"""One test per convention of doc/conventions.md (the doc cites these names).

Each test pins the convention with a case computed by hand here, and where it helps with a
physical consequence (a released arm falls, a pushed wall needs the stated torque sign).
"""
from __future__ import annotations

import math

import erd_models
import numpy as np
import pytest

import robot_dynamics as rd

G = 9.81
ZERO_INERTIA = {'ixx': 0.0, 'iyy': 0.0, 'izz': 0.0, 'ixy': 0.0, 'ixz': 0.0, 'iyz': 0.0}


def inertia(ixx=0.0, iyy=0.0, izz=0.0, ixy=0.0, ixz=0.0, iyz=0.0):
    return {'ixx': ixx, 'iyy': iyy, 'izz': izz, 'ixy': ixy, 'ixz': ixz, 'iyz': iyz}


def dh_model(links, convention='standard', gravity=(0.0, -G, 0.0), tool=None, name='test_arm'):
    """A DH model from rows {joint, theta, d, a, alpha, mass, com, inertia} (dict source)."""
    raw = {'name': name, 'convention': convention, 'gravity': list(gravity), 'links': []}
    for i, row in enumerate(links):
        full = {'name': f'link{i + 1}', 'joint': 'revolute', 'theta': 0.0, 'd': 0.0, 'a': 0.0,
                'alpha': 0.0, 'mass': 1.0, 'com': [0.0, 0.0, 0.0], 'inertia': dict(ZERO_INERTIA)}
        full.update(row)
        raw['links'].append(full)
    if tool is not None:
        raw['tool'] = tool
    return rd.load_model(raw)


def pendulum(m=2.0, a=0.8, izz=0.05, gravity=(0.0, -G, 0.0)):
    """One revolute joint about z0; a bar along x1 of length a, COM at mid-length (frame 1 is at
    the distal end, so com = [-a/2, 0, 0]); q = 0 is the bar along +x0."""
    return dh_model([{'a': a, 'mass': m, 'com': [-a / 2, 0.0, 0.0],
                      'inertia': inertia(izz / 10, izz, izz)}], gravity=gravity)


def close(actual, expected, tol=1e-12):
    np.testing.assert_allclose(np.asarray(actual, float), np.asarray(expected, float), rtol=tol, atol=tol)


# --- gravity -------------------------------------------------------------------------------------

def test_gravity_sign():
    """gravity_torque(q) = g(q) = ∂P/∂q is the torque that HOLDS the arm (not gravity's torque)."""
    m, a, izz = 2.0, 0.8, 0.05
    p = pendulum(m, a, izz)
    # horizontal bar, y0 up: gravity's torque about z0 is (a/2 x0) × (−m g y0) = −m g a/2 z0,
    # so the holding torque is +m g a/2 and, released, the bar accelerates towards negative q
    close(p.gravity_torque([0.0]), [m * G * a / 2])
    i_pivot = izz + m * (a / 2) ** 2          # parallel axis
    close(p.forward_dynamics([0.0], [0.0], [0.0]), [-m * G * (a / 2) / i_pivot])
    # hanging straight down (q = −π/2): no holding torque; pushed aside it swings back
    close(p.gravity_torque([-math.pi / 2]), [0.0])
    assert p.forward_dynamics([-math.pi / 2 + 0.1], [0.0], [0.0])[0] < 0.0
    assert p.forward_dynamics([-math.pi / 2 - 0.1], [0.0], [0.0])[0] > 0.0
    # g(q) holds every arm at rest: forward_dynamics(q, 0, g(q)) = 0
    panda = erd_models.load_panda()
    rng = np.random.default_rng(1)
    for model in (p, rd.load_model('planar_2r'), panda):
        for _ in range(5):
            q = rng.uniform(-1.5, 1.5, model.dof)
            q = np.clip(q, model.limits.lower, model.limits.upper)
            z = np.zeros(model.dof)
            close(model.forward_dynamics(q, z, model.gravity_torque(q)), z, tol=1e-9)
            # released, the arm loses potential energy: d²P/dt² = gᵀ q̈ = −gᵀ D⁻¹ g < 0
            g = model.gravity_torque(q)
            assert g @ model.forward_dynamics(q, z, z) < 0.0


def test_gravity_vector_direction():
    """`gravity` is the gravitational acceleration in the base frame; bodies fall along it."""
    m, a = 1.5, 1.0
    up_y = pendulum(m, a, gravity=(0.0, -G, 0.0))
    down_y = pendulum(m, a, gravity=(0.0, G, 0.0))
    x_down = pendulum(m, a, gravity=(G, 0.0, 0.0))   # x0 down: q = 0 is the hanging position
    close(up_y.gravity_torque([0.0]), [m * G * a / 2])
    close(down_y.gravity_torque([0.0]), [-m * G * a / 2])
    close(x_down.gravity_torque([0.0]), [0.0])
    close(x_down.gravity_torque([0.3]), [m * G * (a / 2) * math.sin(0.3)])
    # released from rest, the COM accelerates along the gravity vector
    for model in (up_y, down_y, x_down):
        q = np.array([0.3])
        qdd = model.forward_dynamics(q, [0.0], [0.0])
        com_acc = model.jacobian(q, 1, [-a / 2, 0.0, 0.0])[:3] @ qdd   # at rest: a_c = J q̈
        assert com_acc @ model.gravity > 0.0
    # the setter and load_model(gravity=...) change it; P follows: P = −m gravityᵀ r_c
    p = pendulum(m, a)
    p.gravity = [0.0, G, 0.0]
    close(p.gravity_torque([0.0]), [-m * G * a / 2])
    q = [0.4]
    r_c = p.point_position(q, 1, [-a / 2, 0.0, 0.0])
    close(p.potential_energy(q) - p.potential_energy([0.0]),
          -m * p.gravity @ (r_c - p.point_position([0.0], 1, [-a / 2, 0.0, 0.0])))
    with pytest.raises(ValueError, match='gravity'):
        p.gravity = [0.0, 0.0]
    # URDF default: [0, 0, -9.81], z up. A bar along x rotating about +y falls for q > 0
    # (rotation about y takes x towards -z), so its holding torque is negative.
    urdf = URDF_ONE_LINK.format(axis='0 1 0', ixy=0.0)
    bar = rd.load_model(urdf)
    close(bar.gravity, [0.0, 0.0, -G])
    close(bar.gravity_torque([0.0]), [-1.0 * G * 0.5])
    assert bar.forward_dynamics([0.0], [0.0], [0.0])[0] > 0.0
    flipped = rd.load_model(urdf, gravity=[0.0, 0.0, G])
    close(flipped.gravity_torque([0.0]), [1.0 * G * 0.5])


URDF_ONE_LINK = """<?xml version="1.0"?>
<robot name="one_link">
  <link name="base"/>
  <link name="bar">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="{ixy}" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <joint name="j1" type="revolute">
    <parent link="base"/>
    <child link="bar"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="{axis}"/>
    <limit lower="-3" upper="3" effort="10" velocity="5"/>
  </joint>
</robot>
"""


# --- DH ------------------------------------------------------------------------------------------

# a spatial 3R arm in standard DH: (theta offset, d, a, alpha), and its links' inertial data
STD_ROWS = [
    dict(theta=0.1, d=0.4, a=0.05, alpha=math.pi / 2),
    dict(theta=-0.2, d=0.02, a=0.45, alpha=0.0),
    dict(theta=0.3, d=0.1, a=0.3, alpha=-0.7),
]
BODIES = [
    dict(mass=3.0, com=[-0.02, -0.15, 0.01], inertia=inertia(0.03, 0.025, 0.02, 0.001, -0.002, 0.0015)),
    dict(mass=2.2, com=[-0.22, 0.01, 0.03], inertia=inertia(0.004, 0.04, 0.041, 0.0005, 0.001, -0.0008)),
    dict(mass=1.1, com=[-0.12, 0.02, -0.01], inertia=inertia(0.002, 0.012, 0.013, -0.0003, 0.0002, 0.0004)),
]


def rx(t):
    c, s = math.cos(t), math.sin(t)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def test_standard_vs_modified_dh():
    """The same arm in standard DH (frame i distal, A_i = Rz Tz Tx Rx) and in modified DH
    (row i holds a_{i-1}, α_{i-1}; frame i proximal, A_i = Rx Tx Rz Tz) has the same dynamics.

    Standard frame i = modified frame i · X_i with X_i = Tx(a_i) Rx(α_i), so the COM and inertia
    given in standard frame i become c' = Rx(α_i) c + [a_i, 0, 0], I' = Rx(α_i) I Rx(α_i)ᵀ in
    modified frame i, and the tip (standard frame n) is the modified model's tool X_n.
    """
    std = dh_model([{**r, **b} for r, b in zip(STD_ROWS, BODIES)], convention='standard',
                   gravity=(0.0, 0.0, -G))
    mod_rows = []
    for i, (row, body) in enumerate(zip(STD_ROWS, BODIES)):
        prev = STD_ROWS[i - 1] if i else dict(a=0.0, alpha=0.0)
        R = rx(row['alpha'])
        I = std.dh.links[i].inertia
        Im = R @ I @ R.T
        mod_rows.append(dict(theta=row['theta'], d=row['d'], a=prev['a'], alpha=prev['alpha'],
                             mass=body['mass'], com=(R @ np.array(body['com']) + [row['a'], 0, 0]).tolist(),
                             inertia=inertia(Im[0, 0], Im[1, 1], Im[2, 2], Im[0, 1], Im[0, 2], Im[1, 2])))
    last = STD_ROWS[-1]
    mod = dh_model(mod_rows, convention='modified', gravity=(0.0, 0.0, -G),
                   tool={'position': [last['a'], 0.0, 0.0], 'rpy': [last['alpha'], 0.0, 0.0]})
    rng = np.random.default_rng(7)
    for _ in range(10):
        q, qd, qdd = rng.uniform(-2, 2, 3), rng.uniform(-2, 2, 3), rng.uniform(-3, 3, 3)
        close(mod.mass_matrix(q), std.mass_matrix(q), 1e-12)
        close(mod.coriolis_matrix(q, qd), std.coriolis_matrix(q, qd), 1e-12)
        close(mod.gravity_torque(q), std.gravity_torque(q), 1e-12)
        close(mod.inverse_dynamics(q, qd, qdd), std.inverse_dynamics(q, qd, qdd), 1e-12)
        close(mod.textbook.mass_matrix(q), std.textbook.mass_matrix(q), 1e-12)
        close(mod.link_pose(q), std.link_pose(q), 1e-12)                   # tip pose
        close(mod.link_pose(q), std.link_pose(q, 3), 1e-12)                # = standard frame 3
        close(mod.jacobian(q), std.jacobian(q), 1e-12)
        for i in range(3):   # standard frame i = modified frame i · Tx(a_i) Rx(α_i)
            X = np.eye(4)
            X[:3, :3] = rx(STD_ROWS[i]['alpha'])
            X[0, 3] = STD_ROWS[i]['a']
            close(mod.link_pose(q, i + 1) @ X, std.link_pose(q, i + 1), 1e-12)

    # one row by hand in each convention: θ = theta + q, d, a, α
    th0, d, a, al, q = 0.3, 0.25, 0.6, 0.7, 0.45
    th = th0 + q
    c, s, ca, sa = math.cos(th), math.sin(th), math.cos(al), math.sin(al)
    row = dict(theta=th0, d=d, a=a, alpha=al, mass=1.0)
    A_std = np.array([[c, -s * ca, s * sa, a * c],          # Rz(θ) Tz(d) Tx(a) Rx(α)
                      [s, c * ca, -c * sa, a * s],
                      [0, sa, ca, d],
                      [0, 0, 0, 1]])
    A_mod = np.array([[c, -s, 0, a],                         # Rx(α) Tx(a) Rz(θ) Tz(d)  (Craig 3.6)
                      [s * ca, c * ca, -sa, -sa * d],
                      [s * sa, c * sa, ca, ca * d],
                      [0, 0, 0, 1]])
    close(dh_model([row], 'standard').link_pose([q], 1), A_std, 1e-14)
    close(dh_model([row], 'modified').link_pose([q], 1), A_mod, 1e-14)
    # prismatic: q adds to d
    prow = dict(row, joint='prismatic')
    A_p = A_std.copy()
    c0, s0 = math.cos(th0), math.sin(th0)
    A_p[:3, :3] = [[c0, -s0 * ca, s0 * sa], [s0, c0 * ca, -c0 * sa], [0, sa, ca]]
    A_p[:3, 3] = [a * c0, a * s0, d + q]
    close(dh_model([prow], 'standard').link_pose([q], 1), A_p, 1e-14)


# --- Jacobians -----------------------------------------------------------------------------------

def test_jacobian_row_order_and_frame():
    """J is 6 × n, linear rows first, base-frame axes: [v; ω] = J q̇."""
    p2 = rd.load_model('planar_2r')
    l1, l2 = p2.dh.links[0].a, p2.dh.links[1].a
    q1, q2 = 0.4, 0.9
    s1, c1, s12, c12 = math.sin(q1), math.cos(q1), math.sin(q1 + q2), math.cos(q1 + q2)
    J_hand = np.array([[-l1 * s1 - l2 * s12, -l2 * s12],
                       [l1 * c1 + l2 * c12, l2 * c12],
                       [0, 0], [0, 0], [0, 0],
                       [1, 1]])
    close(p2.jacobian([q1, q2]), J_hand, 1e-14)
    close(p2.jacobian([q1, q2], 'link2'), J_hand, 1e-14)
    # the COM of link 1 (frame 1 distal: com [-l1/2, 0, 0]); column 2 is zero
    close(p2.jacobian([q1, q2], 1, [-l1 / 2, 0, 0]),
          [[-l1 / 2 * s1, 0], [l1 / 2 * c1, 0], [0, 0], [0, 0], [0, 0], [1, 0]], 1e-14)

    # a spatial arm: base-frame axes (not the link frame's), by finite differences
    ur5 = erd_models.load_ur5()
    rng = np.random.default_rng(3)
    q, qd = rng.uniform(-2, 2, 6), rng.uniform(-1, 1, 6)
    J = ur5.jacobian(q)
    h = 1e-6
    Tp, Tm = ur5.link_pose(q + h * qd), ur5.link_pose(q - h * qd)
    v = (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)
    W = (Tp[:3, :3] - Tm[:3, :3]) / (2 * h) @ ur5.link_pose(q)[:3, :3].T   # Ṙ Rᵀ = [ω]× (base)
    w = np.array([W[2, 1], W[0, 2], W[1, 0]])
    np.testing.assert_allclose(J[:3] @ qd, v, atol=1e-8)
    np.testing.assert_allclose(J[3:] @ qd, w, atol=1e-8)
    # the body-frame angular velocity is different here, so the frame is really the base's
    R = ur5.link_pose(q)[:3, :3]
    assert np.linalg.norm(R.T @ w - w) > 1e-3
    # angular rows of a revolute joint column are its axis in base axes (unit length)
    np.testing.assert_allclose(np.linalg.norm(J[3:], axis=0), 1.0, atol=1e-12)


# --- wrenches ------------------------------------------------------------------------------------

def test_wrench_sign():
    """W = [f; m] is what the tool exerts ON the environment; static_torques = Jᵀ W."""
    p2 = rd.load_model('planar_2r', gravity=[0.0, 0.0, 0.0])
    l1, l2 = p2.dh.links[0].a, p2.dh.links[1].a
    # arm straight up (along +y0): to push a wall on its right (+x0) with 10 N, both joints
    # must turn clockwise (negative about z0): τ = Jᵀ W = (−10 (l1 + l2), −10 l2)
    q = [math.pi / 2, 0.0]
    W = [10.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    close(p2.static_torques(q, W), [-10.0 * (l1 + l2), -10.0 * l2], 1e-12)
    # a pure moment about +z0 on the environment: both joints push with it
    close(p2.static_torques(q, [0, 0, 0, 0, 0, 2.0]), [2.0, 2.0], 1e-14)
    # in equilibrium the environment pushes back with −W: τ + Jᵀ(−W) = 0. Without the wall,
    # the same torque accelerates the tool towards +x0 from rest (zero gravity)
    rng = np.random.default_rng(5)
    for _ in range(5):
        q = rng.uniform(-2.5, 2.5, 2)
        if abs(math.sin(q[1])) < 0.1:
            continue
        tau = p2.static_torques(q, W)
        acc = p2.jacobian(q)[:3] @ p2.forward_dynamics(q, [0, 0], tau)
        assert acc[0] > 0.0
    # the moment is about the origin of the link frame given
    q = [0.3, 0.5]
    f = np.array([1.0, 2.0, 0.0])
    r = p2.link_pose(q, 2)[:3, 3] - p2.link_pose(q, 1)[:3, 3]   # frame-2 origin from frame-1 origin
    W2 = np.r_[f, 0, 0, 0]
    W1 = np.r_[f, np.cross(r, f)]     # the same force, moment now about frame 1's origin
    close(p2.static_torques(q, W1, 1), np.r_[p2.static_torques(q, W2, 2)[0], 0.0], 1e-12)


# --- COM and inertia frames --------------------------------------------------------------------

def test_com_and_inertia_frame():
    """`com` and `inertia` are in DH frame i (distal end of link i in the standard convention),
    the tensor about the COM: D = I_axis + m d² (parallel axis), computed by hand."""
    m, a, cx, cy, cz = 1.7, 0.6, -0.25, 0.08, 0.05
    I = inertia(0.011, 0.023, 0.019, 0.002, -0.001, 0.003)
    # α = 0: frame 1 axes are z0-aligned, the joint axis is z1: D = izz + m((a + cx)² + cy²)
    flat = dh_model([dict(a=a, alpha=0.0, mass=m, com=[cx, cy, cz], inertia=I)])
    for q in (0.0, 0.7, -2.1):
        close(flat.mass_matrix([q]), [[I['izz'] + m * ((a + cx) ** 2 + cy ** 2)]], 1e-13)
        # g = ∂P/∂q with the COM at Rz(q)(a + cx, cy, cz), gravity −9.81 y0
        close(flat.gravity_torque([q]), [m * G * ((a + cx) * math.cos(q) - cy * math.sin(q))], 1e-13)
    # α = π/2: the joint axis z0 is y1 in frame 1, so D = iyy + m((a + cx)² + cz²)
    tilted = dh_model([dict(a=a, alpha=math.pi / 2, mass=m, com=[cx, cy, cz], inertia=I)])
    for q in (0.0, 0.7, -2.1):
        close(tilted.mass_matrix([q]), [[I['iyy'] + m * ((a + cx) ** 2 + cz ** 2)]], 1e-13)
        close(tilted.textbook.mass_matrix([q]), [[I['iyy'] + m * ((a + cx) ** 2 + cz ** 2)]], 1e-13)
    # the link's kinetic energy about the pivot at q̇ = 1: ½ (I_axis + m d²)
    close(tilted.kinetic_energy([0.2], [1.0]), 0.5 * (I['iyy'] + m * ((a + cx) ** 2 + cz ** 2)), 1e-13)


def test_products_of_inertia_sign():
    """Products of inertia follow URDF: ixy = −∫xy dm (the tensor [[ixx, ixy, ...], ...]).

    A body of two point masses m/2 at ±(0, r, r) (plus an isotropic part k) has
    iyy = izz = m r² + k, iyz = −∫yz dm = −m r². Its line of masses lies on the axis
    u = (0, 1, 1)/√2, so the moment of inertia about u is uᵀ I u = (iyy + izz)/2 + iyz = k;
    with the opposite sign convention it would be 2 m r² + k.
    """
    m, r, k = 2.0, 0.1, 1e-3
    I = inertia(2 * m * r ** 2 + k, m * r ** 2 + k, m * r ** 2 + k, 0.0, 0.0, -m * r ** 2)
    # standard DH, one row with α = π/4: the joint axis z0 is (0, sin α, cos α) = u in frame 1
    body = dh_model([dict(a=0.0, alpha=math.pi / 4, mass=m, com=[0.0, 0.0, 0.0], inertia=I)])
    close(body.mass_matrix([0.3]), [[k]], 1e-13)
    close(body.textbook.mass_matrix([0.3]), [[k]], 1e-13)
    # URDF: ixy with the joint axis along (1, 1, 0)/√2 in the link frame, masses at ±(r, r, 0)
    # about the COM (0.5, 0, 0): D = k + (COM offset from the axis)² m,
    # the COM (0.5, 0, 0) is at distance 0.5/√2 from that axis
    ixy = -m * r ** 2
    s = 1 / math.sqrt(2)
    urdf = URDF_ONE_LINK.format(axis=f'{s} {s} 0', ixy=ixy).replace(
        'ixx="0.01" iyy="0.01" izz="0.01"',
        f'ixx="{m * r**2 + k}" iyy="{m * r**2 + k}" izz="{2 * m * r**2 + k}"').replace(
        '<mass value="1.0"/>', f'<mass value="{m}"/>')
    bar = rd.load_model(urdf)
    close(bar.mass_matrix([0.0]), [[k + m * (0.5 * s) ** 2]], 1e-12)
    close(bar.textbook.mass_matrix([0.0]), [[k + m * (0.5 * s) ** 2]], 1e-12)
