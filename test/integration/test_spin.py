"""robot_dynamics.ros.spin: the executor every node runs on serves what rclpy's executor serves.

The node under test runs ``spin`` in a thread on its own context; the test talks to it from a
RosProbe (another context, so every message crosses DDS as between processes).
"""
import threading
import time

import pytest

rclpy = pytest.importorskip('rclpy')

from rcl_interfaces.msg import ParameterDescriptor  # noqa: E402
from rclpy.context import Context  # noqa: E402
from std_msgs.msg import Float64MultiArray, String  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

from robot_dynamics.ros.spin import make_executor, spin, with_message_info  # noqa: E402


class Served:
    """A node with one of each entity kind, spun by ``spin`` in a thread."""

    def __init__(self, info='wrapped'):
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = node = rclpy.create_node('spin_under_test', context=self.context)
        node.declare_parameter('gain', 1.0, ParameterDescriptor(description='test gain'))
        self.echo = node.create_publisher(Float64MultiArray, 'answer', 10)
        self.messages, self.infos, self.ticks = [], [], []
        node.create_subscription(Float64MultiArray, 'ask', self._on_ask, 10)
        def on_note(m, info):
            self.infos.append((m.data, info))
        if info == 'plain':      # served by the SingleThreadedExecutor (EventsExecutor 7.1.6 fails on it)
            node.create_subscription(String, 'note', on_note, 10)
        elif info == 'wrapped':  # the EventsExecutor passes (msg, info) as one tuple: unpacked
            node.create_subscription(String, 'note', with_message_info(on_note), 10)
        self.executor_kind = type(make_executor(node)).__name__
        node.create_timer(0.01, lambda: self.ticks.append(time.monotonic()))
        node.create_service(Trigger, '~/poke', self._on_poke)
        self.late_timer_ticks = []
        self.stop = threading.Event()
        self.thread = threading.Thread(target=spin, args=(node, self.stop), daemon=True)
        self.thread.start()

    def _on_ask(self, msg):
        self.messages.append(list(msg.data))
        self.echo.publish(Float64MultiArray(data=[2.0 * x for x in msg.data]))

    def _on_poke(self, request, response):
        # a callback that creates an entity: the loop picks it up on its next wait
        self.node.create_timer(0.01, lambda: self.late_timer_ticks.append(1))
        response.success, response.message = True, 'poked'
        return response

    def close(self):
        self.stop.set()
        self.thread.join(5)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture(params=['plain', 'wrapped', None],
                ids=['plain-info-callback', 'wrapped-info-callback', 'no-info-callback'])
def served(request):
    s = Served(info=request.param)
    try:
        yield s
    finally:
        s.close()


def test_spin_serves_subscriptions_timers_services_and_parameters(served, probe):
    answers = probe.collect(Float64MultiArray, '/answer')
    ask = probe.publisher(Float64MultiArray, '/ask')
    note = probe.publisher(String, '/note')
    with_info = bool(served.node.get_subscriptions_info_by_topic('/note'))
    plain = with_info and not isinstance(list(served.node.subscriptions)[-1].callback,
                                            with_message_info)
    expected = 'SingleThreadedExecutor' if plain else 'EventsExecutor'
    assert served.executor_kind == expected
    assert probe.wait_for_subscribers(ask) and (not with_info or probe.wait_for_subscribers(note))
    assert probe.wait_for_publishers('/answer')

    # the answer's writer may not have matched the probe's reader yet (matched on the probe's side
    # says nothing of it), and an answer sent before is lost: a priming ask, sent again until
    # answered, proves the path both ways; its answers are told apart by their data
    prime = [-1.0, 0.0]
    assert probe.send_until(lambda: ask.publish(Float64MultiArray(data=prime)), lambda: answers, 10)
    counted = lambda: [list(a.data) for a in answers if list(a.data) != [-2.0, 0.0]]
    # subscription (message only) answered through a publisher
    for k in range(5):
        ask.publish(Float64MultiArray(data=[float(k), 1.0]))
        assert probe.wait_until(lambda: len(counted()) == k + 1, 5), f'no answer to message {k}'
    assert counted() == [[2.0 * k, 2.0] for k in range(5)]
    # subscription whose callback takes the MessageInfo too
    if with_info:
        note.publish(String(data='hello'))
        assert probe.wait_until(lambda: served.infos, 5)
        text, info = served.infos[0]
        assert text == 'hello' and info['source_timestamp'] > 0
        assert info['received_timestamp'] >= info['source_timestamp']
        assert info['publication_sequence_number'] == 1
    # timer at 100 Hz keeps ticking
    n0 = len(served.ticks)
    probe.spin_for(0.3)
    assert len(served.ticks) - n0 >= 10
    # a service, and a timer created inside its callback
    client = probe.node.create_client(Trigger, '/spin_under_test/poke')
    assert probe.wait_until(client.service_is_ready, 5)
    future = client.call_async(Trigger.Request())
    assert probe.wait_until(future.done, 5) and future.result().message == 'poked'
    assert probe.wait_until(lambda: len(served.late_timer_ticks) >= 3, 5)
    # the parameter services (set, refused type, get back)
    ok = probe.set_parameters('/spin_under_test', {'gain': 2.5})
    assert ok[0].successful and served.node.get_parameter('gain').value == 2.5
    bad = probe.set_parameters('/spin_under_test', {'gain': 'high'})
    assert not bad[0].successful and served.node.get_parameter('gain').value == 2.5


def test_spin_returns_on_stop_and_on_shutdown():
    for how, info in (('stop', 'plain'), ('shutdown', 'plain'), ('stop', 'wrapped'), ('shutdown', 'wrapped'),
                      ('stop', None), ('shutdown', None)):
        s = Served(info)
        try:
            time.sleep(0.05)       # let it enter its wait (nothing to wait for otherwise)
            t0 = time.monotonic()
            if how == 'stop':
                s.stop.set()
            else:
                rclpy.shutdown(context=s.context)
            s.thread.join(2)
            assert not s.thread.is_alive(), f'spin did not return after {how}'
            assert time.monotonic() - t0 < 0.5
        finally:
            s.close()
