"""A lean receive loop for nodes on a 1 kHz path: the one ``run_node`` uses instead of ``rclpy.spin``.

rclpy's ``SingleThreadedExecutor`` builds a new wait set around every callback: it walks every
entity of the node (subscriptions, timers, services, QoS-event handlers), enters each handle,
waits, then wraps the ready callback in a task. Here that costs 100–200 µs of wall time per
message, more than everything the torque controller computes, and it sits on the path of every
``joint_states`` → ``effort_commands`` round trip (``bench/bench_controller_latency.py``).

:func:`spin` keeps one wait set and does what the executor does for the entities that carry the
traffic, itself:

* **subscriptions**: ``take_message`` then the callback (with the ``MessageInfo`` when the
  callback takes two arguments), every subscription of the node;
* **timers**: ``call_timer`` then the callback;
* **services and clients**: when one of them is ready, one ``spin_once`` of a helper
  ``SingleThreadedExecutor`` on the same node serves it (parameter services, ``~/reset``);
* **waitables and guard conditions** (the QoS-event handlers of publishers and subscriptions,
  which only log; a guard is consumed by the wait that sees it, so it is left to the helper):
  served by that helper every ``chores_period`` seconds.

Callbacks run in the calling thread, one at a time, in the order subscriptions then timers.
Entities created or destroyed by a callback are picked up on the next wait. The loop ends when
the context shuts down (SIGINT, SIGTERM, ``rclpy.shutdown``) or ``stop`` (a ``threading.Event``)
is set; either is noticed within 0.1 s. If this rclpy has no ``WaitSet`` the helper executor
spins instead, so the node behaves the same, only slower.
"""
from __future__ import annotations

import time

WAIT_MAX_S = 0.1


def spin(node, stop=None, chores_period: float = 0.25) -> None:
    """Serve ``node`` until its context shuts down or ``stop`` is set (see the module docstring)."""
    from rclpy.executors import SingleThreadedExecutor

    helper = SingleThreadedExecutor(context=node.context)
    helper.add_node(node)
    try:
        try:
            from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
            wait_set_type = _rclpy.WaitSet
            invalid = _rclpy.InvalidHandle
        except (ImportError, AttributeError):
            wait_set_type = None
        if wait_set_type is None:
            while node.context.ok() and not (stop is not None and stop.is_set()):
                helper.spin_once(timeout_sec=WAIT_MAX_S)
            return
        _Loop(node, helper, wait_set_type, invalid, chores_period).run(stop)
    finally:
        helper.shutdown(timeout_sec=0)


class _Loop:
    def __init__(self, node, helper, wait_set_type, invalid, chores_period):
        self.node, self.helper = node, helper
        self.wait_set_type, self.invalid = wait_set_type, invalid
        self.chores_period = float(chores_period)
        self.ws, self.capacity = None, None

    def _wait_set(self, counts):
        if counts != self.capacity:
            self.ws = self.wait_set_type(*counts, 0, self.node.context.handle)
            self.capacity = counts
        return self.ws

    def run(self, stop):
        from rclpy.subscription import Subscription

        node, helper, ctx = self.node, self.helper, self.node.context
        message_only = Subscription.CallbackType.MessageOnly
        invalid = self.invalid
        next_chores = time.monotonic()
        while ctx.ok() and not (stop is not None and stop.is_set()):
            now = time.monotonic()
            if now >= next_chores:
                helper.spin_once(timeout_sec=0)        # QoS events, anything not waited on below
                next_chores = now + self.chores_period
            subs, timers = list(node.subscriptions), list(node.timers)
            clients, services = list(node.clients), list(node.services)
            ws = self._wait_set((len(subs), 0, len(timers), len(clients), len(services)))
            ws.clear_entities()
            try:
                for s in subs:
                    ws.add_subscription(s.handle)
                for t in timers:
                    ws.add_timer(t.handle)
                for c in clients:
                    ws.add_client(c.handle)
                for s in services:
                    ws.add_service(s.handle)
            except invalid:          # destroyed meanwhile: build the lists again
                continue
            timeout = min(WAIT_MAX_S, max(0.0, next_chores - time.monotonic()))
            try:
                ws.wait(int(timeout * 1e9))
            except Exception:
                if not ctx.ok():     # shut down while waiting
                    break
                raise
            ready = ws.get_ready_entities('subscription')
            if ready:
                for s in subs:
                    if s.handle.pointer not in ready:
                        continue
                    try:
                        with s.handle:
                            got = s.handle.take_message(s.msg_type, s.raw)
                    except invalid:
                        continue
                    if got is None:
                        continue
                    if s._callback_type is message_only:
                        s.callback(got[0])
                    else:
                        s.callback(*got)
            ready = ws.get_ready_entities('timer')
            if ready:
                for t in timers:
                    if t.handle.pointer not in ready:
                        continue
                    try:
                        with t.handle:
                            t.handle.call_timer()
                    except invalid:
                        continue
                    t.callback()
            if ws.get_ready_entities('service') or ws.get_ready_entities('client'):
                helper.spin_once(timeout_sec=0)
