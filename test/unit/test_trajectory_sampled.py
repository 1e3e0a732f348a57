"""PlanSampler: the plan (JointTrajectory points) interpolated back into the trajectory."""
from types import SimpleNamespace

import numpy as np
import pytest

from robot_dynamics.trajectory import build_trajectory
from robot_dynamics.trajectory.sampled import PlanSampler

SPEC = {'joints': ['a', 'b', 'c'], 'start': [0.0, 0.1, 0.2], 'max_velocity': 1.5, 'max_acceleration': 3.0,
        'segments': [{'type': 'hold', 'duration': 0.25},
                     {'type': 'trapezoid', 'to': [1.0, -0.5, 0.2]},
                     {'type': 'quintic', 'to': [0.2, 0.4, -0.6], 'duration': 1.37},
                     {'type': 'step', 'to': [0.0, 0.0, 0.0], 'duration': 0.5},
                     {'type': 'trapezoid', 'to': [0.3, 0.0, 0.1], 'duration': 1.1},
                     {'type': 'sine', 'amplitude': [0.1, 0.2, 0.0], 'frequency': [1.0, 0.5, 0.0], 'duration': 2.0}]}


def test_quintic_hermite_reproduces_a_quintic_polynomial():
    rng = np.random.default_rng(1)
    coef = rng.normal(size=(6, 2))

    def poly(t):
        q = sum(coef[k] * t ** k for k in range(6))
        qd = sum(k * coef[k] * t ** (k - 1) for k in range(1, 6))
        qdd = sum(k * (k - 1) * coef[k] * t ** (k - 2) for k in range(2, 6))
        return q, qd, qdd

    times = np.array([0.0, 0.4, 1.1, 1.5])
    pts = [poly(t) for t in times]
    s = PlanSampler(times, [p[0] for p in pts], [p[1] for p in pts], [p[2] for p in pts])
    assert s.order == 5
    for t in np.linspace(0.0, 1.5, 301)[1:-1]:
        for got, want in zip(s.sample(t), poly(t)):
            np.testing.assert_allclose(got, want, atol=1e-10)


def test_the_plan_gives_back_the_trajectory():
    traj = build_trajectory(SPEC)
    times = traj.plan_times(0.01)
    q, qd, qdd = traj.sample_many(times)
    s = PlanSampler(times, q, qd, qdd)
    rng = np.random.default_rng(2)
    probe = np.sort(rng.uniform(-0.5, traj.duration + 0.5, 5000))
    want = traj.sample_many(probe)
    got = [np.array(x) for x in zip(*(s.sample(t) for t in probe))]
    # exact (rounding) on holds, steps, trapezoids and quintics; ~1e-9 on the sine
    np.testing.assert_allclose(got[0], want[0], atol=1e-9)
    np.testing.assert_allclose(got[1], want[1], atol=1e-7)
    np.testing.assert_allclose(got[2], want[2], atol=1e-5)
    in_sine = probe >= traj.start_times[-1]
    np.testing.assert_allclose(got[0][~in_sine], want[0][~in_sine], atol=1e-12)
    # the blend corners and the point before the step are in the plan
    move = traj.segments[1]
    t_corner = traj.start_times[1] + move.profile.blend_time
    assert np.min(np.abs(times - t_corner)) < 1e-12
    assert np.min(np.abs(times - (traj.start_times[3] - 1e-6))) < 1e-12


def test_from_a_joint_trajectory_message_and_its_stamp():
    traj = build_trajectory(SPEC)
    times = traj.plan_times(0.01)
    q, qd, qdd = traj.sample_many(times)

    def dur(t):
        ns = int(round(t * 1e9))
        return SimpleNamespace(sec=ns // 10 ** 9, nanosec=ns % 10 ** 9)

    msg = SimpleNamespace(joint_names=['a', 'b', 'c'],
                          header=SimpleNamespace(stamp=SimpleNamespace(sec=100, nanosec=5)),
                          points=[SimpleNamespace(time_from_start=dur(t), positions=list(q[i]),
                                                  velocities=list(qd[i]), accelerations=list(qdd[i]))
                                  for i, t in enumerate(times)])
    s = PlanSampler.from_message(msg)
    assert s.joint_names == ('a', 'b', 'c') and s.origin_ns == 100 * 10 ** 9 + 5
    got = s.sample_at_stamp(100 * 10 ** 9 + 5 + 1_234_000_000)
    np.testing.assert_allclose(got[0], traj.sample(1.234)[0], atol=1e-8)


def test_lower_orders_and_ends():
    s = PlanSampler([0.0, 1.0], [[0.0], [1.0]])
    assert s.order == 1 and s.sample(0.25)[0][0] == pytest.approx(0.25) and s.sample(0.25)[1][0] == pytest.approx(1.0)
    s = PlanSampler([0.0, 1.0], [[0.0], [1.0]], [[0.0], [0.0]])
    assert s.order == 3 and s.sample(0.5)[0][0] == pytest.approx(0.5) and s.sample(0.5)[1][0] == pytest.approx(1.5)
    q, qd, qdd = s.sample(5.0)
    assert (q[0], qd[0], qdd[0]) == (1.0, 0.0, 0.0)
    assert s.sample(-1.0)[0][0] == 0.0
    assert PlanSampler([2.0], [[3.0, 4.0]]).sample(7.0)[0].tolist() == [3.0, 4.0]


@pytest.mark.parametrize('args, match', [
    (([0.0, 1.0], [[0.0]]), 'positions must be'),
    (([0.0, 0.0], [[0.0], [1.0]]), 'times must increase'),
    (([0.0, 1.0], [[0.0], [np.nan]]), 'positions must be finite'),
    (([0.0, 1.0], [[0.0], [1.0]], [[0.0, 1.0], [0.0, 1.0]]), 'velocities must be'),
    (([0.0, 1.0], [[0.0], [1.0]], None, [[0.0], [0.0]]), 'accelerations without velocities'),
])
def test_bad_plans_are_refused(args, match):
    with pytest.raises(ValueError, match=match):
        PlanSampler(*args)
