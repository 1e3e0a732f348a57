"""The executor every node runs on (through :func:`robot_dynamics.ros.node_main.run_node`):
rclpy's ``EventsExecutor``, public API only.

``rclpy.spin`` (the Python ``SingleThreadedExecutor``) builds a new wait set around every
callback; ``rclpy.experimental.EventsExecutor`` (rclpy ≥ 7) keeps a C++ event queue instead and
serves the events in the order they arrived, which is measured faster here
(``bench/bench_controller_latency.py``: the controller on it, next to a bare echo on each
executor, in one run; see doc/torque_controller.md).

It is driven by ``spin_once(timeout_sec=WAIT_MAX_S)`` in a loop that checks the context and
``stop`` between calls, not by its ``spin()``: with rclpy 7.1.5 from PyPI, ``EventsExecutor.spin()``
does not return when the context is shut down (``rclpy.shutdown()``, which SIGINT/SIGTERM call),
so a node spun that way cannot be stopped; and a second context's executor in another thread of
the same process stopped answering while ``spin()`` ran (``spin_once`` served both).

One more defect of that EventsExecutor: for a subscription whose callback takes the
``MessageInfo`` (``callback(msg, info)``), rclpy 7.1.6 calls ``callback((msg, info))``, one
tuple (``events_executor.cpp``, ``HandleSubscriptionReady``), so a two-parameter callback raises
and ``spin_once`` reports ``SystemError: null argument to internal routine``; the message is lost.
:func:`with_message_info` wraps such a callback so that it takes either form (the one tuple, or
``msg, info`` as rclpy's other executors and later releases pass them): the recorder's callbacks,
which take each message's ``received_timestamp`` and ``source_timestamp`` from the info, are
wrapped so. A node with an unwrapped ``(msg, info)`` callback is served by rclpy's
``SingleThreadedExecutor`` (the executor of ``rclpy.spin``), same loop; so is every node where
``rclpy.experimental`` is missing. :func:`make_executor` decides from the node's subscriptions
when ``spin`` starts.

Every entity of the node is served as rclpy serves it: subscriptions (a callback with two
parameters gets the ``MessageInfo``), timers, services and clients (parameter services
included), guard conditions and QoS events; entities created or destroyed by a callback are
picked up. The loop ends when the context shuts down or ``stop`` (a ``threading.Event``) is set,
either noticed within ``WAIT_MAX_S``.
"""
from __future__ import annotations

import inspect

WAIT_MAX_S = 0.1


_INFO_SIGNATURE = inspect.Signature([
    inspect.Parameter('msg', inspect.Parameter.POSITIONAL_ONLY),
    inspect.Parameter('info', inspect.Parameter.POSITIONAL_ONLY)])


class with_message_info:  # noqa: N801 (used like a decorator)
    """A subscription callback ``fn(msg, info)`` that any executor of rclpy 7 can call.

    Its signature says ``(msg, info)``, so rclpy's ``Subscription`` asks for the
    ``MessageInfo``; it is called as ``cb(msg, info)`` (rclpy's Python executors) or as
    ``cb((msg, info))`` (the EventsExecutor of rclpy 7.1.6, see the module docstring) and passes
    ``msg, info`` on to ``fn`` either way."""

    __slots__ = ('fn',)
    __signature__ = _INFO_SIGNATURE

    def __init__(self, fn):
        self.fn = fn

    def __call__(self, *args):
        if len(args) == 1:
            args = args[0]
        return self.fn(*args)


def takes_info(callback) -> bool:
    """The subscription callback takes ``(msg, info)`` (two positional parameters) and is not
    wrapped by :func:`with_message_info`."""
    if isinstance(callback, with_message_info):
        return False
    try:
        params = inspect.signature(callback).parameters.values()
    except (TypeError, ValueError):
        return False
    positional = [p for p in params if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)]
    return len(positional) >= 2 or any(p.kind is p.VAR_POSITIONAL for p in params)


def make_executor(node):
    """The executor for ``node`` on its context: an ``EventsExecutor``, or rclpy's
    ``SingleThreadedExecutor`` when a subscription's callback takes the ``MessageInfo`` without
    :func:`with_message_info`, or this rclpy has no ``rclpy.experimental`` (see the module
    docstring)."""
    from rclpy.executors import SingleThreadedExecutor
    if any(takes_info(s.callback) for s in node.subscriptions):
        return SingleThreadedExecutor(context=node.context)
    try:
        from rclpy.experimental import EventsExecutor
    except ImportError:
        return SingleThreadedExecutor(context=node.context)
    return EventsExecutor(context=node.context)


def spin(node, stop=None, executor=None) -> None:
    """Serve ``node`` until its context shuts down or ``stop`` is set (see the module docstring)."""
    ex = make_executor(node) if executor is None else executor
    ex.add_node(node)
    ctx = node.context
    try:
        while ctx.ok() and not (stop is not None and stop.is_set()):
            ex.spin_once(timeout_sec=WAIT_MAX_S)
    except Exception:
        # shut down while waiting or in a callback (ExternalShutdownException, RCLError): a stop
        if ctx.ok() and not (stop is not None and stop.is_set()):
            raise
    finally:
        ex.remove_node(node)
        if executor is None:
            ex.shutdown(timeout_sec=0)
