"""Serialized messages: :class:`SerializedTemplate` writes the nodes' 1 kHz outputs by patching a
template; :class:`LayoutDecoder` reads serialized messages by their byte layout.

The decoder walks a message with the type's schema (:mod:`robot_dynamics.bag.cdr`), keeps where
every field sits and which bytes define that layout (CDR header, length prefixes, string bytes),
and reads the next messages that share it with ``np.frombuffer`` at the known offsets.

* :meth:`LayoutDecoder.take` is the live use, on the two 1 kHz hot paths: the controller's
  ``joint_states`` (parameter ``state_decoder``, doc/torque_controller.md) and the plant's
  ``effort_commands`` (``command_decoder``, doc/simulated_plant.md). rclpy's
  ``deserialize_message`` stays the judge of what is a message: a layout is learned only from
  bytes rclpy has read (and read by the walker as rclpy read them), and only bytes with that same
  layout and length skip rclpy (every bit pattern of a number is a value rclpy would read as
  well). It shortens the controller's round trip by 10–13 %, measured by
  ``bench/bench_controller_latency.py`` in the same run as the rclpy-read controller, above the
  5 % that justifies a second reader on the live path (issue 12).
* :meth:`LayoutDecoder.decode` / :meth:`LayoutDecoder.read` walk first and fall back to rclpy:
  offline use and tests.

rclpy's serializer through :mod:`robot_dynamics.ros.serialization`.
"""
from __future__ import annotations

import struct

import numpy as np

from robot_dynamics.bag.cdr import NotColumnar, layout_of, parse_schema
from robot_dynamics.bag.errors import UnknownMessageType
from robot_dynamics.bag.msgdefs import message_definition, normalize_type
from robot_dynamics.ros.serialization import message_class, serialize

__all__ = ['LayoutDecoder', 'NotColumnar', 'SerializedTemplate', 'UnreadableMessage', 'raw_decoder']


class UnreadableMessage(ValueError):
    """Bytes that neither the layout decoder nor rclpy's deserializer can read as the type."""


def raw_decoder(type_name: str, fields):
    """A :class:`LayoutDecoder`, or None when the type's ``.msg`` definition is not installed
    (the caller then subscribes the usual way)."""
    try:
        return LayoutDecoder(type_name, fields)
    except UnknownMessageType:
        return None


class LayoutDecoder:
    """Decode serialized messages of one type into ``{path: value}``.

    Args:
        type_name: ``pkg/msg/Type`` (its ``.msg`` files are read from the ament prefixes).
        fields: the paths wanted (``'data'``, ``'position'``, ``'header.stamp.sec'``, ``'name'``).
            Numeric sequences come back as read-only float arrays viewing the buffer, numeric
            scalars as Python numbers, strings as ``str`` and string sequences as one ``list``
            object per layout (the same list while the layout repeats: compare it cheaply, never
            modify it).

    Raises:
        UnknownMessageType: the type's definition is not installed.
    """

    def __init__(self, type_name: str, fields):
        self.root = normalize_type(type_name)
        self.types = parse_schema(message_definition(self.root), self.root)
        self.fields = tuple(fields)
        self._layout = None
        self._plan = None
        self._taken = None      # the layout of the last message rclpy read in take(): bytes like it skip rclpy
        self.walks = 0          # layouts walked (1 while the input keeps its shape)
        self.rclpy_reads = 0    # messages take() handed to rclpy's deserializer

    def _learn(self, buf):
        lay = layout_of(self.types, self.root, buf)
        plan = []
        for path in self.fields:
            if path in lay.numbers:
                dtype, off, count, shape = lay.numbers[path]
                if shape == ():
                    plan.append((path, struct.Struct(dtype[0] + np.dtype(dtype).char), off, None))
                else:
                    plan.append((path, np.dtype(dtype), off, count))
            elif path in lay.strings:
                value = lay.strings[path]
                plan.append((path, None, list(value) if isinstance(value, tuple) else value, None))
            else:
                raise NotColumnar(f'{self.root} has no field {path!r}')
        self._layout, self._plan = lay, plan
        self.walks += 1
        return lay

    def decode(self, buf) -> dict:
        """The wanted fields of one serialized message (bytes)."""
        lay = self._layout
        if lay is None or lay.length != len(buf) or \
                np.frombuffer(buf, np.uint8)[lay.struct_pos].tobytes() != lay.struct_bytes:
            self._learn(buf)
        return self._fields(buf)

    def _fields(self, buf) -> dict:
        out = {}
        for path, kind, where, count in self._plan:
            if kind is None:
                out[path] = where
            elif count is None:
                out[path] = kind.unpack_from(buf, where)[0]
            else:
                out[path] = np.frombuffer(buf, kind, count, where)
        return out

    def take(self, buf) -> dict:
        """The wanted fields of one serialized message, rclpy the judge of what is a message.

        Bytes of the length and layout (CDR header, every length prefix and string byte) of the
        last message this method handed to rclpy's ``deserialize_message`` are read at its
        offsets; any other bytes go to rclpy, and when it reads them their layout is learned.
        So exactly the bytes rclpy reads are read, with the same values (arrays as float arrays,
        string sequences as one list per layout, as :meth:`decode`). Raises
        :class:`UnreadableMessage` (with rclpy's reason) for bytes rclpy cannot read."""
        lay = self._taken
        if lay is not None and lay is self._layout and lay.length == len(buf) and \
                np.frombuffer(buf, np.uint8)[lay.struct_pos].tobytes() == lay.struct_bytes:
            return self._fields(buf)
        from rclpy.serialization import deserialize_message
        self.rclpy_reads += 1
        try:
            msg = deserialize_message(buf, message_class(self.root))
        except Exception as exc:
            raise UnreadableMessage(str(exc) or type(exc).__name__) from exc
        out = {path: _plain(_field(msg, path)) for path in self.fields}
        try:
            lay = self._learn(buf)
        except NotColumnar:       # rclpy reads what the walker cannot: no fast path for it
            lay = None
        # the fast path only where the walker reads these very bytes as rclpy did (rclpy also
        # reads strings the walker may read otherwise: no NUL at the end, invalid UTF-8)
        self._taken = lay if lay is not None and _same_fields(self._fields(buf), out) else None
        return out

    def read(self, buf) -> dict:
        """:meth:`decode`; for bytes the layout walker cannot read, rclpy's deserializer, giving the
        same fields (arrays as float arrays, string sequences as lists). Raises
        :class:`UnreadableMessage` when rclpy cannot read them either (not CDR of this type)."""
        try:
            return self.decode(buf)
        except NotColumnar:
            from rclpy.serialization import deserialize_message
            try:
                msg = deserialize_message(buf, message_class(self.root))
            except Exception as exc:
                raise UnreadableMessage(str(exc) or type(exc).__name__) from exc
        return {path: _plain(_field(msg, path)) for path in self.fields}


def _same_fields(a: dict, b: dict) -> bool:
    for path, x in a.items():
        y = b[path]
        if isinstance(x, np.ndarray):
            if not (isinstance(y, np.ndarray) and x.shape == y.shape and x.tobytes() == y.tobytes()):
                return False
        elif x != y or type(x) is not type(y):
            return False
    return True


def _field(msg, path):
    for name in path.split('.'):
        msg = getattr(msg, name)
    return msg


def _plain(value):
    # rclpy: string sequences are lists, numeric sequences array.array (or numpy) objects
    if isinstance(value, (str, int, float)):
        return value
    if isinstance(value, (list, tuple)):
        return list(value)
    return np.asarray(value, dtype=float)


class SerializedTemplate:
    """A message serialized once and republished with new numbers written into its bytes.

    rclpy serialises a message in Python-wrapped C code on every ``publish`` (14 µs for the
    56-name controller_terms here); the names never change, only the stamp and the float64
    arrays. The template is serialised by rclpy itself with sentinel values in those fields and
    cut to the end of its last field (:func:`robot_dynamics.ros.serialization.serialize`):
    ``serialize_message`` leaves slack bytes after an empty ``float64[]`` (controller_terms'
    position and velocity) that ``publish(msg)`` does not send and strict readers refuse, so the
    template holds exactly the bytes ``publish(msg)`` would send. The sentinels' byte offsets are
    found by searching for them, and the arrays are exposed as numpy views
    (``self.arrays[field]``) into the buffer. ``publish(pub)`` hands the bytes to
    ``Publisher.publish`` (which accepts serialized messages).

    Args:
        msg: the message with every constant field set (names...).
        arrays: {field name: length} of the float64[] fields to be written per message.
        stamp: the message has ``header.stamp`` to be written per message.
    """

    _SEC, _NSEC = 1_234_567_891, 987_654_321

    def __init__(self, msg, arrays: dict, stamp: bool = True):
        self._struct = struct
        for k, (field, n) in enumerate(arrays.items()):
            setattr(msg, field, [self._sentinel(k, i) for i in range(n)])
        if stamp:
            msg.header.stamp.sec, msg.header.stamp.nanosec = self._SEC, self._NSEC
        buf = bytearray(serialize(msg))
        self.buf = buf
        self.arrays = {}
        for k, (field, n) in enumerate(arrays.items()):
            if n == 0:
                continue
            expected = b''.join(struct.pack('<d', self._sentinel(k, i)) for i in range(n))
            off = buf.find(expected)
            if off < 0 or buf.find(expected, off + 1) >= 0:
                raise RuntimeError(f'SerializedTemplate: cannot locate {type(msg).__name__}.{field}')
            self.arrays[field] = np.frombuffer(buf, dtype='<f8', count=n, offset=off)
        self._stamp_off = None
        if stamp:
            off = buf.find(struct.pack('<iI', self._SEC, self._NSEC))
            if off < 0:
                raise RuntimeError(f'SerializedTemplate: cannot locate {type(msg).__name__}.header.stamp')
            self._stamp_off = off
        for view in self.arrays.values():
            view[:] = 0.0

    @staticmethod
    def _sentinel(k, i) -> float:
        # 8 distinctive bytes, a finite (tiny, positive) double: b'RD', field, index, 0x0f, 0x00
        import struct
        return struct.unpack('<d', b'RD' + bytes([k]) + i.to_bytes(3, 'little') + b'\x0f\x00')[0]

    def set_stamp(self, sec: int, nanosec: int):
        self._struct.pack_into('<iI', self.buf, self._stamp_off, sec, nanosec)

    def publish(self, publisher):
        publisher.publish(bytes(self.buf))
