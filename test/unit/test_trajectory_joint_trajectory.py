"""The JointTrajectory sampler (robot_dynamics.trajectory.joint_trajectory), JTC's splines."""
import numpy as np
import pytest

from robot_dynamics.trajectory.joint_trajectory import (
    CUBIC,
    LINEAR,
    QUINTIC,
    TrajectoryRejected,
    check_trajectory,
)

J = ('a', 'b')
S = 1_000_000_000
RNG = np.random.default_rng(7)


def _traj(points, names=J, start=5 * S):
    return check_trajectory(J, names, points, start)


def _numdiff(tr, t_ns, h=1000):
    """Central differences of q and q̇ (independent of the analytic derivatives)."""
    qp, vp, _ = tr.sample(t_ns + h)
    qm, vm, _ = tr.sample(t_ns - h)
    return (qp - qm) / (2e-9 * h), (vp - vm) / (2e-9 * h)


def test_linear_cubic_quintic_against_closed_forms_at_random_times():
    # positions only: linear between points 0 and 1
    p0, p1 = RNG.normal(size=2), RNG.normal(size=2)
    tr = _traj([(p0, [], [], 1 * S), (p1, [], [], 3 * S)])
    tr.begin(5 * S, p0, [0, 0])
    assert tr.kind(0) == LINEAR
    for s in RNG.uniform(1.0, 3.0, 5):
        q, qd, qdd = tr.sample(5 * S + int(s * S))
        np.testing.assert_allclose(q, p0 + (p1 - p0) * (s - 1) / 2, atol=1e-12)
        np.testing.assert_allclose(qd, (p1 - p0) / 2, atol=1e-12)
        assert not qdd.any()
    # the cubic q = c0 + c1 t + c2 t^2 + c3 t^3 through its own values and slopes at t = 1, 3
    c = RNG.normal(size=(4, 2))
    f = lambda t: c[0] + c[1] * t + c[2] * t ** 2 + c[3] * t ** 3          # noqa: E731
    fd = lambda t: c[1] + 2 * c[2] * t + 3 * c[3] * t ** 2                # noqa: E731
    tr = _traj([(f(1), fd(1), [], 1 * S), (f(3), fd(3), [], 3 * S)])
    tr.begin(5 * S, f(0), fd(0))
    assert tr.kind(0) == CUBIC
    for s in RNG.uniform(1.0, 3.0, 5):
        q, qd, qdd = tr.sample(5 * S + int(round(s * 1e9)))
        s = int(round(s * 1e9)) * 1e-9
        np.testing.assert_allclose(q, f(s), atol=1e-9)
        np.testing.assert_allclose(qd, fd(s), atol=1e-9)
        np.testing.assert_allclose(qdd, 2 * c[2] + 6 * c[3] * s, atol=1e-9)
    # a quintic polynomial is reproduced exactly from its values, slopes and curvatures at the knots
    c = RNG.normal(size=(6, 2))
    pw = lambda t, d: sum(c[k] * np.prod(range(k - d + 1, k + 1)) * t ** (k - d)   # noqa: E731
                          for k in range(d, 6))
    tr = _traj([(pw(1, 0), pw(1, 1), pw(1, 2), 1 * S), (pw(3, 0), pw(3, 1), pw(3, 2), 3 * S)])
    tr.begin(5 * S, pw(0, 0), pw(0, 1))
    assert tr.kind(0) == QUINTIC
    for s in RNG.uniform(1.0, 3.0, 5):
        t = int(round(s * 1e9))
        q, qd, qdd = tr.sample(5 * S + t)
        for d, got in enumerate((q, qd, qdd)):
            np.testing.assert_allclose(got, pw(t * 1e-9, d), atol=1e-8)


def test_continuity_at_the_knots_and_analytic_derivatives():
    m = 4
    pts = [(RNG.normal(size=2), RNG.normal(size=2), RNG.normal(size=2), (k + 1) * S // 2) for k in range(m)]
    for fields in (1, 2, 3):
        tr = _traj([(p, v if fields > 1 else [], a if fields > 2 else [], t) for p, v, a, t in pts])
        tr.begin(5 * S, [0.1, 0.2], [0.3, -0.1])
        for k in range(m - 1):
            knot = 5 * S + pts[k][3]
            before, after = tr.sample(knot - 1), tr.sample(knot + 1)
            np.testing.assert_allclose(before[0], after[0], atol=1e-7)
            np.testing.assert_allclose(after[0], pts[k][0], atol=1e-7)
            if fields > 1:
                np.testing.assert_allclose(before[1], after[1], atol=1e-6)
                np.testing.assert_allclose(after[1], pts[k][1], atol=1e-6)
            if fields > 2:
                np.testing.assert_allclose(before[2], after[2], atol=1e-5)
                np.testing.assert_allclose(after[2], pts[k][2], atol=1e-5)
        mid = 5 * S + 3 * S // 4 + 12345           # inside segment 0 -> 1
        dq, dv = _numdiff(tr, mid)
        _, qd, qdd = tr.sample(mid)
        np.testing.assert_allclose(qd, dq, atol=1e-5)
        np.testing.assert_allclose(qdd, dv, atol=1e-4)


def test_first_segment_from_the_start_state_and_the_hold_after_the_end():
    p = np.array([1.0, -1.0])
    tr = _traj([(p, [0, 0], [0, 0], 2 * S)])
    q0, v0 = np.array([0.5, 0.0]), np.array([0.2, 0.1])
    tr.begin(5 * S, q0, v0)                       # at the start time
    q, qd, qdd = tr.sample(5 * S)
    np.testing.assert_allclose(q, q0)
    np.testing.assert_allclose(qd, v0)            # the measured velocity: no jump in q̇_d
    np.testing.assert_allclose(qdd, 0.0, atol=1e-12)
    np.testing.assert_allclose(tr.sample(7 * S - 1)[0], p, atol=1e-8)
    for t in (7 * S, 9 * S):                      # after the last point: its position, at rest
        q, qd, qdd = tr.sample(t)
        np.testing.assert_array_equal(q, p)
        assert not qd.any() and not qdd.any()
    # started late (1 s after a start time whose first point is at 0.5 s): no first segment,
    # the segments of the points go on as timed
    tr = _traj([(p, [], [], S // 2), (2 * p, [], [], 2 * S)])
    tr.begin(6 * S, q0, v0)
    np.testing.assert_allclose(tr.sample(6 * S)[0], p + p * (0.5 / 1.5), atol=1e-12)
    np.testing.assert_allclose(tr.sample(7 * S)[0], 2 * p)


def test_joints_matched_by_name_in_any_order():
    tr = check_trajectory(J, ['b', 'a'], [([2.0, 1.0], [], [], S)], 0)
    tr.begin(0, [0, 0], [0, 0])
    np.testing.assert_allclose(tr.sample(S)[0], [1.0, 2.0])


@pytest.mark.parametrize('names, points, cause, words', [
    (['a', 'c'], [([0, 0], [], [], S)], 'unknown_joint', "'c'"),
    (['a'], [([0], [], [], S)], 'missing_joint', "'b'"),
    (['a', 'a'], [([0, 0], [], [], S)], 'duplicate_joint', "'a'"),
    (J, [([0], [], [], S)], 'wrong_length', 'points[0].positions'),
    (J, [([0, 0], [1], [], S)], 'wrong_length', 'points[0].velocities'),
    (J, [([0, 0], [], [], S), ([0, float('nan')], [], [], 2 * S)], 'non_finite', 'points[1]'),
    (J, [([0, 0], [], [float('inf'), 0], S)], 'non_finite', 'points[0]'),
    # found by the topic fuzz: finite but absurd values made every command non-finite
    (J, [([1e308, 0], [], [], S)], 'out_of_range', 'position[a]=1e+308 (bounds: |position| <= 1e+06'),
    (J, [([0, 0], [0, 1e6 * 1.5], [], S)], 'out_of_range', 'velocity[b]=1.5e+06'),
    (J, [([0, 0], [0, 0], [1e300, 0], 1)], 'out_of_range', 'acceleration[a]=1e+300'),
    (J, [([0, 0], [], [], S), ([1, 1], [], [], S)], 'time_not_increasing', 'points[1]'),
    (J, [([0, 0], [], [], -1)], 'time_not_increasing', 'negative'),
])
def test_refused_with_a_cause_and_a_reason(names, points, cause, words):
    with pytest.raises(TrajectoryRejected) as err:
        check_trajectory(J, names, points, 0)
    assert err.value.cause == cause
    assert words in str(err.value)


def test_empty_trajectory_means_stop():
    assert check_trajectory(J, [], [], 0).empty
    assert check_trajectory(J, ['c', 'c'], [], 0).empty       # whatever its joint_names


def test_values_at_the_bounds_are_in_range():
    tr = check_trajectory(J, J, [([1e6, -1e6], [1e6, -1e6], [1e9, -1e9], 1)], 0)
    tr.begin(0, [0, 0], [0, 0])
    assert all(np.isfinite(x).all() for x in tr.sample(1))


# --- in the controller core: replacement, hold, which input is in force ---------------------------

def _core():
    import robot_dynamics as rd
    from robot_dynamics.control.controller import TorqueControllerCore
    return TorqueControllerCore(rd.load_model('planar_2r'), control_law='computed_torque',
                                reference_acceleration='zero')


def test_core_replacement_refusal_and_the_last_input_in_force():
    from robot_dynamics.control.joint_map import InputRejected
    core = _core()
    names = list(core.joints)
    zero = [0.0, 0.0]
    core.on_state(names, zero, zero, [], 1 * S, 1 * S)
    core.on_trajectory(names, [([1.0, 1.0], [0, 0], [0, 0], S)], 0, 1 * S)      # starts at the next state
    assert core.reference_source == 'hold'
    core.on_state(names, zero, zero, [], 1 * S, 1 * S)
    out = core.on_state(names, zero, zero, [], 1 * S + S // 2, 1 * S + S // 2)
    assert core.reference_source == 'joint_trajectory'
    np.testing.assert_allclose(out.q_d, [0.5, 0.5], atol=1e-12)                 # quintic midpoint
    assert out.qdd_d.shape == (2,)
    # a trajectory starting at 3 s: the current one goes on until then
    core.on_trajectory(names, [([-1.0, 0.0], [], [], S)], 3 * S, 1 * S + S // 2)
    np.testing.assert_allclose(core.on_state(names, zero, zero, [], 2 * S, 2 * S).q_d, [1.0, 1.0])
    np.testing.assert_allclose(core.on_state(names, zero, zero, [], 3 * S, 3 * S).q_d, zero, atol=1e-12)
    np.testing.assert_allclose(core.on_state(names, zero, zero, [], 3 * S + S // 2, 3 * S + S // 2).q_d,
                               [-0.5, 0.0], atol=1e-12)
    # refused: counted, the motion goes on unchanged
    with pytest.raises(InputRejected):
        core.on_trajectory(names[:1], [([0.3], [], [], S)], 0, 3 * S + S // 2)
    assert core.counters['joint_trajectory.rejected.missing_joint'] == 1
    t = 3 * S + 3 * S // 4
    np.testing.assert_allclose(core.on_state(names, zero, zero, [], t, t).q_d, [-0.75, 0.0], atol=1e-12)
    # a setpoint after it: the setpoint is in force
    core.on_setpoint(names, [0.2, 0.2], [], [], 0, 4 * S)
    np.testing.assert_allclose(core.on_state(names, zero, zero, [], 4 * S, 4 * S).q_d, [0.2, 0.2])
    assert core.reference_source == 'setpoint'
    # an empty trajectory stops: holds the measured position
    core.on_trajectory(names, [], 0, 4 * S)
    out = core.on_state(names, [0.1, 0.1], zero, [], 5 * S, 5 * S)
    assert core.reference_source == 'hold'
    np.testing.assert_allclose(out.q_d, zero)          # the position measured at the stop


def test_the_accept_line_says_when_a_trajectory_starts_and_how_late_it_came():
    core = _core()
    names = list(core.joints)
    core.on_state(names, [0.0, 0.0], [0.0, 0.0], [], 1 * S, 1 * S)
    point = [([1.0, 1.0], [0, 0], [0, 0], S)]
    assert core.on_trajectory(names, point, 0, 1 * S).endswith('accepted, starting now')
    assert core.on_trajectory(names, point, 3 * S, S + S // 2).endswith('accepted, starting in 1.5 s')
    late = core.on_trajectory(names, point, S, S + S // 4)      # received 0.25 s after its stamp
    assert late.endswith('accepted, starting now, 0.25 s after its stamp (late: the points before are skipped)')


def test_a_point_outside_the_joint_limits_refuses_the_trajectory_at_either_limit():
    lower, upper = np.array([-1.0, -2.0]), np.array([1.0, 2.0])
    ok = [([1.0, -2.0], [], [], S)]                       # on the limits: inside
    assert not check_trajectory(J, J, ok, 0, lower, upper).empty
    for pos, words in (([0.0, 2.5], 'b = 2.5 is above its upper limit 2'),
                       ([-1.25, 0.0], 'a = -1.25 is below its lower limit -1')):
        with pytest.raises(TrajectoryRejected) as info:
            check_trajectory(J, ['b', 'a'], [([0.0, 0.0], [], [], S), (pos[::-1], [], [], 2 * S)], 0, lower, upper)
        assert info.value.cause == 'outside_limits'
        assert str(info.value).startswith(f'points[1].positions: {words}'), str(info.value)
    inf = np.array([np.inf, np.inf])                       # continuous joints: no limit
    assert not check_trajectory(J, J, [([1e5, -1e5], [], [], S)], 0, -inf, inf).empty


def test_in_the_core_an_overshooting_spline_is_clamped_and_counted_and_a_point_beyond_refused():
    from robot_dynamics.control.joint_map import InputRejected
    core = _core()
    names = list(core.joints)
    upper = core.upper[1]                                  # planar_2r joint2: 2.8 rad
    zero = [0.0, 0.0]
    core.on_state(names, zero, zero, [], 1 * S, 1 * S)
    with pytest.raises(InputRejected) as info:
        core.on_trajectory(names, [([0.0, upper + 0.1], [], [], S)], 0, 1 * S)
    assert info.value.cause == 'outside_limits' and core.counters['joint_trajectory.rejected.outside_limits'] == 1
    # cubic: to the limit with a fast velocity there, then back: the spline overshoots the limit
    core.on_trajectory(names, [([0.0, upper], [0.0, 3.0], [], S), ([0.0, 0.0], [0.0, 0.0], [], 2 * S)], 0, 1 * S)
    qs = []
    for k in range(1, 200):
        t = 1 * S + k * S // 100
        out = core.on_state(names, zero, zero, [], t, t)
        qs.append(out.q_d[1])
        assert out.q_d[1] <= upper and np.isfinite(out.effort).all()
    assert max(qs) == upper and core.counters['joint_trajectory.clamped'] > 0
