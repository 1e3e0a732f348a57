"""Cheap loop statistics for diagnostics: samples go into a preallocated ring on the hot path
(one store and one increment), summaries are computed when a report is built.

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
