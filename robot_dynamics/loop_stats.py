"""Loop statistics for diagnostics, of the controller and of the plant; cheap on the hot path.

* :class:`Window`, :class:`Period`: the controller's compute, callback and latency times and its
  period: samples go into a preallocated ring (one store and one increment), summaries are
  computed when a report is built.
* :class:`LoopStats`: a real-time plant's period jitter (a histogram of |error| in 1 µs bins up
  to 50 ms, one more bin above: percentiles over hours cost nothing per step and ~0.1 ms to read)
  and its share of answered cycles (a *cycle* is the time from publishing a state to the next
  step; it is *answered* when a new command arrived within it, i.e. the step applies the
  controller's answer to the state just published rather than an older command).

No rclpy here.
"""
from __future__ import annotations

import numpy as np


class Window:
    """The last ``capacity`` samples of one quantity (e.g. µs), plus a running count.

    ``add(x)`` costs a store and an increment; ``summary()`` returns count (this window),
    mean, median, p99 and max of the samples added since the previous ``summary(reset=True)``
    (at most ``capacity`` of them), or None when there were none.
    """

    def __init__(self, capacity: int = 4096):
        self.buf = np.zeros(capacity)
        self.capacity = capacity
        self.i = 0           # samples in this window
        self.total = 0       # samples ever

    def add(self, x: float):
        self.buf[self.i % self.capacity] = x
        self.i += 1

    def summary(self, reset: bool = True):
        k = min(self.i, self.capacity)
        count = self.i
        if reset:
            self.total += self.i
            self.i = 0
        if k == 0:
            return None
        # one sort, then numpy's default (linear) quantile by hand: np.median + np.percentile cost
        # ~0.25 ms a window here, and the report is built in the control thread
        a = np.sort(self.buf[:k])
        return {'count': count, 'mean': float(a.mean()), 'median': _quantile(a, 0.5),
                'p99': _quantile(a, 0.99), 'max': float(a[-1])}


def _quantile(sorted_a: np.ndarray, q: float) -> float:
    """``np.quantile(a, q)`` (method 'linear') of an already sorted, non-empty array."""
    pos = q * (sorted_a.size - 1)
    lo = int(pos)
    hi = min(lo + 1, sorted_a.size - 1)
    return float(sorted_a[lo] + (sorted_a[hi] - sorted_a[lo]) * (pos - lo))


class Period:
    """Intervals between successive events (steady-clock ns in, seconds out): their mean
    (the period), standard deviation (the jitter) and extremes over the window."""

    def __init__(self, capacity: int = 4096):
        self.window = Window(capacity)
        self._last = None

    def tick(self, t_ns: int):
        last, self._last = self._last, t_ns
        if last is not None:
            self.window.add((t_ns - last) * 1e-9)

    def summary(self, reset: bool = True):
        k = min(self.window.i, self.window.capacity)
        a = self.window.buf[:k].copy()
        s = self.window.summary(reset)
        if s is None:
            return None
        s['std'] = float(a.std())
        s['min'] = float(a.min())
        return s


BIN_US = 1.0
N_BINS = 50_000


class LoopStats:
    def __init__(self, period: float):
        self.period = float(period)
        self.hist = np.zeros(N_BINS + 1, dtype=np.int64)
        self.last_tick = None
        self.ticks = 0
        self.max_error = 0.0
        self.cycles = 0
        self.answered = 0
        self._cycle_open = False
        self._answer_seen = False

    def tick(self, now: float) -> None:
        """A step happens at wall time ``now`` (s): closes the open cycle, records the period."""
        if self._cycle_open:
            self.cycles += 1
            if self._answer_seen:
                self.answered += 1
            self._cycle_open = False
        if self.last_tick is not None:
            err = abs(now - self.last_tick - self.period) * 1e6
            if err > self.max_error:
                self.max_error = err
            i = int(err / BIN_US)
            self.hist[i if i < N_BINS else N_BINS] += 1
        self.last_tick = now
        self.ticks += 1

    def state_published(self) -> None:
        self._cycle_open = True
        self._answer_seen = False

    def command_arrived(self) -> None:
        if self._cycle_open:
            self._answer_seen = True

    def restart(self) -> None:
        """Forget the previous tick (after a pause), so the gap is not counted as jitter."""
        self.last_tick = None

    @property
    def answered_share(self) -> float:
        return self.answered / self.cycles if self.cycles else float('nan')

    def jitter_percentile(self, p: float) -> float:
        """The p-th percentile (0..100) of |period − nominal| in µs (upper edge of its bin;
        inf if it falls above 50 ms; nan before two ticks)."""
        total = int(self.hist.sum())
        if total == 0:
            return float('nan')
        rank = max(1, int(np.ceil(p / 100.0 * total)))
        i = int(np.searchsorted(np.cumsum(self.hist), rank))
        return float('inf') if i >= N_BINS else (i + 1) * BIN_US

    def summary(self) -> dict:
        return {'ticks': self.ticks, 'cycles': self.cycles, 'answered': self.answered,
                'answered_share': self.answered_share,
                'jitter_p50_us': self.jitter_percentile(50.0),
                'jitter_p99_us': self.jitter_percentile(99.0), 'jitter_max_us': self.max_error}
