"""The batch MCAP writer (hsmc_mj/recorders/mcap_file.py, mcap_rows.py).

References: the ``mcap`` library's own writer given the same messages (same messages, same
summary), its readers (indexed and streamed, with CRCs checked), the chunks' Message Index
entries checked against the records they point at, and the protobuf library's parsing of every
``/signals`` and ``/tf`` message (with the message type rebuilt from the file's schema by
``mcap-protobuf-support``).
"""

from __future__ import annotations

import struct

import numpy as np
import pytest
import zstandard
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from mcap.reader import make_reader
from mcap.records import Chunk, MessageIndex
from mcap.stream_reader import StreamReader
from mcap.writer import Writer
from mcap_protobuf.decoder import DecoderFactory

from hsmc_mj.recorders.mcap_file import McapFile
from hsmc_mj.recorders.mcap_rows import SIGNALS_TYPE, RowRecords, SignalsMessage
from hsmc_mj.recorders.tf_batch import FrameTransformsBatch

NAMES = ["x1", "x2", "u", "u_equivalent", "layer_S1", "s1", "d1"]
BODIES = ["cart", "pole_1"]


def _rows(k: int, seed: int = 5):
    rng = np.random.default_rng(seed)
    step = np.arange(0, 2 * k, 2, dtype=np.int64)
    # 1 ms apart from 0.990 s: crosses a second and several /tf varint size classes
    ns = 990_000_000 + np.arange(k, dtype=np.int64) * 1_000_000
    ns[0] = 0
    values = rng.normal(size=(k, 1 + len(NAMES))) * 10.0 ** rng.integers(-300, 300, size=(k, 1 + len(NAMES)))
    values[:, 0] = ns / 1e9
    values[3, 2], values[4, 1], values[5, 3], values[6, 4], values[7, 5] = np.nan, np.inf, -np.inf, 0.0, -0.0
    xpos = rng.normal(size=(k, len(BODIES), 3))
    xpos[:, :, 1] = 0.0
    xquat = rng.normal(size=(k, len(BODIES), 4))
    return step, ns, values, xpos, xquat


def _write_ours(path, k=600, chunk_size=4096):
    signals = SignalsMessage(NAMES)
    tf = FrameTransformsBatch("world", BODIES)
    f = McapFile(path, library="test", chunk_size=chunk_size)
    tf_schema = f.add_schema("foxglove.FrameTransforms", "protobuf", b"fds")
    ch_tf = f.add_channel("/tf", "protobuf", tf_schema)
    ch_sig = f.add_channel("/signals", "protobuf", f.add_schema(SIGNALS_TYPE, "protobuf", signals.schema))
    f.add_message(ch_tf, 0, b"first")
    rows = RowRecords(signals, tf, ch_sig, ch_tf)
    data = _rows(k)
    for a in range(0, k, 97):  # uneven batches
        for batch in rows.runs(*(c[a : a + 97] for c in data)):
            f.add_records(*batch)
    f.add_message(ch_tf, 5_000_000, b"late")  # an event-like message after the rows, earlier in time
    f.add_metadata("run", {"status": "completed", "a": "1"})
    f.close()
    return signals, data


def _messages(path):
    with open(path, "rb") as fh:
        reader = make_reader(fh, validate_crcs=True)
        return [(c.topic, m.log_time, m.publish_time, m.sequence, m.data) for _, c, m in reader.iter_messages()], reader.get_summary(), list(reader.iter_metadata())


def test_the_file_holds_what_mcaps_own_writer_writes_for_the_same_messages(tmp_path):
    ours = tmp_path / "ours.mcap"
    _write_ours(ours)
    got, summary, metadata = _messages(ours)
    # the library's writer, given the same messages one by one
    ref = tmp_path / "ref.mcap"
    with open(ours, "rb") as fh:
        reader = make_reader(fh)
        ref_summary = reader.get_summary()
        with open(ref, "wb") as out:
            w = Writer(out, chunk_size=4096)
            w.start()
            ids = {}
            for sid, s in ref_summary.schemas.items():
                ids[sid] = w.register_schema(s.name, s.encoding, s.data)
            channel_ids = {}
            for cid, c in ref_summary.channels.items():
                channel_ids[cid] = w.register_channel(c.topic, c.message_encoding, ids[c.schema_id])
            for _, c, m in make_reader(open(ours, "rb")).iter_messages(log_time_order=False):
                w.add_message(channel_ids[c.id], m.log_time, m.data, m.publish_time, m.sequence)
            w.add_metadata("run", {"status": "completed", "a": "1"})
            w.finish()
    expected, expected_summary, expected_metadata = _messages(ref)
    assert len(got) == 2 * 600 + 2
    assert sorted(got) == sorted(expected)
    s, e = summary.statistics, expected_summary.statistics
    assert (s.message_count, s.message_start_time, s.message_end_time, s.channel_count, s.schema_count,
            s.metadata_count) == (e.message_count, e.message_start_time, e.message_end_time, e.channel_count,
                                  e.schema_count, e.metadata_count)
    assert dict(s.channel_message_counts) == dict(e.channel_message_counts)
    assert s.chunk_count == len(summary.chunk_indexes) > 5  # a chunk closes after a batch passes chunk_size
    assert [(m.name, m.metadata) for m in metadata] == [(m.name, m.metadata) for m in expected_metadata]
    # in log-time order as written (each row: /signals then /tf), except the late message
    rows = [g for g in got if g[4] not in (b"first", b"late")]
    assert [g[1] for g in rows] == sorted(g[1] for g in rows)


def test_every_message_index_entry_points_at_its_record_and_crcs_hold(tmp_path):
    path = tmp_path / "ours.mcap"
    _write_ours(path)
    chunk, indexed = None, 0
    # the streamed reader checks every chunk's CRC and the structure of every record
    for record in StreamReader(str(path), emit_chunks=True, validate_crcs=True).records:
        if isinstance(record, Chunk):
            assert record.compression == "zstd"
            chunk = zstandard.ZstdDecompressor().decompress(record.data, max_output_size=record.uncompressed_size)
            assert len(chunk) == record.uncompressed_size
        elif isinstance(record, MessageIndex):
            for log_time, offset in record.records:
                opcode, length, channel, _seq, t = struct.unpack_from("<BQHIQ", chunk, offset)
                assert (opcode, channel, t) == (0x05, record.channel_id, log_time)
                assert offset + 9 + length <= len(chunk)
                indexed += 1
    assert indexed == 2 * 600 + 2


def test_every_row_decodes_with_the_protobuf_library_exactly(tmp_path):
    path = tmp_path / "ours.mcap"
    signals, (step, ns, values, xpos, xquat) = _write_ours(path)
    with open(path, "rb") as fh:
        decoded = [(c.topic, m, d) for _, c, m, d in
                   make_reader(fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages(topics=["/signals"])]
    assert len(decoded) == len(step)
    for i, (_, m, msg) in enumerate(decoded):
        assert type(msg).DESCRIPTOR.full_name == SIGNALS_TYPE
        assert msg.step == step[i] and m.log_time == ns[i]
        got = np.array([msg.t, *(getattr(msg, n) for n in NAMES)])
        assert got.tobytes() == values[i].tobytes()  # bit for bit: NaN, infinities, -0.0
    with open(path, "rb") as fh:
        tfs = [m for _, c, m in make_reader(fh).iter_messages(topics=["/tf"]) if m.data not in (b"first", b"late")]
    assert len(tfs) == len(step)
    for i, m in enumerate(tfs):
        msg = FrameTransforms.FromString(m.data)
        assert [t.child_frame_id for t in msg.transforms] == BODIES
        for j, t in enumerate(msg.transforms):
            assert t.timestamp.ToNanoseconds() == ns[i]
            assert [t.translation.x, t.translation.y, t.translation.z] == xpos[i, j].tolist()
            assert [t.rotation.w, t.rotation.x, t.rotation.y, t.rotation.z] == xquat[i, j].tolist()


def test_signal_names_that_protobuf_would_refuse_are_an_error():
    with pytest.raises(ValueError, match="distinct up to case"):
        SignalsMessage(["S1", "s1"])
    with pytest.raises(ValueError, match="identifiers"):
        SignalsMessage(["x 1"])
