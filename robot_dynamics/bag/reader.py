"""Read rosbag2 MCAP bags: a bag folder (``metadata.yaml`` + ``*.mcap``) or a bare ``.mcap`` file,
closed or not.

:func:`open_bag` scans the file structure itself instead of trusting the summary, so a file whose
recorder was killed (no summary, no footer, a half-written last chunk) still opens: every complete
chunk is read, and :attr:`Bag.problems` says what is missing (``not closed``, where it is
truncated, how many bytes of the last record are lost). A file with a summary is cross-checked
against it.

Three ways to get the messages:

* :meth:`Bag.messages` - raw :class:`BagMessage` (CDR bytes), in log-time or file order;
* :meth:`Bag.decoded` - ``(BagMessage, message object)`` decoded from the bag's schema with
  ``mcap-ros2-support``; :func:`robot_dynamics.ros.serialization.decoded` gives rclpy's message
  objects instead (the ROS side);
* :meth:`Bag.read_columns` - numpy columns per topic (:mod:`robot_dynamics.bag.cdr`), the fast path
  for analysis: about 1.8 M JointState-sized messages in a few seconds.

No rclpy import, at import or at call time.
"""
from __future__ import annotations

import heapq
import io
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator, Optional

import numpy as np
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Channel, ChunkIndex, Header, Metadata, MetadataIndex, Schema, Statistics

from robot_dynamics.bag import cdr
from robot_dynamics.bag import qos as qosmod
from robot_dynamics.bag.errors import BagError, MissingTopicsError, NotABagError, UnknownMessageType
from robot_dynamics.yaml_io import YAMLInputError, load_yaml_file

MAGIC = b'\x89MCAP0\r\n'
SQLITE_MAGIC = b'SQLite format 3\x00'
FOOTER_LEN = 1 + 8 + 8 + 8 + 4          # opcode, length, summary_start, summary_offset_start, crc
_REC = struct.Struct('<BQ')
_MSG = struct.Struct('<HIQQ')            # channel_id, sequence, log_time, publish_time
MSG_HEADER = 9 + 22                      # record header + message fields before the data


@dataclass
class BagMessage:
    """One message: topic, type, times (ns), publisher sequence number and CDR bytes."""

    topic: str
    type: str
    log_time: int
    publish_time: int
    sequence: int
    data: bytes


@dataclass
class ChunkRef:
    """Where a chunk is and what it covers (from the file itself, not the summary)."""

    file: int
    offset: int                   # record start (the opcode byte)
    length: int                   # whole record, header included
    start_time: int
    end_time: int
    uncompressed_size: int
    crc: int
    compression: str
    data_offset: int
    data_length: int
    index: dict = field(default_factory=dict)    # channel id -> (log_times, offsets) from MessageIndex
    channels: Optional[set] = None               # channel ids it holds, when known


@dataclass(eq=False)
class TopicInfo:
    """A topic of the bag: name, type, message count, offered QoS, type hash, schema text."""

    name: str
    type: str
    message_count: int
    qos_profiles: list
    type_hash: str
    definition: str
    schema_encoding: str
    message_encoding: str
    channel_ids: list


@dataclass
class McapFile:
    """The structure of one ``.mcap`` file as found on disk."""

    path: Path
    size: int
    header: Optional[Header] = None
    schemas: dict = field(default_factory=dict)
    channels: dict = field(default_factory=dict)
    chunks: list = field(default_factory=list)
    loose: list = field(default_factory=list)          # (offset, length) of messages outside chunks
    metadata: list = field(default_factory=list)       # (offset, Metadata)
    data_end: Optional[int] = None                     # offset of the DataEnd record
    data_crc: Optional[int] = None
    footer: Optional[tuple] = None                     # (summary_start, summary_offset_start, crc)
    summary: Optional[dict] = None                     # opcode name -> list of records
    statistics: Optional[Statistics] = None
    truncated: Optional[str] = None
    problems: list = field(default_factory=list)
    channel_counts: dict = field(default_factory=dict)

    @property
    def closed(self) -> bool:
        return self.footer is not None and self.summary is not None


class Bag:
    """An opened bag. Build with :func:`open_bag`. Use as a context manager or call close()."""

    def __init__(self, path: Path, folder: Optional[Path], files: list, metadata: Optional[dict],
                 problems: list, validate_crcs: bool):
        self.path = path
        self.folder = folder
        self.files = files
        self.metadata = metadata
        self.problems = problems
        self.validate_crcs = validate_crcs
        self._handles = {}
        self._build_topics()

    # --- description ----------------------------------------------------------------------

    @property
    def closed(self) -> bool:
        """True if every file has its summary and footer, and a folder has ``metadata.yaml``."""
        return all(f.closed for f in self.files) and (self.folder is None or self.metadata is not None)

    @property
    def message_count(self) -> int:
        return sum(t.message_count for t in self.topics.values())

    @property
    def start_time(self) -> int:
        times = [c.start_time for f in self.files for c in f.chunks] + self._loose_times('min')
        return min(times) if times else 0

    @property
    def end_time(self) -> int:
        times = [c.end_time for f in self.files for c in f.chunks] + self._loose_times('max')
        return max(times) if times else 0

    @property
    def duration_s(self) -> float:
        return (self.end_time - self.start_time) / 1e9 if self.message_count else 0.0

    def _loose_times(self, which):
        out = []
        for fi, f in enumerate(self.files):
            if f.loose:
                times = [m.log_time for m in self._read_loose(fi)]
                out.append(min(times) if which == 'min' else max(times))
        return out

    def metadata_record(self, name: str) -> Optional[dict]:
        """The last MCAP Metadata record called ``name`` (e.g. ``rosbag2``, ``robot_dynamics``)."""
        found = None
        for f in self.files:
            for _off, rec in f.metadata:
                if rec.name == name:
                    found = dict(rec.metadata)
        return found

    def describe(self) -> str:
        """A few lines: files, state, duration, topics with types and counts."""
        lines = [f'bag: {self.path}',
                 f'files: {", ".join(str(f.path.name) for f in self.files)}',
                 f'state: {"closed" if self.closed else "NOT CLOSED"}',
                 f'duration: {self.duration_s:.3f} s, {self.message_count} messages']
        lines += [f'  {t.name}  {t.type}  {t.message_count}' for t in self.topics.values()]
        lines += [f'problem: {p}' for p in self.problems]
        return '\n'.join(lines)

    def require(self, topics, purpose='') -> None:
        """Raise MissingTopicsError naming what is missing and what the bag has."""
        missing = [t for t in topics if self.topic(t) is None]
        if missing:
            have = ', '.join(f'{t.name} ({t.type}, {t.message_count})' for t in self.topics.values()) or 'none'
            raise MissingTopicsError(f'{self.path}: missing topic(s) {", ".join(missing)}'
                                     f'{" needed for " + purpose if purpose else ""}; the bag has: {have}')

    def topic(self, name) -> Optional[TopicInfo]:
        """A topic by name (``joint_states`` matches ``/joint_states``), or None."""
        if name in self.topics:
            return self.topics[name]
        if not name.startswith('/'):
            return self.topics.get('/' + name)
        return None

    def _build_topics(self):
        self.topics = {}
        yaml_counts = {}
        if self.metadata:
            for entry in self.metadata.get('topics_with_message_count') or []:
                tm = entry.get('topic_metadata') or {}
                yaml_counts[tm.get('name')] = entry.get('message_count')
        for fi, f in enumerate(self.files):
            for cid, ch in f.channels.items():
                schema = f.schemas.get(ch.schema_id)
                tname = schema.name if schema else ''
                try:
                    profiles = qosmod.parse_profiles(ch.metadata.get('offered_qos_profiles', ''))
                except ValueError:
                    profiles = []
                t = self.topics.get(ch.topic)
                count = f.channel_counts.get(cid, 0)
                if t is None:
                    self.topics[ch.topic] = TopicInfo(
                        ch.topic, tname, count, profiles, ch.metadata.get('topic_type_hash', ''),
                        schema.data.decode('utf-8', 'replace') if schema else '',
                        schema.encoding if schema else '', ch.message_encoding, [(fi, cid)])
                else:
                    t.message_count += count
                    t.channel_ids.append((fi, cid))

    # --- raw access -----------------------------------------------------------------------

    def _handle(self, fi):
        h = self._handles.get(fi)
        if h is None:
            h = self._handles[fi] = open(self.files[fi].path, 'rb')
        return h

    def chunk_bytes(self, chunk: ChunkRef) -> bytes:
        """The uncompressed records of a chunk (CRC checked if the bag was opened so)."""
        h = self._handle(chunk.file)
        h.seek(chunk.data_offset)
        data = h.read(chunk.data_length)
        if len(data) != chunk.data_length:
            raise BagError(f'{self.files[chunk.file].path}: chunk at byte {chunk.offset} is cut short '
                           f'({len(data)} of {chunk.data_length} bytes): the file is truncated')
        if chunk.compression in ('zstd', 'lz4'):
            try:
                if chunk.compression == 'zstd':
                    import zstandard
                    raw = zstandard.ZstdDecompressor().decompress(
                        data, max_output_size=chunk.uncompressed_size)
                else:
                    import lz4.frame
                    raw = lz4.frame.decompress(data)
            except Exception as exc:     # zstandard.ZstdError, lz4's RuntimeError: corrupt compressed data
                raise BagError(f'{self.files[chunk.file].path}: chunk at byte {chunk.offset} does not '
                               f'decompress ({chunk.compression}: {" ".join(str(exc).split())}): the file is '
                               f'corrupt') from None
        elif chunk.compression == '':
            raw = data
        else:
            raise BagError(f'{self.files[chunk.file].path}: chunk at byte {chunk.offset} uses compression '
                           f'{chunk.compression!r}, which this reader does not support (zstd, lz4, none)')
        if len(raw) != chunk.uncompressed_size:
            raise BagError(f'{self.files[chunk.file].path}: chunk at byte {chunk.offset} decompresses to '
                           f'{len(raw)} bytes, its record says {chunk.uncompressed_size}')
        if self.validate_crcs and chunk.crc and zlib.crc32(raw) != chunk.crc:
            raise BagError(f'{self.files[chunk.file].path}: chunk at byte {chunk.offset} fails its CRC '
                           f'(stored {chunk.crc:08x}, computed {zlib.crc32(raw):08x}): the file is corrupt')
        return raw

    def _chunk_messages(self, chunk: ChunkRef, wanted=None) -> list:
        """(channel_id, sequence, log_time, publish_time, data) of the messages of a chunk."""
        buf = self.chunk_bytes(chunk)
        out = []
        pos, end = 0, len(buf)
        unpack_rec, unpack_msg = _REC.unpack_from, _MSG.unpack_from
        while pos + 9 <= end:
            op, length = unpack_rec(buf, pos)
            if op == Opcode.MESSAGE:
                cid, seq, lt, pt = unpack_msg(buf, pos + 9)
                if wanted is None or cid in wanted:
                    out.append((cid, seq, lt, pt, buf[pos + MSG_HEADER:pos + 9 + length]))
            pos += 9 + length
        return out

    def _read_loose(self, fi) -> list:
        f = self.files[fi]
        h = self._handle(fi)
        out = []
        for off, length in f.loose:
            h.seek(off + 9)
            body = h.read(length)
            cid, seq, lt, pt = _MSG.unpack_from(body, 0)
            out.append(_Loose(cid, seq, lt, pt, body[22:]))
        return out

    def _channel_map(self, topics):
        """{(file, channel id): TopicInfo} for the wanted topic names (None = all)."""
        wanted = {}
        names = None if topics is None else [topics] if isinstance(topics, str) else list(topics)
        if names is not None:
            self.require(names)
        for t in self.topics.values():
            if names is None or any(self.topic(n) is t for n in names):
                for key in t.channel_ids:
                    wanted[key] = t
        return wanted

    def messages(self, topics=None, order: str = 'log_time') -> Iterator[BagMessage]:
        """Raw messages of the given topics (default all), in ``log_time`` order (ties in file
        order) or in ``file`` order."""
        if order not in ('log_time', 'file'):
            raise ValueError(f"order must be 'log_time' or 'file', got {order!r}")
        chan = self._channel_map(topics)
        per_file = {}
        for (fi, cid) in chan:
            per_file.setdefault(fi, set()).add(cid)
        units = []        # (start, end, loader)
        for fi, f in enumerate(self.files):
            if fi not in per_file:
                continue
            cids = per_file[fi]
            for c in f.chunks:
                if c.channels is not None and not (c.channels & cids):
                    continue
                units.append((c.start_time, c.end_time, fi, c))
            if f.loose:
                loose = self._read_loose(fi)
                if loose:
                    units.append((min(m.log_time for m in loose), max(m.log_time for m in loose), fi, loose))

        def load(fi, unit):
            cids = per_file[fi]
            if isinstance(unit, ChunkRef):
                rows = self._chunk_messages(unit, cids)
            else:
                rows = [(m.cid, m.seq, m.lt, m.pt, m.data) for m in unit if m.cid in cids]
            return [(lt, BagMessage(chan[(fi, cid)].name, chan[(fi, cid)].type, lt, pt, seq, data))
                    for cid, seq, lt, pt, data in rows]

        if order == 'file':
            for _s, _e, fi, unit in units:
                for _lt, m in load(fi, unit):
                    yield m
            return
        units.sort(key=lambda u: u[0])
        heap, counter, i = [], 0, 0
        while i < len(units) or heap:
            while i < len(units) and (not heap or units[i][0] <= heap[0][0]):
                for lt, m in load(units[i][2], units[i][3]):
                    heap.append((lt, counter, m))
                    counter += 1
                i += 1
                heapq.heapify(heap)
            yield heapq.heappop(heap)[2]

    def decoded(self, topics=None, order: str = 'log_time', decoder_for=None):
        """``(BagMessage, message object)`` pairs.

        ``decoder_for(topic_info)`` returns a function bytes -> message object for a topic, or
        None to decode it from the bag's schema with ``mcap-ros2-support`` (the default for every
        topic; no rclpy). rclpy's message classes come from the ROS side:
        :func:`robot_dynamics.ros.serialization.decoded`."""
        decoders = {}
        for m in self.messages(topics, order):
            dec = decoders.get(m.topic)
            if dec is None:
                info = self.topic(m.topic)
                dec = decoder_for(info) if decoder_for is not None else None
                dec = decoders[m.topic] = dec or self._schema_decoder(info)
            yield m, dec(m.data)

    def _schema_decoder(self, t: TopicInfo):
        if t.schema_encoding != 'ros2msg' or not t.definition:
            raise UnknownMessageType(f'{self.path}: {t.name}: type {t.type} is not installed and the bag '
                                     f'has no ros2msg schema for it')
        from mcap_ros2._dynamic import generate_dynamic
        decoders = generate_dynamic(t.type, t.definition)
        return decoders[t.type]

    # --- fast columns -----------------------------------------------------------------------

    def read_columns(self, topics, progress=None) -> dict:
        """Numeric columns of whole topics, decoded with numpy from the bag's schema.

        Returns {topic name: :class:`TopicColumns`} (messages in file order; ``log_time``,
        ``publish_time`` and ``sequence`` per message, the fields in layout groups).
        ``progress(done_bytes, total_bytes)`` is called after every chunk.
        """
        chan = self._channel_map(topics)
        decoders, meta = {}, {}
        for t in set(chan.values()):
            if t.message_encoding != 'cdr':
                raise BagError(f'{self.path}: {t.name} has message encoding {t.message_encoding!r}, not cdr')
            if t.schema_encoding != 'ros2msg':
                raise BagError(f'{self.path}: {t.name}: schema encoding {t.schema_encoding!r} is not ros2msg; '
                               f'use Bag.decoded() for it')
            decoders[t.name] = cdr.ColumnDecoder(t.definition, t.type)
            meta[t.name] = ([], [], [], [0])     # log_time, publish_time, sequence parts, count
        work = []
        for fi, f in enumerate(self.files):
            cids = {cid for (ffi, cid) in chan if ffi == fi}
            if not cids:
                continue
            for c in f.chunks:
                if c.channels is None or c.channels & cids:
                    work.append((fi, c, cids))
            if f.loose:
                work.append((fi, None, cids))
        total = sum(c.data_length if c is not None else 1 for _fi, c, _ in work) or 1
        done = 0
        for fi, c, cids in work:
            if c is None:
                recs = [(m.cid, m.seq, m.lt, m.pt, m.data) for m in self._read_loose(fi) if m.cid in cids]
                self._columns_from_records(recs, fi, chan, decoders, meta)
                done += 1
            else:
                self._columns_from_chunk(c, fi, cids, chan, decoders, meta)
                done += c.data_length
            if progress is not None:
                progress(done, total)
        out = {}
        for name, dec in decoders.items():
            lts, pts, seqs, _n = meta[name]
            out[name] = TopicColumns(
                name, self.topic(name).type,
                np.concatenate(lts) if lts else np.zeros(0, np.int64),
                np.concatenate(pts) if pts else np.zeros(0, np.int64),
                np.concatenate(seqs) if seqs else np.zeros(0, np.int64), dec.finish())
        return out

    def _columns_from_chunk(self, c: ChunkRef, fi, cids, chan, decoders, meta):
        buf = self.chunk_bytes(c)
        arr = np.frombuffer(buf, np.uint8)
        if c.index and all(cid in c.index for cid in cids if c.channels is None or cid in c.channels):
            per = {cid: c.index[cid][1].astype(np.int64) for cid in cids if cid in c.index}
            if not self._index_ok(arr, per):
                per = self._walk_offsets(buf, cids)
        else:
            per = self._walk_offsets(buf, cids)
        for cid, offs in per.items():
            if offs.size == 0:
                continue
            t = chan[(fi, cid)]
            hdr = _gather(arr, offs, MSG_HEADER)        # opcode, length, channel, sequence, log, publish
            lens = np.ascontiguousarray(hdr[:, 1:9]).view('<u8').ravel().astype(np.int64) - 22
            seq = np.ascontiguousarray(hdr[:, 11:15]).view('<u4').ravel().astype(np.int64)
            lt = np.ascontiguousarray(hdr[:, 15:23]).view('<u8').ravel().astype(np.int64)
            pt = np.ascontiguousarray(hdr[:, 23:31]).view('<u8').ravel().astype(np.int64)
            self._add_rows(t.name, arr, offs + MSG_HEADER, lens, lt, pt, seq, decoders, meta)

    def _columns_from_records(self, recs, fi, chan, decoders, meta):
        by = {}
        for cid, seq, lt, pt, data in recs:
            by.setdefault(cid, []).append((seq, lt, pt, data))
        for cid, items in by.items():
            t = chan[(fi, cid)]
            blob = b''.join(d for *_x, d in items)
            lens = np.array([len(d) for *_x, d in items], dtype=np.int64)
            starts = np.concatenate([[0], np.cumsum(lens)[:-1]]).astype(np.int64)
            self._add_rows(t.name, np.frombuffer(blob, np.uint8), starts, lens,
                           np.array([x[1] for x in items], np.int64), np.array([x[2] for x in items], np.int64),
                           np.array([x[0] for x in items], np.int64), decoders, meta)

    @staticmethod
    def _add_rows(name, arr, starts, lens, lt, pt, seq, decoders, meta):
        lts, pts, seqs, count = meta[name]
        base = count[0]
        index = np.arange(base, base + starts.size, dtype=np.int64)
        lts.append(lt)
        pts.append(pt)
        seqs.append(seq)
        count[0] += starts.size
        dec = decoders[name]
        for L in np.unique(lens):
            sel = np.flatnonzero(lens == L)
            rows = _gather(arr, starts[sel], int(L))
            dec.add(rows, index[sel])

    @staticmethod
    def _index_ok(arr, per) -> bool:
        """Message index offsets must point at Message records of their channel."""
        for cid, offs in per.items():
            if offs.size == 0:
                continue
            if offs.max() + MSG_HEADER > arr.size or (arr[offs] != Opcode.MESSAGE).any():
                return False
            if (_gather(arr, offs + 9, 2).view('<u2').ravel() != cid).any():
                return False
        return True

    @staticmethod
    def _walk_offsets(buf, cids) -> dict:
        found = {cid: [] for cid in cids}
        pos, end = 0, len(buf)
        unpack = _REC.unpack_from
        while pos + 9 <= end:
            op, length = unpack(buf, pos)
            if op == Opcode.MESSAGE:
                cid = buf[pos + 9] | (buf[pos + 10] << 8)
                if cid in found:
                    found[cid].append(pos)
            pos += 9 + length
        return {cid: np.array(v, dtype=np.int64) for cid, v in found.items()}

    def close(self):
        for h in self._handles.values():
            h.close()
        self._handles.clear()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


@dataclass
class _Loose:
    cid: int
    seq: int
    lt: int
    pt: int
    data: bytes

    @property
    def log_time(self):
        return self.lt


def _gather(arr: np.ndarray, starts: np.ndarray, width: int) -> np.ndarray:
    """rows[i] = arr[starts[i] : starts[i] + width], as a (k, width) uint8 array."""
    if width == 0 or starts.size == 0:
        return np.zeros((starts.size, width), np.uint8)
    if arr.size < width:
        raise BagError(f'record of {width} bytes does not fit in {arr.size} bytes')
    return np.lib.stride_tricks.sliding_window_view(arr, width)[starts]


@dataclass
class TopicColumns:
    """The decoded messages of one topic: per-message times and the fields in layout groups."""

    name: str
    type: str
    log_time: np.ndarray
    publish_time: np.ndarray
    sequence: np.ndarray
    groups: list

    def __len__(self):
        return int(self.log_time.size)

    def column(self, path: str) -> np.ndarray:
        """One numeric field for all messages (message order), if every group has the same shape."""
        shapes = {g.arrays[path].shape[1:] for g in self.groups if path in g.arrays}
        if not shapes:
            raise KeyError(f'{self.name}: no numeric field {path!r}')
        if len(shapes) != 1 or any(path not in g.arrays for g in self.groups):
            raise BagError(f'{self.name}: field {path!r} has different shapes across messages '
                           f'({sorted(shapes)}); read it group by group')
        first = next(iter(g.arrays[path] for g in self.groups))
        out = np.empty((len(self),) + first.shape[1:], dtype=first.dtype)
        for g in self.groups:
            out[g.index] = g.arrays[path]
        return out

    def strings(self, path: str) -> list:
        """One string field for every message (message order)."""
        out = [None] * len(self)
        for g in self.groups:
            v = g.strings.get(path)
            for i in g.index:
                out[i] = v
        return out


# --- opening and scanning ------------------------------------------------------------------

def open_bag(path, validate_crcs: bool = True) -> Bag:
    """Open a bag folder, a ``metadata.yaml`` or a bare ``.mcap`` file.

    Raises NotABagError naming what was found instead. A bag that was not closed opens, with
    :attr:`Bag.problems` saying what is missing.
    """
    p = Path(path)
    if not p.exists():
        raise NotABagError(f'{p} does not exist')
    problems = []
    folder, metadata = None, None
    if p.is_file() and p.name == 'metadata.yaml':
        p = p.parent
    if p.is_dir():
        folder = p
        meta_path = p / 'metadata.yaml'
        mcaps = sorted(p.glob('*.mcap'), key=_split_index)
        if meta_path.is_file():
            metadata = _load_metadata(meta_path, problems)
        if metadata is not None:
            listed = [p / Path(x).name for x in metadata.get('relative_file_paths') or []]
            missing = [x.name for x in listed if not x.exists()]
            if missing:
                problems.append(f'metadata.yaml lists file(s) that do not exist: {", ".join(missing)}')
            paths = [x for x in listed if x.exists()] or mcaps
            storage = metadata.get('storage_identifier')
            if storage not in (None, 'mcap'):
                short = isinstance(storage, str) and len(storage) < 80
                shown = repr(storage) if short else type(storage).__name__
                raise NotABagError(f'{p}: storage_identifier is {shown}; '
                                   f'only MCAP bags are supported (convert with `ros2 bag convert`)')
        else:
            paths = mcaps
            if mcaps and not meta_path.is_file():
                problems.append('metadata.yaml is missing: the recording was not closed '
                                '(messages are read from the .mcap files)')
        if not paths:
            found = sorted(x.name for x in p.iterdir())[:12]
            db3 = [x for x in found if x.endswith('.db3')]
            if db3:
                raise NotABagError(f'{p}: a rosbag2 sqlite3 bag ({", ".join(db3)}); only MCAP bags are '
                                   f'supported (convert with `ros2 bag convert` or rosbags-convert)')
            raise NotABagError(f'{p}: not a bag: no metadata.yaml and no .mcap file '
                               f'(found: {", ".join(found) or "an empty folder"})')
    elif p.is_file():
        paths = [p]
    else:
        raise NotABagError(f'{p} is neither a file nor a folder')
    files = [scan_mcap(x) for x in paths]
    for f in files:
        problems.extend(f'{f.path.name}: {msg}' for msg in f.problems)
    return Bag(p, folder, files, metadata, problems, validate_crcs)


def _split_index(path: Path):
    stem = path.stem
    tail = stem.rsplit('_', 1)[-1]
    return (int(tail) if tail.isdigit() else 0, path.name)


def _load_metadata(meta_path: Path, problems) -> Optional[dict]:
    try:
        doc = load_yaml_file(meta_path)
    except OSError as exc:
        problems.append(f'metadata.yaml cannot be read ({exc.strerror})')
        return None
    except YAMLInputError as exc:      # one line: not YAML, or over a bound of the loader
        problems.append(f'metadata.yaml cannot be parsed ({str(exc).removeprefix(f"{meta_path}: ")})')
        return None
    if not isinstance(doc, dict) or not isinstance(doc.get('rosbag2_bagfile_information'), dict):
        problems.append('metadata.yaml has no rosbag2_bagfile_information mapping')
        return None
    return doc['rosbag2_bagfile_information']


def _parse(cls, body: bytes, *args):
    return cls.read(ReadDataStream(io.BytesIO(body)), *args)


def scan_mcap(path) -> McapFile:
    """Walk the records of an MCAP file (never decompressing more than needed), tolerating a
    missing summary and a truncated end. Raises NotABagError if it is not an MCAP file."""
    path = Path(path)
    size = path.stat().st_size
    f = McapFile(path, size)
    with open(path, 'rb', buffering=1 << 16) as h:
        head = h.read(len(SQLITE_MAGIC))
        if head.startswith(SQLITE_MAGIC[:15]):
            raise NotABagError(f'{path}: a rosbag2 sqlite3 file; only MCAP bags are supported '
                               f'(convert with `ros2 bag convert` or rosbags-convert)')
        if not head.startswith(MAGIC):
            raise NotABagError(f'{path}: not an MCAP file (starts with {head[:8]!r}, expected {MAGIC!r})')
        _read_footer_and_summary(h, f)
        _scan_data_section(h, f)
    if f.summary is None or not f.channels:
        _deep_scan(f)
    _count_messages(f)
    return f


def _read_footer_and_summary(h, f: McapFile):
    if f.size < len(MAGIC) * 2 + FOOTER_LEN:
        return
    h.seek(f.size - len(MAGIC) - FOOTER_LEN)
    tail = h.read(FOOTER_LEN + len(MAGIC))
    if tail[-8:] != MAGIC or tail[0] != Opcode.FOOTER:
        return
    summary_start, summary_offset_start, crc = struct.unpack_from('<QQI', tail, 9)
    f.footer = (summary_start, summary_offset_start, crc)
    if summary_start == 0:
        return
    footer_pos = f.size - len(MAGIC) - FOOTER_LEN
    h.seek(summary_start)
    blob = h.read(footer_pos - summary_start)
    summary = {}
    pos = 0
    while pos + 9 <= len(blob):
        op, length = _REC.unpack_from(blob, pos)
        body = blob[pos + 9:pos + 9 + length]
        pos += 9 + length
        name = Opcode(op).name if op in Opcode._value2member_map_ else f'op{op}'
        rec = None
        if op == Opcode.SCHEMA:
            rec = _parse(Schema, body)
            f.schemas[rec.id] = rec
        elif op == Opcode.CHANNEL:
            rec = _parse(Channel, body)
            f.channels[rec.id] = rec
        elif op == Opcode.STATISTICS:
            rec = f.statistics = _parse(Statistics, body)
        elif op == Opcode.CHUNK_INDEX:
            rec = _parse(ChunkIndex, body)
        elif op == Opcode.METADATA_INDEX:
            rec = _parse(MetadataIndex, body)
        else:
            rec = body
        summary.setdefault(name, []).append(rec)
    f.summary = summary


def _scan_data_section(h, f: McapFile):
    pos = len(MAGIC)
    h.seek(pos)
    last_chunk = None
    end_of_data = f.footer[0] if f.footer and f.footer[0] else f.size - (len(MAGIC) + FOOTER_LEN if f.footer else 0)
    while True:
        if pos >= end_of_data:
            if f.data_end is None:
                f.problems.append('no DataEnd record: the file was not closed')
            break
        head = h.read(9)
        if len(head) < 9:
            f.truncated = f'truncated at byte {pos} of {f.size} inside a record header'
            f.problems.append(f'not closed: {f.truncated}')
            break
        op, length = _REC.unpack(head)
        if pos + 9 + length > f.size:
            kind = Opcode(op).name if op in Opcode._value2member_map_ else f'opcode {op}'
            f.truncated = (f'truncated at byte {f.size}: the last {kind} record (at byte {pos}) needs '
                           f'{pos + 9 + length - f.size} more bytes')
            f.problems.append(f'not closed: {f.truncated} and is dropped')
            break
        if op == Opcode.CHUNK:
            fixed = h.read(8 + 8 + 8 + 4 + 4)
            st, et, usize, crc, clen = struct.unpack('<QQQII', fixed)
            comp = h.read(clen).decode('utf-8', 'replace')
            (dlen,) = struct.unpack('<Q', h.read(8))
            data_off = pos + 9 + 32 + clen + 8
            last_chunk = ChunkRef(0, pos, 9 + length, st, et, usize, crc, comp, data_off, dlen)
            f.chunks.append(last_chunk)
            h.seek(pos + 9 + length)
        elif op == Opcode.MESSAGE_INDEX:
            body = h.read(length)
            cid, nbytes = struct.unpack_from('<HI', body, 0)
            entries = np.frombuffer(body, dtype=[('t', '<u8'), ('o', '<u8')], count=nbytes // 16, offset=6)
            if last_chunk is not None:
                last_chunk.index[cid] = (entries['t'].astype(np.int64), entries['o'].astype(np.int64))
        elif op == Opcode.MESSAGE:
            f.loose.append((pos, length))
            h.seek(pos + 9 + length)
        elif op in (Opcode.HEADER, Opcode.SCHEMA, Opcode.CHANNEL, Opcode.METADATA, Opcode.DATA_END):
            body = h.read(length)
            if op == Opcode.HEADER:
                f.header = _parse(Header, body)
            elif op == Opcode.SCHEMA:
                s = _parse(Schema, body)
                f.schemas.setdefault(s.id, s)
            elif op == Opcode.CHANNEL:
                c = _parse(Channel, body)
                f.channels.setdefault(c.id, c)
            elif op == Opcode.METADATA:
                f.metadata.append((pos, _parse(Metadata, body)))
            else:
                f.data_end = pos
                f.data_crc = struct.unpack_from('<I', body, 0)[0] if len(body) >= 4 else 0
                break
        else:
            h.seek(pos + 9 + length)
        pos += 9 + length
    for c in f.chunks:
        if c.index:
            c.channels = set(c.index)
    if f.header is None:
        f.problems.append('no Header record at the start of the file')


def _chunk_records(f: McapFile):
    """(chunk, records) for every chunk of a file, records = [(opcode, position, length)] of its
    uncompressed data (None where the chunk cannot be decompressed, with the error)."""
    bag = Bag.__new__(Bag)
    bag.files, bag.validate_crcs, bag._handles = [f], False, {}
    try:
        for c in f.chunks:
            try:
                buf = bag.chunk_bytes(c)
            except BagError as exc:
                yield c, None, None, exc
                continue
            recs, pos, end = [], 0, len(buf)
            while pos + 9 <= end:
                op, length = _REC.unpack_from(buf, pos)
                recs.append((op, pos, length))
                pos += 9 + length
            yield c, buf, recs, None
    finally:
        bag.close()


def _deep_scan(f: McapFile):
    """Find schemas and channels written inside chunks (a file without a summary) and which
    channels each chunk holds."""
    for c, buf, recs, exc in _chunk_records(f):
        if exc is not None:
            f.problems.append(str(exc))
            c.channels = set()
            continue
        chans = set()
        for op, pos, length in recs:
            if op == Opcode.MESSAGE:
                chans.add(buf[pos + 9] | (buf[pos + 10] << 8))
            elif op == Opcode.SCHEMA:
                sch = _parse(Schema, buf[pos + 9:pos + 9 + length])
                f.schemas.setdefault(sch.id, sch)
            elif op == Opcode.CHANNEL:
                ch = _parse(Channel, buf[pos + 9:pos + 9 + length])
                f.channels.setdefault(ch.id, ch)
        if c.channels is None:
            c.channels = chans


def _count_messages(f: McapFile):
    """Messages per channel: from the chunks' message indexes where every chunk has them, else by
    counting records; the summary's Statistics are only compared (by ``bag check``)."""
    counts = {}
    if f.chunks and all(c.index or c.channels == set() for c in f.chunks):
        for c in f.chunks:
            for cid, (times, _offs) in c.index.items():
                counts[cid] = counts.get(cid, 0) + times.size
    elif f.chunks:
        for _c, buf, recs, exc in _chunk_records(f):
            for op, pos, _length in recs or ():
                if op == Opcode.MESSAGE:
                    cid = buf[pos + 9] | (buf[pos + 10] << 8)
                    counts[cid] = counts.get(cid, 0) + 1
    if f.loose:
        with open(f.path, 'rb') as h:
            for off, _length in f.loose:
                h.seek(off + 9)
                (cid,) = struct.unpack('<H', h.read(2))
                counts[cid] = counts.get(cid, 0) + 1
    for ch in f.channels:
        counts.setdefault(ch, 0)
    f.channel_counts = counts
