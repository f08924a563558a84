"""The MCAP recording (hsmc_mj/recorders/mcap_recorder.py), read by independent readers.

References: the ``mcap`` library's readers (indexed, and streamed record by record, with
every CRC checked: chunks, data section, summary), ``mcap-protobuf-support``'s decoder
factory (each message type rebuilt from the file's own schema), the protobuf library, and
MuJoCo's kinematics and the run's trajectory for what the messages must say.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.records import Chunk, DataEnd
from mcap.stream_reader import StreamReader
from mcap_protobuf.decoder import DecoderFactory

from conftest import SCENARIOS
from hsmc_mj.recorders import make_recorder
from hsmc_mj.recorders.buffer import LoggedRows, SampleBuffer
from hsmc_mj.recorders.files import PendingFile
from hsmc_mj.recorders.mcap_recorder import SIGNALS_TYPE, McapSink, signal_fields, signals_type
from hsmc_mj.scenario.runner import prepare, run_setup

FIG3 = SCENARIOS / "paper_fig3.yaml"


def _decoded(path):
    """(topic, log time, publish time, decoded message) of every message, in file order, by
    mcap's indexed reader with CRCs checked and mcap_protobuf's decoders."""
    with open(path, "rb") as fh:
        reader = make_reader(fh, validate_crcs=True, decoder_factories=[DecoderFactory()])
        return [(c.topic, m.log_time, m.publish_time, d) for _, c, m, d in reader.iter_decoded_messages(log_time_order=False)]


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """A 1.5 s paper_fig3 run recorded as MCAP (by the writer process where there is one)."""
    out = tmp_path_factory.mktemp("mcap")
    setup, resolved = prepare(FIG3, ["timing.duration=1.5"])
    rec = make_recorder(setup, resolved, out, ("mcap",))
    report = run_setup(setup, resolved)
    (path,) = rec.paths
    return path, setup, report.result.trajectory, rec.info


def test_every_record_and_crc_holds_for_mcaps_stream_reader(recorded):
    path = recorded[0]
    chunks, data_end = 0, None
    for record in StreamReader(str(path), emit_chunks=True, validate_crcs=True).records:
        if isinstance(record, Chunk):
            chunks += 1
            assert record.compression == "lz4" and record.uncompressed_crc != 0
        elif isinstance(record, DataEnd):
            data_end = record
    assert chunks >= 1
    assert data_end is not None and data_end.data_section_crc != 0  # readback checks it too
    with open(path, "rb") as fh:
        summary = make_reader(fh, validate_crcs=True).get_summary()
    topics = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
    assert topics == {"/scene": "foxglove.SceneUpdate", "/tf": "foxglove.FrameTransforms",
                      "/events": "foxglove.Log", "/signals": SIGNALS_TYPE}
    assert summary.statistics.message_count == 1 + 2 * 1501 + summary.statistics.channel_message_counts[
        next(i for i, c in summary.channels.items() if c.topic == "/events")]


def test_signals_and_tf_decode_to_the_runs_rows_and_mujocos_poses(recorded):
    path, setup, traj, info = recorded
    messages = _decoded(path)
    signals = [(t, p, m) for topic, t, p, m in messages if topic == "/signals"]
    tfs = [(t, m) for topic, t, _, m in messages if topic == "/tf"]
    assert len(signals) == len(tfs) == traj.length == 1501
    n = len(setup.nominal_plant.names)
    names = signal_fields(info)
    model, data = setup.stepped_plant.model, mujoco.MjData(setup.stepped_plant.model)
    for row in (0, 1, 700, 1500):
        log_time, publish_time, msg = signals[row]
        assert type(msg).DESCRIPTOR.full_name == SIGNALS_TYPE
        assert msg.step == row and log_time == publish_time == round(traj.t[row] * 1e9)
        got = np.array([getattr(msg, name) for name in names[: 2 * n]])
        np.testing.assert_array_equal(got, traj.x[row])
        assert msg.u == traj.u[row] and msg.t == traj.t[row]
        np.testing.assert_array_equal([getattr(msg, f"d{i + 1}") for i in range(n)], traj.d[row])
        # /tf: MuJoCo's forward kinematics at the recorded state, timestamped like the row
        setup.stepped_plant.write_state(data, traj.x[row])
        mujoco.mj_kinematics(model, data)
        tf_time, frames = tfs[row]
        assert tf_time == log_time
        for j, t in enumerate(frames.transforms):
            assert t.parent_frame_id == "world" and t.timestamp.ToNanoseconds() == log_time
            np.testing.assert_allclose([t.translation.x, t.translation.y, t.translation.z], data.xpos[j + 1], atol=1e-12)
            np.testing.assert_allclose([t.rotation.w, t.rotation.x, t.rotation.y, t.rotation.z], data.xquat[j + 1], atol=1e-12)
    # a row's /signals then its /tf, in log-time order; the scene first, the events last
    assert messages[0][0] == "/scene" and messages[-1][0] == "/events"
    rows = [t for topic, t, _, _ in messages if topic in ("/signals", "/tf")]
    assert rows == sorted(rows)


def test_non_finite_and_zero_values_survive_bit_for_bit(tmp_path):
    """proto3 leaves a zero out of the wire and any parser reads it back as 0; NaN,
    infinities and -0.0 are ordinary doubles."""
    setup, resolved = prepare(FIG3, ["timing.duration=0.01"])
    rec = make_recorder(setup, resolved, tmp_path / "unused", ("mcap",))
    rec.discard()
    sim = setup.simulation
    k = 8
    rng = np.random.default_rng(3)
    traj = sim.trajectory
    cols = {name: rng.normal(size=(k,) + getattr(traj, name).shape[1:]) for name in traj.layout.names}
    cols["t"] = np.arange(k) * 0.999
    cols["x"][1, 0], cols["u"][2], cols["d"][3, 1], cols["x"][4, 2], cols["x"][5, 3] = np.nan, np.inf, -np.inf, 0.0, -0.0
    cols["step"] = np.arange(k, dtype=np.int64) * 3
    cols["xpos"], cols["xquat"] = SampleBuffer.of(sim)._poses(cols["x"])
    rows = LoggedRows(SampleBuffer.of(sim).body_names, cols)
    path = tmp_path / "rows.mcap"
    sink = McapSink(path, "test", file=PendingFile(path, "test"))
    sink.open(sim, rec.info)
    sink.append(rows)
    sink.close(rec.info, [(0.5, "INFO", "an event")])
    signals = [m for topic, _, _, m in _decoded(sink.publish()) if topic == "/signals"]
    assert [m.step for m in signals] == cols["step"].tolist()
    for i, m in enumerate(signals):
        got = np.array([m.x1, m.x2, m.x3, m.x4, m.x5, m.x6, m.u, m.d2])
        want = np.array([*cols["x"][i], cols["u"][i], cols["d"][i, 1]])
        assert got.tobytes() == want.tobytes()  # bit for bit: NaN, infinities, -0.0


def test_signal_names_that_protobuf_would_refuse_are_an_error():
    with pytest.raises(ValueError, match="distinct up to case"):
        signals_type(["S1", "s1"])
    with pytest.raises(ValueError, match="identifiers"):
        signals_type(["x 1"])
