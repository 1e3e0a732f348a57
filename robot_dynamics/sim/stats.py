"""Loop statistics of a real-time plant: period jitter and the share of answered cycles.

* jitter: the wall time between two consecutive steps minus the nominal period, kept as a
  histogram of |error| in 1 µs bins up to 50 ms (one more bin above), so percentiles over hours
  cost nothing per step and ~0.1 ms to read;
* answered cycles: a *cycle* is the time from publishing a state to the next step; it is
  *answered* when a new command arrived within it, i.e. the step applies the controller's
  answer to the state just published rather than an older command.
"""
from __future__ import annotations

import numpy as np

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
