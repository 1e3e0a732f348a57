"""The `bag_player` node (also ``robot-dynamics play``): replays a bag onto its topics.

Messages are published as the recorded CDR bytes (nothing is re-serialised), in log-time order,
with the recorded timing: message k goes out ``(log_time_k - log_time_0) / rate`` seconds after
the start. Options: ``rate`` (2.0 = twice as fast), ``clock`` (publish ``/clock`` at that many Hz
with the bag time, for nodes with ``use_sim_time:=true``), ``topics`` (a selection),
``remap`` (``from:=to`` pairs, e.g. ``effort_commands:=/replay/effort_commands``), ``start_offset``
(skip the first seconds), ``loop``, ``ack_timeout`` (at the end, wait until the subscribers of
reliable topics have acknowledged everything: retransmissions need the player alive),
``wait_for_subscribers`` (wait up to that long for a
subscriber on every topic before starting) and ``start_paused`` (wait for a call of the
``~/resume`` service, std_srvs/Trigger; ``~/pause`` pauses again, the timing resumes where it
stopped). A progress line shows bag time, share and messages.

Each topic is published with the QoS its recorded publishers offered (reliable only if all of
them were, transient-local only if all were; keep-last ``qos_depth``). A bag that was not closed
plays the messages of its complete chunks (with a warning). Ctrl-C or SIGTERM stop the replay.

Use: replay a recorded run (``joint_states`` + ``setpoint``) against a new controller, record its
answers, and compare the two bags with ``robot-dynamics analyze``.
"""
from __future__ import annotations

import argparse
import sys
import threading
import time

import rclpy
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

from robot_dynamics.bag.errors import UnknownMessageType
from robot_dynamics.bag.reader import open_bag
from robot_dynamics.cli.errors import ArgumentParser, one_line
from robot_dynamics.exceptions import RobotDynamicsError
from robot_dynamics.ros.node_main import USAGE_ERROR, ros_args_error, split_arguments
from robot_dynamics.ros.params import (
    ParameterError,
    ParamSpec,
    Range,
    Type,
    declare,
    depth,
    help_text,
    in_range,
    report_unused_overrides,
    seconds,
)
from robot_dynamics.ros.serialization import message_class
from robot_dynamics.ros.spin import spin
from robot_dynamics.ros.topics import qos_for

NAME = 'bag_player'
TOPICS = ["<the bag's topics> (out, their types): the recorded messages", '/clock (out, with --clock)']

SPECS = [
    ParamSpec('bag', Type.STRING, '', 'bag folder or .mcap file to play', read_only=True),
    ParamSpec('rate', Type.DOUBLE, 1.0, 'playback speed factor (2.0: twice as fast)', read_only=True,
              validate=in_range(0.0, 1000.0, lo_open=True)),
    ParamSpec('clock', Type.DOUBLE, 0.0, 'Hz: publish /clock (bag time) at this rate; 0: no /clock',
              read_only=True, validate=Range(0.001, 10000.0, 'Hz', off=True)),
    ParamSpec('topics', Type.STRING_ARRAY, [], 'topics to play (default: all)', read_only=True),
    ParamSpec('remap', Type.STRING_ARRAY, [], 'from:=to topic renames, e.g. effort_commands:=/replay/effort',
              read_only=True),
    ParamSpec('start_offset', Type.DOUBLE, 0.0, 's of the bag to skip', read_only=True,
              validate=seconds()),
    ParamSpec('loop', Type.BOOL, False, 'play again from the start when the bag ends', read_only=True),
    ParamSpec('wait_for_subscribers', Type.DOUBLE, 0.0,
              's: before playing, wait up to this long for a subscriber on every topic', read_only=True,
              validate=seconds()),
    ParamSpec('start_paused', Type.BOOL, False,
              'wait for a call of the ~/resume service (std_srvs/Trigger) before playing; ~/pause pauses',
              read_only=True),
    ParamSpec('qos_depth', Type.INTEGER, 1000,
              'keep-last depth of the publishers (room for retransmissions)', read_only=True,
              validate=depth()),
    ParamSpec('ack_timeout', Type.DOUBLE, 10.0,
              's: at the end, wait up to this long until every subscriber has acknowledged every '
              'reliable message (a retransmission needs the player alive); 0: exit at once',
              read_only=True, validate=seconds()),
    ParamSpec('progress', Type.BOOL, True, 'show a progress line on stderr', read_only=True),
]




def parse_remaps(pairs) -> dict:
    """``['a:=/b', ...]`` -> ``{'/a': '/b'}`` (names made absolute)."""
    out = {}
    for pair in pairs or []:
        if ':=' not in pair:
            raise ParameterError(f'remap {pair!r}: expected from:=to, e.g. effort_commands:=/replay/effort')
        src, dst = (x.strip() for x in pair.split(':=', 1))
        if not src or not dst:
            raise ParameterError(f'remap {pair!r}: both names must be given')
        out['/' + src.lstrip('/')] = '/' + dst.lstrip('/')
    return out


class BagPlayer(Node):
    """Plays a bag: publishers with the recorded QoS, ``~/pause`` and ``~/resume`` services (served
    by :func:`robot_dynamics.ros.spin.spin` in a thread while :meth:`play` publishes from the
    calling thread). ``overrides``: parameter values (the command line's options)."""

    def __init__(self, overrides: dict | None = None, out=None):
        super().__init__(NAME, parameter_overrides=[Parameter(k, value=v) for k, v in (overrides or {}).items()])
        self.values = v = declare(self, SPECS)
        self.out = out if out is not None else sys.stderr      # the stderr of the call, not of the import
        if not v['bag']:
            raise ParameterError('no bag given (robot-dynamics play BAG, or -p bag:=PATH)')
        self.bag = open_bag(v['bag'])
        for p in self.bag.problems:
            self.get_logger().warn(f'{self.bag.path}: {p}')
        names = v['topics'] or list(self.bag.topics)
        if v['topics']:
            self.bag.require(names, 'playing')
        self.topics = [self.bag.topic(n).name for n in names]
        self.remap = parse_remaps(v['remap'])
        unknown = [s for s in self.remap if s not in self.bag.topics]
        if unknown:
            raise ParameterError(f'remap of {", ".join(unknown)}: not a topic of the bag '
                                 f'({", ".join(self.bag.topics)})')
        self.publishers_by_topic = {}
        for name in self.topics:
            info = self.bag.topic(name)
            try:
                cls = message_class(info.type)
            except UnknownMessageType as exc:
                raise ParameterError(f'cannot play {name}: {exc}') from exc
            qos = qos_for(info.qos_profiles, v['qos_depth'])
            self.publishers_by_topic[name] = self.create_publisher(cls, self.remap.get(name, name), qos)
        self.clock_pub = self.create_publisher(Clock, '/clock', 10) if v['clock'] > 0 else None
        self.played = 0
        self._running = threading.Event()
        if not v['start_paused']:
            self._running.set()
        self.create_service(Trigger, '~/resume', self._on_resume)
        self.create_service(Trigger, '~/pause', self._on_pause)
        self._stop_serving = threading.Event()
        self._server = None

    def serve(self):
        """Serve ``~/pause`` and ``~/resume`` in a thread (the node's executor) from now on."""
        self._server = threading.Thread(target=spin, args=(self, self._stop_serving), daemon=True,
                                        name=f'{NAME} services')
        self._server.start()

    def run(self) -> int:
        """Serve the services, wait for subscribers if asked, (wait for ~/resume,) play."""
        self.serve()
        if self.values['wait_for_subscribers'] > 0:
            self.wait_for_subscribers(self.values['wait_for_subscribers'])
        if self.values['start_paused']:
            print(f'{NAME}: paused; call {self.get_fully_qualified_name()}/resume (std_srvs/srv/Trigger) '
                  f'to start', file=sys.stderr, flush=True)
        return self.play()

    def _on_resume(self, request, response):
        response.success = not self._running.is_set()
        response.message = 'playing' if response.success else 'already playing'
        self._running.set()
        return response

    def _on_pause(self, request, response):
        response.success = self._running.is_set()
        response.message = 'paused' if response.success else 'already paused'
        self._running.clear()
        return response

    def _wait_while_paused(self) -> float:
        """Block while paused; return the seconds spent paused."""
        if self._running.is_set():
            return 0.0
        t = time.monotonic()
        while not self._running.wait(0.1):
            if not rclpy.ok(context=self.context):
                break
        return time.monotonic() - t

    def wait_for_subscribers(self, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and rclpy.ok(context=self.context):
            if all(p.get_subscription_count() > 0 for p in self.publishers_by_topic.values()):
                return True
            time.sleep(0.02)
        missing = [n for n, p in self.publishers_by_topic.items() if p.get_subscription_count() == 0]
        if missing:
            self.get_logger().warn(f'no subscriber after {timeout} s on {", ".join(missing)}; playing anyway')
        return not missing

    def play(self) -> int:
        """Play (once, or until stopped with ``loop``); returns the number of messages published."""
        while True:
            self._play_once()
            if not self.values['loop'] or not rclpy.ok(context=self.context):
                break
        self._progress(final=True)
        self.wait_for_acks(self.values['ack_timeout'])
        return self.played

    def wait_for_acks(self, timeout: float) -> bool:
        """Wait until every subscriber acknowledged every message of the reliable publishers (a
        subscriber that missed a packet gets it again only while this process lives)."""
        if timeout <= 0 or not rclpy.ok(context=self.context):
            return True
        deadline = time.monotonic() + timeout
        late = []
        for name, pub in self.publishers_by_topic.items():
            left = max(0.0, deadline - time.monotonic())
            if not pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))):
                late.append(self.remap.get(name, name))
        if late:
            self.get_logger().warn(f'not every subscriber acknowledged every message after {timeout} s: '
                                        f'{", ".join(late)}')
        return not late

    def _play_once(self):
        self._wait_while_paused()
        if not rclpy.ok(context=self.context):
            return
        rate = self.values['rate']
        start = self.bag.start_time + int(self.values['start_offset'] * 1e9)
        self._bag_t0, self._bag_span = start, max(1, self.bag.end_time - start)
        wall0 = time.monotonic()
        clock_dt = 1.0 / self.values['clock'] if self.clock_pub is not None else None
        next_clock = wall0
        self._next_progress = wall0
        self._bag_now = start
        ctx = self.context
        for m in self.bag.messages(self.topics):
            if m.log_time < start:
                continue
            target = wall0 + (m.log_time - start) / 1e9 / rate
            while True:
                now = time.monotonic()
                if clock_dt is not None and next_clock <= min(now, target):
                    t = start + int((next_clock - wall0) * rate * 1e9)
                    msg = Clock()
                    msg.clock.sec, msg.clock.nanosec = divmod(t, 10**9)
                    self.clock_pub.publish(msg)
                    next_clock += clock_dt
                    continue
                if now >= target:
                    break
                paused = self._wait_while_paused()
                if paused:                       # shift the time base by the pause
                    wall0 += paused
                    target += paused
                    next_clock += paused
                    continue
                wake = target if clock_dt is None else min(target, next_clock)
                time.sleep(min(max(0.0, wake - now), 0.1))
                if not rclpy.ok(context=ctx):
                    return
            self.publishers_by_topic[m.topic].publish(m.data)
            self.played += 1
            self._bag_now = m.log_time
            if self.values['progress'] and now >= self._next_progress:
                self._progress()
                self._next_progress = now + (0.5 if self.out.isatty() else 5.0)
            if not rclpy.ok(context=ctx):
                return

    def _progress(self, final=False):
        if not self.values['progress'] and not final:
            return
        done = (self._bag_now - self._bag_t0) / 1e9 if hasattr(self, '_bag_t0') else 0.0
        span = self._bag_span / 1e9 if hasattr(self, '_bag_span') else 0.0
        share = 100.0 * done / span if span else 100.0
        line = (f'{NAME}: {"played" if final else "playing"} {done:8.3f} / {span:.3f} s ({share:5.1f} %), '
                f'{self.played} messages, rate {self.values["rate"]:g}x')
        if self.out.isatty() and not final:
            print('\r' + line, end='', file=self.out, flush=True)
        else:
            print(('\r' if self.out.isatty() else '') + line, file=self.out, flush=True)

    def close(self):
        """Stop serving the services (before the node is destroyed) and close the bag."""
        self._stop_serving.set()
        if self._server is not None:
            self._server.join(5.0)
        self.bag.close()


def _argparser():
    p = ArgumentParser(
        prog='robot-dynamics play', formatter_class=argparse.RawDescriptionHelpFormatter,
        description='Replay a bag onto its topics with the recorded timing.',
        epilog='The options set the node parameters below (also settable as --ros-args -p name:=value).\n\n'
               + node_help())
    p.add_argument('bag', nargs='?', help='bag folder or .mcap file')
    p.add_argument('-r', '--rate', type=float, help='speed factor (default 1.0)')
    p.add_argument('--clock', type=float, nargs='?', const=100.0, metavar='HZ',
                   help='publish /clock with the bag time (default 100 Hz when given)')
    p.add_argument('--topics', nargs='+', metavar='TOPIC', help='play only these topics')
    p.add_argument('--remap', nargs='+', metavar='FROM:=TO', help='rename topics')
    p.add_argument('--start-offset', type=float, metavar='S', help='skip the first S seconds')
    p.add_argument('-l', '--loop', action='store_true', help='play again and again')
    p.add_argument('--wait-for-subscribers', type=float, metavar='S',
                   help='wait up to S seconds for a subscriber on every topic before playing')
    p.add_argument('--start-paused', action='store_true',
                   help='wait for a call of the ~/resume service (std_srvs/Trigger) before playing')
    p.add_argument('--qos-depth', type=int, metavar='N')
    p.add_argument('-q', '--quiet', action='store_true', help='no progress line')
    return p


def node_help() -> str:
    return help_text(f'The {NAME} node', __doc__.split('\n\n')[0], SPECS, TOPICS)


def overrides_of(args) -> dict:
    """The parameter values the command-line options set."""
    out = {key: value for key, value in (
        ('bag', args.bag), ('rate', args.rate), ('clock', args.clock), ('start_offset', args.start_offset),
        ('wait_for_subscribers', args.wait_for_subscribers), ('qos_depth', args.qos_depth)) if value is not None}
    if args.topics:
        out['topics'] = list(args.topics)
    if args.remap:
        out['remap'] = list(args.remap)
    if args.loop:
        out['loop'] = True
    if args.quiet:
        out['progress'] = False
    if args.start_paused:
        out['start_paused'] = True
    return out


def main(argv=None, prog=NAME) -> int:
    """``bag_player`` / ``robot-dynamics play``: options, then ``--ros-args ...``. ``prog`` starts
    the one-line errors (the node's name, or the subcommand's under ``robot-dynamics``)."""
    own, ros = split_arguments([NAME] + list(sys.argv[1:] if argv is None else argv))
    overrides = overrides_of(_argparser().parse_args(own))
    error = ros_args_error(ros)
    if error:
        print(f'{prog}: error: {error}', file=sys.stderr, flush=True)
        return USAGE_ERROR
    rclpy.init(args=ros)
    report_unused_overrides(ros)
    node = None
    try:
        node = BagPlayer(overrides)
        node.run()
    except (KeyboardInterrupt, ExternalShutdownException):
        if node is not None:
            node._progress(final=True)
    except RobotDynamicsError as exc:
        print(f'{prog}: error: {one_line(exc)}', file=sys.stderr, flush=True)
        return 1
    finally:
        if node is not None:
            node.close()
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


def play_main(argv=None) -> int:
    """``robot-dynamics play``: :func:`main` with the subcommand's name on its error lines."""
    return main(argv, prog='robot-dynamics play')


if __name__ == '__main__':
    sys.exit(main())
