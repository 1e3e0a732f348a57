"""Write rosbag2-compatible bags: a folder ``NAME/`` with ``NAME_0.mcap`` and ``metadata.yaml``.

What goes in, exactly as ``ros2 bag record -s mcap`` (Jazzy) writes it:

* MCAP header profile ``ros2``; one Schema per message type, named ``pkg/msg/Type``, encoding
  ``ros2msg``, data = the complete concatenated definition (:mod:`robot_dynamics.bag.msgdefs`);
* one Channel per topic (absolute name), ``message_encoding: cdr``, metadata
  ``offered_qos_profiles`` (YAML string, :mod:`robot_dynamics.bag.qos`) and ``topic_type_hash``
  (``RIHS01_...``);
* Message records holding the CDR bytes exactly as rclpy / the middleware serialised them,
  ``log_time`` = receive time, ``publish_time`` = send time (ns since the epoch, or simulated time);
* chunked (default 1 MiB, or at most ``chunk_interval`` seconds of log time per chunk) and
  compressed (``zstd`` or ``lz4``) with chunk CRCs, message indexes after every chunk, a data
  section CRC, and a summary with schemas, channels, Statistics, chunk and metadata indexes;
* a Metadata record ``rosbag2`` with ``serialized_metadata`` (the bag metadata as YAML) written at
  close, and ``metadata.yaml`` (root ``rosbag2_bagfile_information``, version 9) beside the file.

Chunk compression is internal to MCAP, so ``metadata.yaml`` says ``compression_format: ''`` and
``compression_mode: ''`` (those fields mean rosbag2's own file/message compression, which a reader
would otherwise try to undo).

Every record the MCAP writer emits goes straight to the kernel (no user-space buffer): if the
process is killed, every complete chunk is on disk and readable (see :mod:`robot_dynamics.bag.reader`).
No rclpy here: it writes CDR bytes. A message *object* is serialised on the ROS side
(:func:`robot_dynamics.ros.serialization.write_message`).
"""
from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from mcap.writer import CompressionType, IndexType, Writer

from robot_dynamics.bag import msgdefs
from robot_dynamics.bag import qos as qosmod
from robot_dynamics.bag.errors import BagError

METADATA_VERSION = 9
ROS_DISTRO = os.environ.get('ROS_DISTRO') or 'jazzy'
COMPRESSION = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4, 'none': CompressionType.NONE}
ROBOT_DYNAMICS_RECORD = 'robot_dynamics'     # our own MCAP metadata record (model source, etc.)


class WriteFailed(BagError):
    """Writing the MCAP failed (disk full, I/O error); the file holds every record written before.

    ``errno`` is the OS error number (``errno.ENOSPC`` for a full disk).
    """

    def __init__(self, message, errno=None):
        super().__init__(message)
        self.errno = errno


class _DirectFile:
    """A write-only file without a user-space buffer: each ``write`` is an ``os.write``.

    A write that fails (``ENOSPC``, ``EIO``...) is undone: the file is cut back to where that
    write started, so it ends with whole records (every chunk written before stays readable), and
    every later write is refused with the same :class:`WriteFailed`.
    """

    def __init__(self, path):
        self.path = path
        self.fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        self.pos = 0
        self.writes = 0
        self.failed = None           # the WriteFailed once a write failed

    def write(self, data) -> int:
        if self.failed is not None:
            raise self.failed
        start = self.pos
        view = memoryview(data)
        try:
            while view:
                n = os.write(self.fd, view)
                view = view[n:]
                self.pos += n
        except OSError as exc:
            try:
                os.ftruncate(self.fd, start)     # no half record at the end of the file
                self.pos = start
            except OSError:
                pass
            self.failed = WriteFailed(f'{self.path}: {exc.strerror or exc} after {self.pos} bytes',
                                      errno=exc.errno)
            raise self.failed from None
        self.writes += 1
        return len(data)

    def tell(self) -> int:
        return self.pos

    def flush(self):
        pass

    def close(self):
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None


@dataclass
class TopicRecord:
    """A topic as written: name, type, channel id, offered QoS, hash, counts and times (ns)."""

    name: str
    type: str
    channel_id: int
    qos_profiles: list
    type_hash: str
    message_count: int = 0


@dataclass
class WrittenBag:
    """What :meth:`BagWriter.close` wrote."""

    path: Path
    mcap_path: Path
    message_count: int
    start_ns: int
    end_ns: int
    topics: dict = field(default_factory=dict)     # name -> message count

    @property
    def duration_s(self) -> float:
        return (self.end_ns - self.start_ns) / 1e9 if self.message_count else 0.0


def bag_metadata(*, relative_path: str, topics, message_count: int, start_ns: int, end_ns: int,
                 custom_data=None, ros_distro: str = ROS_DISTRO) -> dict:
    """The ``rosbag2_bagfile_information`` mapping (version 9) for one MCAP file.

    Args:
        topics: iterable of (name, type, qos_profiles, type_hash, message_count).
    """
    duration = max(0, end_ns - start_ns) if message_count else 0
    start = start_ns if message_count else 0
    return {
        'version': METADATA_VERSION,
        'storage_identifier': 'mcap',
        'duration': {'nanoseconds': int(duration)},
        'starting_time': {'nanoseconds_since_epoch': int(start)},
        'message_count': int(message_count),
        'topics_with_message_count': [
            {'topic_metadata': {'name': name, 'type': type_, 'serialization_format': 'cdr',
                                'offered_qos_profiles': [qosmod.profile_dict(p) for p in profiles],
                                'type_description_hash': type_hash},
             'message_count': int(count)}
            for name, type_, profiles, type_hash, count in topics],
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [relative_path],
        'files': [{'path': relative_path, 'starting_time': {'nanoseconds_since_epoch': int(start)},
                   'duration': {'nanoseconds': int(duration)}, 'message_count': int(message_count)}],
        'custom_data': dict(custom_data or {}),
        'ros_distro': ros_distro,
    }


def dump_yaml(data) -> str:
    return yaml.safe_dump(data, sort_keys=False, default_flow_style=False, allow_unicode=True)


def absolute_topic(name: str) -> str:
    """Bags store absolute topic names; a relative name is taken in the root namespace."""
    if not name:
        raise BagError('empty topic name')
    return name if name.startswith('/') else '/' + name


class BagWriter:
    """Writes one rosbag2 MCAP bag. Use as a context manager, or call :meth:`close`.

    Args:
        path: the bag folder to create (``runs/pd`` -> ``runs/pd/pd_0.mcap`` + ``metadata.yaml``).
        compression: ``'zstd'`` (default), ``'lz4'`` or ``'none'`` (chunk compression).
        chunk_size: uncompressed bytes after which a chunk is closed (default 1 MiB).
        chunk_interval: a chunk spans less than this many seconds of log time (default 1 s;
            0 = by size only). Bounds what a crash can lose.
        overwrite: replace an existing bag folder (only its ``*.mcap`` and ``metadata.yaml``).
        custom_data: ``custom_data`` of ``metadata.yaml`` (str -> str).
    """

    def __init__(self, path, *, compression='zstd', chunk_size=1 << 20, chunk_interval=1.0,
                 overwrite=False, custom_data=None, library=None):
        if compression not in COMPRESSION:
            raise BagError(f'compression must be one of {", ".join(COMPRESSION)}, got {compression!r}')
        if not chunk_size > 0:
            raise BagError(f'chunk_size must be > 0 bytes, got {chunk_size!r}')
        self.path = Path(path)
        if self.path.suffix == '.mcap':
            raise BagError(f'{self.path}: give the bag folder name (NAME, not NAME.mcap): a rosbag2 bag '
                           f'is a folder NAME/ holding NAME_0.mcap and metadata.yaml')
        self._prepare_folder(overwrite)
        self.mcap_path = self.path / f'{self.path.name}_0.mcap'
        self.custom_data = {str(k): str(v) for k, v in (custom_data or {}).items()}
        self._stream = _DirectFile(self.mcap_path)
        self._writer = Writer(self._stream, chunk_size=int(chunk_size), compression=COMPRESSION[compression],
                              index_types=IndexType.ALL, repeat_channels=True, repeat_schemas=True,
                              use_chunking=True, use_statistics=True, use_summary_offsets=True,
                              enable_crcs=True, enable_data_crcs=True)
        import mcap

        from robot_dynamics.version import __version__
        self._writer.start(profile='ros2', library=library or
                           f'robot_dynamics {__version__}; mcap python {mcap.__version__}')
        self.compression = compression
        self.chunk_interval_ns = int(round(float(chunk_interval) * 1e9))
        self.topics: dict = {}
        self._schemas: dict = {}
        self._count = 0
        self._start = None
        self._end = None
        self._chunk_first = None
        self._closed = False
        self.metadata_written = False

    def _prepare_folder(self, overwrite):
        p = self.path
        if p.exists():
            if not p.is_dir():
                raise BagError(f'{p} exists and is not a folder; choose another bag name')
            content = list(p.iterdir())
            if content and not overwrite:
                raise BagError(f'{p} already exists and is not empty; choose another bag name or '
                               f'allow overwriting')
            for c in content:
                if c.suffix == '.mcap' or c.name == 'metadata.yaml':
                    c.unlink()
        p.mkdir(parents=True, exist_ok=True)

    # --- topics ---------------------------------------------------------------------------

    def add_topic(self, name, msg_type, *, qos_profiles=(), type_hash=None, definition=None) -> int:
        """Register a topic (once) and return its channel id.

        Args:
            name: topic name (absolute; a relative name gets a leading ``/``).
            msg_type: ``pkg/msg/Type`` (or ``pkg/Type``).
            qos_profiles: the QoS profiles offered by its publishers (rclpy profiles or mappings).
            type_hash: ``RIHS01_...``; default: from the installed type description.
            definition: the complete ``ros2msg`` text; default: built from the installed files.
        """
        self._check_open()
        name = absolute_topic(name)
        full = msgdefs.normalize_type(msg_type)
        if name in self.topics:
            t = self.topics[name]
            if t.type != full:
                raise BagError(f'topic {name} was added as {t.type}, now as {full}')
            return t.channel_id
        if full not in self._schemas:
            text = definition if definition is not None else msgdefs.message_definition(full)
            self._schemas[full] = self._writer.register_schema(full, 'ros2msg', text.encode('utf-8'))
        profiles = [qosmod.profile_dict(p) for p in qos_profiles]
        thash = type_hash or msgdefs.type_hash(full)
        cid = self._writer.register_channel(name, 'cdr', self._schemas[full], {
            'offered_qos_profiles': qosmod.dump_profiles(profiles), 'topic_type_hash': thash})
        self.topics[name] = TopicRecord(name, full, cid, profiles, thash)
        return cid

    # --- messages -------------------------------------------------------------------------

    def write(self, topic, data, log_time: int, publish_time=None, sequence: int = 0):
        """Append one serialised message (CDR bytes) to a registered topic; times in ns."""
        t = self.topics.get(topic) or self.topics.get(absolute_topic(topic))
        if t is None:
            raise BagError(f'topic {topic!r} was not added to {self.path} (add_topic first)')
        self.write_channel(t, data, log_time, publish_time, sequence)

    def write_channel(self, t: TopicRecord, data, log_time: int, publish_time=None, sequence: int = 0):
        """:meth:`write` for a TopicRecord already looked up (the recorder's hot path)."""
        log_time = int(log_time)
        if log_time < 0:
            raise BagError(f'{t.name}: log_time must be >= 0 ns, got {log_time}')
        if (self._chunk_first is not None and self.chunk_interval_ns
                and log_time - self._chunk_first >= self.chunk_interval_ns):
            self.flush()                           # this message would make the chunk too long
        writes = self._stream.writes
        self._writer.add_message(t.channel_id, log_time, data,
                                 log_time if publish_time is None else int(publish_time),
                                 int(sequence) & 0xFFFFFFFF)
        t.message_count += 1
        self._count += 1
        if self._start is None or log_time < self._start:
            self._start = log_time
        if self._end is None or log_time > self._end:
            self._end = log_time
        if self._stream.writes != writes:          # the writer closed a chunk (size) with this message
            self._chunk_first = None
        elif self._chunk_first is None:
            self._chunk_first = log_time

    def flush(self):
        """Close the chunk in progress (if any) and hand it to the kernel."""
        self._check_open()
        self._writer.flush()
        self._chunk_first = None

    def flush_if_older(self, now_ns: int):
        """Close the chunk in progress if its first message is ``chunk_interval`` old at
        ``now_ns`` (call from a timer so a quiet topic does not keep a chunk open)."""
        if (self._chunk_first is not None and self.chunk_interval_ns
                and now_ns - self._chunk_first >= self.chunk_interval_ns):
            self.flush()

    def add_metadata(self, name: str, data: dict):
        """Write an MCAP Metadata record (str -> str), e.g. the model a run used."""
        self._check_open()
        self._writer.add_metadata(name, {str(k): str(v) for k, v in data.items()})

    # --- closing --------------------------------------------------------------------------

    @property
    def message_count(self) -> int:
        return self._count

    def metadata(self) -> dict:
        """The ``rosbag2_bagfile_information`` mapping for what was written so far."""
        return bag_metadata(
            relative_path=self.mcap_path.name,
            topics=[(t.name, t.type, t.qos_profiles, t.type_hash, t.message_count) for t in self.topics.values()],
            message_count=self._count, start_ns=self._start or 0, end_ns=self._end or 0,
            custom_data=self.custom_data)

    @property
    def failed(self):
        """The :class:`WriteFailed` that stopped the writing (disk full...), or None."""
        return self._stream.failed

    def close(self) -> WrittenBag:
        """Finalise the MCAP (rosbag2 record, summary, footer) and write ``metadata.yaml``.

        After a failed write (:attr:`failed`, e.g. disk full) the MCAP cannot be finished: it keeps
        every complete chunk, no summary, and ``metadata.yaml`` describes what it holds (counted
        from the file), when there is room for it; ``robot-dynamics bag repair`` makes a closed copy.
        """
        if self._closed:
            return self._written
        if self._stream.failed is not None:
            return self._close_failed()
        meta = self.metadata()
        self._writer.add_metadata('rosbag2', {'serialized_metadata': dump_yaml(meta)})
        self._writer.finish()
        self._stream.close()
        tmp = self.path / 'metadata.yaml.tmp'
        tmp.write_text(dump_yaml({'rosbag2_bagfile_information': meta}), encoding='utf-8')
        os.replace(tmp, self.path / 'metadata.yaml')
        self._closed = True
        self._written = WrittenBag(self.path, self.mcap_path, self._count, self._start or 0, self._end or 0,
                                   {t.name: t.message_count for t in self.topics.values()})
        return self._written

    def _close_failed(self) -> WrittenBag:
        from robot_dynamics.bag.reader import open_bag
        self._stream.close()
        self._closed = True
        with open_bag(self.mcap_path) as bag:        # what is on disk, complete chunks only
            topics = {t.name: t.message_count for t in bag.topics.values()}
            count = bag.message_count
            start, end = (bag.start_time, bag.end_time) if count else (0, 0)
        for t in self.topics.values():
            t.message_count = topics.get(t.name, 0)
        self._count, self._start, self._end = count, start, end
        tmp = self.path / 'metadata.yaml.tmp'
        try:
            tmp.write_text(dump_yaml({'rosbag2_bagfile_information': self.metadata()}), encoding='utf-8')
            os.replace(tmp, self.path / 'metadata.yaml')
            self.metadata_written = True
        except OSError:
            self.metadata_written = False
            tmp.unlink(missing_ok=True)
        self._written = WrittenBag(self.path, self.mcap_path, count, start, end,
                                   {t.name: t.message_count for t in self.topics.values()})
        return self._written

    def _check_open(self):
        if self._closed:
            raise BagError(f'{self.path} is already closed')

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            self.close()
            return
        try:                # keep what was written readable; the original error is what matters
            self.close()
        except Exception:
            pass


def model_record(model: str, joints=()) -> dict:
    """The ``robot_dynamics`` metadata record for a model source: the source string, the joints,
    and the text of the file it names (a path, or a bundled model's file) so the bag stays
    analysable where the file is not."""
    rec = {'model': model, 'model_joints': json.dumps(list(joints or []))}
    path = _model_file(model) if model else None
    if path is not None:
        rec['model_file'] = str(path.resolve())
        rec['model_format'] = 'dh_yaml' if path.suffix in ('.yaml', '.yml') else 'urdf'
        rec['model_text'] = path.read_text(encoding='utf-8', errors='replace')
    return rec


def _model_file(model: str):
    """The file a model source names (a path, or a bundled model's file), or None."""
    path = Path(model).expanduser()
    if path.is_file():
        return path
    try:
        from robot_dynamics.paths import robots_dir
        candidates = [p for p in robots_dir().iterdir() if p.stem == model]
    except (OSError, FileNotFoundError):
        candidates = []
    return candidates[0] if candidates and candidates[0].is_file() else None


def model_source_problem(model: str):
    """None when ``model`` is a source the analysis can load later (empty, a file, a bundled
    name, ``example-robot-data:NAME`` or URDF XML); else why not, with the fix. A recorder checks
    its ``model`` with it at start, so that a mistyped path is not found only in ``analyze``."""
    if not model or model.lstrip().startswith('<') or model.startswith('example-robot-data:'):
        return None
    if _model_file(model) is not None:
        return None
    if Path(model).expanduser().exists():
        return f'{model!r} is not a file'
    return (f'{model!r}: no such file, and not a bundled model name (`robot-dynamics models` lists them), '
            f'example-robot-data:NAME or URDF XML')


def now_ns() -> int:
    """Wall-clock time in ns since the epoch (the default log time)."""
    return time.time_ns()
