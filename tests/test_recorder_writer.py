"""The writer processes (hsmc_mj/recorders/writer.py) and the logged poses.

References: MuJoCo's kinematics, the in-memory trajectory of the run, recordings written in
process (HSMC_MJ_RECORD_IN_PROCESS=1), and the modules a process has imported.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from conftest import SCENARIOS, hsmc_mj_command, recording_rows_written, wait_until
from hsmc_mj.recorders.readback import load
from hsmc_mj.recorders import make_recorder, writer as background
from hsmc_mj.recorders import mcap_recorder
from hsmc_mj.recorders.buffer import SampleBuffer
from hsmc_mj.scenario.runner import prepare, run_setup

FIG3 = SCENARIOS / "paper_fig3.yaml"
ENV = dict(os.environ, CI="1")
needs_fork = pytest.mark.skipif(not hasattr(os, "fork"), reason="no fork on this platform")


def test_poses_are_mujocos_kinematics():
    setup, _ = prepare(FIG3, ["timing.duration=0.3"])
    result = setup.simulation.run()
    rows = SampleBuffer.of(setup.simulation, 1).take(result.trajectory, 0, result.trajectory.length)
    model, data = setup.stepped_plant.model, mujoco.MjData(setup.stepped_plant.model)
    for row in (0, 150, result.trajectory.length - 1):
        setup.stepped_plant.write_state(data, result.trajectory.x[row])
        mujoco.mj_kinematics(model, data)
        np.testing.assert_allclose(rows.column("xpos")[row], data.xpos[1:], atol=1e-14)
        np.testing.assert_allclose(rows.column("xquat")[row], data.xquat[1:], atol=1e-14)


def test_a_recorded_runs_rows_hold_the_loops_body_poses(engine):
    """A recorded run's trajectory has the body poses the compiled loop copied from its
    MjData after ``mj_step1``: MuJoCo's kinematics at each control-step row's state. The rows
    the loop does not write there (the end row; every row of the Python engine, which leaves
    them to the writers) have NaN, and the buffer computes those poses."""
    setup, _ = prepare(FIG3, ["timing.duration=0.3"])
    sim = setup.simulation
    sim.engine = engine
    sim.trajectory = sim.trajectory.with_poses(sim.model.nbody - 1)
    result = sim.run()
    tr = result.trajectory
    assert sim.engine_for_run() == engine and tr.bodies == sim.model.nbody - 1 == 3
    model, data = setup.stepped_plant.model, mujoco.MjData(setup.stepped_plant.model)
    written = engine == "compiled"
    assert np.isnan(tr.poses[-1]).all() and np.isnan(tr.poses[:-1]).all() != written
    for row in range(tr.length - 1) if written else ():
        setup.stepped_plant.write_state(data, tr.x[row])
        mujoco.mj_kinematics(model, data)
        np.testing.assert_allclose(tr.poses[row, :, :3], data.xpos[1:], rtol=0, atol=1e-14)
        np.testing.assert_allclose(tr.poses[row, :, 3:], data.xquat[1:], rtol=0, atol=1e-14)
    rows = SampleBuffer.of(sim, 1).take(tr, 0, tr.length, 0, result.end_time)
    if written:
        np.testing.assert_array_equal(rows.column("xpos")[:-1], tr.poses[:-1, :, :3])
        np.testing.assert_array_equal(rows.column("xquat")[:-1], tr.poses[:-1, :, 3:])
    for row in (0, tr.length // 2, tr.length - 1):
        setup.stepped_plant.write_state(data, tr.x[row])
        mujoco.mj_kinematics(model, data)
        np.testing.assert_allclose(rows.column("xpos")[row], data.xpos[1:], rtol=0, atol=1e-14)
        np.testing.assert_allclose(rows.column("xquat")[row], data.xquat[1:], rtol=0, atol=1e-14)


def test_rows_too_wide_for_memory_leave_the_poses_to_the_writers(tmp_path, monkeypatch):
    """Where the rows with the poses would take more memory than a run may hold, the rows
    stay as they are and the poses are computed from the logged states, as MuJoCo's."""
    from hsmc_mj.scenario import build

    setup, resolved = prepare(FIG3, ["timing.duration=0.5"])
    limit = setup.simulation.trajectory.block.nbytes  # the rows fit; with the poses they would not
    monkeypatch.setattr(build, "trajectory_limit", lambda: limit)
    rec = make_recorder(setup, resolved, tmp_path, ("mcap",))
    assert setup.simulation.trajectory.bodies == 0
    report = run_setup(setup, resolved)
    r = load(rec.paths[0])
    tr = report.result.trajectory
    model, data = setup.stepped_plant.model, mujoco.MjData(setup.stepped_plant.model)
    for row in (0, 250, tr.length - 1):
        setup.stepped_plant.write_state(data, tr.x[row])
        mujoco.mj_kinematics(model, data)
        np.testing.assert_allclose(r.body_pos[row], data.xpos[1:], rtol=0, atol=1e-14)
        np.testing.assert_allclose(r.body_quat[row], data.xquat[1:], rtol=0, atol=1e-14)


def _recorded_run_code(out: Path, kinds: tuple[str, ...]) -> str:
    """Python source that runs the paper's scenario for 0.5 s recorded to ``out`` (``rec``)."""
    return (
        "from pathlib import Path\n"
        "from hsmc_mj.scenario.runner import prepare, run_setup\n"
        "from hsmc_mj.recorders import make_recorder\n"
        f"setup, resolved = prepare(Path({str(FIG3)!r}), ['timing.duration=0.5'])\n"
        f"rec = make_recorder(setup, resolved, Path({str(out)!r}), {kinds!r})\n"
        "run_setup(setup, resolved)\n"
    )


@needs_fork
def test_the_recording_process_never_imports_rerun_mcap_nor_protobuf(tmp_path):
    """What the user waits for: the writer processes import the writing libraries; the run's
    own process does not (their import is as long as the paper's run)."""
    code = (
        "import sys\n"
        + _recorded_run_code(tmp_path, ("rrd", "mcap")) +
        "print(sorted(p.suffix for p in rec.paths))\n"
        "print(sorted(m for m in ('rerun', 'mcap', 'mcap_protobuf', 'google.protobuf', 'foxglove_schemas_protobuf') if m in sys.modules))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], env=dict(ENV, HSMC_MJ_RECORD_IN_PROCESS="0"),
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines() == ["['.mcap', '.rrd']", "[]"], done.stdout
    assert {p.suffix: load(p).step.size for p in tmp_path.iterdir()} == {".rrd": 501, ".mcap": 501}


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


def test_a_writer_process_writes_without_pandas(tmp_path):
    """pyarrow imports pandas the first time it converts a Python list (~0.2 s of the .rrd
    writer's CPU, bench/RESULTS.md); a writer process makes pandas unimportable
    (``without_pandas``). Rerun then still builds the blueprint and writes every row: in its
    strict mode (a conversion that fails raises instead of warning) and with warnings as
    errors, and the .rrd loads back with the run's rows. Where pandas is imported already
    (the Python API's process), nothing changes."""
    code = (
        "import sys, warnings\n"
        "from hsmc_mj.recorders.writer_child import without_pandas\n"
        "print(without_pandas())\n"
        "warnings.simplefilter('error')\n"
        "import rerun as rr\n"
        "rr.set_strict_mode(True)\n"
        "from hsmc_mj.recorders.rerun_blueprint import warm\n"
        "warm()\n"
        + _recorded_run_code(tmp_path, ("rrd",)) +
        "print([p.suffix for p in rec.paths], 'pandas' in sys.modules)\n"
        "try:\n"
        "    import pandas\n"
        "except ModuleNotFoundError as exc:\n"
        "    print('refused', exc.name)\n"
    )
    done = subprocess.run([sys.executable, "-c", code], env=dict(ENV, HSMC_MJ_RECORD_IN_PROCESS="1"),
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines() == ["True", "['.rrd'] False", "refused pandas"], done.stdout
    (rrd,) = tmp_path.iterdir()
    assert load(rrd).step.size == 501
    inherited = subprocess.run(
        [sys.executable, "-c", "import pandas\nfrom hsmc_mj.recorders.writer_child import without_pandas\n"
                               "print(without_pandas())\nimport pandas.api\n"],
        capture_output=True, text=True, timeout=120)
    assert inherited.returncode == 0 and inherited.stdout == "False\n", inherited.stderr
