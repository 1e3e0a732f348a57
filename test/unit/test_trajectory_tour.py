"""The demo's generated tour: valid for every bundled model (and a URDF arm), inside the limits,
with trapezoidal and quintic moves and one fast move."""

import erd_models
import numpy as np
import pytest

from robot_dynamics import bundled_models, load_model
from robot_dynamics.trajectory import build_trajectory, load_trajectory
from robot_dynamics.trajectory.tour import FAST_SHARE, FAST_VELOCITY_CAP, home_pose, workspace_tour


def _panda():
    return erd_models.load_panda()


@pytest.mark.parametrize('name', sorted(bundled_models()) + ['panda'])
def test_tour_is_valid_inside_the_limits_and_has_a_fast_move(name):
    model = _panda() if name == 'panda' else load_model(name)
    traj = build_trajectory(workspace_tour(model), model=model)   # refuses anything outside the limits
    kinds = {s.kind for s in traj.segments}
    assert {'trapezoid', 'quintic', 'hold'} <= kinds
    t = np.linspace(0.0, traj.duration, 4001)
    q, qd, _ = traj.sample_many(t)
    lim = model.limits
    assert np.all(q >= lim.lower - 1e-12) and np.all(q <= lim.upper + 1e-12)
    assert np.all(np.abs(qd) <= lim.velocity * (1 + 1e-9))
    fast = next(s for s in traj.segments if s.name == 'fast_swing')
    v, _ = fast.peaks()
    target = np.minimum(FAST_VELOCITY_CAP, FAST_SHARE * lim.velocity)
    assert np.max(v / target) == pytest.approx(1.0, rel=1e-6)      # the fastest joint at its cap
    np.testing.assert_allclose(traj.start, home_pose(model))
    np.testing.assert_allclose(traj.end, traj.start)


def test_the_shipped_ur5e_tour_is_inside_the_limits():
    from robot_dynamics.paths import config_path
    model = load_model('ur5e')
    traj = load_trajectory(config_path('trajectories', 'ur5e_tour.yaml'), model=model)
    assert traj.duration == pytest.approx(10.0)
    assert {'trapezoid', 'quintic'} <= {s.kind for s in traj.segments}
    fast = next(s for s in traj.segments if s.name == 'fast_swing')
    assert np.max(fast.peaks()[0]) == pytest.approx(3.0)
