"""The controller's defaults close a stable loop: every bundled model, every law, both plant modes,
with the simulator core (no ROS), and the gains follow the documented rule.

Default gains come from a closed-loop bandwidth ω (20 rad/s) and damping ratio ζ (1): computed
torque K_p = ω², K_d = 2ζω; PD laws K_p = ω² D_ii(q₀), K_d = 2ζω D_ii(q₀), q₀ = the first measured
position; ω is capped so that the fastest closed-loop rate times 1 ms is at most 0.5. (The old
defaults K_p = 100, K_d = 20 for every joint faulted the UR5e plant in 11 ms: K_d/D_ii·dt = 78 on
wrist 3.)

The plant's two modes, as the loop sees them: lock-step answers state k with the command applied
over step k (no delay); realtime applies the latest command received at each 1 ms tick, one step
late when the answer misses the tick (here: always one step late, the harder case)."""
import shlex
from pathlib import Path

import numpy as np
import pytest
import yaml

import robot_dynamics as rd
from robot_dynamics.control import TorqueControllerCore
from robot_dynamics.control.gains import (
    CONTROL_PERIOD,
    MAX_RATE_STEP,
    ControlConfigError,
    bandwidth_gains,
    coupling_factor,
)
from robot_dynamics.sim import Simulator

REPO = Path(__file__).resolve().parents[2]
BUNDLED_MODELS = sorted(rd.bundled_models())
LAWS = ('gravity', 'pd', 'pd_gravity', 'computed_torque')
MODES = {'lockstep': 0, 'realtime': 1}      # command delay in steps
SECONDS = 2.0


def closed_loop(name, law, delay, q0=None, seconds=SECONDS, **settings):
    """Plant (default Simulator, 1 ms semi-implicit Euler) and controller (default settings but
    the law), holding the first measured position; returns (simulator, max |q − q0|, the core)."""
    sim = Simulator(rd.load_model(name), q0=q0)
    core = TorqueControllerCore(rd.load_model(name), control_law=law, **settings)
    start = sim.q
    names = list(core.model.joint_names)
    queue = [np.zeros(sim.n)] * delay
    worst = 0.0
    for k in range(int(round(seconds / sim.dt))):
        out = core.on_state(names, sim.q, sim.qd, [], now_ns=k * 1_000_000, stamp_ns=k * 1_000_000)
        queue.append(out.effort.copy())
        if not sim.step(queue.pop(0)):
            break
        worst = max(worst, float(np.abs(sim.q - start).max()))
    return sim, worst, core


def test_the_bundled_models_are_the_ones_checked():
    assert set(BUNDLED_MODELS) == {'planar_2r', 'planar_elbow', 'single_link', 'puma560', 'ur5e'}


@pytest.mark.parametrize('name', BUNDLED_MODELS)
def test_defaults_close_a_stable_loop_for_every_law_and_mode(name):
    for law in LAWS:
        for mode, delay in MODES.items():
            sim, worst, _ = closed_loop(name, law, delay)
            where = f'{name}, {law}, {mode}'
            assert sim.fault is None, f'{where}: {sim.fault}'
            assert sim.t == pytest.approx(SECONDS), where
            # bounded: gravity (no feedback) drifts by what a one-step-late g(q) leaves, pd sags
            # by K_p e = g (0.065 rad on the UR5e), the others hold
            bound = {'gravity': 0.2, 'pd': 0.1}.get(law, 0.005)
            assert worst < bound, f'{where}: max |q - q0| = {worst:.3g} rad'
            if law != 'gravity':
                assert np.abs(sim.qd).max() < 1e-2, f'{where}: still moving, qd = {sim.qd}'


@pytest.mark.parametrize('name', BUNDLED_MODELS)
def test_default_pd_damping_stays_well_inside_the_discrete_limit(name):
    """h·K_d/D_ii (each joint alone) and h·λ_max(D⁻¹K_d) (the joints coupled) at 1 ms: ≤ 0.5,
    the semi-implicit Euler loop being stable up to 2 (1 with a one-step delay)."""
    model = rd.load_model(name)
    q0 = Simulator(model).q0
    kp, kd, w = bandwidth_gains(model, 'pd_gravity', q0, 20.0, 1.0)
    D = model.mass_matrix(q0)
    assert w == 20.0                                  # no bundled model needs the cap at 20 rad/s
    np.testing.assert_allclose(CONTROL_PERIOD * kd / np.diag(D), 0.04)
    rate = np.linalg.eigvals(np.linalg.solve(D, np.diag(kd))).real.max()
    assert rate * CONTROL_PERIOD <= MAX_RATE_STEP


def test_the_gains_follow_the_rule_from_the_first_measured_position():
    model = rd.load_model('ur5e')
    q0 = np.array([0.1, -1.2, 1.3, -1.5, -1.4, 0.2])
    core = TorqueControllerCore(rd.load_model('ur5e'), control_law='pd_gravity')
    assert core.gain_info['pending'] and core.q_start is None
    out = core.on_state(model.joint_names, q0, np.zeros(6), [], now_ns=1)
    d = np.diag(model.mass_matrix(q0))
    np.testing.assert_allclose(core.law.gains.kp, 400.0 * d)
    np.testing.assert_allclose(core.law.gains.kd, 40.0 * d)
    assert 'from bandwidth 20 rad/s, damping ratio 1 with D(q0) at the first measured position' in out.event
    # a later change keeps q0 (the start configuration), not the current position
    core.on_state(model.joint_names, q0 + 0.3, np.zeros(6), [], now_ns=2)
    core.configure(bandwidth=10.0, damping_ratio=0.7)
    np.testing.assert_allclose(core.law.gains.kp, 100.0 * d)
    np.testing.assert_allclose(core.law.gains.kd, 14.0 * d)
    # explicit gains win, each on its own
    core.configure(kp=[50.0])
    np.testing.assert_allclose(core.law.gains.kp, 50.0)
    np.testing.assert_allclose(core.law.gains.kd, 14.0 * d)
    core.configure(control_law='computed_torque', kp=[], kd=[], bandwidth=20.0, damping_ratio=1.0)
    np.testing.assert_allclose(core.law.gains.kp, 400.0)
    np.testing.assert_allclose(core.law.gains.kd, 40.0)
    assert core.check(bandwidth=0.0).startswith('bandwidth') and core.check(damping_ratio=-1.0)


def test_joints_order_of_explicit_gains_and_the_default_ones():
    model = rd.load_model('planar_2r')
    core = TorqueControllerCore(model, joints=['joint2', 'joint1'], control_law='pd', kd=[3.0, 4.0])
    core.on_state(['joint1', 'joint2'], [0.2, 0.4], [0.0, 0.0], [], now_ns=1)
    np.testing.assert_allclose(core.law.gains.kd, [4.0, 3.0])                # model order
    np.testing.assert_allclose(core.law.gains.kp, 400.0 * np.diag(model.mass_matrix([0.2, 0.4])))


def test_a_bandwidth_too_high_for_a_1_ms_loop_is_capped_and_still_stable():
    model = rd.load_model('ur5e')
    q0 = Simulator(model).q0
    kp, kd, w = bandwidth_gains(model, 'pd_gravity', q0, 200.0, 1.0)
    lam = coupling_factor(model.mass_matrix(q0))
    assert w < 200.0 and 2.0 * w * lam * CONTROL_PERIOD == pytest.approx(MAX_RATE_STEP)
    sim, worst, core = closed_loop('ur5e', 'pd_gravity', 1, bandwidth=200.0)
    assert sim.fault is None and worst < 1e-3 and np.abs(sim.qd).max() < 1e-6
    assert core.gain_info['capped'] and 'capped from 200' in core.gains_text()
    # the same bandwidth uncapped (explicit gains): the wrist never settles (1.7 rad/s after 2 s)
    d = np.diag(model.mass_matrix(q0))
    sim, _, _ = closed_loop('ur5e', 'pd_gravity', 1, kp=(200.0 ** 2 * d).tolist(), kd=(400.0 * d).tolist())
    assert sim.fault is not None or np.abs(sim.qd).max() > 0.1
    with pytest.raises(ControlConfigError, match='damping_ratio'):
        bandwidth_gains(model, 'pd', q0, 20.0, 0.0)


def _doc_command(text, command):
    """The ``-p name:=value`` arguments of the first ``command --ros-args`` line (with its
    continuation lines) of a doc."""
    lines = text.replace('\\\n', ' ').splitlines()
    line = next((x for x in lines if x.startswith(f'{command} --ros-args') and ' -p ' in x), None)
    assert line, f'no {command} command in the doc'
    words = shlex.split(line)
    return dict(words[i + 1].split(':=', 1) for i, w in enumerate(words) if w == '-p')


def test_the_pd_gravity_example_of_the_plant_doc_holds_in_both_modes():
    """doc/simulated_plant.md's closed loop by hand: its gains and initial positions, in the two
    plant modes, hold the arm for 2 s without a fault."""
    text = (REPO / 'doc' / 'simulated_plant.md').read_text()
    ctl = _doc_command(text, 'torque_controller')
    plant = _doc_command(text, 'simulated_plant')
    assert ctl['model'] == plant['model'] == 'ur5e' and ctl['control_law'] == 'pd_gravity'
    q0 = yaml.safe_load(plant['initial_positions'])
    gains = {k: yaml.safe_load(ctl[k]) for k in ('kp', 'kd') if k in ctl}
    for mode, delay in MODES.items():
        sim, worst, _ = closed_loop('ur5e', 'pd_gravity', delay, q0=q0, **gains)
        assert sim.fault is None, f'{mode}: {sim.fault}'
        assert worst < 5e-3, (mode, worst)


def test_a_damping_ratio_that_underflows_gives_finite_gains_not_a_division_by_zero():
    # found by the parameter fuzz: damping_ratio 5e-324 (> 0, accepted) made 2 * zeta * lambda *
    # period underflow to 0 and the cap divide by it: the controller died on the parameter set
    from robot_dynamics.control.gains import bandwidth_gains
    model = rd.load_model('planar_2r')
    for law in ('pd', 'pd_gravity', 'computed_torque'):
        kp, kd, w = bandwidth_gains(model, law, [0.3, -0.2], 20.0, 5e-324)
        assert w == 20.0 and np.all(np.isfinite(kp)) and np.all(np.isfinite(kd)), law
