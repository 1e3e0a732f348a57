r"""Figures of a control run, from aligned numpy arrays (no ROS, no plotting, no model).

Arrays are samples × joints, SI units (rad or m, rad/s, N m), time ``t`` in seconds. NaN marks a
sample where a signal is missing (e.g. a state the controller did not answer); every figure is
computed over the samples where its inputs exist.

* tracking error e = q_d − q: RMS √(mean e²), max |e|, final |e| (last sample with both);
* steps of the reference (a jump of at least ``threshold`` in one sample, then constant):
  rise time (10 % → 90 % of the jump), overshoot (peak beyond the target, % of the jump),
  2 % settling time (after which the response stays within 2 % of the jump around the target;
  "not settled" unless it stays there over the last 20 % of the data before the next step, at
  least 10 samples); crossings are interpolated linearly between samples;
* torque: peak |τ| and RMS per joint; saturation share = fraction of samples where the
  controller's saturation term is non-zero (or |τ| is at the effort limit);
* latency and loop period: percentiles (p50, p99, max) and jitter (standard deviation);
* mechanical power P_i = τ_i q̇_i (W), energy E_i = ∫ P_i dt (J, trapezoid rule), total = Σ_i;
  positive work ∫ max(P, 0) dt (what the actuators put in);
* acceleration q̈ from q̇ by a Savitzky–Golay derivative (local polynomial fit, smoothing finite
  differences) and the model residual r = τ_applied − τ_model, with its RMS, mean (bias), max,
  relative RMS (‖r‖/‖τ‖) and the least-squares scale s of the rigid-body torque
  (τ_applied − τ_friction ≈ s · τ_rigid): s = 0.91 means the arm behaves like the model with its
  masses and inertias times 0.91, i.e. the model is 1/0.91 = 1.10 times too heavy.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Optional

import numpy as np

SETTLING_BAND = 0.02
SETTLED_SHARE = 0.2        # "settled" needs the band held over the last 20 % of the window
SETTLED_SAMPLES = 10       # ... and for at least 10 samples
RISE_LOW, RISE_HIGH = 0.1, 0.9


def _finite_rows(*arrays):
    ok = np.ones(arrays[0].shape[0], dtype=bool)
    for a in arrays:
        ok &= np.isfinite(a).all(axis=tuple(range(1, a.ndim))) if a.ndim > 1 else np.isfinite(a)
    return ok


def rms(x, axis=0):
    """√(mean x²) along axis 0 of a (N, n) array, NaN rows ignored (without a copy when none)."""
    x = np.asarray(x, dtype=float)
    if not x.size:
        return np.full(x.shape[1:], np.nan)
    if x.ndim == 2 and axis == 0 and np.isfinite(x).all():
        return np.sqrt(np.einsum('ij,ij->j', x, x) / x.shape[0])
    return np.sqrt(np.nanmean(x * x, axis=axis))


def _take(a, ok):
    """a[ok]; a view, not a copy, when the wanted rows are one contiguous block (e.g. all but
    the last, after a shift)."""
    if ok.all():
        return a
    idx = np.flatnonzero(ok)
    if idx.size and idx[-1] - idx[0] + 1 == idx.size:
        return a[idx[0]:idx[-1] + 1]
    return a[ok]


MEDIAN_SAMPLES = 200000


# --- tracking -----------------------------------------------------------------------------------

def tracking_error(q, q_d) -> dict:
    """RMS, max |e| and final |e| of e = q_d − q per joint (arrays (n,)) and overall (floats:
    RMS over every joint and sample, the largest |e|, the largest final |e|); ``samples`` used."""
    e = np.asarray(q_d, float) - np.asarray(q, float)
    ok = _finite_rows(e)
    e = _take(e, ok)
    if e.shape[0] == 0:
        n = q.shape[1]
        nan = np.full(n, np.nan)
        return {'rms': nan, 'max': nan, 'final': nan, 'overall_rms': math.nan, 'overall_max': math.nan,
                'overall_final': math.nan, 'samples': 0}
    a = np.abs(e)
    return {'rms': rms(e), 'max': a.max(axis=0), 'final': a[-1],
            'overall_rms': float(np.sqrt(np.einsum('ij,ij->', e, e) / e.size)),
            'overall_max': float(a.max()), 'overall_final': float(a[-1].max()), 'samples': int(e.shape[0])}


# --- step responses -------------------------------------------------------------------------------

@dataclass
class StepResponse:
    """One step of one joint's reference and how the joint followed it (times in s from the step)."""

    joint: int
    index: int                 # sample of the jump
    time: float                # t of the jump
    start: float               # measured position at the jump
    target: float              # reference after the jump
    amplitude: float           # target − start
    rise_time: Optional[float]
    overshoot: float           # % of the amplitude (0 if none)
    settling_time: Optional[float]
    settled: bool
    window: float              # s of data after the step (up to the next step or the end)

    def to_dict(self):
        return asdict(self)


def detect_steps(q_d, threshold: float, flat_tolerance: float = 1e-9) -> list:
    """Jumps of the reference: (joint, index) where |q_d[k] − q_d[k−1]| >= threshold and the
    reference stays within ``flat_tolerance`` (relative to the jump, plus 1e-12) of q_d[k]
    until the next jump of that joint (a jump within a moving trajectory is not a step)."""
    q_d = np.asarray(q_d, float)
    out = []
    d = np.abs(np.diff(q_d, axis=0))
    for j in range(q_d.shape[1]):
        jumps = np.flatnonzero(np.nan_to_num(d[:, j], nan=0.0) >= threshold) + 1
        for i, k in enumerate(jumps):
            end = jumps[i + 1] if i + 1 < len(jumps) else q_d.shape[0]
            seg = q_d[k:end, j]
            seg = seg[np.isfinite(seg)]
            tol = flat_tolerance * abs(d[k - 1, j]) + 1e-12
            if seg.size and np.all(np.abs(seg - seg[0]) <= tol):
                out.append((j, int(k), int(end)))
    return out


def _first_crossing(t, s, level):
    """First time s(t) reaches ``level`` (interpolated), or None."""
    idx = np.flatnonzero(s >= level)
    if idx.size == 0:
        return None
    k = idx[0]
    if k == 0:
        return float(t[0])
    s0, s1 = s[k - 1], s[k]
    return float(t[k - 1] + (level - s0) / (s1 - s0) * (t[k] - t[k - 1]))


def step_response(t, q, q_d, joint, index, end) -> StepResponse:
    """Rise time, overshoot and 2 % settling time of the response ``q[index:end, joint]`` to the
    jump of ``q_d`` at ``index`` (see the module docstring)."""
    t = np.asarray(t, float)
    y = q[:, joint]
    k0 = index
    start = float(y[k0 - 1]) if k0 > 0 and math.isfinite(y[k0 - 1]) else float(y[k0])
    target = float(q_d[k0, joint])
    amp = target - start
    tt = t[k0:end] - t[k0]
    s = (y[k0:end] - start) / amp if amp != 0 else np.zeros(end - k0)
    ok = np.isfinite(s)
    tt, s = tt[ok], s[ok]
    window = float(tt[-1]) if tt.size else 0.0
    t10 = _first_crossing(tt, s, RISE_LOW)
    t90 = _first_crossing(tt, s, RISE_HIGH)
    rise = (t90 - t10) if (t10 is not None and t90 is not None) else None
    overshoot = float(max(0.0, (s.max() - 1.0) * 100.0)) if s.size else 0.0
    outside = np.flatnonzero(np.abs(s - 1.0) > SETTLING_BAND)
    if outside.size == 0:
        settling, settled = 0.0, True
    elif outside[-1] == s.size - 1 or (tt[-1] - tt[outside[-1]] < SETTLED_SHARE * window
                                       or s.size - 1 - outside[-1] < SETTLED_SAMPLES):
        settling, settled = None, False      # still outside, or back inside too recently to tell
    else:
        k = outside[-1]
        e0, e1 = abs(s[k] - 1.0), abs(s[k + 1] - 1.0)
        frac = (e0 - SETTLING_BAND) / (e0 - e1) if e0 != e1 else 1.0
        settling, settled = float(tt[k] + frac * (tt[k + 1] - tt[k])), True
    return StepResponse(joint, int(index), float(t[k0]), start, target, amp, rise, overshoot, settling,
                        settled, window)


# --- torque, saturation ------------------------------------------------------------------------

def torque_stats(tau) -> dict:
    """Peak |τ| and RMS per joint (NaN rows ignored)."""
    tau = np.asarray(tau, float)
    ok = _finite_rows(tau)
    if not ok.any():
        n = tau.shape[1]
        return {'peak': np.full(n, np.nan), 'rms': np.full(n, np.nan), 'samples': 0}
    t = _take(tau, ok)
    return {'peak': np.maximum(t.max(axis=0), -t.min(axis=0)), 'rms': rms(t), 'samples': int(ok.sum())}


def saturation_share(active) -> dict:
    """Share (0..1) of samples with saturation active, per joint and for any joint."""
    a = np.asarray(active, bool)
    if a.shape[0] == 0:
        return {'per_joint': np.full(a.shape[1], np.nan), 'any': math.nan}
    return {'per_joint': a.mean(axis=0), 'any': float(a.any(axis=1).mean())}


def saturation_from_terms(saturation_term, tau, rel_tol=1e-9):
    """Saturation is active where the controller's saturation term (commanded − unsaturated)
    is non-zero beyond rounding."""
    s = np.asarray(saturation_term, float)
    scale = np.maximum(1.0, np.abs(np.asarray(tau, float)))
    return np.nan_to_num(np.abs(s), nan=0.0) > rel_tol * np.nan_to_num(scale, nan=1.0)


def saturation_from_limits(tau, limits, rel_tol=1e-9):
    """Saturation is active where |τ| has reached the effort limit (finite limits only)."""
    lim = np.asarray(limits, float)
    t = np.nan_to_num(np.abs(np.asarray(tau, float)), nan=0.0)
    return np.isfinite(lim) & (t >= lim * (1.0 - rel_tol))


# --- timing --------------------------------------------------------------------------------------

def distribution(x) -> dict:
    """p50, p99, max, mean and standard deviation of the finite values (seconds stay seconds)."""
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return {'count': 0, 'p50': math.nan, 'p99': math.nan, 'max': math.nan, 'min': math.nan,
                'mean': math.nan, 'std': math.nan}
    p50, p99 = np.percentile(x, [50, 99])
    return {'count': int(x.size), 'p50': float(p50), 'p99': float(p99), 'max': float(x.max()),
            'min': float(x.min()), 'mean': float(x.mean()), 'std': float(x.std())}


def period_stats(times_ns) -> dict:
    """Loop period from event times (integer ns: differences are taken before any conversion to
    seconds, an epoch time in float64 is only good to ~0.2 µs): the periods' distribution in
    seconds, the nominal period (median), the jitter (standard deviation and p99 of
    |period − median|), the largest period (gaps) and the mean rate."""
    t = np.sort(np.asarray(times_ns, np.int64))
    if t.size < 3:
        return {'count': int(t.size), 'median': math.nan, 'mean': math.nan, 'jitter_std': math.nan,
                'jitter_p99': math.nan, 'max': math.nan, 'rate_hz': math.nan}
    p = np.diff(t).astype(float) / 1e9
    med = float(np.median(p))
    dev = np.abs(p - med)
    span = (t[-1] - t[0]) / 1e9
    return {'count': int(t.size), 'median': med, 'mean': float(p.mean()), 'jitter_std': float(p.std()),
            'jitter_p99': float(np.percentile(dev, 99)), 'max': float(p.max()),
            'rate_hz': float((t.size - 1) / span) if span > 0 else math.nan}


# --- power and energy ---------------------------------------------------------------------------

def power_energy(t, tau, qd) -> dict:
    """P = τ ⊙ q̇ per joint (W) and its integrals: net energy ∫P dt and positive work ∫max(P,0) dt
    per joint (J), totals over the joints, and the peak total power."""
    t = np.asarray(t, float)
    P = np.asarray(tau, float) * np.asarray(qd, float)
    ok = _finite_rows(P)
    t, P = _take(t, ok), _take(P, ok)
    if t.size < 2:
        n = P.shape[1]
        z = np.full(n, np.nan)
        return {'power': P, 'energy': z, 'positive_work': z, 'total_energy': math.nan,
                'total_positive_work': math.nan, 'peak_total_power': math.nan}
    dt = np.diff(t)[:, None]
    energy = np.sum(0.5 * (P[1:] + P[:-1]) * dt, axis=0)
    Pp = np.maximum(P, 0.0)
    work = np.sum(0.5 * (Pp[1:] + Pp[:-1]) * dt, axis=0)
    total = P.sum(axis=1)
    return {'power': P, 'energy': energy, 'positive_work': work, 'total_energy': float(energy.sum()),
            'total_positive_work': float(work.sum()), 'peak_total_power': float(np.abs(total).max())}


# --- acceleration and residual -----------------------------------------------------------------

def savgol_weights(window: int, polyorder: int, deriv: int = 1, delta: float = 1.0) -> np.ndarray:
    """(window, window) weights: row p gives the ``deriv``-th derivative at sample p of the
    least-squares polynomial of degree ``polyorder`` through the window (Savitzky–Golay)."""
    h = window // 2
    x = np.arange(window, dtype=float) - h
    powers = np.arange(polyorder + 1)
    fit = np.linalg.pinv(x[:, None] ** powers)                 # (order+1, window): samples -> coefficients
    k = powers[deriv:]
    fact = np.array([math.factorial(int(i)) // math.factorial(int(i - deriv)) for i in k], dtype=float)
    D = np.zeros((window, polyorder + 1))
    D[:, deriv:] = fact * x[:, None] ** (k - deriv)
    return D @ fit / delta ** deriv


def savgol_derivative(y, window: int, polyorder: int, delta: float, deriv: int = 1) -> np.ndarray:
    """Savitzky–Golay derivative of ``y`` (N, ...) along axis 0 with uniform spacing ``delta``:
    the polynomial fitted to each centred window, differentiated at its centre; the first and
    last half-windows use the polynomial of the first/last whole window (scipy's mode='interp')."""
    y = np.asarray(y, float)
    N = y.shape[0]
    W = savgol_weights(window, polyorder, deriv, delta)
    h = window // 2
    out = np.empty_like(y)
    flat = y.reshape(N, -1)
    kernel = W[h][::-1]
    inner = out.reshape(N, -1)
    for j in range(flat.shape[1]):          # one C convolution per column: no (N, w) temporary
        inner[h:N - h, j] = np.convolve(flat[:, j], kernel, mode='valid')
    out[:h] = np.tensordot(W[:h], y[:window], axes=(1, 0))
    out[N - h:] = np.tensordot(W[h + 1:], y[N - window:], axes=(1, 0))
    return out


def acceleration(t, qd, window: int = 11, polyorder: int = 3):
    """q̈ from q̇ by a Savitzky–Golay derivative over ``window`` samples (odd). Needs uniform
    sampling: if the steps vary by more than 1 %, q̇ is first differentiated with
    ``np.gradient`` on the real times and then smoothed. Returns (q̈, method)."""
    t = np.asarray(t, float)
    qd = np.asarray(qd, float)
    n = qd.shape[0]
    if n < 3:
        return np.full_like(qd, np.nan), 'too few samples'
    window = int(window) | 1
    window = min(window, n if n % 2 else n - 1)
    polyorder = min(polyorder, window - 1)
    dt = np.diff(t)
    h = float(np.median(dt))
    if h <= 0:
        raise ValueError('time stamps do not increase')
    uniform = np.max(np.abs(dt - h)) <= 0.01 * h
    if uniform:
        if window < 3 or polyorder < 1:
            return np.gradient(qd, t, axis=0), 'central differences'
        return (savgol_derivative(qd, window, polyorder, h),
                f'Savitzky-Golay derivative (window {window} samples = {window * h * 1e3:.3g} ms, order {polyorder})')
    g = np.gradient(qd, t, axis=0)
    if window >= 3 and polyorder >= 1:
        g = savgol_derivative(g, window, polyorder, 1.0, deriv=0)
    return g, f'np.gradient on non-uniform stamps, Savitzky-Golay smoothed (window {window})'


class ResidualStats:
    """Residual statistics accumulated block by block (each block is used while it is in the
    cache; see :func:`residual_stats` for the figures). ``add`` takes r = τ − τ_model, τ, τ_model
    and the friction part τ_f of τ_model (or None) for a block of rows; rows with a NaN in r
    are left out."""

    def __init__(self, n, rows=None):
        z = np.zeros(n)
        self.stride = max(1, (rows or 0) // MEDIAN_SAMPLES)    # rows kept for the median
        self.k = 0
        self.sum, self.r2, self.t2 = z.copy(), z.copy(), z.copy()
        self.max, self.min = np.full(n, -np.inf), np.full(n, np.inf)
        self.dots = np.zeros(5)     # τ·τm, τm·τm, τ·τf, τm·τf, τf·τf
        self.samples = []

    def add(self, r, tau, tau_model, tau_friction=None):
        ok = _finite_rows(r)
        r, tau, tm = _take(r, ok), _take(tau, ok), _take(tau_model, ok)
        if r.shape[0] == 0:
            return
        self.k += r.shape[0]
        self.sum += r.sum(axis=0)
        self.r2 += np.einsum('ij,ij->j', r, r)
        self.t2 += np.einsum('ij,ij->j', tau, tau)
        np.maximum(self.max, r.max(axis=0), out=self.max)
        np.minimum(self.min, r.min(axis=0), out=self.min)
        dot = lambda a, b: float(np.einsum('ij,ij->', a, b))      # noqa: E731
        self.dots[0] += dot(tau, tm)
        self.dots[1] += dot(tm, tm)
        if tau_friction is not None:
            f = _take(np.asarray(tau_friction, float), ok)
            self.dots[2] += dot(tau, f)
            self.dots[3] += dot(tm, f)
            self.dots[4] += dot(f, f)
        self.samples.append(np.abs(r[::self.stride]))

    def result(self) -> dict:
        if self.k == 0:
            n = self.sum.size
            z = np.full(n, np.nan)
            return {'rms': z, 'mean': z, 'max': z, 'median_abs': z, 'relative_rms': z, 'overall_rms': math.nan,
                    'overall_relative_rms': math.nan, 'mass_scale': math.nan, 'samples': 0}
        r_rms, t_rms = np.sqrt(self.r2 / self.k), np.sqrt(self.t2 / self.k)
        rr, tt = float(self.r2.sum()), float(self.t2.sum())
        num = self.dots[0] - self.dots[2] - self.dots[3] + self.dots[4]
        den = self.dots[1] - 2 * self.dots[3] + self.dots[4]
        sample = np.concatenate(self.samples)
        return {'rms': r_rms, 'mean': self.sum / self.k, 'max': np.maximum(self.max, -self.min),
                'median_abs': np.median(sample, axis=0),
                'relative_rms': r_rms / np.where(t_rms > 0, t_rms, np.nan),
                'overall_rms': math.sqrt(rr / (self.k * self.sum.size)),
                'overall_relative_rms': math.sqrt(rr / tt) if tt > 0 else math.nan,
                'mass_scale': num / den if den > 0 else math.nan, 'samples': int(self.k)}


def residual_stats(tau, tau_model, tau_friction=None, r=None) -> dict:
    """Statistics of r = τ − τ_model per joint (rms, mean, max |r|, median |r| (robust to the
    transients a sudden torque change leaves in a smoothed q̈), relative rms = rms(r)/rms(τ))
    and overall; and the least-squares mass scale s minimising ‖τ − τ_f − s (τ_model − τ_f)‖
    over every joint and sample (τ_f = the friction part of τ_model, zero if not given):
    s = Σ (τ − τ_f)(τ_model − τ_f) / Σ (τ_model − τ_f)², summed without temporaries. ``r`` may
    be given if already computed (rows with a NaN in r are left out)."""
    tau = np.asarray(tau, float)
    tau_model = np.asarray(tau_model, float)
    r = tau - tau_model if r is None else r
    acc = ResidualStats(tau.shape[1], rows=tau.shape[0])
    acc.add(r, tau, tau_model, tau_friction)
    return acc.result()


def shifted(a, lag):
    """a[k + lag] at row k (NaN past the end): a torque lined up with the state it acted on."""
    if not lag:
        return a
    out = np.full_like(a, np.nan)
    out[:a.shape[0] - lag] = a[lag:]
    return out
