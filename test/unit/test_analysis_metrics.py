"""The pure figures of robot_dynamics.analysis.metrics against signals whose figures are known in
closed form: a second-order step response, a delayed sine, constant and sinusoidal power, known
latency and period distributions, a Savitzky–Golay derivative equal to scipy's."""
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from robot_dynamics.analysis import metrics

DT = 1e-3


def second_order(t, wn, zeta):
    """Unit step response of wn² / (s² + 2 ζ wn s + wn²), t >= 0."""
    wd = wn * math.sqrt(1 - zeta**2)
    return 1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t))


def exact_figures(wn, zeta):
    f = lambda t, lvl: float(second_order(np.array(t), wn, zeta)) - lvl      # noqa: E731
    wd = wn * math.sqrt(1 - zeta**2)
    t_peak = math.pi / wd
    rise = brentq(f, 1e-9, t_peak, args=(0.9,)) - brentq(f, 1e-9, t_peak, args=(0.1,))
    overshoot = 100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))
    grid = np.arange(0, 10 / (zeta * wn), 1e-5)
    out = np.flatnonzero(np.abs(second_order(grid, wn, zeta) - 1) > 0.02)[-1]
    g = lambda t: abs(float(second_order(np.array(t), wn, zeta)) - 1) - 0.02   # noqa: E731
    settling = brentq(g, grid[out], grid[out + 1])
    return rise, overshoot, settling


@pytest.mark.parametrize('wn, zeta', [(20.0, 0.4), (35.0, 0.7), (12.0, 0.25)])
def test_step_response_of_a_second_order_system(wn, zeta):
    t = np.arange(0, 3.0, DT)
    k0 = 200                                        # the step at t = 0.2 s
    q_d = np.where(t >= t[k0] - 1e-12, 0.6, 0.1)[:, None]
    q = np.where(t >= t[k0] - 1e-12, 0.1 + 0.5 * second_order(t - t[k0], wn, zeta), 0.1)[:, None]
    steps = metrics.detect_steps(q_d, threshold=0.01)
    assert steps == [(0, k0, t.size)]
    r = metrics.step_response(t, q, q_d, *steps[0])
    rise, overshoot, settling = exact_figures(wn, zeta)
    assert (r.start, r.target, r.amplitude) == pytest.approx((0.1, 0.6, 0.5))
    assert r.rise_time == pytest.approx(rise, abs=2e-5)
    assert r.overshoot == pytest.approx(overshoot, abs=0.01)
    assert r.settled and r.settling_time == pytest.approx(settling, abs=1e-4)


def test_step_window_ends_at_the_next_step_and_unsettled():
    wn, zeta = 10.0, 0.2                             # settles in ~2 s: the next step comes first
    t = np.arange(0, 2.0, DT)
    q_d = np.where(t < 0.5, 0.0, np.where(t < 1.0, 1.0, -1.0))[:, None]
    q = np.where(t < 0.5, 0.0, second_order(np.clip(t - 0.5, 0, None), wn, zeta))
    q = np.where(t < 1.0, q, 0.0)[:, None]
    steps = metrics.detect_steps(q_d, 0.5)
    assert [s[1] for s in steps] == [500, 1000]
    r = metrics.step_response(t, q, q_d, *steps[0])
    assert not r.settled and r.settling_time is None
    assert r.window == pytest.approx(0.499)
    assert metrics.detect_steps(np.sin(t)[:, None] + q_d, 0.5) == []   # jumps inside a moving reference


def test_tracking_error_of_a_delayed_sine():
    A, f, delay = 0.4, 2.0, 0.002                    # 2 ms late: e = 2A sin(ω τ / 2) cos(ω (t - τ/2))
    w = 2 * math.pi * f
    t = np.arange(0, 3.0, DT)                        # six whole periods
    q_d = np.column_stack([A * np.sin(w * t), np.zeros_like(t)])
    q = np.column_stack([A * np.sin(w * (t - delay)), np.zeros_like(t)])
    e = metrics.tracking_error(q, q_d)
    amp = 2 * A * math.sin(w * delay / 2)
    assert e['rms'][0] == pytest.approx(amp / math.sqrt(2), rel=1e-9)
    assert e['max'][0] == pytest.approx(amp, rel=1e-12)
    assert e['final'][0] == pytest.approx(abs(amp * math.cos(w * (t[-1] - delay / 2))), rel=1e-9)
    assert e['rms'][1] == 0 and e['overall_rms'] == pytest.approx(amp / 2, rel=1e-9)
    q_d[::2] = np.nan                                # unanswered states are left out
    assert metrics.tracking_error(q, q_d)['samples'] == t.size // 2


def test_torque_and_saturation():
    tau = np.column_stack([np.linspace(-3, 5, 101), np.full(101, 2.0)])
    s = metrics.torque_stats(tau)
    assert s['peak'].tolist() == [5.0, 2.0] and s['rms'][1] == pytest.approx(2.0)
    sat_term = np.zeros((100, 2))
    sat_term[:15, 0] = -1.5
    sat_term[10:30, 1] = 0.25
    share = metrics.saturation_share(metrics.saturation_from_terms(sat_term, np.ones((100, 2))))
    assert share['per_joint'].tolist() == [0.15, 0.20] and share['any'] == pytest.approx(0.30)
    lim = metrics.saturation_from_limits(np.array([[80.0, 1.0], [-80.0, 40.0], [79.0, -40.0]]), [80.0, 40.0])
    assert lim.tolist() == [[True, False], [True, True], [False, True]]


def test_distribution_and_period_stats():
    lat = np.full(1000, 0.4e-3)
    lat[::50] = 2.0e-3                               # 2 % slow answers
    d = metrics.distribution(lat)
    assert d['p50'] == pytest.approx(0.4e-3) and d['p99'] == pytest.approx(2.0e-3) and d['max'] == 2.0e-3
    t0 = 1_750_000_000_000_000_000                   # epoch ns: float64 seconds would blur 0.1 µs
    periods = np.tile([900_000, 1_100_000], 500)
    p = metrics.period_stats(t0 + np.concatenate([[0], np.cumsum(periods)]))
    assert p['median'] == pytest.approx(1e-3) and p['jitter_std'] == pytest.approx(1e-4, rel=1e-9)
    assert p['max'] == pytest.approx(1.1e-3) and p['rate_hz'] == pytest.approx(1000.0)


def test_power_and_energy():
    t = np.arange(0, 2.0 + DT / 2, DT)               # four whole periods of 2 Hz
    w = 2 * math.pi * 2.0
    tau = np.column_stack([3.0 * np.sin(w * t), np.full_like(t, 2.0)])
    qd = np.column_stack([0.5 * np.sin(w * t), np.full_like(t, -0.25)])
    pe = metrics.power_energy(t, tau, qd)
    assert pe['energy'][0] == pytest.approx(3.0 * 0.5 / 2 * 2.0, rel=1e-6)     # ∫ ab sin² = ab T / 2
    assert pe['energy'][1] == pytest.approx(-0.5 * 2.0, rel=1e-12)             # braking joint
    assert pe['positive_work'][0] == pytest.approx(pe['energy'][0]) and pe['positive_work'][1] == 0
    assert pe['total_energy'] == pytest.approx(1.5 - 1.0, rel=1e-6)


def test_savgol_derivative_equals_scipy_and_differentiates_polynomials():
    from scipy.signal import savgol_filter
    rng = np.random.default_rng(0)
    y = rng.normal(size=(300, 3))
    for window, order in ((11, 3), (5, 2), (21, 4)):
        ours = metrics.savgol_derivative(y, window, order, DT)
        ref = savgol_filter(y, window, order, deriv=1, delta=DT, axis=0, mode='interp')
        np.testing.assert_allclose(ours, ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())
    t = np.arange(0, 0.5, DT)
    qd = 2 - 3 * t + 4 * t**2 - t**3                 # cubic: exact for order 3, edges included
    acc, method = metrics.acceleration(t, qd[:, None])
    np.testing.assert_allclose(acc[:, 0], -3 + 8 * t - 3 * t**2, atol=1e-7)
    assert 'Savitzky-Golay' in method


def test_residual_statistics_and_mass_scale():
    rng = np.random.default_rng(2)
    rigid = rng.normal(size=(500, 3)) * [5.0, 2.0, 1.0]
    friction = 0.1 * np.sign(rng.normal(size=(500, 3)))
    tau = 0.9 * rigid + friction                     # the arm is 0.9 x the model
    r = metrics.residual_stats(tau, rigid + friction, friction)
    assert r['mass_scale'] == pytest.approx(0.9, rel=1e-12)
    np.testing.assert_allclose(r['rms'], 0.1 * np.sqrt(np.mean(rigid**2, axis=0)), rtol=1e-12)
    np.testing.assert_allclose(r['mean'], -0.1 * rigid.mean(axis=0), rtol=1e-9)
