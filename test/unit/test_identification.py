"""Identification of the dynamic parameters on simulated data from a known model (no ROS).

The data: a Fourier-series excitation (the package's own trajectory type) through the true
model's inverse dynamics (exact), or the same positions/velocities with q̈ from the filter.
"""
import numpy as np
import pytest

import robot_dynamics as rd
from robot_dynamics.identification.feasible import is_physical
from robot_dynamics.identification.identify import Options, identify_run, identify_samples
from robot_dynamics.identification.model_io import write_identified
from robot_dynamics.identification.parameters import IdentificationError, layout_of, model_parameters
from robot_dynamics.trajectory.fourier import FourierSeries, at_rest_coefficients

THREE_JOINT = {
    'name': 'spatial_3r', 'convention': 'standard', 'gravity': [0.0, 0.0, -9.81],
    'links': [
        {'name': 'link1', 'joint': 'revolute', 'theta': 0.0, 'd': 0.3, 'a': 0.0, 'alpha': 1.5707963267948966,
         'mass': 3.0, 'com': [0.0, -0.05, 0.01], 'inertia': {'ixx': 0.02, 'iyy': 0.018, 'izz': 0.015,
                                                               'ixy': 0.0, 'ixz': 0.0, 'iyz': 0.001}},
        {'name': 'link2', 'joint': 'revolute', 'theta': 0.0, 'd': 0.0, 'a': 0.4, 'alpha': 0.0,
         'mass': 2.0, 'com': [-0.2, 0.0, 0.02], 'inertia': {'ixx': 0.004, 'iyy': 0.03, 'izz': 0.03,
                                                              'ixy': 0.0005, 'ixz': 0.0, 'iyz': 0.0}},
        {'name': 'link3', 'joint': 'revolute', 'theta': 0.0, 'd': 0.0, 'a': 0.3, 'alpha': 0.0,
         'mass': 1.0, 'com': [-0.15, 0.01, 0.0], 'inertia': {'ixx': 0.002, 'iyy': 0.01, 'izz': 0.01,
                                                               'ixy': 0.0, 'ixz': 0.0, 'iyz': 0.0}},
    ]}


def true_model(nominal, seed=3):
    """The nominal model with a payload on the last link, viscous and Coulomb friction, armature."""
    true = nominal.scaled(1.0, 1.5, (0.03, -0.02, 0.05))
    rng = np.random.default_rng(seed)
    pm = true.model
    n = true.dof
    pm.damping = rng.uniform(0.5, 2.0, n)
    pm.friction = rng.uniform(0.1, 0.5, n)
    pm.armature = rng.uniform(0.01, 0.05, n)
    return rd.load_model(rd.RobotModel(pm, name=true.name, link_names=true.link_names,
                                       tool_frame=true.tool_frame,
                                       limits=true.limits, source=true.source, dh=true.dh))


def excitation(model, seed, f=0.2, K=5, amp=0.5, rate=1000.0, periods=1):
    rng = np.random.default_rng(seed)
    a, b = at_rest_coefficients(rng.normal(0, amp, (model.dof, K)), rng.normal(0, amp, (model.dof, K)))
    q0 = np.zeros(model.dof) if model.name != 'ur5e' else np.array([0.0, -1.57, 1.57, -1.57, -1.57, 0.0])
    series = FourierSeries(q0, a, b, f)
    t = np.arange(0.0, periods / f, 1.0 / rate)
    q, qd, qdd = series.sample(t)
    return t, q, qd, qdd


def torques(model, q, qd, qdd):
    return np.array([model.inverse_dynamics(a, b, c) for a, b, c in zip(q, qd, qdd)])


@pytest.fixture(scope='module', params=['ur5e', 'spatial_3r'])
def case(request):
    nominal = rd.load_model('ur5e' if request.param == 'ur5e' else THREE_JOINT)
    true = true_model(nominal)
    t, q, qd, qdd = excitation(nominal, seed=1, rate=500.0)
    tau = torques(true, q, qd, qdd)
    exact = identify_samples(nominal, q, qd, qdd, tau, Options(effort_lag=0))
    return nominal, true, (t, q, qd, qdd, tau), exact


def _relative(est, ref):
    return np.max(np.abs(est - ref)) / np.max(np.abs(ref))


def test_exact_data_recovers_the_base_parameters(case):
    nominal, true, _data, ident = case
    layout = ident.layout
    theta_b_true = ident.base.of(model_parameters(true, layout))
    floor = 1e-3 * np.abs(theta_b_true).max()
    rel = np.abs(ident.estimate.theta_b - theta_b_true) / np.maximum(np.abs(theta_b_true), floor)
    assert rel.max() < 1e-6
    # and the nominal model is measurably wrong
    assert np.max(ident.estimate.rms_before) > 100 * np.max(ident.estimate.rms_after)


def test_qdd_from_positions_recovers_the_base_parameters_to_one_percent(case):
    nominal, true, (t, q, _qd, _qdd, tau), _exact = case
    ident = identify_run(nominal, t, q, None, tau, Options(qdd_from='position', effort_lag=0, qdd_shift=0.0))
    theta_b_true = ident.base.of(model_parameters(true, ident.layout))
    # relative to the parameter's size, and for the small ones to the largest of the same kind
    rel = np.abs(ident.estimate.theta_b - theta_b_true) / np.maximum(np.abs(theta_b_true),
                                                                      1e-2 * np.abs(theta_b_true).max())
    assert rel.max() < 0.01
    assert 'from q by a Savitzky-Golay derivative' in ident.derivative


def test_written_model_predicts_an_unseen_trajectory_and_loads(case, tmp_path):
    nominal, true, _data, ident = case
    path = write_identified(ident.model, tmp_path)
    assert path.name == 'identified.yaml'
    loaded = rd.load_model(str(path))          # the loader's inertia checks pass
    layout = layout_of(loaded)
    theta = model_parameters(loaded, layout)
    assert all(is_physical(theta[10 * k:10 * k + 10]) for k in range(loaded.dof))
    _t, q, qd, qdd = excitation(nominal, seed=7, f=0.25, K=4, amp=0.4, rate=100.0)
    tau_true = torques(true, q, qd, qdd)
    err = torques(loaded, q, qd, qdd) - tau_true
    rms = np.sqrt(np.mean(err ** 2, axis=0))
    assert np.all(rms <= 0.01 * np.sqrt(np.mean(tau_true ** 2, axis=0)))
    nominal_err = np.sqrt(np.mean((torques(nominal, q, qd, qdd) - tau_true) ** 2, axis=0))
    assert nominal_err.max() > 10 * rms.max()


def test_feasible_set_reproduces_the_base_parameters(case):
    _nominal, _true, _data, ident = case
    assert ident.feasible.base_mismatch < 1e-6
    assert np.all(ident.theta[10 * ident.layout.n:] >= 0.0)


def test_too_little_excitation_says_how_many_are_identifiable():
    nominal = rd.load_model(THREE_JOINT)
    t = np.arange(0.0, 2.0, 1e-3)
    q = np.zeros((t.size, 3))
    q[:, 0] = 0.5 * np.sin(2 * np.pi * 0.5 * t)          # only the first joint moves
    qd = np.gradient(q, t, axis=0)
    qdd = np.gradient(qd, t, axis=0)
    tau = torques(nominal, q, qd, qdd)
    with pytest.raises(IdentificationError,
                       match=r'too little excitation: the data identify only \d+ of the \d+ '
                                                  r'base parameters'):
        identify_samples(nominal, q, qd, qdd, tau, Options(effort_lag=0))


def test_an_ill_conditioned_regressor_is_refused_above_max_condition(tmp_path, capsys):
    """Every base parameter is excited, but less well than `--max-condition` asks: refused with the
    condition number reached, the limit, how many parameters the data do identify and the fix."""
    from robot_dynamics.cli.main import main
    nominal = rd.load_model(THREE_JOINT)
    _t, q, qd, qdd = excitation(nominal, seed=1, rate=200.0)
    tau = torques(nominal, q, qd, qdd)
    cond = identify_samples(nominal, q, qd, qdd, tau, Options(effort_lag=0)).estimate.scaled_condition
    assert 1.0 < cond < 1e7
    identify_samples(nominal, q, qd, qdd, tau, Options(effort_lag=0, max_condition=2 * cond))   # accepted
    with pytest.raises(IdentificationError) as refused:
        identify_samples(nominal, q, qd, qdd, tau, Options(effort_lag=0, max_condition=cond / 2))
    text = str(refused.value)
    assert f'column-scaled condition number of the base regressor {cond:.3g} > {cond / 2:.3g}' in text
    assert 'too little excitation: the data identify only' in text and 'of the 22 base parameters' in text
    assert 'robot-dynamics excite MODEL' in text

    model_file = tmp_path / 'spatial_3r.yaml'
    import yaml
    model_file.write_text(yaml.safe_dump(THREE_JOINT))
    bag = _bag(tmp_path / 'run', nominal, q, qd, tau)
    out = tmp_path / 'out'
    assert main(['identify', str(bag), '--model', str(model_file), '-o', str(out), '--no-plots',
                 '--effort-lag', '0', '--max-condition', f'{cond / 2:g}']) == 1
    err = capsys.readouterr().err
    assert err.startswith('robot-dynamics identify: error: too little excitation') and \
        f'> {cond / 2:.3g}' in err and len(err.strip().splitlines()) == 1, err
    assert not (out / 'identified.yaml').exists()


def test_no_efforts_is_refused():
    nominal = rd.load_model(THREE_JOINT)
    t, q, qd, qdd = excitation(nominal, seed=2, rate=100.0)
    with pytest.raises(IdentificationError, match='no applied torques'):
        identify_samples(nominal, q, qd, qdd, np.full_like(q, np.nan))


def test_effort_lag_is_found():
    nominal = rd.load_model(THREE_JOINT)
    true = true_model(nominal)
    t, q, qd, qdd = excitation(nominal, seed=4, rate=200.0)
    tau = torques(true, q, qd, qdd)
    late = np.vstack([np.full((1, 3), np.nan), tau[:-1]])     # effort reported one state later
    ident = identify_run(nominal, t, q, qd, late, Options())
    assert ident.estimate.lag == 1
    assert ident.qdd_shift == 0.0          # exact accelerations at the samples: no half-sample shift
    every = identify_run(nominal, t, q, qd, late, Options(every=3))     # down-sampled after the filter
    assert every.estimate.lag == 1 and abs(every.samples_used - ident.samples_used / 3) < 3
    assert np.allclose(every.estimate.theta_b, ident.estimate.theta_b, rtol=1e-3, atol=1e-6)


# --- the command on bags (written with the package's bag writer) ---------------------------------

def _bag(path, model, q, qd, tau, joints=None):
    from robot_dynamics.analysis.synthetic import write_run_bag
    stamps = (np.arange(q.shape[0]) * 5_000_000).astype(np.int64)       # 200 Hz
    write_run_bag(path, joints=list(joints or model.joint_names), stamp_ns=stamps, q=q, qd=qd, tau=tau)
    return path


def test_identify_command_writes_a_loadable_model_and_the_report(tmp_path, capsys):
    from robot_dynamics.cli.main import main
    nominal = rd.load_model(THREE_JOINT)
    model_file = tmp_path / 'spatial_3r.yaml'
    import yaml
    model_file.write_text(yaml.safe_dump(THREE_JOINT))
    true = true_model(nominal)
    _t, q, qd, qdd = excitation(nominal, seed=1, rate=200.0)
    bag = _bag(tmp_path / 'run', nominal, q, qd, torques(true, q, qd, qdd))
    _t, q2, qd2, qdd2 = excitation(nominal, seed=9, rate=200.0, K=4)
    val = _bag(tmp_path / 'val', nominal, q2, qd2, torques(true, q2, qd2, qdd2))
    out = tmp_path / 'out'
    assert main(['identify', str(bag), '--model', str(model_file), '-o', str(out), '--validate', str(val),
                 '--qdd-shift', '0']) == 0
    text = capsys.readouterr().out
    assert 'base parameters' in text and 'identified.yaml' in text
    loaded = rd.load_model(str(out / 'identified.yaml'))
    assert loaded.joint_names == nominal.joint_names
    import json
    s = json.loads((out / 'summary.json').read_text())
    for j in nominal.joint_names:      # the identified model explains the unseen bag far better
        assert s['validation']['rms_after'][j] < 0.05 * s['validation']['rms_before'][j]
    assert (out / 'report.md').is_file() and (out / 'torques_validation.png').is_file()


def test_identify_command_bad_bags_get_clear_messages(tmp_path, capsys):
    from robot_dynamics.cli.main import main
    nominal = rd.load_model('ur5e')
    _t, q, qd, qdd = excitation(nominal, seed=1, rate=50.0, f=1.0)
    no_effort = _bag(tmp_path / 'noeff', nominal, q, qd, None)
    assert main(['identify', str(no_effort), '--model', 'ur5e', '-o', str(tmp_path / 'o1'),
                 '--no-plots']) == 1                      # a runtime failure (robot_dynamics.cli.errors)
    err = capsys.readouterr().err
    assert err.startswith('robot-dynamics identify: error: ') and 'carries no efforts' in err
    other = _bag(tmp_path / 'other', nominal, q, qd, q, joints=[f'j{i}' for i in range(6)])
    assert main(['identify', str(other), '--model', 'ur5e', '-o', str(tmp_path / 'o2'), '--no-plots']) == 1
    err = capsys.readouterr().err
    assert 'joint_states has no joint(s) shoulder_pan_joint' in err and 'j0' in err


def test_fourier_segment_is_played_and_checked():
    from robot_dynamics.trajectory import TrajectoryError, build_trajectory
    a, b = at_rest_coefficients(np.array([[0.3, -0.2, 0.1]]), np.array([[0.2, 0.1, -0.1]]))
    spec = {'joints': ['j1'], 'start': [0.0],
            'segments': [{'type': 'fourier', 'base_frequency': 0.5, 'periods': 2, 'a': a.tolist(),
                          'b': b.tolist()}]}
    traj = build_trajectory(spec)
    assert traj.duration == pytest.approx(4.0)
    q, qd, _ = traj.sample_many(np.array([0.0, 2.0, 4.0]))
    assert np.allclose(q, 0.0) and np.allclose(qd, 0.0)          # periodic, from rest to rest
    again = build_trajectory(traj.to_spec())                      # the resolved spec loads back
    assert np.allclose(again.sample_many(np.array([1.3]))[0], traj.sample_many(np.array([1.3]))[0])
    with pytest.raises(TrajectoryError, match='velocity limit'):
        build_trajectory({**spec, 'limits': {'velocity': [0.1]}})
    with pytest.raises(TrajectoryError, match='does not start at rest'):
        build_trajectory({**spec, 'segments': [{**spec['segments'][0], 'a': [[0.3, 0.1, 0.1]]}]})


def test_demo_loop_parts_identify_the_plant_and_track_better(tmp_path):
    """demo --identify's parts on the 3-joint arm: a plant with a payload and friction, computed
    torque with the nominal model on an excitation, the bag identified, the tour tracked better."""
    from robot_dynamics.apps.identify_demo import plant_model, run_loop, tracking_rms, write_bag
    from robot_dynamics.cli.identify import run_identify
    from robot_dynamics.trajectory import build_trajectory
    nominal = rd.load_model(THREE_JOINT)
    plant = plant_model(nominal, 1.0, (0.0, 0.0, 0.05), (2.0, 1.5, 0.5))
    a, b = at_rest_coefficients(*np.random.default_rng(5).normal(0, 0.6, (2, 3, 5)))
    excite = build_trajectory({'joints': list(nominal.joint_names), 'start': [0.0, 0.0, 0.0], 'segments': [
        {'type': 'fourier', 'base_frequency': 0.4, 'periods': 1, 'a': a.tolist(), 'b': b.tolist()}]})
    run = run_loop(plant, nominal, excite, excite.duration)
    write_bag(tmp_path / 'excite', nominal, run)
    ident, summary = run_identify(tmp_path / 'excite', nominal, tmp_path / 'out', Options(), plots=False,
                                  stream=None)
    assert ident.estimate.lag == 1 and ident.qdd_shift == 0.5        # the plant's own timing, found
    identified = rd.load_model(summary['written'])
    tour = build_trajectory({'joints': list(nominal.joint_names), 'start': [0.0, 0.0, 0.0], 'segments': [
        {'type': 'quintic', 'to': [0.8, -0.6, 0.9], 'duration': 1.0},
        {'type': 'trapezoid', 'to': [-0.5, 0.4, -0.7], 'duration': 1.0}]})
    rms = {m: tracking_rms(run_loop(plant, model, tour, tour.duration))
           for m, model in (('nominal', nominal), ('identified', identified), ('true', plant))}
    assert rms['identified'] * 5 < rms['nominal']
    assert rms['identified'] < 2 * rms['true']


def test_urdf_input_gives_an_identified_urdf(tmp_path):
    from robot_dynamics.paths import example_robot_urdf
    try:
        path = example_robot_urdf('ur_description/urdf/ur5_robot.urdf')
    except FileNotFoundError as exc:
        pytest.skip(str(exc))
    nominal = rd.load_model(str(path))
    true = nominal.scaled(1.0, 1.0, (0.0, 0.0, 0.05))
    _t, q, qd, qdd = excitation(nominal, seed=1, rate=100.0, f=0.5, amp=0.6)
    ident = identify_samples(nominal, q, qd, qdd, torques(true, q, qd, qdd), Options(effort_lag=0))
    written = write_identified(ident.model, tmp_path)
    assert written.name == 'identified.urdf'
    loaded = rd.load_model(str(written))
    assert loaded.joint_names == nominal.joint_names
    _t, q2, qd2, qdd2 = excitation(nominal, seed=8, rate=50.0, f=0.5, K=4, amp=0.5)
    tau = torques(true, q2, qd2, qdd2)
    err = np.sqrt(np.mean((torques(loaded, q2, qd2, qdd2) - tau) ** 2, axis=0))
    assert np.all(err <= 0.01 * np.sqrt(np.mean(tau ** 2, axis=0)) + 1e-9)


def test_regressor_times_parameters_is_the_models_inverse_dynamics():
    """The convention of θ (doc/conventions.md, Identification): Y(q, q̇, q̈) θ = τ of the model,
    inertias, viscous and Coulomb friction and armature included."""
    from robot_dynamics.identification.parameters import Regressor
    true = true_model(rd.load_model('ur5e'))
    layout = layout_of(true)
    _t, q, qd, qdd = excitation(true, seed=11, rate=20.0)
    Y = Regressor(true, layout)(q, qd, qdd)
    assert np.allclose(Y @ model_parameters(true, layout), torques(true, q, qd, qdd), rtol=0, atol=1e-10)
    assert layout.names[:10] == ['m_1', 'mx_1', 'my_1', 'mz_1', 'Ixx_1', 'Ixy_1', 'Iyy_1', 'Ixz_1', 'Iyz_1',
                                 'Izz_1']


def test_pseudo_inertia_is_the_physical_test_and_no_physical_set_gives_the_nearest():
    from robot_dynamics.identification.feasible import (
        all_physical,
        feasible_parameters,
        from_pseudo_inertia,
        pseudo_inertia,
    )
    from robot_dynamics.identification.parameters import base_parameters
    nominal = rd.load_model(THREE_JOINT)
    layout = layout_of(nominal)
    theta = model_parameters(nominal, layout)
    link = theta[:10]
    assert np.allclose(from_pseudo_inertia(pseudo_inertia(link)), link)
    assert np.linalg.eigvalsh(pseudo_inertia(link))[0] > 0 and is_physical(link)
    bad = link.copy()
    bad[4] = bad[6] + bad[9] + 0.01            # Ixx above Iyy + Izz: no rigid body
    assert np.linalg.eigvalsh(pseudo_inertia(bad))[0] < 0 and not is_physical(bad)
    # base parameters no physical set can give: the last joint's Izz + armature made negative
    base = base_parameters(nominal, layout)
    theta_b = base.of(theta)
    i = next(k for k, name in enumerate(base.names) if name.startswith('Izz_3'))
    theta_b[i] = -0.05
    res = feasible_parameters(layout, base, theta_b, theta)
    assert all_physical(layout, res.theta) and 'convex' in res.status
    got = base.of(res.theta)
    assert got[i] >= 0.0                       # the impossible value is moved to the boundary...
    others = np.delete(np.arange(base.count), i)
    assert np.median(np.abs(got[others] - theta_b[others])) < 1e-4      # ...the rest mostly kept
