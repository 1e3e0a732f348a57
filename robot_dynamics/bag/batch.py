"""Serialise many messages of one layout at once: rclpy serialises a template message, numpy
writes each message's numbers into copies of those bytes (the offsets come from
:func:`robot_dynamics.bag.cdr.layout_of`). For offline-generated bags (simulated runs, tests,
benchmarks): 600 000 JointState in well under a second instead of ~10 s of ``serialize_message``.

The strings and the array lengths are the template's; only numeric fields change. The result
decodes with rclpy exactly like ``serialize_message`` of the same message (pinned by a test), and
has the length ``publish(msg)`` sends (no slack bytes after empty arrays).
"""
from __future__ import annotations

import numpy as np

from robot_dynamics.bag import cdr, msgdefs


class MessageBatch:
    """Rows of CDR bytes for messages like ``template`` (an rclpy message object)."""

    def __init__(self, template):
        self.type = msgdefs.type_name_of(template)
        # as publish(msg) sends it: serialize_message's slack after empty arrays cut off
        self.raw = np.frombuffer(cdr.serialize(template), np.uint8).copy()
        self.layout = cdr.layout_of(cdr.types_of(self.type), self.type, self.raw)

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
