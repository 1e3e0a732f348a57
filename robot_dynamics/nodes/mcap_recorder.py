"""The `mcap_recorder` node (also ``robot-dynamics record``): records topics into a rosbag2 bag.

Writes a folder ``NAME/`` with ``NAME_0.mcap`` and ``metadata.yaml`` exactly as
``ros2 bag record -s mcap`` (Jazzy) does (see :mod:`robot_dynamics.bag.writer`), from the bytes
the middleware delivers (raw subscriptions: nothing is deserialised or re-serialised).

* Topics: ``topics`` (default ``joint_states``, ``setpoint``, ``effort_commands``,
  ``controller_state``, ``controller_terms``; relative names resolve in the node's namespace and
  follow remaps) or every topic (``all_topics``). The graph is checked every ``discovery_period``:
  a topic is subscribed as soon as a publisher shows up, with its type from the graph, and the QoS
  rosbag2 would request (reliable only if every publisher offers reliable, transient-local only if
  every one does; keep-last ``queue_depth``). The publishers' offered QoS profiles are recorded.
* Times: ``log_time`` = the time the message was received (the middleware's receive timestamp,
  ns since the epoch; with ``use_sim_time:=true`` the node clock when the callback runs),
  ``publish_time`` = the publisher's source timestamp, ``sequence`` = its publication number.
* The callbacks only queue the bytes; a writer thread appends them to the MCAP (zstd or lz4 chunks
  of at most ``chunk_size`` bytes or ``chunk_interval`` seconds, each handed to the kernel as it is
  closed). SIGINT/SIGTERM (or ``max_duration``) finalise the file (summary, indexes, rosbag2
  record) and write ``metadata.yaml``; after a SIGKILL every complete chunk is still readable
  (``robot-dynamics bag repair`` makes it a closed bag again).
* ``model`` (and ``model_joints``) name the robot model of the run; they go into a Metadata record
  ``robot_dynamics`` (with the model file's text), where ``robot-dynamics analyze`` finds them.

In another program's process: :class:`Recorder` (own rclpy context and thread; ``start()``,
``wait_for_topics()``, ``stop()``).
"""
from __future__ import annotations

import argparse
import queue
import sys
import threading
import time

from rclpy.node import Node

from robot_dynamics.bag import msgdefs
from robot_dynamics.bag import qos as qosmod
from robot_dynamics.bag.errors import BagError, UnknownMessageType
from robot_dynamics.bag.writer import BagWriter, model_record, model_source_problem
from robot_dynamics.cli.errors import ArgumentParser, one_line
from robot_dynamics.exceptions import RobotDynamicsError
from robot_dynamics.ros import topics as topics_mod
from robot_dynamics.ros.params import ParameterError, declare
from robot_dynamics.ros.serialization import message_class
from robot_dynamics.ros.spin import spin, with_message_info
from robot_dynamics.ros.topics import qos_for

NAME = 'mcap_recorder'
# pose_setpoint: the reference of a cartesian_impedance run (analyze's task-space figures); a
# joint-space run has no publisher of it (the close line then says "never published: /pose_setpoint")
DEFAULT_TOPICS = [topics_mod.JOINT_STATES, topics_mod.SETPOINT, topics_mod.EFFORT_COMMANDS,
                  topics_mod.CONTROLLER_STATE, topics_mod.CONTROLLER_TERMS, topics_mod.POSE_SETPOINT]
HIDDEN = {'/rosout', '/parameter_events'}
METADATA_RECORD = 'robot_dynamics'
WRITER_POLL = 0.005   # s the writer thread sleeps when its queue is empty
_ADD = object()


def _specs():
    from robot_dynamics.ros.params import MAX_SECONDS, ParamSpec, Range, Type, depth, one_of, seconds

    return [
        ParamSpec('output', Type.STRING, '', 'bag folder to create (NAME/NAME_0.mcap + metadata.yaml); '
                  'empty: rd_YYYYMMDD_HHMMSS in the working directory', read_only=True),
        ParamSpec('topics', Type.STRING_ARRAY, list(DEFAULT_TOPICS),
                  'topics to record (relative names resolve in the node namespace and follow remaps)',
                  read_only=True),
        ParamSpec('all_topics', Type.BOOL, False,
                  'record every topic of the graph (except /rosout and /parameter_events)', read_only=True),
        ParamSpec('compression', Type.STRING, 'zstd', 'chunk compression: zstd | lz4 | none', read_only=True,
                  validate=one_of('zstd', 'lz4', 'none')),
        ParamSpec('chunk_size', Type.INTEGER, 1 << 20, 'uncompressed bytes per chunk', read_only=True,
                  validate=Range(1, 1 << 30, 'bytes')),
        ParamSpec('chunk_interval', Type.DOUBLE, 1.0,
                  's: a chunk holds less than this much log time (bounds what a crash loses); 0: by size only',
                  read_only=True, validate=seconds()),
        ParamSpec('queue_depth', Type.INTEGER, 1000,
                  'subscription history depth per topic, messages (absorbs stalls of this process)',
                  read_only=True, validate=depth()),
        ParamSpec('discovery_period', Type.DOUBLE, 0.1, 's between looks at the graph for the topics',
                  read_only=True, validate=seconds(0.001, MAX_SECONDS)),
        ParamSpec('model', Type.STRING, '',
                  'robot model of the run (bundled name, DH YAML or URDF path), stored in the bag for '
                  '`robot-dynamics analyze`', read_only=True, validate=model_source_problem),
        ParamSpec('model_joints', Type.STRING_ARRAY, [],
                  'URDF models: the joints of the model (the others locked), stored with `model`',
                  read_only=True),
        ParamSpec('overwrite', Type.BOOL, False, 'replace an existing bag folder of that name', read_only=True),
        ParamSpec('max_duration', Type.DOUBLE, 0.0, 's after the start: stop and close the bag (0: run '
                  'until SIGINT/SIGTERM)', read_only=True, validate=seconds()),
    ]


TOPICS_HELP = ['<topics> (in, any type): recorded as they are published']


class _Record:
    """Callback of one recorded topic (raw subscription): queue (topic, bytes, log time, publish
    time, sequence). The times and the sequence come from rclpy's ``MessageInfo``; wrapped by
    :func:`robot_dynamics.ros.spin.with_message_info`, so the EventsExecutor can call it."""

    __slots__ = ('name', 'put', 'clock')

    def __init__(self, name, put, clock):
        self.name, self.put, self.clock = name, put, clock

    def __call__(self, data, info):
        log = self.clock.now().nanoseconds if self.clock is not None else (info.get('received_timestamp')
                                                                            or time.time_ns())
        self.put((self.name, data, log, info.get('source_timestamp') or 0,
                  info.get('publication_sequence_number') or 0))


class McapRecorder(Node):
    """Records topics into a rosbag2 MCAP bag (see the module docstring)."""

    def __init__(self, *, node_name=NAME, context=None, parameter_overrides=None, namespace=None):
        super().__init__(node_name, context=context, parameter_overrides=parameter_overrides,
                         namespace=namespace)
        self.params = declare(self, _specs())
        self.prog = NAME                # starts the error line at exit (main sets the subcommand's)
        p = self.params
        out = p['output'] or time.strftime('rd_%Y%m%d_%H%M%S')
        try:
            self.writer = BagWriter(out, compression=p['compression'], chunk_size=p['chunk_size'],
                                    chunk_interval=p['chunk_interval'], overwrite=p['overwrite'])
        except BagError as exc:
            raise ParameterError(f'output {out!r}: {exc}') from exc
        if p['model']:
            self.writer.add_metadata(METADATA_RECORD, model_record(p['model'], p['model_joints']))
        self.use_sim_time = bool(self.get_parameter('use_sim_time').value)
        self.wanted = None if p['all_topics'] else [self.resolve_topic_name(t) for t in p['topics']]
        self.subscribed = {}            # topic -> type
        self.refused = {}               # topic -> reason (logged once)
        self.gaps = {}                  # topic -> publication sequence numbers never received
        self._single_publisher = set()
        self._queue = queue.SimpleQueue()
        self._error = None
        self._closed = False
        self._thread = threading.Thread(target=self._drain, name='mcap_writer', daemon=True)
        self._thread.start()
        self._discover()
        self.create_timer(p['discovery_period'], self._discover)
        if p['max_duration'] > 0:
            self._end = self.create_timer(p['max_duration'], self._time_up)
        self.get_logger().info(f'recording to {self.writer.path} '
                               f'({"all topics" if self.wanted is None else ", ".join(self.wanted)})')

    # --- graph ----------------------------------------------------------------------

    def _discover(self):
        if self.wanted is not None and all(t in self.subscribed or t in self.refused for t in self.wanted):
            return
        graph = dict(self.get_topic_names_and_types())
        names = [t for t in graph if t not in HIDDEN] if self.wanted is None else self.wanted
        for name in names:
            if name in self.subscribed or name in self.refused or name not in graph:
                continue
            infos = self.get_publishers_info_by_topic(name)
            if not infos:
                continue
            types = graph[name]
            if len(types) > 1:
                self.get_logger().warn(f'{name} has several types {types}; recording {types[0]}')
            self._subscribe(name, types[0], infos)

    def _subscribe(self, name, type_name, infos):
        try:
            cls = message_class(type_name)
            definition = msgdefs.message_definition(type_name)
        except UnknownMessageType as exc:
            self.refused[name] = str(exc)
            self.get_logger().error(f'not recording {name}: {exc}')
            return
        offered = [i.qos_profile for i in infos]
        thash = next((str(i.topic_type_hash) for i in infos
                      if str(getattr(i, 'topic_type_hash', '')).startswith('RIHS01_')), None)
        req = qosmod.adapted_request(offered)
        qos = qos_for(offered, self.params['queue_depth'])
        self._queue.put((_ADD, name, type_name, [qosmod.profile_dict(q) for q in offered], thash, definition))
        if len(infos) == 1:
            self._single_publisher.add(name)
        self.create_subscription(cls, name, self._callback(name), qos, raw=True)
        self.subscribed[name] = type_name
        self.get_logger().info(f'recording {name} ({type_name}, {len(infos)} publisher(s), '
                               f'{req["reliability"]})')

    def _callback(self, name):
        """The subscription callback: queue (topic, bytes, log time, publish time, sequence)."""
        return with_message_info(_Record(name, self._queue.put,
                                         self.get_clock() if self.use_sim_time else None))

    def _time_up(self):
        self._end.cancel()
        self.get_logger().info(f'max_duration {self.params["max_duration"]} s reached')
        self.context.try_shutdown()

    # --- the receive loop -----------------------------------------------------------

    def spin(self, stop=None):
        """Receive until the context shuts down (or ``stop``, a threading.Event, is set): the
        executor every node runs on (:func:`robot_dynamics.ros.spin.spin`, rclpy's
        EventsExecutor), which serves the subscriptions, the graph timer, ``max_duration`` and
        the parameter services."""
        spin(self, stop)

    # --- writing --------------------------------------------------------------------

    def _now(self):
        return self.get_clock().now().nanoseconds if self.use_sim_time else time.time_ns()

    def _drain(self):
        q, w = self._queue, self.writer
        topics = w.topics
        last_seq = {}
        get = q.get_nowait
        try:
            while True:
                try:
                    item = get()
                except queue.Empty:        # poll: no thread wake-up per message
                    w.flush_if_older(self._now())
                    time.sleep(WRITER_POLL)
                    continue
                if item is None:
                    break
                name = item[0]
                if name is _ADD:
                    _, tname, ttype, profiles, thash, definition = item
                    w.add_topic(tname, ttype, qos_profiles=profiles, type_hash=thash, definition=definition)
                    continue
                _, data, lt, pt, seq = item
                w.write_channel(topics[name], data, lt, pt, seq)
                if seq and name in self._single_publisher:
                    prev = last_seq.get(name)
                    if prev is not None and seq > prev + 1:
                        self.gaps[name] = self.gaps.get(name, 0) + seq - prev - 1
                    last_seq[name] = seq
        except Exception as exc:          # disk full, ...: stop recording, say why
            self._error = exc
            try:
                self.get_logger().error(f'writing {w.path} failed: {exc}; stopping')
                self.context.try_shutdown()
            except Exception:
                pass

    def close(self):
        """Stop recording: write what is queued, finalise the MCAP, write metadata.yaml."""
        if self._closed:
            return self.written
        self._closed = True
        self._queue.put(None)
        self._thread.join()
        self.written = self.writer.close()
        counts = ', '.join(f'{k} {v}' for k, v in self.written.topics.items()) or 'no topics'
        missing = [t for t in (self.wanted or []) if t not in self.subscribed]
        line = (f'{NAME}: wrote {self.written.path}: {self.written.message_count} messages, '
                f'{self.written.duration_s:.3f} s ({counts})')
        if missing:
            line += f'; never published: {", ".join(missing)}'
        if self.gaps:
            line += '; publisher sequence gaps (messages lost before reaching the recorder): ' \
                    + ', '.join(f'{k} {v}' for k, v in self.gaps.items())
        if self._error is not None:
            line = self._error_line()
        print(line, file=sys.stderr, flush=True)
        return self.written

    @property
    def failed(self) -> bool:
        """Recording stopped on an error (disk full...): ``main`` exits with status 1."""
        return self._error is not None

    def _error_line(self) -> str:
        """The one line said at exit after a write error: what happened, what the bag holds."""
        w, path = self.written, self.writer.path
        counts = ', '.join(f'{k} {v}' for k, v in w.topics.items()) or 'no topics'
        line = f'{self.prog}: error: {self._error}: recording stopped'
        if self.writer.failed is None:           # not a write of the file: it was closed normally
            return f'{line}; {path} closed with {w.message_count} messages ({counts})'
        kept = f'{path} keeps {w.message_count} messages in complete chunks ({counts})'
        meta = ('metadata.yaml written' if self.writer.metadata_written
                else 'no room for metadata.yaml')
        return (f'{line}; {kept}, {meta}; the MCAP has no summary: '
                f'`robot-dynamics bag repair {path} -o OTHER_DISK/{path.name}` writes a closed copy')


def make_recorder_node(**kwargs):
    """The recorder node; an OSError creating the bag becomes a ParameterError naming it."""
    try:
        return McapRecorder(**kwargs)
    except RobotDynamicsError:
        raise
    except OSError as exc:
        raise ParameterError(f'cannot create the bag: {exc}') from exc


class Recorder:
    """Record topics from inside another program (the demo): own rclpy context, own thread.

    Args:
        output: bag folder to create.
        topics: topics to record (default: :data:`DEFAULT_TOPICS`); ``None`` with
            ``all_topics=True`` records everything.
        model, model_joints: the run's model, stored in the bag for the analysis.
        domain_id: ROS domain (default: ``$ROS_DOMAIN_ID``).
        **params: any other recorder parameter (``compression``, ``queue_depth``, ...).

    ``start()`` returns once the node exists; ``wait_for_topics()`` until it has subscribed;
    ``stop()`` closes the bag and returns :class:`robot_dynamics.bag.writer.WrittenBag`.
    """

    def __init__(self, output, topics=None, *, model='', model_joints=(), domain_id=None, namespace=None,
                 **params):
        self.params = {'output': str(output), 'model': model or '', **params}
        if topics is not None:
            self.params['topics'] = list(topics)
        if model_joints:
            self.params['model_joints'] = list(model_joints)
        self.domain_id = domain_id
        self.namespace = namespace
        self.node = None
        self.written = None

    def start(self):
        import os

        import rclpy
        from rclpy.context import Context
        from rclpy.parameter import Parameter

        self.context = Context()
        domain = int(os.environ.get('ROS_DOMAIN_ID', '0')) if self.domain_id is None else self.domain_id
        rclpy.init(context=self.context, domain_id=domain, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        overrides = [Parameter(k, value=v) for k, v in self.params.items()]
        try:
            self.node = make_recorder_node(context=self.context, parameter_overrides=overrides,
                                           namespace=self.namespace)
        except Exception:
            rclpy.try_shutdown(context=self.context)
            raise
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self.node.spin, args=(self._stop,), name='recorder', daemon=True)
        self._thread.start()
        return self

    def wait_for_topics(self, topics=None, timeout=10.0) -> bool:
        """Wait until the given topics (default: all requested) are subscribed."""
        wanted = self.node.wanted if topics is None else [self.node.resolve_topic_name(t) for t in topics]
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if all(t in self.node.subscribed for t in wanted or []):
                return True
            time.sleep(0.02)
        return all(t in self.node.subscribed for t in wanted or [])

    @property
    def message_count(self) -> int:
        return self.node.writer.message_count if self.node is not None else 0

    def stop(self):
        import rclpy
        if self.node is None:
            return self.written
        self._stop.set()
        self._thread.join(10.0)
        self.written = self.node.close()
        rclpy.try_shutdown(context=self.context)
        self.node.destroy_node()
        self.node = None
        return self.written

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()


def _argparser():
    p = ArgumentParser(
        prog='robot-dynamics record', formatter_class=argparse.RawDescriptionHelpFormatter,
        description='Record topics into a rosbag2 MCAP bag (folder NAME/ with NAME_0.mcap and '
                    'metadata.yaml). Stop with Ctrl-C or SIGTERM; the bag is then closed.',
        epilog='The options set the node parameters below (also settable as --ros-args -p name:=value).\n\n'
               + _param_help())
    p.add_argument('topics', nargs='*', help=f'topics to record (default: {" ".join(DEFAULT_TOPICS)})')
    p.add_argument('-o', '--output', help='bag folder to create (default: rd_YYYYMMDD_HHMMSS)')
    p.add_argument('-a', '--all', action='store_true', help='record every topic of the graph')
    p.add_argument('--model', help='model of the run, stored in the bag for `analyze`')
    p.add_argument('--model-joints', nargs='+', metavar='JOINT', help='URDF: joints of the model')
    p.add_argument('--compression', choices=['zstd', 'lz4', 'none'])
    p.add_argument('--chunk-size', type=int, metavar='BYTES')
    p.add_argument('--chunk-interval', type=float, metavar='S')
    p.add_argument('--queue-depth', type=int, metavar='N')
    p.add_argument('--max-duration', type=float, metavar='S', help='stop after S seconds')
    p.add_argument('--overwrite', action='store_true', help='replace an existing bag folder')
    return p


def _param_help() -> str:
    from robot_dynamics.ros.params import help_text
    return help_text(f'The {NAME} node', __doc__.split('\n\n')[0], _specs(), TOPICS_HELP)


def main(argv=None, prog=NAME) -> int:
    """``mcap_recorder`` / ``robot-dynamics record``: options, then ``--ros-args ...``. ``prog``
    starts the one-line errors (the node's name, or the subcommand's under ``robot-dynamics``)."""
    from robot_dynamics.ros.node_main import USAGE_ERROR, ros_args_error, split_arguments
    own, ros = split_arguments([NAME] + list(sys.argv[1:] if argv is None else argv))
    args = _argparser().parse_args(own)
    overrides = {}
    for key, value in (('output', args.output), ('model', args.model), ('compression', args.compression),
                       ('chunk_size', args.chunk_size), ('chunk_interval', args.chunk_interval),
                       ('queue_depth', args.queue_depth), ('max_duration', args.max_duration)):
        if value is not None:
            overrides[key] = value
    if args.topics:
        overrides['topics'] = list(args.topics)
    if args.model_joints:
        overrides['model_joints'] = list(args.model_joints)
    if args.all:
        overrides['all_topics'] = True
    if args.overwrite:
        overrides['overwrite'] = True

    # run_node's contract (one-line error and status 1 on a bad configuration, close() on the way
    # out), with the recorder's own options before --ros-args
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.parameter import Parameter

    from robot_dynamics.ros.params import report_unused_overrides
    error = ros_args_error(ros)
    if error:
        print(f'{prog}: error: {error}', file=sys.stderr, flush=True)
        return USAGE_ERROR
    rclpy.init(args=ros)
    report_unused_overrides(ros)
    node = None
    try:
        node = make_recorder_node(parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()])
        node.prog = prog
        node.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RobotDynamicsError as exc:
        print(f'{prog}: error: {one_line(exc)}', file=sys.stderr, flush=True)
        return 1
    finally:
        if node is not None:
            node.close()
            node.destroy_node()
        rclpy.try_shutdown()
    return 1 if node is not None and node.failed else 0


def record_main(argv=None) -> int:
    """``robot-dynamics record``: :func:`main` with the subcommand's name on its error lines."""
    return main(argv, prog='robot-dynamics record')


if __name__ == '__main__':
    sys.exit(main())
