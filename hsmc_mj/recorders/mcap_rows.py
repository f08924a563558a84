"""The MCAP records of logged rows, built for a whole batch at once with numpy.

Each logged row becomes two Message records, ``/signals`` then ``/tf``, both protobuf:

* ``hsmc_mj.Signals``: ``fixed32 step = 1; double t = 2;`` then one ``double`` per signal
  (x1..x2n, u, u_equivalent, u_switching, u_compensator, the layer surfaces, s1..sn, d1..dn),
  a message type described at run time (its FileDescriptorSet is the channel's schema).
  Fixed-width fields only, so every message has the same size; NaN and infinities are
  ordinary doubles.
* ``foxglove.FrameTransforms``: the templates of :mod:`.tf_batch`; the size depends on the
  timestamp's varint lengths, which change a few times per simulated second.

For a run of rows of one ``/tf`` size class, a row's two records have a fixed layout: the
Message header (:data:`~.mcap_file.MESSAGE_HEADER`), the signals message, the header, the
transforms message. The protobuf library serializes both messages once, with a distinct
sentinel in every field, which locates each field on the wire; the batch then copies that
template into every row and writes each field's column into its place, and the whole run
goes to :meth:`.McapFile.add_records` as one buffer. As with ``/tf``, a signal that is
exactly zero is written explicitly (proto3 would leave it out; every parser reads it as 0).
The tests decode every message with the protobuf library.
"""

from __future__ import annotations

import re
import struct

import numpy as np
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

from .mcap_file import MESSAGE_HEADER
from .tf_batch import FrameTransformsBatch, column_runs, write_columns

__all__ = ["SignalsMessage", "RowRecords", "SIGNALS_TYPE"]

SIGNALS_TYPE = "hsmc_mj.Signals"
_FIELD = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")


class SignalsMessage:
    """The ``hsmc_mj.Signals`` message type for the given signal names, and its template:
    ``bytes`` (the serialized template), ``step_at`` (where the uint32 step is) and
    ``double_at`` (where t and each signal are, in order)."""

    def __init__(self, names: list[str]):
        fields = ["step", "t", *names]
        bad = [f for f in fields if not _FIELD.match(f)]
        # protoc's rule: names equal up to case and underscores would share a JSON name
        folded = [f.replace("_", "").lower() for f in fields]
        if bad or len(set(folded)) != len(fields):
            raise ValueError(f"signal names must be identifiers distinct up to case and underscores, got {bad or fields}")
        F = descriptor_pb2.FieldDescriptorProto
        proto = descriptor_pb2.FileDescriptorProto(name="hsmc_mj/signals.proto", package="hsmc_mj", syntax="proto3")
        msg = proto.message_type.add(name="Signals")
        for number, name in enumerate(fields, start=1):
            kind = F.TYPE_FIXED32 if name == "step" else F.TYPE_DOUBLE
            msg.field.add(name=name, number=number, type=kind, label=F.LABEL_OPTIONAL)
        self.schema = descriptor_pb2.FileDescriptorSet(file=[proto]).SerializeToString()
        pool = descriptor_pool.DescriptorPool()
        pool.Add(proto)
        self.message_class = message_factory.GetMessageClass(pool.FindMessageTypeByName(SIGNALS_TYPE))
        # the template: distinct non-zero sentinels, so that every field is on the wire once
        sentinels = -np.e * (1.0 + (np.arange(len(fields) - 1) + 1) * 2.0**-20)
        step_sentinel = 0x9E3779B1
        template = self.message_class(step=step_sentinel, **{f: float(v) for f, v in zip(fields[1:], sentinels)})
        wire = template.SerializeToString()
        self.bytes = np.frombuffer(wire, dtype=np.uint8)
        self.step_at = self._find(wire, struct.pack("<I", step_sentinel))
        self.double_at = np.array([self._find(wire, struct.pack("<d", v)) for v in sentinels.tolist()])
        self.double_runs = column_runs(self.double_at)

    @staticmethod
    def _find(wire: bytes, pattern: bytes) -> int:
        if wire.count(pattern) != 1:
            raise RuntimeError("Signals template: a sentinel is not unique on the wire")
        return wire.find(pattern)


class RowRecords:
    """Builds the ``/signals`` + ``/tf`` Message records of a batch of logged rows."""

    def __init__(self, signals: SignalsMessage, tf: FrameTransformsBatch, signals_channel: int, tf_channel: int):
        self.signals, self.tf = signals, tf
        self.channels = (signals_channel, tf_channel)
        self._channel_pair = np.array(self.channels, dtype=np.uint16)
        self._layouts: dict[int, tuple] = {}

    def _layout(self, key: int):
        """For ``/tf`` size class ``key``: a row's template bytes, where its second record
        starts, and the ``/tf`` template."""
        if key not in self._layouts:
            tpl = self.tf.template(key)
            h, s, f = MESSAGE_HEADER.itemsize, self.signals.bytes.size, tpl.bytes.size
            row = np.zeros(2 * h + s + f, dtype=np.uint8)
            row[h : h + s] = self.signals.bytes
            row[2 * h + s :] = tpl.bytes
            for at, channel, size in ((0, self.channels[0], s), (h + s, self.channels[1], f)):
                header = row[at : at + h].view(MESSAGE_HEADER)
                header["opcode"] = 0x05  # Message
                header["length"] = h - 9 + size
                header["channel"] = channel
            self._layouts[key] = (row, h + s, tpl)
        return self._layouts[key]

    def runs(self, step: np.ndarray, ns: np.ndarray, values: np.ndarray, xpos: np.ndarray, xquat: np.ndarray):
        """For each run of consecutive rows of one ``/tf`` size class: ``(records, channels,
        log_times, offsets)`` for :meth:`.McapFile.add_records`. ``values`` (rows, 1 + signals)
        holds t and the signals; ``ns`` the log times."""
        k = len(step)
        if k == 0:
            return
        if step[-1] >= 1 << 32:  # fixed32: 50 days of 1 kHz rows
            raise ValueError(f"/signals: step {step[-1]} does not fit the message's fixed32 field")
        classes = self.tf.classes(ns)
        cuts = np.flatnonzero(np.diff(classes)) + 1
        tf_values = self.tf.values(xpos, xquat)
        bounds = [0, *cuts.tolist(), k]
        h = MESSAGE_HEADER.itemsize
        time_at = [MESSAGE_HEADER.fields[name][1] for name in ("log_time", "publish_time")]
        for a, b in zip(bounds[:-1], bounds[1:]):
            template, second, tpl = self._layout(int(classes[a]))
            m, size = b - a, template.size
            raw = np.empty((m, size), dtype=np.uint8)
            raw[:] = template
            when = ns[a:b]
            when_bytes = when.astype("<u8").view(np.uint8).reshape(m, 8)
            for at in (0, second):
                for t in time_at:
                    raw[:, at + t : at + t + 8] = when_bytes
            raw[:, h + self.signals.step_at : h + self.signals.step_at + 4] = (
                step[a:b].astype("<u4").view(np.uint8).reshape(m, 4))
            write_columns(raw, self.signals.double_runs, values[a:b], h)
            self.tf.fill(raw, second + h, tpl, when, tf_values[a:b])
            offsets = np.empty(2 * m, dtype=np.int64)
            offsets[0::2] = np.arange(m) * size
            offsets[1::2] = offsets[0::2] + second
            channels = np.tile(self._channel_pair, m)
            yield raw, channels, np.repeat(when, 2), offsets
