"""Excitation design (`robot-dynamics excite`, identification/excitation.py) and the `fourier`
trajectory segment's limit checks, on the bundled 2-joint arm with few harmonics (about a second)."""
import numpy as np
import pytest

import robot_dynamics as rd
from robot_dynamics.identification.excitation import design_excitation
from robot_dynamics.trajectory import TrajectoryError, build_trajectory, load_trajectory
from robot_dynamics.trajectory.fourier import at_rest_coefficients

CENTER = np.array([0.3, -0.2])
SWING, VMAX, AMAX = 0.4, 0.8, 1.5           # rad, rad/s, rad/s^2: tighter than planar_2r's own limits


@pytest.fixture(scope='module')
def designed():
    model = rd.load_model('planar_2r')
    res = design_excitation(model, harmonics=3, base_frequency=0.2, center=CENTER, max_velocity=VMAX,
                            max_acceleration=AMAX, swing=SWING, seed=1, max_seconds=5.0)
    return model, res


def test_the_design_stays_within_position_velocity_and_acceleration_limits(designed):
    model, res = designed
    series = res.series()
    t = np.linspace(0.0, series.period, 20001)        # far denser than the design's constraint grid
    q, qd, qdd = series.sample(t)
    lower = np.maximum(CENTER - SWING, model.limits.lower)
    upper = np.minimum(CENTER + SWING, model.limits.upper)
    assert np.all(q >= lower - 1e-9) and np.all(q <= upper + 1e-9), (q.min(0), q.max(0))
    assert np.abs(qd).max() <= VMAX * (1 + 1e-6), np.abs(qd).max(0)
    assert np.abs(qdd).max() <= AMAX * (1 + 1e-6), np.abs(qdd).max(0)
    # the limits are what holds the optimum back: some bound is nearly reached
    reach = max((np.abs(qd).max(0) / VMAX).max(), (np.abs(qdd).max(0) / AMAX).max(),
                ((q.max(0) - CENTER) / SWING).max(), ((CENTER - q.min(0)) / SWING).max())
    assert reach > 0.9, reach
    # from rest to rest, back where it started: a whole period plays as one segment
    assert np.allclose(qd[0], 0.0, atol=1e-9) and np.allclose(qdd[0], 0.0, atol=1e-9)
    assert np.allclose(q[0], q[-1], atol=1e-9)


def test_the_design_lowers_the_condition_number_of_its_start(designed):
    _model, res = designed
    assert res.base_count == 11
    assert np.isfinite(res.condition) and res.condition < 0.5 * res.initial_condition, \
        (res.condition, res.initial_condition)


def test_the_written_file_plays_under_the_models_limits(designed, tmp_path):
    model, res = designed
    path = res.write(tmp_path / 'exc.yaml', periods=2)
    traj = load_trajectory(path, model=model)
    assert traj.duration == pytest.approx(2 * res.series().period + 1.0)       # holds of 0.5 s each
    q, _qd, _qdd = traj.sample_many(np.linspace(0.0, traj.duration, 500))
    assert np.allclose(q[0], q[-1], atol=1e-9)


def test_excite_command_prints_the_condition_reached_and_writes_the_file(tmp_path, capsys):
    from robot_dynamics.cli.main import main
    out = tmp_path / 'exc.yaml'
    assert main(['excite', 'planar_2r', '--harmonics', '3', '--base-frequency', '0.2', '--max-seconds', '3',
                 '-o', str(out)]) == 0
    text = capsys.readouterr().out
    assert 'condition number of the base regressor over one period:' in text and '(start ' in text
    assert f'wrote {out}' in text
    assert load_trajectory(out, model=rd.load_model('planar_2r')).duration > 5.0


def test_excite_refuses_a_centre_outside_the_limits_with_one_line(capsys):
    from robot_dynamics.cli.main import main
    assert main(['excite', 'planar_2r', '--center', '0,3.0', '--harmonics', '3', '--max-seconds', '1',
                 '-o', '/nonexistent/exc.yaml']) == 1
    err = capsys.readouterr().err
    assert err.startswith('robot-dynamics excite: error: centre 3 of joint') and 'not inside its limits' in err
    assert len(err.strip().splitlines()) == 1


# the Fourier segment's checks against the limits: each one refuses with its reason

def _fourier_spec():
    a, b = at_rest_coefficients(np.array([[0.3, -0.2, 0.1]]), np.array([[0.2, 0.1, -0.1]]))
    return {'joints': ['j1'], 'start': [0.0],
            'segments': [{'type': 'fourier', 'base_frequency': 0.5, 'periods': 1, 'a': a.tolist(),
                          'b': b.tolist()}]}


def test_fourier_within_its_limits_is_accepted():
    traj = build_trajectory({**_fourier_spec(), 'limits': {'lower': [-1.0], 'upper': [1.0], 'velocity': [1.0],
                                                           'acceleration': [5.0]}})
    assert traj.duration == pytest.approx(2.0)


@pytest.mark.parametrize('limits, reason', [
    ({'upper': [0.05]}, r"the series' highest point: joint 'j1' = \S+ is above its upper limit 0.05"),
    ({'lower': [-0.02]}, r"the series' lowest point: joint 'j1' = \S+ is below its lower limit -0.02"),
    ({'acceleration': [0.5]}, r"joint 'j1' would accelerate at \S+ rad/s\^2, above its acceleration limit 0.5"),
    ({'velocity': [0.1]}, r"joint 'j1' would move at \S+ rad/s, above its velocity limit 0.1"),
], ids=['upper position', 'lower position', 'acceleration', 'velocity'])
def test_fourier_beyond_a_limit_is_refused_with_its_reason(limits, reason):
    with pytest.raises(TrajectoryError, match=reason):
        build_trajectory({**_fourier_spec(), 'limits': limits})
