"""The recorders' fast paths: the writer process, the batch /tf encoder, the compiled helpers.

References: the protobuf library's own serialization and parsing of foxglove.FrameTransforms,
the recorders' plain Python paths, MuJoCo's kinematics, the in-memory trajectory of the run,
and recordings written in process (HSMC_MJ_RECORD_IN_PROCESS=1).
"""

from __future__ import annotations

import os
import signal
import struct
import subprocess
import time
from pathlib import Path

import mujoco
import numpy as np
import pytest
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms

from conftest import SCENARIOS, compiled_unavailable, hsmc_mj_command, recording_rows_written, wait_until
from hsmc_mj.loop import kernel
from hsmc_mj.recorders.readback import load
from hsmc_mj.recorders import background, compiled, make_recorder
from hsmc_mj.recorders import mcap_recorder
from hsmc_mj.recorders.buffer import SampleBuffer
from hsmc_mj.recorders.mcap_rows import RowRecords, SignalsMessage
from hsmc_mj.recorders.tf_batch import FrameTransformsBatch
from hsmc_mj.scenario.runner import prepare, run_setup

FIG3 = SCENARIOS / "paper_fig3.yaml"
ENV = dict(os.environ, CI="1")
needs_fork = pytest.mark.skipif(not hasattr(os, "fork"), reason="no fork on this platform")


def _reference_tf(names, ns, pos, quat) -> FrameTransforms:
    msg = FrameTransforms()
    for j, name in enumerate(names):
        tf = msg.transforms.add(parent_frame_id="world", child_frame_id=name)
        tf.timestamp.FromNanoseconds(int(ns))
        tf.translation.x, tf.translation.y, tf.translation.z = pos[j]
        tf.rotation.w, tf.rotation.x, tf.rotation.y, tf.rotation.z = quat[j]
    return msg


def _tf_messages(names, ns, pos, quat) -> list[bytes]:
    """The /tf message of each row, taken out of the Message records that the batch builds."""
    k = len(ns)
    rows = RowRecords(SignalsMessage(["x1"]), FrameTransformsBatch("world", names), 1, 2)
    messages = []
    for raw, channels, times, offsets in rows.runs(np.arange(k), ns, np.zeros((k, 2)), pos, quat):
        buf = raw.tobytes()
        for channel, at, when in zip(channels.tolist(), offsets.tolist(), times.tolist()):
            opcode, length, ch, _, log_time = struct.unpack_from("<BQHIQ", buf, at)
            assert (opcode, ch, log_time) == (0x05, channel, when)
            if channel == 2:
                messages.append(buf[at + 31 : at + 9 + length])
    return messages


def test_frame_transforms_batch_parses_to_the_library_message():
    rng = np.random.default_rng(7)
    names = ["cart", "pole_1", "pole_2"]
    # timestamps in every varint size class: 0, whole seconds, 1 ns, 1 ms steps, > 127 s, > 16383 s
    ns = np.array([0, 1_000_000, 999_999_999, 1, 127, 128, 16_384, 2_097_152, 268_435_456,
                   1_000_000_000, 5_000_000_000, 130_000_000_007, 20_000_000_000_000] + list(range(0, 3_000_000_000, 7_000_001)),
                  dtype=np.int64)
    k = ns.size
    pos = rng.normal(size=(k, 3, 3))
    pos[:, :, 1] = 0.0  # planar: a zero that the library leaves off the wire
    pos[4, 0, 0] = -0.0
    quat = rng.normal(size=(k, 3, 4))
    quat[5] = np.nan
    quat[6, 1] = np.inf
    messages = _tf_messages(names, ns, pos, quat)
    assert len(messages) == k
    for i, wire in enumerate(messages):
        got = FrameTransforms.FromString(wire)
        ref = _reference_tf(names, ns[i], pos[i], quat[i])
        if i in (5, 6):  # NaN != NaN: compare the doubles bit for bit instead
            for a, b in zip(got.transforms, ref.transforms):
                for field in ("x", "y", "z", "w"):
                    assert np.float64(getattr(a.rotation, field)).tobytes() == np.float64(getattr(b.rotation, field)).tobytes()
            continue
        assert got == ref, i
        # every byte but the explicit zeros is the library's own serialization
        if not np.any(pos[i] == 0) and not np.any(quat[i] == 0):
            assert wire == ref.SerializeToString()


def test_frame_transforms_batch_is_the_library_bytes_without_zeros():
    names = ["a", "b"]
    ns = np.array([3_000_000_000 + 1_234_567, 7], dtype=np.int64)
    pos = np.array([[[1.5, -2.0, 3.25], [4.0, 5.0, 6.0]]] * 2)
    quat = np.array([[[0.5, 0.5, -0.5, 0.5], [1.0, 2.0, 3.0, 4.0]]] * 2)
    for wire, t in zip(_tf_messages(names, ns, pos, quat), ns):
        assert wire == _reference_tf(names, t, pos[0], quat[0]).SerializeToString()


def test_compiled_poses_are_mujocos_kinematics(monkeypatch):
    if (why := compiled_unavailable()) is not None:
        pytest.skip(f"the compiled engine is not available: {why}")
    setup, _ = prepare(FIG3, ["timing.duration=0.3"])
    result = setup.simulation.run()
    kernel._load()
    assert compiled.prepare() and compiled.ready()
    fast = SampleBuffer(setup.simulation, 1).take(result.trajectory, 0, result.trajectory.length)
    monkeypatch.setattr(compiled, "ready", lambda: False)
    slow = SampleBuffer(setup.simulation, 1).take(result.trajectory, 0, result.trajectory.length)
    np.testing.assert_array_equal(fast.column("xpos"), slow.column("xpos"))
    np.testing.assert_array_equal(fast.column("xquat"), slow.column("xquat"))
    # and the Python path is MuJoCo's own forward kinematics at the recorded state
    model, data = setup.stepped_plant.model, mujoco.MjData(setup.stepped_plant.model)
    for row in (0, 150, result.trajectory.length - 1):
        setup.stepped_plant.write_state(data, result.trajectory.x[row])
        mujoco.mj_kinematics(model, data)
        np.testing.assert_allclose(slow.column("xpos")[row], data.xpos[1:], atol=1e-14)


def test_the_loop_publishes_its_progress(engine):
    setup, _ = prepare(FIG3, ["timing.duration=0.5"])
    setup.simulation.engine = engine
    result = setup.simulation.run()
    assert setup.simulation.engine_for_run() == engine
    # the control steps' rows are published as they come; the end row comes with the outcome
    assert result.trajectory.length == 501 and int(setup.simulation.trajectory.progress[0]) == 500


def _record(tmp: Path, overrides: list[str], engine: str, in_process: bool, monkeypatch):
    monkeypatch.setenv("HSMC_MJ_RECORD_IN_PROCESS", "1" if in_process else "0")
    setup, resolved = prepare(FIG3, overrides)
    setup.simulation.engine = engine
    rec = make_recorder(setup, resolved, tmp, ("rrd", "mcap"))
    report = run_setup(setup, resolved)
    return report, {p.suffix: load(p) for p in rec.paths}


@needs_fork
def test_the_writer_process_records_what_the_run_computed(tmp_path, engine, monkeypatch):
    """Rows read from shared memory while the loop writes them, by the writer process, are the
    run's rows; and the files hold what a recording written in this process holds."""
    overrides = ["timing.duration=3"]
    report, streamed = _record(tmp_path / "writer", overrides, engine, False, monkeypatch)
    _, here = _record(tmp_path / "here", overrides, engine, True, monkeypatch)
    tr = report.result.trajectory
    for suffix in (".rrd", ".mcap"):
        a, b = streamed[suffix], here[suffix]
        np.testing.assert_array_equal(a.step, np.arange(tr.length))
        for name in ("t", "x", "u", "parts", "layers", "surfaces", "d"):
            np.testing.assert_array_equal(getattr(a, name), getattr(tr, name) if name != "t" else b.t)
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
        np.testing.assert_array_equal(a.body_pos, b.body_pos)
        np.testing.assert_array_equal(a.body_quat, b.body_quat)
        assert a.events == b.events
        assert a.meta["status"] == "completed" and a.meta["metrics"] == b.meta["metrics"]


@needs_fork
def test_a_killed_run_leaves_no_file_behind(tmp_path):
    """The writer process notices that its run died (no outcome will come) and removes its
    temporary files: no half-written recording is ever published."""
    proc = subprocess.Popen([*hsmc_mj_command(), "run", str(FIG3), "--set", "timing.duration=120", "--out", str(tmp_path)],
                            env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        wait_until(lambda: recording_rows_written(tmp_path), "the first rows in the recording", proc=proc)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        proc.kill()
    wait_until(lambda: not list(tmp_path.iterdir()), "the writer process to remove its files", timeout=60)


def test_background_writing_can_be_turned_off(monkeypatch):
    monkeypatch.setenv("HSMC_MJ_RECORD_IN_PROCESS", "1")
    assert not background.available()
    monkeypatch.setenv("HSMC_MJ_RECORD_IN_PROCESS", "0")
    assert background.available() == hasattr(os, "fork")


@pytest.mark.parametrize("writer", ["0", "1"])
def test_a_failing_write_is_a_clear_error_and_leaves_no_file(tmp_path, writer, engine, monkeypatch):
    """A write that fails part way (here: a full disk once the second half of the run is being
    written) is one clear error naming --out, and no recording, complete or not, is left
    behind. The disk fills at a row, not at an append: how the rows are batched (one append
    or many, by how far the writer process keeps up) does not decide whether it fails."""
    from hsmc_mj.errors import ScenarioError

    monkeypatch.setenv("HSMC_MJ_RECORD_IN_PROCESS", writer)
    original = mcap_recorder.McapSink.append

    def failing(self, rows):
        if rows.length and rows.column("step")[-1] >= 1500:
            raise OSError(28, "No space left on device")
        original(self, rows)

    monkeypatch.setattr(mcap_recorder.McapSink, "append", failing)
    setup, resolved = prepare(FIG3, ["timing.duration=3"])
    make_recorder(setup, resolved, tmp_path, ("rrd", "mcap"))
    with pytest.raises(ScenarioError) as err:
        run_setup(setup, resolved)
    assert err.value.key == "--out" and "No space left on device" in str(err.value)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("writer", ["0", "1"])
def test_a_failing_write_in_a_window_run_leaves_no_file(tmp_path, writer, monkeypatch):
    from hsmc_mj.errors import ScenarioError

    monkeypatch.setenv("HSMC_MJ_RECORD_IN_PROCESS", writer)

    def failing(self, rows):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(mcap_recorder.McapSink, "append", failing)
    setup, resolved = prepare(FIG3, ["timing.duration=3", "timing.keep_rows=500"])
    make_recorder(setup, resolved, tmp_path, ("rrd", "mcap"))
    with pytest.raises(ScenarioError) as err:
        run_setup(setup, resolved)
    assert err.value.key == "--out" and "No space left on device" in str(err.value)
    assert list(tmp_path.iterdir()) == []
