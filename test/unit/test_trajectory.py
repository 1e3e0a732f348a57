"""The trajectory core: LSPB (trapezoidal) and quintic moves, sine, step, hold; limit checks."""
import math

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from robot_dynamics import load_model
from robot_dynamics.trajectory import (
    JointBounds,
    TrajectoryError,
    build_trajectory,
    load_trajectory,
    spec_from_parameters,
)

J3 = ['a', 'b', 'c']


def dense(traj, step=1e-3):
    t = np.arange(0.0, traj.duration + step, step)
    return (t, *traj.sample_many(t))


# --- the normalised profiles, against hand-computed values ------------------------------------

def test_lspb_fastest_hand_values():
    # Δq = 2 rad, V = 1 rad/s, A = 2 rad/s^2: t_b = V/A = 0.5 s, T = Δq/V + V/A = 2.5 s
    traj = build_trajectory({'joints': ['j'], 'start': [0.0], 'max_velocity': 1.0,
                             'max_acceleration': 2.0, 'segments': [{'type': 'trapezoid', 'to': [2.0]}]})
    assert traj.duration == pytest.approx(2.5)
    move = traj.segments[0]
    assert move.profile.blend_time == pytest.approx(0.5)
    q, qd, qdd = traj.sample(0.25)                                    # in the first blend: A t^2 / 2
    assert q[0] == pytest.approx(0.5 * 2.0 * 0.25 ** 2) and qd[0] == pytest.approx(0.5) and qdd[0] == pytest.approx(2.0)
    q, qd, qdd = traj.sample(1.25)                                    # cruise, half way
    assert q[0] == pytest.approx(1.0) and qd[0] == pytest.approx(1.0) and qdd[0] == 0.0
    q, qd, qdd = traj.sample(2.4)                                     # last blend: qf - A (T-t)^2 / 2
    assert q[0] == pytest.approx(2.0 - 0.5 * 2.0 * 0.1 ** 2) and qd[0] == pytest.approx(0.2)
    assert qdd[0] == pytest.approx(-2.0)


def test_lspb_triangular_when_the_cruise_speed_is_never_reached():
    # Δq = 0.5, V = 2, A = 2: V^2/A = 2 > Δq, so the peak is sqrt(A Δq) = 1 at T/2, T = 2 sqrt(Δq/A) = 1
    traj = build_trajectory({'joints': ['j'], 'start': [0.0], 'max_velocity': 2.0, 'max_acceleration': 2.0,
                             'segments': [{'type': 'trapezoid', 'to': [0.5]}]})
    assert traj.duration == pytest.approx(1.0)
    t, q, qd, qdd = dense(traj, 1e-4)
    assert np.max(np.abs(qd)) == pytest.approx(1.0, rel=1e-3)
    assert np.max(np.abs(qd)) <= 1.0 + 1e-12


def test_lspb_with_a_stated_time_uses_blends_of_a_third():
    # T = 3 s, Δq = 1.5: default blend T/3 gives V = Δq / (T (1 - 1/3)) = 0.75 rad/s
    traj = build_trajectory({'joints': ['j'], 'start': [0.0],
                             'segments': [{'type': 'trapezoid', 'to': [1.5], 'duration': 3.0}]})
    assert traj.duration == pytest.approx(3.0)
    assert traj.sample(1.5)[1][0] == pytest.approx(0.75)
    assert traj.segments[0].profile.blend_time == pytest.approx(1.0)


def test_lspb_with_a_stated_time_and_a_tight_acceleration_limit():
    # Δq = 1, T = 3, A = 0.45: blends of T/3 would need 0.5 rad/s^2, so a = A and V is the
    # smaller root of V^2 - A T V + A Δq = 0: V = (1.35 - sqrt(1.35^2 - 1.8)) / 2 = 0.6 rad/s
    traj = build_trajectory({'joints': ['j'], 'start': [0.0], 'max_acceleration': 0.45,
                             'segments': [{'type': 'trapezoid', 'to': [1.0], 'duration': 3.0}]})
    v_expected = 0.6
    t, q, qd, qdd = dense(traj, 1e-4)
    assert np.max(qd) == pytest.approx(v_expected, rel=1e-6)
    assert np.max(np.abs(qdd)) == pytest.approx(0.45)
    assert q[-1, 0] == 1.0


def test_quintic_hand_values():
    # Δq = 1, T = 2: s(1/2) = 1/2, peak velocity 15/8 Δq/T at T/2, peak |acc| 10/sqrt(3) Δq/T^2
    traj = build_trajectory({'joints': ['j'], 'start': [0.0],
                             'segments': [{'type': 'quintic', 'to': [1.0], 'duration': 2.0}]})
    q, qd, qdd = traj.sample(1.0)
    assert q[0] == pytest.approx(0.5) and qd[0] == pytest.approx(15 / 16) and qdd[0] == pytest.approx(0.0, abs=1e-12)
    t, q, qd, qdd = dense(traj, 1e-4)
    assert np.max(np.abs(qdd)) == pytest.approx(10 / math.sqrt(3) / 4, rel=1e-6)


def test_quintic_zero_velocity_and_acceleration_at_both_ends():
    traj = build_trajectory({'joints': J3, 'start': [0.1, -0.2, 0.3],
                             'segments': [{'type': 'quintic', 'to': [0.9, 0.4, -1.2], 'duration': 1.7},
                                          {'type': 'quintic', 'to': [0.0, 0.0, 0.0], 'duration': 0.8}]})
    for i, seg in enumerate(traj.segments):
        for t_local in (0.0, seg.duration):
            q, qd, qdd = seg.sample(t_local)
            np.testing.assert_allclose(qd, 0.0, atol=1e-14)
            np.testing.assert_allclose(qdd, 0.0, atol=1e-14)
        np.testing.assert_allclose(seg.sample(0.0)[0], seg.start, atol=1e-15)
        np.testing.assert_array_equal(seg.sample(seg.duration)[0], seg.target)
    # and through the trajectory's own sampling, just inside and at each boundary
    for t_b in traj.start_times.tolist() + [traj.duration]:
        for t in (t_b - 1e-9, t_b):
            _, qd, qdd = traj.sample(max(t, 0.0))
            np.testing.assert_allclose(qd, 0.0, atol=1e-6)
            np.testing.assert_allclose(qdd, 0.0, atol=1e-6)


# --- properties over random moves -------------------------------------------------------------

finite = st.floats(min_value=-2.5, max_value=2.5, allow_nan=False)
limit = st.floats(min_value=0.1, max_value=5.0, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(q0=st.lists(finite, min_size=3, max_size=3), q1=st.lists(finite, min_size=3, max_size=3),
       vmax=st.lists(limit, min_size=3, max_size=3), amax=st.lists(limit, min_size=3, max_size=3),
       stretch=st.one_of(st.none(), st.floats(min_value=1.0, max_value=3.0)),
       kind=st.sampled_from(['trapezoid', 'quintic']))
def test_moves_respect_their_limits_and_all_joints_arrive_together(q0, q1, vmax, amax, stretch, kind):
    q0, q1 = np.array(q0), np.array(q1)
    if np.max(np.abs(q1 - q0)) < 1e-3:
        q1 = q1 + 0.5
    spec = {'joints': J3, 'start': q0.tolist(), 'max_velocity': vmax, 'max_acceleration': amax,
            'segments': [{'type': kind, 'to': q1.tolist()}]}
    fastest = build_trajectory(spec).duration
    if stretch is not None:   # a stated time, at or beyond the fastest
        spec['segments'][0]['duration'] = fastest * stretch
    traj = build_trajectory(spec)
    T = traj.duration
    assert T >= fastest * (1 - 1e-9)
    t, q, qd, qdd = dense(traj, T / 2000)
    # velocity and acceleration never exceed the limits, joint by joint
    assert np.all(np.abs(qd) <= np.array(vmax) * (1 + 1e-9))
    assert np.all(np.abs(qdd) <= np.array(amax) * (1 + 1e-9))
    # the fastest move is limited by something: one joint reaches its velocity or acceleration bound
    if stretch is None:
        v_share = np.max(np.abs(qd), axis=0) / vmax
        a_share = np.max(np.abs(qdd), axis=0) / amax
        assert max(v_share.max(), a_share.max()) == pytest.approx(1.0, rel=2e-2)
    # all joints arrive together: every joint's progress s_i = (q_i - q0_i)/Δq_i is the same s(t),
    # still short of 1 before T and exactly 1 at T
    delta = q1 - q0
    moving = np.abs(delta) > 1e-9
    progress = (q[:, moving] - q0[moving]) / delta[moving]
    np.testing.assert_allclose(progress, progress[:, :1] * np.ones((1, moving.sum())), atol=1e-9)
    before = t < T * (1 - 1e-3)
    assert np.all(progress[before] < 1.0)
    np.testing.assert_array_equal(traj.sample(T)[0], q1)
    np.testing.assert_allclose(traj.sample(T)[1], 0.0)


def test_each_waypoint_is_reached_at_its_stated_time():
    spec = {'joints': J3, 'start': [0.0, 0.0, 0.0], 'max_velocity': 2.0, 'max_acceleration': 4.0,
            'segments': [{'type': 'trapezoid', 'to': [1.0, -0.5, 0.2], 'time': 1.5, 'name': 'one'},
                         {'type': 'quintic', 'to': [0.2, 0.4, -0.6], 'time': 3.0, 'name': 'two'},
                         {'type': 'hold', 'duration': 0.5},
                         {'type': 'trapezoid', 'to': [-0.5, 0.0, 0.0], 'duration': 2.0, 'name': 'three'},
                         {'type': 'trapezoid', 'to': [0.0, 0.0, 0.0], 'name': 'fastest'}]}
    traj = build_trajectory(spec)
    stated = {'one': 1.5, 'two': 3.0, 'three': 5.5}
    names = {w.name: w for w in traj.waypoints}
    for name, t_stated in stated.items():
        wp = names[name]
        assert wp.time == pytest.approx(t_stated, abs=1e-12)
        q, qd, _ = traj.sample(t_stated)
        np.testing.assert_allclose(q, wp.position, atol=1e-12)
        np.testing.assert_allclose(qd, 0.0, atol=1e-12)
        # and not before: just ahead of the stated time the arm is still moving towards it
        q_before, qd_before, _ = traj.sample(t_stated - 1e-3)
        assert np.max(np.abs(qd_before)) > 0.0
    np.testing.assert_array_equal(traj.sample(traj.duration)[0], [0.0, 0.0, 0.0])


def test_derivatives_are_consistent_with_positions():
    spec = {'joints': J3, 'start': [0.0, 0.1, 0.2], 'max_velocity': 1.5, 'max_acceleration': 3.0,
            'segments': [{'type': 'trapezoid', 'to': [1.0, -0.5, 0.2]},
                         {'type': 'quintic', 'to': [0.2, 0.4, -0.6], 'duration': 1.5},
                         {'type': 'sine', 'amplitude': [0.2, 0.1, 0.0], 'frequency': [0.5, 1.0, 0.0],
                          'phase': [0.0, 1.0, 0.0], 'duration': 2.0}]}
    traj = build_trajectory(spec)
    h = 1e-6
    for t in np.linspace(0.05, traj.duration - 0.05, 97):
        q_m, qd_m, _ = traj.sample(t - h)
        q_p, qd_p, _ = traj.sample(t + h)
        _, qd, qdd = traj.sample(t)
        np.testing.assert_allclose((q_p - q_m) / (2 * h), qd, atol=2e-6)
        # (the acceleration jumps at the LSPB blend corners; these sample times miss them)
        np.testing.assert_allclose((qd_p - qd_m) / (2 * h), qdd, atol=2e-3 * (1 + np.abs(qdd).max()))


def test_position_is_continuous_across_segments_except_at_steps():
    spec = {'joints': J3, 'start': [0.0, 0.0, 0.0], 'max_velocity': 1.0, 'max_acceleration': 2.0,
            'segments': [{'type': 'trapezoid', 'to': [0.5, 0.5, 0.5]},
                         {'type': 'sine', 'amplitude': 0.1, 'frequency': 0.7, 'phase': 0.3, 'duration': 1.3},
                         {'type': 'quintic', 'to': [0.0, 0.0, 0.0], 'duration': 2.0},
                         {'type': 'step', 'to': [0.3, 0.0, -0.3], 'duration': 1.0},
                         {'type': 'hold', 'duration': 1.0}]}
    traj = build_trajectory(spec)
    for i, t_b in enumerate(traj.start_times[1:], start=1):
        before = traj.sample(t_b - 1e-9)[0]
        after = traj.sample(t_b)[0]
        if traj.segments[i].kind == 'step':
            np.testing.assert_array_equal(after, [0.3, 0.0, -0.3])
        else:
            np.testing.assert_allclose(before, after, atol=1e-6)


def test_sine_hold_and_step_values():
    spec = {'joints': ['x', 'y'], 'start': [0.2, -0.1],
            'segments': [{'type': 'hold', 'duration': 1.0},
                         {'type': 'sine', 'amplitude': [0.3, 0.0], 'frequency': [0.25, 0.0],
                          'duration': 4.0},
                         {'type': 'step', 'to': {'y': 0.4}, 'time': 6.0}]}
    traj = build_trajectory(spec)
    np.testing.assert_array_equal(traj.sample(0.5)[0], [0.2, -0.1])
    q, qd, qdd = traj.sample(2.0)           # a quarter period into the sine: crest, at rest
    np.testing.assert_allclose(q, [0.5, -0.1], atol=1e-12)
    np.testing.assert_allclose(qd, [0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(qdd, [-0.3 * (2 * math.pi * 0.25) ** 2, 0.0], atol=1e-12)
    q, qd, _ = traj.sample(1.0)             # start of the sine: peak velocity 2 pi f A
    assert qd[0] == pytest.approx(2 * math.pi * 0.25 * 0.3)
    q, qd, qdd = traj.sample(5.0)           # the step: y jumps, x stays where the sine ended
    np.testing.assert_allclose(q, [0.2, 0.4], atol=1e-12)
    assert qd.tolist() == [0.0, 0.0] and qdd.tolist() == [0.0, 0.0]
    assert [w.time for w in traj.waypoints] == [0.0, 5.0]


def test_before_the_start_and_after_the_end_the_trajectory_rests():
    traj = build_trajectory({'joints': ['j'], 'start': [0.5], 'max_velocity': 1.0, 'max_acceleration': 1.0,
                             'segments': [{'type': 'trapezoid', 'to': [-0.5]}]})
    assert traj.sample(-3.0)[0][0] == 0.5 and traj.sample(-3.0)[1][0] == 0.0
    q, qd, qdd = traj.sample(traj.duration + 10.0)
    assert (q[0], qd[0], qdd[0]) == (-0.5, 0.0, 0.0)


def test_sample_many_matches_sample():
    spec = {'joints': J3, 'start': [0.0, 0.1, 0.2], 'max_velocity': 1.5, 'max_acceleration': 3.0,
            'segments': [{'type': 'trapezoid', 'to': [1.0, -0.5, 0.2]},
                         {'type': 'step', 'to': [0.0, 0.0, 0.0], 'duration': 0.0},
                         {'type': 'quintic', 'to': [0.2, 0.4, -0.6], 'duration': 1.5},
                         {'type': 'sine', 'amplitude': 0.1, 'frequency': 1.0, 'duration': 2.0}]}
    traj = build_trajectory(spec)
    times = np.concatenate([[-1.0], traj.plan_times(0.01), [traj.duration + 1]])
    q, qd, qdd = traj.sample_many(times)
    for i, t in enumerate(times):
        a, b, c = traj.sample(t)
        np.testing.assert_allclose(q[i], a, atol=1e-15)
        np.testing.assert_allclose(qd[i], b, atol=1e-15)
        np.testing.assert_allclose(qdd[i], c, atol=1e-15)


def test_resolved_spec_rebuilds_the_same_trajectory():
    spec = {'joints': J3, 'start': [0.0, 0.1, 0.2], 'max_velocity': [1.5, 1.0, 2.0], 'max_acceleration': 3.0,
            'segments': [{'type': 'trapezoid', 'to': [1.0, -0.5, 0.2], 'name': 'a'},
                         {'type': 'quintic', 'to': [0.2, 0.4, -0.6]},
                         {'type': 'sine', 'amplitude': 0.1, 'frequency': 1.0, 'duration': 2.0},
                         {'type': 'step', 'to': [0.0, 0.0, 0.0], 'duration': 1.0}]}
    a = build_trajectory(spec)
    b = build_trajectory(yaml.safe_load(yaml.safe_dump(a.to_spec())))
    times = a.plan_times(0.01)
    for x, y in zip(a.sample_many(times), b.sample_many(times)):
        np.testing.assert_allclose(x, y, atol=1e-12)


# --- refusals ---------------------------------------------------------------------------------

@pytest.fixture(scope='module')
def planar():
    return load_model('planar_2r')   # joint2 limits [-2.8, 2.8], velocity 6 rad/s


def test_waypoint_outside_the_joint_limits_is_refused_naming_waypoint_and_joint(planar):
    spec = {'start': [0.0, 0.0], 'max_acceleration': 5.0,
            'segments': [{'type': 'trapezoid', 'to': [0.5, 0.5]},
                         {'type': 'quintic', 'to': [1.0, 2.9], 'name': 'too_far'}]}
    with pytest.raises(TrajectoryError) as err:
        build_trajectory(spec, model=planar, source='moves.yaml')
    msg = str(err.value)
    assert 'moves.yaml' in msg and "waypoint 2 ('too_far')" in msg and "'joint2'" in msg
    assert 'upper limit 2.8' in msg


def test_start_outside_the_limits_is_refused(planar):
    with pytest.raises(TrajectoryError, match=r"waypoint 0 \(start\).*'joint1' = -3.5 is below"):
        build_trajectory({'start': [-3.5, 0.0], 'segments': [{'type': 'hold', 'duration': 1.0}]}, model=planar)


def test_step_target_and_sine_swing_outside_the_limits_are_refused(planar):
    with pytest.raises(TrajectoryError, match=r"segment 1 \(step\): waypoint 1: joint 'joint2' = -3"):
        build_trajectory({'start': [0.0, 0.0], 'segments': [{'type': 'step', 'to': [0.0, -3.0]}]}, model=planar)
    # the full swing reaches 2.5 + 0.5 = 3.0 > 2.8, but in 0.1 s the sine only gets to
    # 2.5 + 0.5 sin(0.2 pi) = 2.794: accepted; in 0.3 s it passes its crest: refused
    spec = {'start': [0.0, 2.5], 'segments': [{'type': 'sine', 'amplitude': [0.0, 0.5],
                                                'frequency': [0.0, 1.0], 'duration': 0.1}]}
    build_trajectory(spec, model=planar)
    spec['segments'][0]['duration'] = 0.3
    with pytest.raises(TrajectoryError, match="sine's highest point: joint 'joint2'"):
        build_trajectory(spec, model=planar)


def test_moves_faster_than_the_velocity_limit_are_refused(planar):
    # 2 rad in 0.3 s needs at least 2/0.3 = 6.7 rad/s > 6 rad/s
    with pytest.raises(TrajectoryError, match=r"segment 1 \(quintic\): .*too short"):
        build_trajectory({'start': [0.0, 0.0], 'segments': [{'type': 'quintic', 'to': [2.0, 0.0],
                                                             'duration': 0.3}]}, model=planar)
    with pytest.raises(TrajectoryError, match="max_velocity 9 for joint 'joint1' exceeds its velocity limit 6"):
        build_trajectory({'start': [0.0, 0.0], 'max_velocity': 9.0, 'max_acceleration': 5.0,
                          'segments': [{'type': 'trapezoid', 'to': [2.0, 0.0]}]}, model=planar)
    with pytest.raises(TrajectoryError, match="joint 'joint1' would move at 6.28"):
        build_trajectory({'start': [0.0, 0.0], 'segments': [{'type': 'sine', 'amplitude': [1.0, 0.0],
                                                             'frequency': 1.0, 'duration': 1.0}]}, model=planar)


def test_a_stated_time_too_short_for_the_limits_is_refused():
    spec = {'joints': ['j'], 'start': [0.0], 'max_velocity': 1.0, 'max_acceleration': 2.0,
            'segments': [{'type': 'trapezoid', 'to': [2.0], 'duration': 2.4}]}   # fastest: 2.5 s
    with pytest.raises(TrajectoryError, match=r'2.4 s is too short: the limits need at least 2.5 s'):
        build_trajectory(spec)
    spec['segments'][0]['duration'] = 2.5
    assert build_trajectory(spec).duration == pytest.approx(2.5)


@pytest.mark.parametrize('spec, match', [
    ({'segments': [{'type': 'hold', 'duration': 1.0}]}, 'no joint names'),
    ({'joints': ['j'], 'segments': []}, 'non-empty list'),
    ({'joints': ['j'], 'segments': [{'type': 'jump', 'to': [1.0]}]}, "unknown type 'jump'"),
    ({'joints': ['j'], 'segments': [{'type': 'hold'}]}, 'a hold needs a duration'),
    ({'joints': ['j'], 'segments': [{'type': 'trapezoid', 'to': [1.0]}]}, 'needs a finite max_acceleration'),
    ({'joints': ['j'], 'segments': [{'type': 'quintic', 'to': [1.0, 2.0], 'duration': 1}]}, 'has 2 values, expected 1'),
    ({'joints': ['j'], 'segments': [{'type': 'quintic', 'to': {'k': 1.0}, 'duration': 1}]}, "unknown joint 'k'"),
    ({'joints': ['j'], 'segments': [{'type': 'quintic', 'to': [float('nan')], 'duration': 1}]}, 'must be finite'),
    ({'joints': ['j'], 'segments': [{'type': 'quintic', 'to': [1.0], 'duration': 1, 'speed': 2}]}, "unknown keys \\['speed'\\]"),
    ({'joints': ['j'], 'segments': [{'type': 'quintic', 'to': [1.0], 'duration': 1, 'time': 1}]}, 'not both'),
    ({'joints': ['j'], 'segments': [{'type': 'hold', 'duration': 1.0},
                                    {'type': 'quintic', 'to': [1.0], 'time': 0.5}]}, 'not after the previous'),
    ({'joints': ['j'], 'max_velocity': -1.0, 'segments': [{'type': 'hold', 'duration': 1.0}]}, 'must be > 0'),
    ({'joints': ['j'], 'limits': {'lower': [1.0], 'upper': [0.0]},
      'segments': [{'type': 'hold', 'duration': 1.0}]}, 'lower 1.0 > upper 0.0'),
    ({'joints': ['j'], 'colour': 'red', 'segments': [{'type': 'hold', 'duration': 1.0}]}, "unknown keys \\['colour'\\]"),
])
def test_malformed_specs_are_refused_with_a_reason(spec, match):
    with pytest.raises(TrajectoryError, match=match):
        build_trajectory(spec)


def test_limits_given_in_the_spec_apply_without_a_model():
    spec = {'joints': ['j'], 'start': [0.0], 'limits': {'lower': -1.0, 'upper': 1.0, 'velocity': 2.0},
            'segments': [{'type': 'quintic', 'to': [1.2], 'duration': 2.0}]}
    with pytest.raises(TrajectoryError, match=r"joint 'j' = 1.2 is above its upper limit 1"):
        build_trajectory(spec)
    bounds = JointBounds.from_model(load_model('planar_2r'), ['joint2'])
    assert bounds.upper.tolist() == [2.8] and bounds.velocity.tolist() == [6.0]


def test_a_file_loads_and_its_errors_name_it(tmp_path):
    path = tmp_path / 'plan.yaml'
    path.write_text(yaml.safe_dump({'trajectory': {
        'joints': ['joint1', 'joint2'], 'start': [0.0, 0.0], 'max_acceleration': 3.0,
        'segments': [{'type': 'trapezoid', 'to': [1.0, 1.0]}, {'type': 'quintic', 'to': [0.0, 0.0], 'duration': 1.5}]}}))
    traj = load_trajectory(path, model=load_model('planar_2r'))
    assert len(traj.segments) == 2 and traj.source == str(path)
    (tmp_path / 'bad.yaml').write_text('joints: [a\n')
    with pytest.raises(TrajectoryError, match='bad.yaml: not valid YAML'):
        load_trajectory(tmp_path / 'bad.yaml')
    with pytest.raises(TrajectoryError, match='missing.yaml: cannot read'):
        load_trajectory(tmp_path / 'missing.yaml')


# --- the flat parameters of the node ----------------------------------------------------------

def test_flat_parameters_describe_each_kind():
    names = ['a', 'b']
    spec = spec_from_parameters({'trajectory_type': 'trapezoid', 'start': [0.0, 0.0],
                                 'waypoints': [1.0, 0.5, 0.0, 0.0], 'times': [2.0, 4.0],
                                 'max_velocity': [], 'max_acceleration': []}, names)
    traj = build_trajectory(spec)
    assert [w.time for w in traj.waypoints] == pytest.approx([0.0, 2.0, 4.0])
    np.testing.assert_allclose(traj.sample(2.0)[0], [1.0, 0.5])

    spec = spec_from_parameters({'trajectory_type': 'step', 'start': [0.0, 0.0],
                                 'waypoints': [0.3, 0.0, 0.3, 0.2], 'times': [1.0, 2.0], 'duration': 1.0}, names)
    traj = build_trajectory(spec)
    assert traj.duration == pytest.approx(3.0)
    assert traj.sample(0.99)[0].tolist() == [0.0, 0.0]
    assert traj.sample(1.0)[0].tolist() == [0.3, 0.0]
    assert traj.sample(2.5)[0].tolist() == [0.3, 0.2]

    spec = spec_from_parameters({'trajectory_type': 'sine', 'start': [0.1, 0.0], 'amplitude': [0.2],
                                 'frequency': [0.5, 1.0], 'phase': [], 'duration': 4.0}, names)
    traj = build_trajectory(spec)
    assert traj.sample(0.5)[0][0] == pytest.approx(0.1 + 0.2 * math.sin(math.pi * 0.5))

    traj = build_trajectory(spec_from_parameters({'trajectory_type': 'hold', 'start': [0.1, 0.2]}, names))
    assert traj.sample(0.3)[0].tolist() == [0.1, 0.2]

    with pytest.raises(TrajectoryError, match='not a multiple of the 2 joints'):
        spec_from_parameters({'trajectory_type': 'quintic', 'waypoints': [1.0, 2.0, 3.0]}, names)
    with pytest.raises(TrajectoryError, match='times has 1 values for 2 waypoints'):
        spec_from_parameters({'trajectory_type': 'quintic', 'waypoints': [1.0, 2.0, 3.0, 4.0], 'times': [1.0]}, names)
    with pytest.raises(TrajectoryError, match='needs times'):
        spec_from_parameters({'trajectory_type': 'step', 'waypoints': [1.0, 2.0]}, names)
    with pytest.raises(TrajectoryError, match='must be one of'):
        spec_from_parameters({'trajectory_type': 'spline'}, names)
