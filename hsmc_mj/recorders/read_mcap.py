"""Reading an .mcap recording with the ``mcap`` reader: its CRCs checked (data section,
summary, every chunk) before anything is decoded, ``/signals`` decoded by the type in the
file's own schema (mcap-protobuf-support; the JSON rows of earlier recordings too), Foxglove's
messages as protobuf."""

from __future__ import annotations

import json
import os
import struct
import zlib
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import RecordingError
from .recording import _MAGIC, Recording, _arrays, _check_fields, _events_s, _reader_errors, _verify, parse_meta

__all__ = ["load_mcap", "read_mcap_meta"]


def load_mcap(path: Path) -> Recording:
    """The .mcap at ``path`` (checked by :func:`hsmc_mj.recorders.readback.check_file`), verified."""
    with _reader_errors(path, "mcap"):
        return _load_mcap(path)


def read_mcap_meta(path: Path) -> dict[str, Any]:
    """Only the .mcap's metadata (no signal decoded), checked against its digest."""
    with _reader_errors(path, "mcap"):
        fields, scenario_yaml = _mcap_meta(path)
        _check_fields(path, fields, scenario_yaml)
        return parse_meta(fields)


# -- .mcap ---------------------------------------------------------------------------------------
#: Footer record: opcode, length, summary start, summary offset start, summary CRC; Data End:
#: opcode, length, data section CRC (MCAP spec)
_FOOTER = struct.Struct("<BQQQI")
_DATA_END = struct.Struct("<BQI")
_CRC_BLOCK = 1 << 20


def _mcap_tail(path: Path, fh, size: int) -> tuple[int, int]:
    """Check an MCAP's end: the closing magic, the Footer and the summary CRC (the summary and
    the footer up to the CRC). Returns where the Data End record and the Footer start."""
    from mcap.opcode import Opcode

    magic = _MAGIC["mcap"]
    if size < 2 * len(magic) + _DATA_END.size + _FOOTER.size:
        raise RecordingError(path, f"truncated: {size} bytes is too short for a whole MCAP file")
    footer_at = size - len(magic) - _FOOTER.size
    fh.seek(footer_at)
    tail = fh.read(_FOOTER.size + len(magic))
    if tail[_FOOTER.size:] != magic:
        raise RecordingError(path, "truncated or damaged: the file does not end with MCAP's magic "
                                   "(its writing was cut short?)")
    opcode, length, summary_start, offsets_start, crc = _FOOTER.unpack(tail[:_FOOTER.size])
    if opcode != Opcode.FOOTER or length != _FOOTER.size - 9:
        raise RecordingError(path, "damaged: no MCAP footer before the closing magic")
    if summary_start and not len(magic) + _DATA_END.size <= summary_start <= footer_at:
        raise RecordingError(path, f"damaged: the footer's summary start {summary_start} is outside the file")
    if offsets_start and not summary_start <= offsets_start <= footer_at:
        raise RecordingError(path, f"damaged: the footer's summary offsets start {offsets_start} is outside the file")
    start = summary_start or footer_at
    if crc:
        fh.seek(start)
        got = zlib.crc32(tail[:_FOOTER.size - 4], _crc_of(fh, footer_at - start))
        if got != crc:
            raise RecordingError(path, f"corrupted: the MCAP summary CRC does not match (stored {crc:#010x}, "
                                       f"computed {got:#010x})")
    return start - _DATA_END.size, footer_at


def _crc_of(fh, length: int, crc: int = 0) -> int:
    """CRC-32 of the next ``length`` bytes of ``fh``, read in bounded blocks."""
    while length > 0:
        block = fh.read(min(length, _CRC_BLOCK))
        if not block:
            break
        crc = zlib.crc32(block, crc)
        length -= len(block)
    return crc


def _mcap_integrity(path: Path, fh, size: int) -> None:
    """Every byte of an MCAP checked before anything is decoded: the summary and footer
    (:func:`_mcap_tail`), the Data End record and the data section CRC it holds (everything
    before it: header, chunks, indexes, metadata). The chunks' own CRCs are checked as they are
    read; files whose writer stored no data section CRC (0: earlier hsmc-mj recordings) rely on
    those and on the digests."""
    from mcap.opcode import Opcode

    data_end_at, _ = _mcap_tail(path, fh, size)
    fh.seek(data_end_at)
    opcode, length, data_crc = _DATA_END.unpack(fh.read(_DATA_END.size))
    if opcode != Opcode.DATA_END or length != 4:
        raise RecordingError(path, "damaged: no MCAP Data End record before the summary")
    if data_crc:
        fh.seek(0)
        got = _crc_of(fh, data_end_at)
        if got != data_crc:
            raise RecordingError(path, f"corrupted: the MCAP data section CRC does not match (stored {data_crc:#010x}, "
                                       f"computed {got:#010x})")
    fh.seek(0)


def _mcap_records(path: Path, fh, size: int):
    """Schemas, channels, (channel id, log time, data) of every message and the metadata
    records, read in file order by the ``mcap`` library's stream reader with its CRC checks
    (chunks and data section); no record may be larger than the file, and no chunk may claim
    to inflate beyond 1024 times its size (bounded memory on a damaged file)."""
    from mcap.records import Channel, Chunk, Message, Metadata, Schema
    from mcap.stream_reader import StreamReader, breakup_chunk

    schemas, channels, messages, metadata = {}, {}, [], {}

    def take(record) -> None:
        if isinstance(record, Message):
            messages.append((record.channel_id, record.log_time, record.data))
        elif isinstance(record, Schema):
            schemas[record.id] = record
        elif isinstance(record, Channel):
            channels[record.id] = record
        elif isinstance(record, Metadata):
            metadata[record.name] = dict(record.metadata)

    for record in StreamReader(fh, validate_crcs=True, emit_chunks=True, record_size_limit=size).records:
        if isinstance(record, Chunk):
            if record.uncompressed_size > 1024 * len(record.data) + _CRC_BLOCK:
                raise RecordingError(path, f"damaged: a chunk of {len(record.data)} bytes claims to hold "
                                           f"{record.uncompressed_size}")
            for inner in breakup_chunk(record, validate_crc=True):
                take(inner)
        else:
            take(record)
    return schemas, channels, messages, metadata


def _mcap_meta(path: Path) -> tuple[dict[str, str], str | None]:
    """The stored metadata fields and scenario of an MCAP, from its summary's metadata index
    (its footer and summary CRC checked; the fields by their digest): no chunk is read."""
    from mcap.reader import make_reader

    with open(path, "rb") as fh:
        _mcap_tail(path, fh, os.fstat(fh.fileno()).st_size)
        fh.seek(0)
        found = {r.name: dict(r.metadata) for r in make_reader(fh).iter_metadata()}
    return _run_metadata(path, found)


def _run_metadata(path: Path, metadata: dict[str, dict]) -> tuple[dict[str, str], str | None]:
    if "hsmc-mj.run" not in metadata:
        raise RecordingError(path, "no hsmc-mj.run metadata record: not a recording of hsmc-mj (or damaged)")
    scenario = metadata.get("hsmc-mj.scenario", {}).get("yaml")
    return metadata["hsmc-mj.run"], scenario


def _decode_messages(path: Path, schemas: dict, channels: dict, messages: list):
    """The file's messages decoded, in log-time order: the /signals rows (protobuf by the
    file's own schema, or the JSON rows of earlier recordings: ``legacy``), the /tf frames and
    the /events (time [ns], level, text); with the /signals schema."""
    from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
    from foxglove_schemas_protobuf.Log_pb2 import Log
    from mcap_protobuf.decoder import DecoderFactory

    from .mcap_recorder import TOPICS

    rows = []
    topic_key = {v: k for k, v in TOPICS.items()}
    tf_msgs = []
    events = []
    decode_signals, legacy = None, False
    signals_schema = None
    messages.sort(key=lambda m: m[1])  # log-time order (stable: a row's /signals before its /tf)
    for channel_id, _, data in messages:
        channel = channels.get(channel_id)
        if channel is None:
            raise RecordingError(path, f"damaged: a message on channel {channel_id}, which the file does not define")
        key = topic_key.get(channel.topic)
        if key == "signals":
            if decode_signals is None:
                signals_schema = schemas.get(channel.schema_id)
                # protobuf hsmc_mj.Signals; recordings before it have JSON rows
                legacy = channel.message_encoding == "json"
                decode_signals = json.loads if legacy else DecoderFactory().decoder_for(channel.message_encoding, signals_schema)
                if decode_signals is None:
                    raise RecordingError(path, f"/signals has an unknown encoding {channel.message_encoding!r}")
            rows.append(decode_signals(data))
        elif key == "tf":
            tf_msgs.append(FrameTransforms.FromString(data))
        elif key == "events":
            log = Log.FromString(data)
            events.append((log.timestamp.ToNanoseconds(), Log.Level.Name(log.level), log.message))
    if signals_schema is None:  # no row: the channel's schema is the one the file defines for /signals
        for channel in channels.values():
            if channel.topic == TOPICS["signals"]:
                signals_schema = schemas.get(channel.schema_id)
    return rows, tf_msgs, events, legacy, signals_schema


def _load_mcap(path: Path) -> Recording:
    from .mcap_recorder import field_names
    from .meta import rerun_ns

    with open(path, "rb") as fh:
        size = os.fstat(fh.fileno()).st_size
        _mcap_integrity(path, fh, size)
        schemas, channels, messages, metadata = _mcap_records(path, fh, size)
    fields, scenario_yaml = _run_metadata(path, metadata)
    _check_fields(path, fields, scenario_yaml)
    meta = parse_meta(fields)

    rows, tf_msgs, events, legacy, signals_schema = _decode_messages(path, schemas, channels, messages)
    n = len(meta["coordinate_names"])
    nl = len(meta["layer_names"])
    extras = () if legacy else _signal_extras(signals_schema)
    # JSON rows are objects (null for a non-finite value: NaN here), with unprefixed layer names
    names = field_names(meta["state_names"], meta["part_names"], meta["layer_names"], n, "" if legacy else "layer_",
                        extras=extras)
    get = dict.__getitem__ if legacy else getattr
    table = np.array([[get(r, nm) for nm in names] for r in rows], dtype=float).reshape(len(rows), len(names))
    step = np.array([get(r, "step") for r in rows], dtype=np.int64)
    t = np.array([get(r, "t") for r in rows], dtype=float)
    cols = np.cumsum([0, 2 * n, 1, len(meta["part_names"]), nl, n, n])
    x, u, parts, layers, surfaces, d = (table[:, a:b] for a, b in zip(cols[:-1], cols[1:]))
    at = int(cols[-1])
    u_cmd = y = None
    if "u_cmd" in extras:
        u_cmd, at = table[:, at], at + 1
    if "y" in extras:
        y = table[:, at : at + 2 * n]
    bodies = [tf.child_frame_id for tf in tf_msgs[0].transforms] if tf_msgs else []
    bpos = np.array([[[tf.translation.x, tf.translation.y, tf.translation.z] for tf in m.transforms] for m in tf_msgs]).reshape(len(tf_msgs), len(bodies), 3)
    bquat = np.array([[[tf.rotation.w, tf.rotation.x, tf.rotation.y, tf.rotation.z] for tf in m.transforms] for m in tf_msgs]).reshape(len(tf_msgs), len(bodies), 4)
    rec = Recording(path, "mcap", meta, scenario_yaml or "", step, t, x, u[:, 0], parts, layers, surfaces, d,
                    bodies, bpos, bquat, _events_s(events), u_cmd, y)
    # the same digest as the .rrd's: sim_time as Rerun's nanoseconds, the poses as float32
    _verify(path, fields, _arrays(rec, rerun_ns(t, fields.get("digest_scheme"))), events, rec.body_names)
    return rec


def _signal_extras(schema) -> tuple[str, ...]:
    """Which optional signals (``u_cmd``, ``y``) the ``/signals`` message type of a recording
    has, from its schema (the FileDescriptorSet written with the channel)."""
    if schema is None or schema.encoding != "protobuf":
        return ()
    from google.protobuf import descriptor_pb2

    fds = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
    fields = {f.name for file in fds.file for m in file.message_type for f in m.field}
    return tuple(name for name, field_name in (("u_cmd", "u_cmd"), ("y", "y1")) if field_name in fields)
