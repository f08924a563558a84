"""The MCAP rows written a batch at a time (hsmc_mj/recorders/wire.py, mcap_batch.py) are the
bytes of the message-by-message way: each message as the protobuf library serializes it, each
record, chunk and index as the ``mcap`` library's ``Writer.add_message`` writes it."""

from __future__ import annotations

import io

import numpy as np
import pytest
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from mcap.writer import Writer

from conftest import SCENARIOS
from hsmc_mj.recorders.buffer import SampleBuffer
from hsmc_mj.recorders.files import PendingFile
from hsmc_mj.recorders.mcap_recorder import COMPRESSION
from hsmc_mj.recorders import mcap_batch
from hsmc_mj.recorders.mcap_batch import HEADER_BYTES, add_records, message_header
from hsmc_mj.recorders.mcap_recorder import McapSink, signals_type
from hsmc_mj.recorders.meta import RunInfo
from hsmc_mj.recorders.wire import Columns
from hsmc_mj.scenario.runner import prepare

#: values protobuf treats apart: +0.0 (left out), -0.0 (written), non-finite, subnormal, huge
ODD = np.array([0.0, -0.0, np.nan, np.inf, -np.inf, 5e-324, -1e308, 1.0, -2.5, np.pi])


def _values(rng, k, fields):
    picks = rng.integers(0, len(ODD) + 1, size=(k, fields))
    random = rng.normal(size=(k, fields)) * 10.0 ** rng.integers(-8, 8, size=(k, fields))
    return np.where(picks < len(ODD), ODD[np.minimum(picks, len(ODD) - 1)], random)


def test_doubles_and_fixed32_encode_as_protobuf_serializes_them():
    rng = np.random.default_rng(1)
    names = [f"f{j}" for j in range(20)]  # fields 3..22: one- and two-byte tags
    cls, _ = signals_type(names)
    k = 400
    step = rng.integers(0, 1 << 32, size=k, dtype=np.uint64)
    step[:50] = 0
    values = _values(rng, k, 1 + len(names))
    cols = Columns(k)
    cols.scalars([1], step, "fixed32")
    cols.scalars(list(range(2, 3 + len(names))), values, "double")
    mine = cols.encode()
    for r in range(k):
        ref = cls(step=int(step[r]), t=float(values[r, 0]), **{n: float(v) for n, v in zip(names, values[r, 1:])})
        assert mine[r] == ref.SerializeToString(), r
    assert list(cols.lengths()) == [len(m) for m in mine]


@pytest.mark.parametrize("zeros", ["none", "whole columns", "every field"])
def test_rows_of_one_shape_encode_as_protobuf_serializes_them(zeros):
    """The shortcuts of rows of one shape: no field left out, or fields left out in every row
    (a planar model's zero coordinates), or all of them."""
    rng = np.random.default_rng(3)
    names = [f"f{j}" for j in range(20)]
    cls, _ = signals_type(names)
    k = 300
    values = rng.normal(size=(k, 1 + len(names)))
    if zeros == "whole columns":
        values[:, [0, 4, 5, 19]] = 0.0
        values[:, 7] = -0.0  # written: its bits are not all zero
    elif zeros == "every field":
        values[:] = 0.0
    cols = Columns(k)
    cols.scalars(list(range(2, 3 + len(names))), values, "double")
    mine = cols.encode()
    for r in range(k):
        ref = cls(t=float(values[r, 0]), **{n: float(v) for n, v in zip(names, values[r, 1:])})
        assert mine[r] == ref.SerializeToString(), r
    assert list(cols.lengths()) == [len(m) for m in mine]
    assert (zeros == "every field") == (sum(map(len, mine)) == 0)


def test_varints_of_every_width_encode_as_protobuf_serializes_them():
    """uint64 fields from 0 (left out) to 2**63 - 1 (nine bytes), in runs and scattered."""
    from google.protobuf.wrappers_pb2 import UInt64Value

    rng = np.random.default_rng(4)
    k = 2000
    bits = rng.integers(0, 64, size=k)
    values = (rng.integers(0, 1 << 62, size=k, dtype=np.uint64) >> (63 - bits).astype(np.uint64)).astype(np.uint64)
    values[:300] = 5  # a long run of one width, then a run of zeros, then the scattered ones
    values[300:400] = 0
    values[-1] = (1 << 63) - 1
    cols = Columns(k)
    cols.uint(1, values)
    mine = cols.encode()
    for r in range(k):
        assert mine[r] == UInt64Value(value=int(values[r])).SerializeToString(), r


def test_long_runs_and_scattered_zeros_in_one_batch_encode_as_protobuf_serializes_them():
    """Rows in long runs of one shape (written in place) beside rows whose shape changes
    every few rows (written through a buffer of their own), in the same batch."""
    rng = np.random.default_rng(5)
    names = [f"f{j}" for j in range(17)]  # one- and two-byte tags
    cls, _ = signals_type(names)
    k = 3000
    values = rng.normal(size=(k, 1 + len(names)))
    values[500:1500, 3] = 0.0  # a long run without field 5
    scattered = rng.random(k) < 0.3
    scattered[:2000] = False
    values[scattered, 16] = 0.0  # the last 1000 rows: field 18 now and then
    cols = Columns(k)
    cols.scalars(list(range(2, 3 + len(names))), values, "double")
    assert len(cols.runs()) > 100
    mine = cols.encode()
    for r in range(k):
        ref = cls(t=float(values[r, 0]), **{n: float(v) for n, v in zip(names, values[r, 1:])})
        assert mine[r] == ref.SerializeToString(), r
    assert list(cols.lengths()) == [len(m) for m in mine]


@pytest.mark.parametrize("child", ["cart", "b" * 200])  # a frame name longer than a one-byte length
def test_frame_transforms_encode_as_protobuf_serializes_them(child):
    rng = np.random.default_rng(2)
    k = 300
    ns = rng.integers(0, 300 * 10**9, size=k)
    ns[:3] = [0, 10**9, 129 * 10**9]  # zero seconds and nanos, whole seconds, a two-byte varint
    pos, quat = _values(rng, k, 3), _values(rng, k, 4)
    sink = McapSink.__new__(McapSink)
    from hsmc_mj.recorders.mcap_recorder import _string_field

    sink._frames = [(_string_field(2, "world"), _string_field(3, child))]

    class Rows:
        length = k

        @staticmethod
        def column(name):
            return {"xpos": pos[:, None, :], "xquat": quat[:, None, :]}[name]

    mine = sink._transforms(Rows, ns).encode()
    for r in range(k):
        ref = FrameTransforms()
        tr = ref.transforms.add(parent_frame_id="world", child_frame_id=child)
        tr.timestamp.seconds, tr.timestamp.nanos = divmod(int(ns[r]), 10**9)
        tr.translation.x, tr.translation.y, tr.translation.z = (float(v) for v in pos[r])
        tr.rotation.w, tr.rotation.x, tr.rotation.y, tr.rotation.z = (float(v) for v in quat[r])
        assert mine[r] == ref.SerializeToString(), r


def _write(batched: bool, messages, chunk_size: int) -> bytes:
    """A file of a scene message, ``messages`` [(channel, log time, data)] and an event, by
    mcap's own ``add_message`` or by ``add_records`` in uneven batches."""
    out = io.BytesIO()
    w = Writer(out, chunk_size=chunk_size, compression=COMPRESSION, enable_data_crcs=True)
    w.start(profile="", library="test")
    schema = w.register_schema("s", "protobuf", b"schema")
    ch = [w.register_channel(t, "protobuf", schema) for t in ("/scene", "/signals", "/tf", "/events")]
    w.add_message(ch[0], 0, b"scene", 0)
    if batched:
        at = 0
        for size in (1, 7, 300, 2, 1000, len(messages)):
            part = messages[at : at + size]
            if not part:
                break
            times = np.array([m[1] for m in part], dtype=np.int64)
            lengths = np.array([len(m[2]) for m in part])
            records, starts, pos = b"", [], 0
            for (c, t, d), n in zip(part, lengths):
                head = message_header(c, np.array([t]), np.array([n]))
                records += head.joined().tobytes() + d
                starts.append(pos)
                pos += HEADER_BYTES + n
            add_records(w, records, np.array(starts), np.array([m[0] for m in part]), times)
            at += size
    else:
        for c, t, d in messages:
            w.add_message(c, t, d, t)
    w.add_message(ch[3], 5, b"event", 5)
    w.add_metadata("m", {"a": "b"})
    w.finish()
    return out.getvalue()


@pytest.mark.parametrize("chunk_size", [64, 5000, 1 << 20])
@pytest.mark.parametrize("internals", [True, False])  # False: a writer without mcap 1.x's attributes
def test_batched_records_make_the_same_file_as_add_message(chunk_size, internals, monkeypatch):
    if not internals:
        monkeypatch.setattr(mcap_batch, "_internals", lambda writer: None)
    rng = np.random.default_rng(3)
    messages = []
    for r in range(1500):
        t = r * 1_000_000
        messages.append((2, t, rng.bytes(int(rng.integers(0, 300)))))
        messages.append((3, t, rng.bytes(int(rng.integers(0, 60)))))
    assert _write(True, messages, chunk_size) == _write(False, messages, chunk_size)


class _ReferenceSink(McapSink):
    """The recorder's rows written as before: one protobuf message at a time, ``add_message``."""

    def _write_pending(self):
        from hsmc_mj.recorders.buffer import LoggedRows
        from hsmc_mj.recorders.mcap_recorder import _signal_columns

        if not self._pending:
            return
        rows = LoggedRows.concatenate(self._pending)
        self._pending, self._pending_rows = [], 0
        names = self._names
        ns = np.rint(rows.column("t") * 1e9).astype(np.int64).tolist()
        values = _signal_columns(rows, self.extras).tolist()
        poses = np.concatenate([rows.column("xpos"), rows.column("xquat")], axis=2).tolist()
        frames = [b[1][2:].decode() for b in self._frames]
        for k, (when, row, pose) in enumerate(zip(ns, values, poses)):
            msg = self.signals(step=int(rows.column("step")[k]), **dict(zip(names, row)))
            self.writer.add_message(self.channels["signals"], when, msg.SerializeToString(), when)
            tf = FrameTransforms()
            for child, p in zip(frames, pose):
                tr = tf.transforms.add(parent_frame_id="world", child_frame_id=child)
                tr.timestamp.seconds, tr.timestamp.nanos = divmod(when, 1_000_000_000)
                tr.translation.x, tr.translation.y, tr.translation.z, tr.rotation.w, tr.rotation.x, tr.rotation.y, \
                    tr.rotation.z = p
            self.writer.add_message(self.channels["tf"], when, tf.SerializeToString(), when)


@pytest.mark.parametrize("overrides", [["timing.duration=2.5"],  # the paper's run: zeros at t = 0, whole seconds
                                       ["timing.duration=1.2", "sensors.noise.angle=0.001", "actuator=[{type: saturation, u_max: 50}]"]])
def test_a_runs_recording_is_the_message_by_message_file_byte_for_byte(tmp_path, overrides):
    setup, resolved = prepare(SCENARIOS / "paper_fig3.yaml", overrides)
    sim = setup.simulation
    result = sim.run()
    from hsmc_mj import versions
    from hsmc_mj.controllers.base import PART_NAMES
    from hsmc_mj.plant.model import state_names

    info = RunInfo(scenario="fig3", run_id="20261223T000000-0000-00000000", source=setup.source, resolved=resolved,
                   seed=0, versions=versions(), state_names=state_names(3),
                   coordinate_names=list(setup.nominal_plant.names), layer_names=list(sim.controller.layer_names),
                   part_names=list(PART_NAMES), duration=2.5, control_period=1e-3, log_every=1)
    info.status, info.reason, info.end_time = result.status, result.reason, float(result.end_time)
    info.metrics, info.expectations, info.passed, info.wall_time = {}, [], True, 1.0
    buffer, traj = SampleBuffer.of(sim), result.trajectory
    files = []
    for cls in (McapSink, _ReferenceSink):
        path = tmp_path / f"{cls.__name__}.mcap"
        sink = cls(path, "x", file=PendingFile(path, "x"))
        sink.open(sim, info)
        for a in range(0, traj.length, 700):  # uneven batches, and a last one with the end row
            b = min(traj.length, a + 700)
            sink.append(buffer.take(traj, a, b, 0, info.end_time if b == traj.length else None))
        sink.close(info, [(0.5, "INFO", "settled")])
        files.append(sink.publish().read_bytes())
    assert files[0] == files[1]
