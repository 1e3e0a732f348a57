"""analyze_bag on bags written in the test from signals whose figures are known: a second-order
step response, a delayed sine with sinusoidal power, a known latency pattern on both kinds of
clocks, an arm driven along an analytic trajectory whose model is deliberately 10 % too heavy
(the residual is predicted: r = τ − 1.1 τ), and a closed loop simulated like the plant node
(applied torque published one state late). Plus the report files, the CLI, the comparison and the
messages for bags that cannot be analysed."""
import json
import math
import shutil

import numpy as np
import pytest

from robot_dynamics import load_model
from robot_dynamics.analysis import analyze_bag, compare_reports, write_run_bag
from robot_dynamics.bag.errors import MissingTopicsError, NotABagError
from robot_dynamics.cli.analyze import main as analyze_main

DT_NS = 1_000_000
EPOCH = 1_750_000_000_000_000_000
JOINTS = ['joint1', 'joint2']


def second_order(t, wn, zeta):
    wd = wn * math.sqrt(1 - zeta**2)
    return 1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t))


@pytest.fixture(scope='module')
def planar():
    return load_model('planar_2r')


def test_step_sine_power_and_latency_through_a_bag(tmp_path):
    N = 3000
    k = np.arange(N)
    stamp = EPOCH + k * DT_NS                       # stamps on the recorder's clock
    t = k * 1e-3
    wn, zeta = 25.0, 0.5
    q_d = np.column_stack([np.where(k >= 500, 0.8, 0.2), 0.3 * np.sin(2 * math.pi * t)])
    q = np.column_stack([np.where(k >= 500, 0.2 + 0.6 * second_order(np.clip(t - 0.5, 0, None), wn, zeta), 0.2),
                         0.3 * np.sin(2 * math.pi * (t - 0.004))])
    qd = np.column_stack([np.zeros(N), 0.5 * np.sin(4 * math.pi * t)])
    tau = np.column_stack([np.full(N, 1.0), 2.0 * np.sin(4 * math.pi * t)])
    lat_ns = np.where(k % 100 == 0, 2_000_000, 300_000)       # 1 % slow answers
    js_log = stamp + 50_000
    write_run_bag(tmp_path / 'run', joints=JOINTS, stamp_ns=stamp, q=q, qd=qd, tau=tau, log_ns=js_log,
                  q_d=q_d, qd_d=np.zeros_like(q_d), tau_cmd=tau, cs_log_ns=stamp + lat_ns)
    s = analyze_bag(tmp_path / 'run', step_threshold=0.1)
    f = s.figures
    assert f['samples'] == N and f['reference'] == 'controller_state'
    (step,) = f['steps']
    assert step['joint'] == 'joint1' and step['time'] == pytest.approx(0.5)
    overshoot = 100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))
    assert step['overshoot'] == pytest.approx(overshoot, abs=0.01)
    from scipy.optimize import brentq
    y = lambda x, lvl: float(second_order(np.array(x), wn, zeta)) - lvl       # noqa: E731
    rise = brentq(y, 1e-9, 0.2, args=(0.9,)) - brentq(y, 1e-9, 0.2, args=(0.1,))
    assert step['rise_time'] == pytest.approx(rise, abs=2e-5) and step['settled']
    amp = 2 * 0.3 * math.sin(2 * math.pi * 0.004 / 2)
    assert f['tracking']['rms']['joint2'] == pytest.approx(amp / math.sqrt(2), rel=2e-3)
    assert f['tracking']['max']['joint2'] == pytest.approx(amp, rel=1e-3)
    assert f['power']['energy_J']['joint2'] == pytest.approx(2.0 * 0.5 / 2 * (N - 1) * 1e-3, rel=2e-3)
    assert f['power']['energy_J']['joint1'] == 0.0
    lat = f['latency']
    assert lat['method'].startswith('receive time of controller_state - stamp')
    assert (lat['p50_ms'], lat['max_ms'], lat['count']) == (pytest.approx(0.3), pytest.approx(2.0), N)
    assert lat['p99_ms'] == pytest.approx(0.3 + 0.01 * 1.7, abs=0.02)    # between the two populations
    loop = f['loop']['joint_states_received']
    assert loop['median'] == pytest.approx(1.0) and loop['jitter_std'] == pytest.approx(0.0, abs=1e-9)
    assert f['loop']['unanswered_states'] == 0
    assert f['residual'] is None and any('no model' in n for n in f['notes'])


def test_latency_when_the_stamps_are_simulated_time(tmp_path):
    N = 500
    k = np.arange(N)
    stamp = k * DT_NS                                 # simulated time from 0
    js_log = EPOCH + 7 * 10**9 + stamp + np.where(k % 2, 40_000, 60_000)
    q = np.zeros((N, 2))
    write_run_bag(tmp_path / 'sim', joints=JOINTS, stamp_ns=stamp, q=q, qd=q, tau=q, log_ns=js_log,
                  q_d=q, qd_d=q, tau_cmd=q, cs_log_ns=js_log + 450_000)
    lat = analyze_bag(tmp_path / 'sim').figures['latency']
    assert 'receive time of the state it answers' in lat['method']
    assert lat['p50_ms'] == pytest.approx(0.45) and lat['max_ms'] == pytest.approx(0.45)


def test_a_cartesian_impedance_run_has_no_joint_tracking_figures_but_its_torques_and_latency(tmp_path):
    """controller_state of cartesian_impedance carries effort only (no joint reference): the
    analysis said "tracking RMS 0" when that law published the measured q as q_d; now it gives no
    joint tracking figures and says why, and still the commanded torque and the latency."""
    N = 400
    stamp = EPOCH + np.arange(N) * DT_NS
    q = np.column_stack([np.linspace(0.0, 0.4, N), np.zeros(N)])
    tau = np.column_stack([np.full(N, 2.0), np.full(N, -1.0)])
    write_run_bag(tmp_path / 'ci', joints=JOINTS, stamp_ns=stamp, q=q, qd=np.zeros_like(q), tau=tau,
                  q_d=q, tau_cmd=tau, cs_log_ns=stamp + 250_000, joint_reference=False)
    s = analyze_bag(tmp_path / 'ci', out_dir=tmp_path / 'report')
    f = s.figures
    assert f['reference'] == 'controller_state' and f['tracking'] is None and f['steps'] == []
    assert any('no joint reference' in n and 'cartesian_impedance' in n for n in f['notes'])
    assert f['torque']['commanded']['peak'] == {'joint1': 2.0, 'joint2': 1.0}
    assert f['latency']['p50_ms'] == pytest.approx(0.25) and f['loop']['unanswered_states'] == 0
    assert not (tmp_path / 'report' / 'errors.png').exists() and (tmp_path / 'report' / 'torques.png').exists()
    assert 'tracking RMS' not in (tmp_path / 'report' / 'report.md').read_text()


def test_latency_from_send_times_is_never_negative_when_the_recorder_gets_a_state_late(tmp_path):
    """Simulated-time stamps, and the recorder receives every 10th state 5 ms late, after the
    controller's answer to it: the receive times differ by -4.5 ms there, the send times (the
    publishers' source timestamps, written as publish_time) always by the controller's 0.4 ms."""
    N = 500
    k = np.arange(N)
    stamp = k * DT_NS
    js_pub = EPOCH + 7 * 10**9 + stamp
    js_log = js_pub + np.where(k % 10 == 0, 5_000_000, 50_000)
    cs_pub = js_pub + 400_000
    cs_log = cs_pub + 100_000
    q = np.zeros((N, 2))
    write_run_bag(tmp_path / 'late', joints=JOINTS, stamp_ns=stamp, q=q, qd=q, tau=q, log_ns=js_log,
                  pub_ns=js_pub, q_d=q, qd_d=q, tau_cmd=q, cs_log_ns=cs_log, cs_pub_ns=cs_pub)
    assert ((cs_log - js_log) < 0).sum() == N // 10          # what the receive times would say
    lat = analyze_bag(tmp_path / 'late').figures['latency']
    assert 'send time of controller_state' in lat['method']
    assert lat['min_ms'] == pytest.approx(0.4) and lat['max_ms'] == pytest.approx(0.4)


def trajectory(N, dt=1e-3):
    t = np.arange(N) * dt
    w1, w2 = 2 * math.pi * 0.7, 2 * math.pi * 1.1
    q = np.column_stack([0.6 * np.sin(w1 * t), 0.8 * np.sin(w2 * t + 0.3) - 0.4])
    qd = np.column_stack([0.6 * w1 * np.cos(w1 * t), 0.8 * w2 * np.cos(w2 * t + 0.3)])
    qdd = np.column_stack([-0.6 * w1**2 * np.sin(w1 * t), -0.8 * w2**2 * np.sin(w2 * t + 0.3)])
    return t, q, qd, qdd


def test_mass_mismatch_residual_is_predicted(tmp_path, planar):
    N = 4000
    _t, q, qd, qdd = trajectory(N)
    tau = np.array([planar.inverse_dynamics(a, b, c) for a, b, c in zip(q, qd, qdd)])
    stamp = np.arange(N, dtype=np.int64) * DT_NS
    write_run_bag(tmp_path / 'arm', joints=list(planar.joint_names), stamp_ns=stamp, q=q, qd=qd, tau=tau,
                  log_ns=EPOCH + stamp, model='planar_2r')
    right = analyze_bag(tmp_path / 'arm')                 # the model the recorder stored
    assert right.figures['model']['from'].startswith('bag')
    res = right.figures['residual']
    for j in planar.joint_names:
        assert res['rms'][j] < 1e-4 * np.sqrt(np.mean(tau**2))
    assert res['mass_scale'] == pytest.approx(1.0, abs=1e-6)
    heavy = planar.scaled(1.1)
    wrong = analyze_bag(tmp_path / 'arm', model=heavy).figures['residual']
    # planar_2r has no friction or armature: r = τ − 1.1 τ = −0.1 τ exactly (up to q̈ estimation)
    for i, j in enumerate(planar.joint_names):
        assert wrong['rms'][j] == pytest.approx(0.1 * np.sqrt(np.mean(tau[:, i] ** 2)), rel=1e-3)
        assert wrong['mean'][j] == pytest.approx(-0.1 * tau[:, i].mean(), rel=1e-3, abs=1e-4)
        assert wrong['relative_rms'][j] == pytest.approx(0.1, rel=1e-3)
    assert wrong['mass_scale'] == pytest.approx(1 / 1.1, rel=1e-4)
    assert wrong['inverse_dynamics_rate'] > 0


def simulate(true_model, ctrl_model, N=3000, dt=1e-3, kp=(300.0, 150.0), kd=(30.0, 15.0)):
    """PD + gravity compensation (with ctrl_model) on true_model, semi-implicit Euler; state k is
    published with the torque applied from k-1 to k, like the simulated_plant node."""
    t, qr, qrd, _ = trajectory(N, dt)
    kp, kd = np.array(kp), np.array(kd)
    lim = true_model.limits.effort
    x, v, applied = qr[0].copy(), qrd[0].copy(), np.zeros(2)
    out = {k: np.zeros((N, 2)) for k in ('q', 'qd', 'tau', 'cmd', 'fb', 'grav', 'sat')}
    for k in range(N):
        out['q'][k], out['qd'][k], out['tau'][k] = x, v, applied
        fb = kp * (qr[k] - x) + kd * (qrd[k] - v)
        g = ctrl_model.gravity_torque(x)
        u = np.clip(fb + g, -lim, lim)
        out['cmd'][k], out['fb'][k], out['grav'][k], out['sat'][k] = u, fb, g, u - (fb + g)
        v = v + dt * true_model.forward_dynamics(x, v, u)
        x = x + dt * v
        applied = u
    return t, qr, qrd, out


def test_closed_loop_like_the_plant_node(tmp_path, planar):
    t, qr, qrd, sim = simulate(planar, planar)
    N = t.size
    stamp = np.arange(N, dtype=np.int64) * DT_NS
    js_log = EPOCH + stamp + 80_000
    write_run_bag(tmp_path / 'loop', joints=list(planar.joint_names), stamp_ns=stamp, q=sim['q'], qd=sim['qd'],
                  tau=sim['tau'], log_ns=js_log, q_d=qr, qd_d=qrd, tau_cmd=sim['cmd'], cs_log_ns=js_log + 250_000,
                  terms={'feedback': sim['fb'], 'gravity': sim['grav'], 'saturation': sim['sat']}, model='planar_2r')
    f = analyze_bag(tmp_path / 'loop', out_dir=tmp_path / 'report').figures
    res = f['residual']
    assert res['effort_lag'] == 1 and 'best match' in res['effort_lag_method']
    assert res['overall_relative_rms'] < 0.01          # only the q̈ estimate differs from the plant's
    assert res['mass_scale'] == pytest.approx(1.0, abs=0.005)
    sat = (np.abs(sim['sat']) > 0)
    assert f['saturation']['method'].startswith('controller_terms')
    assert f['saturation']['per_joint']['joint1'] == pytest.approx(sat[:, 0].mean())
    assert f['latency']['p50_ms'] == pytest.approx(0.25)
    err = qr - sim['q']
    assert f['tracking']['rms']['joint2'] == pytest.approx(np.sqrt(np.mean(err[:, 1] ** 2)))
    assert f['tracking']['final']['joint1'] == pytest.approx(abs(err[-1, 0]))
    # and with a model 10 % too heavy the fitted scale says so
    heavy = analyze_bag(tmp_path / 'loop', model=planar.scaled(1.1)).figures['residual']
    assert heavy['mass_scale'] == pytest.approx(1 / 1.1, rel=0.01)
    # the report folder
    out = tmp_path / 'report'
    for name in ('report.md', 'summary.json', 'series.csv', 'positions.png', 'errors.png', 'torques.png',
                 'terms.png', 'latency.png', 'residual.png'):
        assert (out / name).stat().st_size > 0, name
    assert json.loads((out / 'summary.json').read_text())['residual']['effort_lag'] == 1
    md = (out / 'report.md').read_text()
    assert '## Headline' in md and '## Model residual' in md and 'tracking RMS' in md
    csv = np.genfromtxt(out / 'series.csv', delimiter=',', names=True)
    assert csv.shape == (N,) and 'e_joint1' in csv.dtype.names and 'latency_ms' in csv.dtype.names
    np.testing.assert_allclose(csv['q_joint2'], sim['q'][:, 1], rtol=1e-9, atol=1e-12)


def test_cli_prints_the_table_and_compares_two_runs(tmp_path, planar, capsys):
    for name, gains in (('soft', ((100.0, 50.0), (10.0, 5.0))), ('stiff', ((900.0, 450.0), (60.0, 30.0)))):
        t, qr, qrd, sim = simulate(planar, planar, N=1500, kp=gains[0], kd=gains[1])
        stamp = np.arange(t.size, dtype=np.int64) * DT_NS
        write_run_bag(tmp_path / name, joints=list(planar.joint_names), stamp_ns=stamp, q=sim['q'], qd=sim['qd'],
                      tau=sim['tau'], log_ns=EPOCH + stamp, q_d=qr, qd_d=qrd, tau_cmd=sim['cmd'],
                      cs_log_ns=EPOCH + stamp + 300_000, model='planar_2r')
    assert analyze_main([str(tmp_path / 'soft'), str(tmp_path / 'stiff'), '--compare', '-o', str(tmp_path / 'cmp'),
                         '--no-plots', '--labels', 'soft', 'stiff']) == 0
    out = capsys.readouterr().out
    assert out.count('tracking RMS [rad]') == 2 and 'comparison:' in out
    soft = json.loads((tmp_path / 'cmp' / 'soft' / 'summary.json').read_text())
    stiff = json.loads((tmp_path / 'cmp' / 'stiff' / 'summary.json').read_text())
    assert stiff['tracking']['overall_rms'] < soft['tracking']['overall_rms']
    cmp = json.loads((tmp_path / 'cmp' / 'comparison.json').read_text())
    assert cmp['runs'] == ['soft', 'stiff']
    assert cmp['figures']['tracking RMS [rad]'] == {'soft': soft['tracking']['overall_rms'],
                                                    'stiff': stiff['tracking']['overall_rms']}
    md = (tmp_path / 'cmp' / 'comparison.md').read_text()
    assert '| figure | soft | stiff |' in md
    # the Python API takes report folders as well, and draws overlays from in-memory summaries
    path = compare_reports([analyze_bag(tmp_path / 'soft'), tmp_path / 'cmp' / 'stiff'], tmp_path / 'cmp2',
                           labels=['a', 'b'])
    assert (tmp_path / 'cmp2' / 'compare_errors.png').exists() and 'a' in path.read_text()


def test_messages_for_bags_that_cannot_be_analysed(tmp_path, capsys):
    with pytest.raises(NotABagError, match='does not exist'):
        analyze_bag(tmp_path / 'missing')
    q = np.zeros((10, 2))
    write_run_bag(tmp_path / 'only_cs', joints=JOINTS, stamp_ns=np.arange(10) * DT_NS, q=q)
    src = tmp_path / 'only_cs'
    # a bag without joint_states: rename the topic in a copy written by hand
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64MultiArray

    from robot_dynamics.bag.writer import BagWriter
    with BagWriter(tmp_path / 'no_js') as w:
        w.add_topic('/effort_commands', 'std_msgs/msg/Float64MultiArray')
        w.write('/effort_commands', serialize_message(Float64MultiArray(data=[1.0])), EPOCH)
    with pytest.raises(MissingTopicsError) as exc:
        analyze_bag(tmp_path / 'no_js')
    assert 'missing topic(s) joint_states' in str(exc.value)
    assert '/effort_commands (std_msgs/msg/Float64MultiArray, 1)' in str(exc.value)
    assert analyze_main([str(tmp_path / 'no_js')]) == 1
    assert 'missing topic(s) joint_states' in capsys.readouterr().err
    # a truncated recording is analysed, and says so
    N = 4000
    stamp = np.arange(N, dtype=np.int64) * DT_NS
    qq = np.column_stack([np.linspace(0, 1, N), np.zeros(N)])
    write_run_bag(tmp_path / 'long', joints=JOINTS, stamp_ns=stamp, q=qq, qd=qq, tau=qq, q_d=qq, tau_cmd=qq,
                  chunk_size=16 * 1024)
    cut = tmp_path / 'cut'
    shutil.copytree(tmp_path / 'long', cut)
    (cut / 'metadata.yaml').unlink()
    (cut / 'long_0.mcap').rename(cut / 'cut_0.mcap')
    with open(cut / 'cut_0.mcap', 'r+b') as f:
        f.truncate(f.seek(0, 2) // 2)
    s = analyze_bag(cut)
    assert 0 < s.figures['samples'] < N
    assert s.figures['notes'][0].startswith('the bag was not closed')
    assert not s.figures['bag']['closed'] and src.exists()


@pytest.mark.parametrize('stamped', [True, False])
def test_the_setpoint_reference_is_held_by_stamp_or_for_unstamped_ones_by_receive_time(tmp_path, stamped):
    """No controller_state: the setpoint topic is the reference. Simulated-time states from stamp 0;
    setpoints q_d = 0.1 then 0.3 from t = 0.1 s and 0.3 s, stamped on that clock or unstamped (0)
    and received then. An unstamped setpoint used to count as "on the states' clock" (a zero lies
    in its range), putting the last one in force from the first state (RMS 0.3)."""
    N = 500
    stamp = np.arange(N) * DT_NS
    js_log = EPOCH + stamp
    q = np.zeros((N, 2))
    t_sp = np.array([100, 300]) * DT_NS
    write_run_bag(tmp_path / 'sp', joints=JOINTS, stamp_ns=stamp, q=q, qd=q, tau=q, log_ns=js_log,
                  setpoint={'stamp_ns': t_sp if stamped else np.zeros(2, np.int64), 'log_ns': EPOCH + t_sp,
                            'q': np.array([[0.1, 0.0], [0.3, 0.0]])})
    f = analyze_bag(tmp_path / 'sp').figures
    assert f['reference'] == ('setpoint (by stamp)' if stamped else 'setpoint (by receive time)')
    tr = f['tracking']
    assert tr['samples'] == 400
    assert tr['rms']['joint1'] == pytest.approx(math.sqrt((200 * 0.1 ** 2 + 200 * 0.3 ** 2) / 400), rel=1e-12)
    assert tr['max']['joint1'] == pytest.approx(0.3) and tr['rms']['joint2'] == 0.0
