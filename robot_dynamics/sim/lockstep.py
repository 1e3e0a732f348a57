r"""The lock-step protocol between the plant and its controller (pure: the node feeds it events).

The plant publishes state k, waits for the command that answers it, steps, publishes state k+1.
``std_msgs/Float64MultiArray`` carries no stamp, so an answer cannot name the state it answers:
the plant takes **the first command received after it published state k** as the answer to k
(reliable QoS delivers one writer's messages in order, and the controller sends exactly one
command per state it accepts).

What can go wrong, and what this protocol does about it:

* **Startup.** The first state is published only once the state topic has a subscriber and the
  command topic a publisher (the node checks the DDS matches). Matching is not symmetric in
  time: the controller's command writer may not have matched the plant's reader yet when its
  first answer goes out, and then that answer is lost.
* **No answer within ``timeout`` (wall seconds).** The plant publishes the *same* state k again
  (same stamp, same values) and keeps waiting. Every copy may be answered (the first copy was
  merely slow) or not (it was lost).
* **The late duplicate.** Two copies of k answered means two answers for k; taking the second
  as the answer to k+1 would shift every later command by one step, silently and for good.
  So once the plant has published k more than once, it does not step on the first answer:
  it **drains** — it keeps the first answer as the answer to k, discards every further one,
  and steps only when it has received one answer per copy, or when the line has been quiet
  for ``timeout`` (a copy was lost; each further answer restarts the quiet period). Only then
  is state k+1 published. A duplicate therefore desynchronises the loop only if it arrives
  more than ``timeout`` after the answer before it: the controller answers the copies of one
  state back to back from its queue, so that takes a controller stalled for ``timeout``
  between two callbacks (the default 0.5 s is above the longest stall seen on these VMs,
  325 ms). ``duplicates_discarded`` and ``lost_copies`` in the diagnostics show every time
  the drain was needed.
* **Commands nobody asked for** (before the first state, or while halted) are counted and
  dropped.

Counters (``counters``): ``published`` (states, copies included), ``republished``,
``answers`` (used as the answer to a state), ``duplicates_discarded``, ``lost_copies`` (copies
never answered, known when a drain times out), ``unsolicited``.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional

WAITING_FOR_PEERS = 'waiting_for_peers'
AWAITING_ANSWER = 'awaiting_answer'
DRAINING = 'draining'
HALTED = 'halted'

REPUBLISH = 'republish'


@dataclass(frozen=True)
class Advance:
    """Step with ``command`` (the first answer to the current state), then publish the next."""

    command: Any


class LockstepSync:
    """The plant side of the lock-step handshake. Times are in seconds on any monotonic clock.

    Drive it with :meth:`published` after every publication of the current state (first copy
    or a republication), :meth:`on_answer` for every command received, and :meth:`on_tick`
    periodically (a few times per ``timeout``). They return ``None``, :data:`REPUBLISH` (publish
    the current state again) or an :class:`Advance`.
    """

    def __init__(self, timeout: float):
        if not timeout > 0.0:
            raise ValueError(f'timeout must be > 0 s, got {timeout!r}')
        self.timeout = float(timeout)
        self.phase = WAITING_FOR_PEERS
        self.copies = 0          # publications of the current state
        self.received = 0        # answers received for it
        self._first = None
        self._last_publish = None
        self._quiet_until = None
        self.counters = {'published': 0, 'republished': 0, 'answers': 0, 'duplicates_discarded': 0,
                         'lost_copies': 0, 'unsolicited': 0}

    def published(self, now: float) -> None:
        """The node has just published (a copy of) the current state."""
        if self.phase in (WAITING_FOR_PEERS, HALTED):
            self.phase = AWAITING_ANSWER
        if self.copies:
            self.counters['republished'] += 1
        self.copies += 1
        self.counters['published'] += 1
        self._last_publish = now

    def on_answer(self, command, now: float) -> Optional[Advance]:
        if self.phase in (WAITING_FOR_PEERS, HALTED) or self.copies == 0:
            self.counters['unsolicited'] += 1
            return None
        self.received += 1
        if self.phase == AWAITING_ANSWER:
            self._first = command
            self.counters['answers'] += 1
            if self.received >= self.copies:
                return self._advance()
            self.phase = DRAINING
            self._quiet_until = now + self.timeout
            return None
        # draining: an answer to another copy of the same state
        self.counters['duplicates_discarded'] += 1
        if self.received >= self.copies:
            return self._advance()
        self._quiet_until = now + self.timeout
        return None

    def on_tick(self, now: float):
        if self.phase == AWAITING_ANSWER and self.copies and now - self._last_publish >= self.timeout:
            return REPUBLISH
        if self.phase == DRAINING and now >= self._quiet_until:
            self.counters['lost_copies'] += self.copies - self.received
            return self._advance()
        return None

    def halt(self) -> None:
        """Stop the exchange (the plant faulted): later commands are unsolicited until the next
        :meth:`published`."""
        self.phase = HALTED
        self.copies = self.received = 0
        self._first = None

    @property
    def waiting_since(self):
        """Wall time of the last publication of the current state (None before the first)."""
        return self._last_publish

    def _advance(self) -> Advance:
        command = self._first
        self.phase = AWAITING_ANSWER
        self.copies = self.received = 0
        self._first = None
        return Advance(command)
