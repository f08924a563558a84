"""``foxglove.FrameTransforms`` messages for many logged poses at once.

Every ``/tf`` message of a run has the same structure: one ``FrameTransform`` per body with
the same frame names, so only the seven doubles per body and the timestamp change. The
protobuf library serializes one template message per timestamp size class (the varint
lengths of ``seconds`` and ``nanos``; proto3 leaves a zero field out), with every double set
to a distinct non-zero sentinel so that each one is on the wire; the batch then writes each
message's doubles (fixed 8 bytes, little-endian IEEE 754) and timestamp varints into a copy of
its class's template with numpy, for all messages of the class at once. A pose component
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

__all__ = ["FrameTransformsBatch"]

#: nanos < 1e9 < 2**35: at most 5 varint bytes; seconds of any run: well under 10
_MAX_VARINT = 10


def _varint_length(v: np.ndarray) -> np.ndarray:
    """Bytes of each value's varint, 0 for 0 (a proto3 field that is left out)."""
    length = np.zeros(v.shape, dtype=np.int64)
    for i in range(_MAX_VARINT):
        length[v >= (1 << (7 * i))] = i + 1
    length[v == 0] = 0
    return length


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
        # the message as a packed record: the doubles and varint bytes as (unaligned) fields
        names, formats, offsets = [], [], []
        for j in range(nb):
            for f in range(7):
                names.append(f"d{j}_{f}"), formats.append("<f8"), offsets.append(int(self.double_at[j, f]))
        for which, starts, length in (("s", self.sec_at, sec_len), ("n", self.nsec_at, nsec_len)):
            for b, at in enumerate(starts):
                for i in range(length):
                    names.append(f"{which}{b}_{i}"), formats.append("u1"), offsets.append(at + i)
        self.record = np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": len(wire)})


def _varint_bytes(values: np.ndarray, length: int) -> list[np.ndarray]:
    """The ``length`` bytes of each value's varint (7 bits each, low first, continuation bit)."""
    out = []
    for i in range(length):
        byte = (values >> (7 * i)) & 0x7F
        if i < length - 1:
            byte |= 0x80
        out.append(byte.astype(np.uint8))
    return out


class FrameTransformsBatch:
    """Encodes ``foxglove.FrameTransforms`` (``parent`` -> each child frame) for many poses."""

    def __init__(self, parent: str, children: list[str]):
        self.parent, self.children = parent, list(children)
        self._templates: dict[tuple[int, int], _Template] = {}

    def _template(self, sec_len: int, nsec_len: int) -> _Template:
        key = (sec_len, nsec_len)
        if key not in self._templates:
            self._templates[key] = _Template(self.parent, self.children, sec_len, nsec_len)
        return self._templates[key]

    def encode(self, ns: np.ndarray, xpos: np.ndarray, xquat: np.ndarray) -> list[bytes]:
        """One serialized message per row: timestamps ``ns`` (k,) in nanoseconds (>= 0), body
        positions ``xpos`` (k, bodies, 3) and MuJoCo quaternions ``xquat`` (k, bodies, 4; w x y z)."""
        k = int(ns.shape[0])
        ns = np.asarray(ns, dtype=np.int64)
        sec, nsec = np.divmod(ns, 1_000_000_000)
        # Foxglove's order: translation x y z, rotation x y z w
        values = np.concatenate([xpos, xquat[:, :, 1:], xquat[:, :, :1]], axis=2).astype("<f8")
        messages = np.empty(k, dtype=object)
        sec_len, nsec_len = _varint_length(sec), _varint_length(nsec)
        classes = sec_len * 16 + nsec_len
        for key in np.unique(classes).tolist():
            rows = np.flatnonzero(classes == key)
            tpl = self._template(key // 16, key % 16)
            out = np.empty(rows.size, dtype=tpl.record)
            out.view(np.uint8).reshape(rows.size, -1)[:] = tpl.bytes
            mine = values[rows]
            for j in range(len(self.children)):
                for f in range(7):
                    out[f"d{j}_{f}"] = mine[:, j, f]
            for which, starts, length, v in (("s", tpl.sec_at, tpl.sec_len, sec), ("n", tpl.nsec_at, tpl.nsec_len, nsec)):
                if starts:
                    parts = _varint_bytes(v[rows], length)
                    for b in range(len(starts)):
                        for i in range(length):
                            out[f"{which}{b}_{i}"] = parts[i]
            blob, size = out.tobytes(), tpl.bytes.size
            messages[rows] = [blob[i : i + size] for i in range(0, rows.size * size, size)]
        return messages.tolist()
