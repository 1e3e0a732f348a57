"""Serialise many messages of one layout at once: a template message (CDR bytes), numpy writes each
message's numbers into copies of those bytes (the offsets come from
:func:`robot_dynamics.bag.cdr.layout_of`). For offline-generated bags (simulated runs, tests,
benchmarks): 600 000 JointState in well under a second instead of ~10 s of ``serialize_message``.

The strings and the array lengths are the template's; only numeric fields change. The result
decodes with rclpy exactly like ``serialize_message`` of the same message (pinned by a test), and
has the length ``publish(msg)`` sends (no slack bytes after empty arrays).

Pure: :meth:`MessageBatch.of` encodes the template from field values (:func:`robot_dynamics.bag.cdr.encode`);
a template that is an rclpy message object goes through
:func:`robot_dynamics.ros.serialization.message_batch` (the ROS side).
"""
from __future__ import annotations

import numpy as np

from robot_dynamics.bag import cdr, msgdefs


class MessageBatch:
    """Rows of CDR bytes for messages like ``template`` (the CDR bytes of one ``type_name`` message,
    as ``publish(msg)`` sends them)."""

    def __init__(self, type_name: str, template: bytes):
        self.type = msgdefs.normalize_type(type_name)
        self.raw = np.frombuffer(template, np.uint8).copy()
        self.layout = cdr.layout_of(cdr.types_of(self.type), self.type, self.raw)

    @classmethod
    def of(cls, type_name: str, **values) -> MessageBatch:
        """A batch whose template is ``type_name`` with these field values (nested dicts for
        nested messages), encoded without rclpy."""
        return cls(type_name, cdr.encode(type_name, values))

    @property
    def fields(self) -> dict:
        """Numeric fields: path -> (dtype, offset, count, shape)."""
        return self.layout.numbers

    def rows(self, n: int, **values) -> np.ndarray:
        """(n, L) uint8: the template n times with fields set; a value is (n,) or (n, count) per
        field path (dots become double underscores in keyword names: ``header__stamp__sec``)."""
        out = np.tile(self.raw, (n, 1))
        for key, v in values.items():
            path = key.replace('__', '.')
            if path not in self.layout.numbers:
                raise KeyError(f'{self.type} has no numeric field {path!r} in this layout '
                               f'(fields: {", ".join(self.layout.numbers)})')
            dtype, off, count, shape = self.layout.numbers[path]
            a = np.asarray(v).astype(np.dtype(dtype), copy=False).reshape(n, *(shape or ()))
            nbytes = np.dtype(dtype).itemsize * count
            out[:, off:off + nbytes] = np.ascontiguousarray(a).reshape(n, -1).view(np.uint8)
        return out


def stamp_fields(stamp_ns) -> dict:
    """``header.stamp`` keyword values for :meth:`MessageBatch.rows` from ns."""
    s = np.asarray(stamp_ns, np.int64)
    return {'header__stamp__sec': (s // 1_000_000_000).astype(np.int32),
            'header__stamp__nanosec': (s % 1_000_000_000).astype(np.uint32)}
