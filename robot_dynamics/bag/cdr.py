r"""Columnar CDR decoding from the ``ros2msg`` schema stored in the bag (numpy, no rclpy).

Why: rclpy's ``deserialize_message`` costs ~11 µs a message (about 60 000 JointState/s on this
machine); a 10-minute 1 kHz run holds 1.8 M messages. Messages of a topic nearly always share one
*layout*: the same string contents (``frame_id``, joint names) and the same sequence lengths, so
every number sits at the same byte offset in every message. This module walks one message with the
schema to find that layout, checks which other messages share it (their length-prefix and string
bytes are equal), and cuts every numeric field out of all of them at once with numpy.

CDR as ROS 2 Jazzy's Fast DDS writes it (XCDR1, plain CDR):

* a 4-byte encapsulation header: ``00 01`` = little endian (``00 00`` = big endian), 2 option bytes;
* then the fields in order; a primitive of size s (1, 2, 4, 8) is aligned to a multiple of s counted
  from the end of the header; a ``string`` is a uint32 length (bytes including the NUL) and the
  bytes; a sequence ``T[]`` is a uint32 count then the elements; the elements of an **empty**
  sequence are not aligned (no padding after its count); fixed arrays ``T[N]`` have no count;
* padding bytes are not initialised (they differ between processes: never compare them);
* the message ends with its last field: ``publish(msg)`` sends exactly that many bytes. The buffer
  that ``rclpy.serialization.serialize_message()`` returns is sized by an estimate and can be
  longer when a ``float64[]`` is empty (the alignment its elements would have needed): 4 or 8
  unused bytes at the end of the buffer, measured with these wheels. Strict readers (``rosbags``)
  refuse those bytes ("CDR message size mismatch"); :func:`message_end` says where the fields end
  (:func:`robot_dynamics.ros.serialization.serialize` cuts them; :func:`encode` writes none).

Only the length prefixes, string bytes and the encapsulation id define a layout; padding and numbers
do not. ``wstring`` fields and other encapsulations are not handled here (:class:`NotColumnar`).
"""
from __future__ import annotations

import functools
import re
import struct
from dataclasses import dataclass, field

import numpy as np

from robot_dynamics.bag.msgdefs import DELIMITER, message_definition, split_type

SIZES = {'bool': 1, 'byte': 1, 'char': 1, 'int8': 1, 'uint8': 1, 'int16': 2, 'uint16': 2, 'int32': 4,
         'uint32': 4, 'float32': 4, 'int64': 8, 'uint64': 8, 'float64': 8}
DTYPES = {'bool': 'u1', 'byte': 'u1', 'char': 'u1', 'int8': 'i1', 'uint8': 'u1', 'int16': 'i2',
          'uint16': 'u2', 'int32': 'i4', 'uint32': 'u4', 'float32': 'f4', 'int64': 'i8', 'uint64': 'u8',
          'float64': 'f8'}
ENCAPSULATIONS = {b'\x00\x01': '<', b'\x00\x00': '>'}
_FIELD = re.compile(r'^\s*([A-Za-z][A-Za-z0-9_/]*)(<=\d+)?(\[(<=)?(\d*)\])?\s+([A-Za-z][A-Za-z0-9_]*)(\s*=)?')


class NotColumnar(ValueError):
    """A message or schema this decoder does not handle (the caller falls back to a per-message decoder)."""


@dataclass(frozen=True)
class Field:
    name: str
    type: str                # primitive name, 'string', 'wstring', or 'pkg/msg/Type'
    array: str = ''          # '' scalar, 'seq' (T[] or T[<=N]), 'fixed' (T[N])
    length: int = 0          # N of a fixed array

    @property
    def primitive(self) -> bool:
        return self.type in SIZES


def parse_schema(text: str, root_type: str) -> dict:
    """Parse a complete ``ros2msg`` definition: {``pkg/msg/Type``: [Field, ...]}.

    Constants (``int32 FOO=1``) and comments are skipped; default values are ignored; a type
    written without a package belongs to the package of the section it appears in.
    """
    sections = [(root_type, [])]
    for line in text.splitlines():
        if line.strip() == DELIMITER:
            sections.append((None, []))
            continue
        if sections[-1][0] is None:
            if line.startswith('MSG:'):
                sections[-1] = (line[4:].strip(), [])
                continue
            if line.startswith('IDL:'):
                raise NotColumnar('ros2idl definitions are not supported by the columnar decoder')
        sections[-1][1].append(line)
    types = {}
    for name, lines in sections:
        if name is None:
            continue
        pkg, ns, typ = split_type(name)
        full = f'{pkg}/{ns}/{typ}'
        fields = []
        for line in lines:
            line = line.split('#', 1)[0]
            if not line.strip():
                continue
            m = _FIELD.match(line)
            if m is None:
                raise NotColumnar(f'{full}: cannot parse the field line {line.strip()!r}')
            if m.group(7):      # a constant
                continue
            base = m.group(1)
            if base not in SIZES and base not in ('string', 'wstring'):
                if '/' in base:
                    bp, bns, bt = split_type(base)
                    base = f'{bp}/{bns}/{bt}'
                else:
                    base = f'{pkg}/msg/{base}'
            array, length = '', 0
            if m.group(3):
                if m.group(4) or not m.group(5):
                    array = 'seq'
                else:
                    array, length = 'fixed', int(m.group(5))
            fields.append(Field(m.group(6), base, array, length))
        types[full] = fields
    for fields in types.values():
        for f in fields:
            if not f.primitive and f.type not in ('string', 'wstring') and f.type not in types:
                raise NotColumnar(f'the definition uses {f.type} but does not define it')
    return types


@dataclass
class Layout:
    """Where every field of one message sits.

    ``numbers``: path -> (dtype, offset, count, shape) of numeric fields (shape () for a scalar);
    ``strings``: path -> str or tuple of str; ``struct_pos``: byte positions that define the layout
    (encapsulation id, length prefixes, string bytes); ``struct_bytes``: their values; ``end``:
    where the last field ends (``length - end`` bytes follow it).
    """

    length: int
    numbers: dict = field(default_factory=dict)
    strings: dict = field(default_factory=dict)
    struct_pos: np.ndarray = None
    struct_bytes: bytes = b''
    end: int = 0

    @property
    def key(self):
        return (self.length, self.struct_pos.tobytes(), self.struct_bytes)


class _Walker:
    def __init__(self, types, buf: bytes):
        self.types = types
        self.buf = buf
        self.n = len(buf)
        enc = bytes(buf[0:2])
        if enc not in ENCAPSULATIONS:
            raise NotColumnar(f'CDR encapsulation {enc.hex()} is not plain CDR (00 01 little endian or '
                              f'00 00 big endian)')
        self.end = ENCAPSULATIONS[enc]
        self.u32 = np.dtype(self.end + 'u4')
        self.numbers = {}
        self.strings = {}
        self.struct = [0, 1]

    def align(self, pos, size):
        r = (pos - 4) % size
        return pos + (size - r if r else 0)

    def need(self, pos, nbytes, path):
        if pos + nbytes > self.n:
            raise NotColumnar(f'message ends inside field {path!r} (needs byte {pos + nbytes} of {self.n})')

    def count(self, pos, path):
        pos = self.align(pos, 4)
        self.need(pos, 4, path)
        self.struct.extend(range(pos, pos + 4))
        return int(np.frombuffer(self.buf, self.u32, 1, pos)[0]), pos + 4

    def string(self, pos, path):
        n, pos = self.count(pos, path)
        self.need(pos, n, path)
        self.struct.extend(range(pos, pos + n))
        raw = bytes(self.buf[pos:pos + n])
        return raw[:-1].decode('utf-8', 'replace') if n else '', pos + n

    def walk(self, type_name, pos, prefix):
        for f in self.types[type_name]:
            path = prefix + f.name
            if f.type == 'wstring':
                raise NotColumnar(f'{path}: wstring fields are not supported by the columnar decoder')
            n = 1
            if f.array == 'seq':
                n, pos = self.count(pos, path)
            elif f.array == 'fixed':
                n = f.length
            if f.primitive:
                size = SIZES[f.type]
                if n:
                    pos = self.align(pos, size)
                self.need(pos, size * n, path)
                shape = () if not f.array else (n,)
                self.numbers[path] = (self.end + DTYPES[f.type], pos, n, shape)
                pos += size * n
            elif f.type == 'string':
                if not f.array:
                    self.strings[path], pos = self.string(pos, path)
                else:
                    vals = []
                    for _ in range(n):
                        v, pos = self.string(pos, path)
                        vals.append(v)
                    self.strings[path] = tuple(vals)
            elif not f.array:
                pos = self.walk(f.type, pos, path + '.')
            else:
                for i in range(n):
                    pos = self.walk(f.type, pos, f'{path}[{i}].')
        return pos


def layout_of(types: dict, root_type: str, buf) -> Layout:
    """Walk one serialised message (bytes or a uint8 array) and return its :class:`Layout`."""
    buf = bytes(buf) if not isinstance(buf, (bytes, bytearray)) else buf
    if len(buf) < 4:
        raise NotColumnar(f'message of {len(buf)} bytes has no CDR header')
    w = _Walker(types, buf)
    end = w.walk(root_type, 4, '')
    pos = np.array(w.struct, dtype=np.int64)
    return Layout(len(buf), w.numbers, w.strings, pos, bytes(np.frombuffer(buf, np.uint8)[pos]), end)


def message_end(types: dict, root_type: str, buf) -> int:
    """The byte where the last field of the serialised message ``buf`` ends (= ``len(buf)`` for
    the bytes ``publish(msg)`` sends). Raises :class:`NotColumnar` for bytes it cannot walk."""
    return layout_of(types, root_type, buf).end


def slack(layout: Layout) -> int:
    """Bytes after the last field that are not CDR's padding of the message to a multiple of 4
    (the alignment an RTPS payload may carry, which readers accept): 0 for a well-formed message."""
    extra = layout.length - layout.end
    return 0 if extra == 0 or (layout.length % 4 == 0 and extra < 4) else extra


@functools.lru_cache(maxsize=64)
def types_of(type_name: str) -> dict:
    """The parsed installed definition of ``pkg/msg/Type`` (:func:`parse_schema`), cached.
    Raises UnknownMessageType when it is not installed."""
    return parse_schema(message_definition(type_name), '/'.join(split_type(type_name)))


_PACK = {'bool': '?', 'byte': 'B', 'char': 'B', 'int8': 'b', 'uint8': 'B', 'int16': 'h', 'uint16': 'H',
         'int32': 'i', 'uint32': 'I', 'float32': 'f', 'int64': 'q', 'uint64': 'Q', 'float64': 'd'}


def encode(type_name: str, values: dict | None = None) -> bytes:
    """One message of ``pkg/msg/Type`` as little-endian plain CDR, from its installed definition
    and ``values`` (a nested dict by field name; a missing field is 0, ``''`` or empty): the bytes
    ``publish(msg)`` sends for the same message, without rclpy (padding bytes are zero).

    For templates of offline-written bags (:class:`robot_dynamics.bag.batch.MessageBatch`).
    Raises KeyError for a field the type does not have, :class:`NotColumnar` for ``wstring``.
    """
    name = '/'.join(split_type(type_name))
    types = types_of(name)
    out = bytearray(b'\x00\x01\x00\x00')

    def put(fmt: str, size: int, v) -> None:
        r = (len(out) - 4) % size
        if r:
            out.extend(bytes(size - r))
        out.extend(struct.pack('<' + fmt, v))

    def one(f: Field, v, path: str) -> None:
        if f.primitive:
            put(_PACK[f.type], SIZES[f.type], 0 if v is None else v)
        elif f.type == 'string':
            raw = (v or '').encode('utf-8') + b'\x00'
            put('I', 4, len(raw))
            out.extend(raw)
        elif f.type == 'wstring':
            raise NotColumnar(f'{path}: wstring fields are not supported by the CDR encoder')
        else:
            walk(f.type, v or {}, path + '.')

    def walk(type_: str, vals: dict, prefix: str) -> None:
        known = {f.name for f in types[type_]}
        unknown = sorted(set(vals) - known)
        if unknown:
            raise KeyError(f'{type_} has no field {prefix}{unknown[0]} (fields: {", ".join(sorted(known))})')
        for f in types[type_]:
            v = vals.get(f.name)
            path = prefix + f.name
            if not f.array:
                one(f, v, path)
                continue
            items = [] if v is None else list(v)
            if f.array == 'fixed':
                items = items or [None] * f.length
                if len(items) != f.length:
                    raise ValueError(f'{path}: {len(items)} values for a fixed array of {f.length}')
            else:
                put('I', 4, len(items))
            for item in items:
                one(f, item, path)

    walk(name, dict(values or {}), '')
    return bytes(out)


def values(layout: Layout, buf) -> dict:
    """Every field of one message: numbers (numpy scalars/arrays) and strings, by path."""
    out = dict(layout.strings)
    for path, (dtype, off, count, shape) in layout.numbers.items():
        a = np.frombuffer(buf, dtype, count, off)
        out[path] = a.reshape(shape)[()] if shape == () else a.copy()
    return out


def extract(layout: Layout, rows: np.ndarray) -> dict:
    """Numeric columns of ``rows`` (k, length) uint8 sharing ``layout``: path -> (k, *shape)."""
    k = rows.shape[0]
    out = {}
    for path, (dtype, off, count, shape) in layout.numbers.items():
        dt = np.dtype(dtype)
        block = np.ascontiguousarray(rows[:, off:off + dt.itemsize * count])
        arr = block.view(dt).reshape((k,) + shape)
        out[path] = arr.astype(dt.newbyteorder('='), copy=False) if dt.byteorder == '>' else arr
    return out


@dataclass
class ColumnGroup:
    """Messages of one topic sharing one layout: their indices (in the topic's message order),
    the string fields (equal for all of them) and the numeric columns (k, ...)."""

    layout: Layout
    index: list = field(default_factory=list)     # chunks of index arrays, joined by finish()
    parts: list = field(default_factory=list)     # chunks of {path: array}
    strings: dict = field(default_factory=dict)
    arrays: dict = field(default_factory=dict)

    def finish(self):
        self.index = np.concatenate(self.index) if self.index else np.zeros(0, np.int64)
        self.arrays = {p: np.concatenate([part[p] for part in self.parts]) for p in self.layout.numbers}
        self.strings = dict(self.layout.strings)
        self.parts = []


class ColumnDecoder:
    """Decodes the messages of one topic into :class:`ColumnGroup` s, batch by batch.

    Args:
        definition: the complete ``ros2msg`` text (the bag's schema), ``root_type`` its type.
    """

    MAX_SCANS = 8      # layouts tried by bulk comparison per batch before walking messages one by one

    def __init__(self, definition: str, root_type: str):
        self.root = '/'.join(split_type(root_type))
        self.types = parse_schema(definition, self.root)
        self.groups: dict = {}

    def add(self, rows: np.ndarray, index: np.ndarray):
        """Add ``rows`` (k, L) uint8: k messages of equal length L with their message indices."""
        remaining = np.arange(rows.shape[0])
        scans = 0
        while remaining.size:
            if scans >= self.MAX_SCANS:
                for i in remaining:
                    self._add_group(layout_of(self.types, self.root, rows[i]), rows[i:i + 1], index[i:i + 1])
                return
            first = rows[remaining[0]]
            layout = self._known(first)
            if layout is None:
                layout = layout_of(self.types, self.root, first)
            sub = rows[remaining]
            same = (sub[:, layout.struct_pos] == first[layout.struct_pos]).all(axis=1)
            take = remaining[same]
            self._add_group(layout, rows[take], index[take])
            remaining = remaining[~same]
            scans += 1

    def _known(self, row):
        """A layout seen before that this message has (same length and structural bytes)."""
        for g in self.groups.values():
            lay = g.layout
            if lay.length == row.shape[0] and row[lay.struct_pos].tobytes() == lay.struct_bytes:
                return lay
        return None

    def _add_group(self, layout, rows, index):
        g = self.groups.get(layout.key)
        if g is None:
            g = self.groups[layout.key] = ColumnGroup(layout)
        g.index.append(np.asarray(index, dtype=np.int64))
        g.parts.append(extract(layout, rows))

    def finish(self) -> list:
        groups = list(self.groups.values())
        for g in groups:
            g.finish()
        return groups
