"""``foxglove.FrameTransforms`` messages for many logged poses at once.

Every ``/tf`` message of a run has the same structure: one ``FrameTransform`` per body with
the same frame names, so only the seven doubles per body and the timestamp change. The
protobuf library serializes one template message per timestamp size class (the varint
lengths of ``seconds`` and ``nanos``; proto3 leaves a zero field out), with every double set
to a distinct non-zero sentinel so that each one is on the wire; the batch then writes each
message's doubles (fixed 8 bytes, little-endian IEEE 754) and timestamp varints into a copy of
its class's template with numpy, for all messages of the class at once (in place, inside the
rows' MCAP records: :mod:`.mcap_rows`). A pose component
that is exactly zero stays on the wire as an explicit 0.0, which every protobuf parser reads
as zero (the library would leave it out); everything else is byte for byte what the library
writes. Building each message with the library costs about 9 us; this costs about 0.2 us.
The tests decode every message with the protobuf library and compare it with MuJoCo's poses.
"""

from __future__ import annotations

import struct

import numpy as np
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from google.protobuf.timestamp_pb2 import Timestamp

__all__ = ["FrameTransformsBatch", "column_runs", "write_columns"]

#: the smallest value of each varint length: 1 byte from 1 (0 is left out), 2 from 128, ...
#: (nanos < 1e9 < 2**35 takes at most 5 bytes; 9 bytes hold any int64 >= 0)
_VARINT_FROM = np.array([1 << (7 * i) for i in range(9)], dtype=np.int64)


def _varint_length(v: np.ndarray) -> np.ndarray:
    """Bytes of each value's varint, 0 for 0 (a proto3 field that is left out)."""
    return np.searchsorted(_VARINT_FROM, v, side="right")


class _Template:
    """One size class: the serialized template and where each value goes in it."""

    def __init__(self, parent: str, children: list[str], sec_len: int, nsec_len: int):
        sec = (1 << (7 * (sec_len - 1))) if sec_len else 0
        nsec = (1 << (7 * (nsec_len - 1))) if nsec_len else 0
        nb = len(children)
        sentinels = -np.pi * (1.0 + (np.arange(nb * 7).reshape(nb, 7) + 1) * 2.0**-20)
        msg = FrameTransforms()
        for j, name in enumerate(children):
            tf = msg.transforms.add(parent_frame_id=parent, child_frame_id=name)
            tf.timestamp.SetInParent()
            tf.timestamp.seconds, tf.timestamp.nanos = sec, nsec
            s = sentinels[j].tolist()
            tf.translation.x, tf.translation.y, tf.translation.z = s[0:3]
            tf.rotation.x, tf.rotation.y, tf.rotation.z, tf.rotation.w = s[3:7]
        wire = msg.SerializeToString()
        self.bytes = np.frombuffer(wire, dtype=np.uint8)
        self.double_at = np.empty((nb, 7), dtype=np.int64)
        for j in range(nb):
            for f in range(7):
                pattern = struct.pack("<d", sentinels[j, f])
                if wire.count(pattern) != 1:
                    raise RuntimeError("FrameTransforms template: a sentinel double is not unique")
                self.double_at[j, f] = wire.find(pattern)
        self.sec_at: list[int] = []
        self.nsec_at: list[int] = []
        stamp = Timestamp(seconds=sec, nanos=nsec).SerializeToString()
        if stamp:  # tag 0x08, seconds varint, tag 0x10, nanos varint
            starts = [i for i in range(len(wire)) if wire.startswith(stamp, i)]
            if len(starts) != nb:
                raise RuntimeError("FrameTransforms template: the timestamps are not where expected")
            for i in starts:
                if sec_len:
                    self.sec_at.append(i + 1)
                if nsec_len:
                    self.nsec_at.append(i + (1 + sec_len + 1 if sec_len else 1))
        self.sec_len, self.nsec_len = sec_len, nsec_len
        self.double_runs = column_runs(self.double_at.ravel())


def _varint_bytes(values: np.ndarray, length: int) -> list[np.ndarray]:
    """The ``length`` bytes of each value's varint (7 bits each, low first, continuation bit)."""
    out = []
    for i in range(length):
        byte = (values >> (7 * i)) & 0x7F
        if i < length - 1:
            byte |= 0x80
        out.append(byte.astype(np.uint8))
    return out


def column_runs(offsets) -> list[tuple[int, int, int, int]]:
    """Group columns whose byte offsets are evenly spaced (a protobuf message's consecutive
    double fields are 9 or 10 bytes apart): ``(first column, columns, first offset, stride)``."""
    offsets = [int(o) for o in offsets]
    runs, j = [], 0
    while j < len(offsets):
        n, stride = 1, 8
        if j + 1 < len(offsets) and offsets[j + 1] - offsets[j] >= 8:  # else overlapping: alone
            n, stride = 2, offsets[j + 1] - offsets[j]
            while j + n < len(offsets) and offsets[j + n] - offsets[j + n - 1] == stride:
                n += 1
        runs.append((j, n, offsets[j], stride))
        j += n
    return runs


def write_columns(raw: np.ndarray, runs: list[tuple[int, int, int, int]], values: np.ndarray, at: int = 0) -> None:
    """``raw[r, at + offset_j : at + offset_j + 8] = values[r, j]`` as little-endian doubles for
    every row r and column j: one strided copy per run of :func:`column_runs`. ``raw`` is a
    C-contiguous (rows, row size) uint8 array."""
    rows, width = raw.shape
    if not (raw.flags.c_contiguous and raw.dtype == np.uint8):
        raise ValueError("write_columns: raw must be a C-contiguous uint8 array")
    for j, n, offset, stride in runs:
        view = np.ndarray((rows, n), dtype="<f8", buffer=raw, offset=at + offset, strides=(width, stride))
        view[...] = values[:, j : j + n]


class FrameTransformsBatch:
    """``foxglove.FrameTransforms`` (``parent`` -> each child frame) for many poses: the size
    class of each message, its template, and :meth:`fill` to write a batch into copies of it."""

    def __init__(self, parent: str, children: list[str]):
        self.parent, self.children = parent, list(children)
        self._templates: dict[tuple[int, int], _Template] = {}

    def _template(self, sec_len: int, nsec_len: int) -> _Template:
        key = (sec_len, nsec_len)
        if key not in self._templates:
            self._templates[key] = _Template(self.parent, self.children, sec_len, nsec_len)
        return self._templates[key]

    def classes(self, ns: np.ndarray) -> np.ndarray:
        """Each message's size class (its timestamp's varint lengths) as one integer key."""
        sec, nsec = np.divmod(np.asarray(ns, dtype=np.int64), 1_000_000_000)
        return _varint_length(sec) * 16 + _varint_length(nsec)

    def template(self, key: int) -> _Template:
        """The template of size class ``key`` (see :meth:`classes`)."""
        return self._template(key // 16, key % 16)

    @staticmethod
    def values(xpos: np.ndarray, xquat: np.ndarray) -> np.ndarray:
        """The doubles of each message in wire order (rows, bodies, 7): translation x y z,
        rotation x y z w, from MuJoCo's positions and (w, x, y, z) quaternions."""
        return np.concatenate([xpos, xquat[:, :, 1:], xquat[:, :, :1]], axis=2).astype("<f8")

    def fill(self, raw: np.ndarray, at: int, tpl: _Template, ns: np.ndarray, values: np.ndarray) -> None:
        """Write the doubles ``values`` (rows, bodies, 7) and the timestamps ``ns`` of messages of
        class ``tpl`` into ``raw`` (rows, row size) uint8, whose rows already hold the
        template's bytes from column ``at`` on."""
        sec, nsec = np.divmod(np.asarray(ns, dtype=np.int64), 1_000_000_000)
        write_columns(raw, tpl.double_runs, values.reshape(len(ns), -1), at)
        for starts, length, v in ((tpl.sec_at, tpl.sec_len, sec), (tpl.nsec_at, tpl.nsec_len, nsec)):
            if starts:
                varint = np.column_stack(_varint_bytes(v, length))
                for start in starts:
                    raw[:, at + start : at + start + length] = varint
