"""The model API's forms (issue 14): batches of (N, n) samples, inverse_dynamics(q) with zero
defaults, a scalar q for one joint, validated ``rows=``, the Jacobian frames and J̇, print(model),
and the batch machinery shared with the analysis."""
from __future__ import annotations

import erd_models
import numpy as np
import pinocchio as pin
import pytest

import robot_dynamics as rd
from robot_dynamics.analysis.dynamics import InverseDynamicsBatch

RNG = np.random.default_rng(14)


def friction_arm():
    """planar_2r with damping, Coulomb friction and armature: every term of τ in play."""
    raw = {'name': 'rough_2r', 'convention': 'standard', 'gravity': [0.0, -9.81, 0.0], 'links': [
        {'name': f'link{i}', 'joint': 'revolute', 'theta': 0.0, 'd': 0.0, 'a': 0.5, 'alpha': 0.0,
         'mass': 1.0 + i, 'com': [-0.25, 0.0, 0.0], 'inertia': {'ixx': 0.01, 'iyy': 0.02, 'izz': 0.02,
                                                                  'ixy': 0.0, 'ixz': 0.0, 'iyz': 0.0},
         'damping': 0.3, 'friction': 0.2, 'armature': 0.05} for i in (1, 2)]}
    return rd.load_model(raw)


def models():
    out = [rd.load_model('puma560'), rd.load_model('planar_2r'), friction_arm()]
    if erd_models.robots_dir() is not None:
        out.append(erd_models.load_panda())
    return out


MODELS = models()
IDS = [m.name for m in MODELS]


def states(m, N=5):
    lo = np.where(np.isfinite(m.limits.lower), m.limits.lower, -3.0)
    hi = np.where(np.isfinite(m.limits.upper), m.limits.upper, 3.0)
    return (RNG.uniform(lo, hi, (N, m.dof)), RNG.uniform(-1.5, 1.5, (N, m.dof)),
            RNG.uniform(-2.0, 2.0, (N, m.dof)))


# --- batches ---------------------------------------------------------------------------------

BATCHED = [
    ('inverse_dynamics', lambda m, q, qd, qdd: m.inverse_dynamics(q, qd, qdd)),
    ('inverse_dynamics(q)', lambda m, q, qd, qdd: m.inverse_dynamics(q)),
    ('gravity_torque', lambda m, q, qd, qdd: m.gravity_torque(q)),
    ('mass_matrix', lambda m, q, qd, qdd: m.mass_matrix(q)),
    ('nonlinear_effects', lambda m, q, qd, qdd: m.nonlinear_effects(q, qd)),
    ('coriolis_matrix', lambda m, q, qd, qdd: m.coriolis_matrix(q, qd)),
    ('coriolis_torque', lambda m, q, qd, qdd: m.coriolis_torque(q, qd)),
    ('joint_friction_torque', lambda m, q, qd, qdd: m.joint_friction_torque(qd)),
    ('forward_dynamics', lambda m, q, qd, qdd: m.forward_dynamics(q, qd, qdd)),
    ('jacobian', lambda m, q, qd, qdd: m.jacobian(q, link=1, point=[0.1, 0.0, 0.05])),
    ('jacobian local', lambda m, q, qd, qdd: m.jacobian(q, frame='local')),
    ('jacobian world', lambda m, q, qd, qdd: m.jacobian(q, frame='world')),
    ('jacobian_derivative', lambda m, q, qd, qdd: m.jacobian_derivative(q, qd, point=[0.0, 0.1, 0.0])),
    ('link_pose', lambda m, q, qd, qdd: m.link_pose(q)),
    ('point_position', lambda m, q, qd, qdd: m.point_position(q, 1, [0.1, 0.2, 0.3])),
    ('kinetic_energy', lambda m, q, qd, qdd: m.kinetic_energy(q, qd)),
    ('potential_energy', lambda m, q, qd, qdd: m.potential_energy(q)),
    ('total_energy', lambda m, q, qd, qdd: m.total_energy(q, qd)),
    ('singular_values', lambda m, q, qd, qdd: m.singular_values(q, rows='linear')),
    ('manipulability', lambda m, q, qd, qdd: m.manipulability(q)),
    ('static_torques', lambda m, q, qd, qdd: m.static_torques(q, [1.0, -2.0, 3.0, 0.1, 0.2, 0.3])),
]


@pytest.mark.parametrize('m', MODELS, ids=IDS)
@pytest.mark.parametrize('name, f', BATCHED, ids=[b[0] for b in BATCHED])
def test_a_batch_gives_the_stacked_one_sample_results(m, name, f):
    q, qd, qdd = states(m)
    batch = f(m, q, qd, qdd)
    one = [f(m, q[k], qd[k], qdd[k]) for k in range(len(q))]
    assert np.shape(batch) == (len(q), *np.shape(one[0])), name
    np.testing.assert_allclose(batch, np.array(one), rtol=1e-10, atol=1e-10, err_msg=name)


@pytest.mark.parametrize('m', MODELS, ids=IDS)
def test_forward_kinematics_of_a_batch_is_a_pose_stack_per_frame(m):
    q, _, _ = states(m, 4)
    fk = m.forward_kinematics(q)
    assert list(fk) == list(m.link_names) + [m.tool_frame]
    for k in range(len(q)):
        for frame, T in m.forward_kinematics(q[k]).items():
            np.testing.assert_allclose(fk[frame][k], T, atol=1e-12)


def test_batch_threads_change_nothing_but_speed_and_the_pool_follows_the_model():
    m = rd.load_model('puma560')
    q, qd, qdd = states(m, 3000)
    m.batch_threads = 1
    one = m.inverse_dynamics(q, qd, qdd)
    m.batch_threads = 2
    np.testing.assert_allclose(m.inverse_dynamics(q, qd, qdd), one, atol=1e-12)
    np.testing.assert_allclose(m.forward_dynamics(q, qd, one), qdd, atol=1e-8)
    # gravity changed after the pool was built: the batch follows (the pool is rebuilt); 12
    # samples: two calls of the stacked gravity model (5 copies of the 6-joint arm) + 2 alone
    before = m.gravity_torque(q[:12])
    m.gravity = [0.0, 0.0, -2 * 9.81]
    np.testing.assert_allclose(m.gravity_torque(q[:12]), 2 * before, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(m.gravity_torque(q[:12]), [m.gravity_torque(x) for x in q[:12]], atol=1e-12)
    m.model.inertias[6] = pin.Inertia(2.0, np.array([0.0, 0.0, 0.1]), np.eye(3) * 0.01)  # an edit
    np.testing.assert_allclose(m.gravity_torque(q[:12]), [m.gravity_torque(x) for x in q[:12]], atol=1e-12)


def test_the_python_loop_fallback_gives_the_same_batch_and_copies_keep_the_threads():
    from robot_dynamics.model.batch import DynamicsPool

    m = friction_arm()
    q, qd, qdd = states(m, 7)
    pool, loop = DynamicsPool(m.model), DynamicsPool(m.model)
    loop.batch = False                 # as with a Pinocchio without rneaInParallel / abaInParallel
    np.testing.assert_allclose(loop.rnea(q, qd, qdd), pool.rnea(q, qd, qdd), atol=1e-12)
    np.testing.assert_allclose(loop.gravity(q), pool.gravity(q), atol=1e-12)
    np.testing.assert_allclose(loop.aba(q, qd, qdd), pool.aba(q, qd, qdd), atol=1e-10)
    m.batch_threads = 1
    assert m.copy().batch_threads == 1 and m.scaled(1.1).batch_threads == 1
    with pytest.raises(ValueError, match='threads must be an integer >= 1'):
        DynamicsPool(m.model, 0)


def test_an_empty_batch_gives_empty_results():
    m = rd.load_model('planar_2r')
    z = np.zeros((0, 2))
    assert m.inverse_dynamics(z, z, z).shape == (0, 2)
    assert m.gravity_torque(z).shape == (0, 2)
    assert m.mass_matrix(z).shape == (0, 2, 2)


@pytest.mark.parametrize('call, pattern', [
    (lambda m, q: m.inverse_dynamics(q, q[:2], q), r'^qd: expected shape \(2,\) for one sample or \(3, 2\)'),
    (lambda m, q: m.inverse_dynamics(q, q[0], q), r'^qd: expected shape \(2,\) for one sample or \(3, 2\)'),
    (lambda m, q: m.forward_dynamics(q, q, q[:, :1]), r'^tau: expected shape .*got shape \(3, 1\)'),
    (lambda m, q: m.gravity_torque(np.where(np.eye(3, 2, -1) > 0, np.nan, q)),
     r'^q: non-finite value at sample 1, joint joint1'),
    (lambda m, q: m.mass_matrix(np.zeros((3, 2, 1))), r'^q: expected shape \(2,\)'),
])
def test_a_bad_batch_is_refused_naming_the_input_and_the_sample(call, pattern):
    m = rd.load_model('planar_2r')
    q = RNG.uniform(-1, 1, (3, 2))
    with pytest.raises(ValueError, match=pattern):
        call(m, q)


def test_the_analysis_batch_is_the_model_layers_pool():
    m = rd.load_model('puma560')
    q, qd, qdd = states(m, 50)
    rigid, friction = InverseDynamicsBatch(m)(q, qd, qdd)
    np.testing.assert_allclose(rigid + friction, m.inverse_dynamics(q, qd, qdd), atol=1e-12)
    from robot_dynamics.model.batch import DynamicsPool
    assert isinstance(InverseDynamicsBatch(m).pool, DynamicsPool)


# --- defaults and forms ----------------------------------------------------------------------

@pytest.mark.parametrize('m', MODELS, ids=IDS)
def test_inverse_dynamics_defaults_to_rest(m):
    q, qd, _ = states(m, 1)
    q, qd = q[0], qd[0]
    zero = np.zeros(m.dof)
    np.testing.assert_allclose(m.inverse_dynamics(q), m.gravity_torque(q), atol=1e-12)
    np.testing.assert_allclose(m.inverse_dynamics(q), m.inverse_dynamics(q, zero, zero), atol=1e-12)
    np.testing.assert_allclose(m.inverse_dynamics(q, qd), m.inverse_dynamics(q, qd, zero), atol=1e-12)
    np.testing.assert_allclose(m.inverse_dynamics(q, qdd=qd), m.inverse_dynamics(q, zero, qd), atol=1e-12)


def test_a_one_joint_model_takes_a_scalar():
    m = rd.load_model('single_link')
    assert m.dof == 1
    np.testing.assert_allclose(m.inverse_dynamics(0.3, 0.5, 1.0), m.inverse_dynamics([0.3], [0.5], [1.0]))
    np.testing.assert_allclose(m.gravity_torque(0.3), m.gravity_torque(np.array([0.3])))
    assert m.mass_matrix(0.3).shape == (1, 1)
    assert m.jacobian(0.3).shape == (6, 1)
    assert m.kinetic_energy(0.3, 2.0) == pytest.approx(0.5 * 4.0 * m.mass_matrix(0.3)[0, 0])
    with pytest.raises(ValueError, match=r'q: expected shape \(2,\)'):
        rd.load_model('planar_2r').gravity_torque(0.3)


@pytest.mark.parametrize('rows, expect', [('linear', [0, 1, 2]), ('angular', [3, 4, 5]),
                                          ('all', list(range(6))), ([0, 2, 4], [0, 2, 4]),
                                          ((5,), [5])])
def test_rows_by_name_or_index(rows, expect):
    m = rd.load_model('puma560')
    q = np.array([0.1, 0.7, -0.4, 0.3, 0.9, -0.2])
    sv = np.linalg.svd(m.jacobian(q)[expect], compute_uv=False)
    np.testing.assert_allclose(m.singular_values(q, rows=rows), sv, atol=1e-12)
    assert m.manipulability(q, rows=rows) == pytest.approx(float(np.prod(sv)), abs=1e-12)
    assert m.is_singular(q, rows=rows) == bool(sv[min(len(expect), 6) - 1] < 1e-6)


@pytest.mark.parametrize('rows', ['lin', 'x', [6], [-1], [], [0, 0], [0.5], {'linear': 1}, 3])
@pytest.mark.parametrize('method', ['singular_values', 'manipulability', 'is_singular'])
def test_bad_rows_are_refused_with_a_value_error(method, rows):
    m = rd.load_model('puma560')
    with pytest.raises(ValueError, match=r"^rows: expected .*'linear'"):
        getattr(m, method)(np.zeros(6), rows=rows)


@pytest.mark.parametrize('wrench', [{'fx': 1.0}, 'force', [1.0, 2.0], [[1.0] * 6] * 2, [np.nan] * 6])
def test_a_bad_wrench_is_refused_with_a_value_error(wrench):
    m = rd.load_model('puma560')
    with pytest.raises(ValueError, match=r'^wrench: expected'):
        m.static_torques(np.zeros(6), wrench)


# --- Jacobian frames and J̇ (doc/conventions.md, "Jacobians") ---------------------------------

@pytest.mark.parametrize('m', MODELS, ids=IDS)
def test_jacobian_frames_are_pinocchios(m):
    q, _, _ = states(m, 1)
    q = q[0]
    fid = m.frame_id(None)
    for frame, rf in (('world', pin.WORLD), ('local', pin.LOCAL),
                      ('local_world_aligned', pin.LOCAL_WORLD_ALIGNED)):
        ref = pin.computeFrameJacobian(m.model, m.data, q, fid, rf)
        np.testing.assert_allclose(m.jacobian(q, frame=frame), ref, atol=1e-12, err_msg=frame)
    np.testing.assert_array_equal(m.jacobian(q), m.jacobian(q, frame='local_world_aligned'))


@pytest.mark.parametrize('m', MODELS, ids=IDS)
def test_the_point_velocity_is_the_derivative_of_its_position(m):
    """'local_world_aligned' and 'local' with a point: v = d/dt of the point's base position, in
    base axes and in link axes; ω the same in both frames up to the rotation."""
    q, qd, _ = states(m, 1)
    q, qd = q[0], qd[0]
    p, h = np.array([0.05, -0.1, 0.2]), 1e-6
    dp = (m.point_position(q + h * qd, None, p) - m.point_position(q - h * qd, None, p)) / (2 * h)
    R = m.link_pose(q)[:3, :3]
    np.testing.assert_allclose(m.jacobian(q, point=p)[:3] @ qd, dp, atol=1e-7)
    np.testing.assert_allclose(m.jacobian(q, point=p, frame='local')[:3] @ qd, R.T @ dp, atol=1e-7)
    np.testing.assert_allclose(m.jacobian(q, point=p, frame='local')[3:], R.T @ m.jacobian(q)[3:], atol=1e-12)


@pytest.mark.parametrize('m', MODELS, ids=IDS)
@pytest.mark.parametrize('frame, point', [('local_world_aligned', None),
                                          ('local_world_aligned', [0.1, 0.0, -0.2]),
                                          ('local', None), ('local', [0.0, 0.3, 0.1]),
                                          ('world', None)])
def test_jacobian_derivative_is_the_time_derivative_of_the_jacobian(m, frame, point):
    q, qd, _ = states(m, 1)
    q, qd = q[0], qd[0]
    h = 1e-6
    for link in (None, 1):
        fd = (m.jacobian(q + h * qd, link, point, frame)
              - m.jacobian(q - h * qd, link, point, frame)) / (2 * h)
        np.testing.assert_allclose(m.jacobian_derivative(q, qd, link, point, frame), fd, atol=1e-6)


def test_bad_frames_are_refused():
    m = rd.load_model('planar_2r')
    with pytest.raises(ValueError, match=r"^frame: expected one of 'local_world_aligned', 'local', 'world'"):
        m.jacobian([0.1, 0.2], frame='base')
    with pytest.raises(ValueError, match=r"^point: frame='world' is the spatial velocity"):
        m.jacobian([0.1, 0.2], point=[0.1, 0.0, 0.0], frame='world')
    with pytest.raises(ValueError, match=r'^point: expected 3 finite'):
        m.jacobian_derivative([0.1, 0.2], [0.0, 1.0], point={'x': 1})


# --- print(model) ----------------------------------------------------------------------------

def test_print_shows_joints_limits_masses_and_the_tool_frame():
    m = rd.load_model('ur5e')
    text = str(m)
    lines = text.splitlines()
    assert f"tool frame '{m.tool_frame}'" in lines[0] and '6 joints' in lines[0]
    assert len(lines) == 1 + 1 + m.dof + 1
    for i, name in enumerate(m.joint_names):
        row = lines[2 + i].split()
        assert row[1] == name and row[2] == 'revolute'
        assert float(row[3]) == pytest.approx(m.limits.lower[i], rel=1e-3)
        assert float(row[6]) == pytest.approx(m.limits.effort[i], rel=1e-3)
        assert float(row[8]) == pytest.approx(m.model.inertias[i + 1].mass, rel=1e-3)
    assert repr(m).startswith("RobotModel('ur5e'")
