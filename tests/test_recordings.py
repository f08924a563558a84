"""Recordings: .rrd and .mcap files round-trip the run, carry its metadata, survive stops.

References are independent of the recorders: the in-memory trajectory of the same run, MuJoCo's
own kinematics recomputed from the recorded states, a fresh run of the same (deterministic)
scenario, the model's geoms, and the file formats' own tools (``rerun rrd verify``, the MCAP
summary).

Rerun's CLI sends usage analytics unless told not to; it turns them off whenever ``CI`` is set
(its documented opt-out besides ``rerun analytics disable``), so every subprocess here gets CI=1.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import mujoco
import numpy as np
import pytest
from google.protobuf.descriptor_pb2 import FileDescriptorSet
from mcap.reader import make_reader
from mcap.writer import Writer
from mcap_protobuf.decoder import DecoderFactory

from conftest import SCENARIOS, hsmc_mj_command, recording_rows_written, wait_until
from hsmc_mj.recorders.readback import blueprint_views, load, read_meta
from hsmc_mj.recorders import make_recorder, parse_kinds
from hsmc_mj.recorders.geometry import model_geoms
from hsmc_mj.recorders.meta import jsonable
from hsmc_mj import versions
from hsmc_mj.scenario.runner import prepare, run_setup

FIG3 = SCENARIOS / "paper_fig3.yaml"
SHORT = ["timing.duration=2"]
ENV = dict(os.environ, CI="1", COLUMNS="200", NO_COLOR="1")
ENV.pop("DISPLAY", None)
ENV.pop("WAYLAND_DISPLAY", None)


def cli(*args, cwd=None, timeout=120) -> subprocess.CompletedProcess:
    return subprocess.run([*hsmc_mj_command(), *map(str, args)], env=ENV, cwd=cwd, capture_output=True,
                          text=True, timeout=timeout)


def recorded(out: Path, suffix: str) -> list[Path]:
    return sorted(p for p in out.iterdir() if p.suffix == suffix and not p.name.startswith("."))


def run_in_process(path: Path, overrides: list[str], out: Path | None = None, log_every: int = 1):
    setup, resolved = prepare(path, overrides)
    rec = make_recorder(setup, resolved, out, parse_kinds("rrd,mcap"), log_every) if out is not None else None
    return run_setup(setup, resolved), rec, resolved


@pytest.fixture(scope="module")
def fig3_run(tmp_path_factory):
    """A 2 s paper_fig3 run recorded in both formats, with its in-memory report."""
    out = tmp_path_factory.mktemp("fig3")
    report, rec, resolved = run_in_process(FIG3, SHORT, out)
    return report, rec, resolved


@pytest.mark.parametrize("fmt", ["rrd", "mcap"])
def test_every_signal_round_trips_to_the_in_memory_trajectory(fig3_run, fmt):
    report, rec, _ = fig3_run
    tr = report.result.trajectory
    r = load(next(p for p in rec.paths if p.suffix == f".{fmt}"))
    assert r.step.size == tr.length > 1000
    np.testing.assert_array_equal(r.step, np.arange(tr.length))
    # Rerun keeps sim_time as integer nanoseconds, the nearest ones (Rerun's own conversion of
    # seconds truncates: 433 of 3001 rows a nanosecond early); MCAP's /signals keeps the double
    if fmt == "rrd":
        np.testing.assert_array_equal(np.rint(r.t * 1e9), np.rint(tr.t * 1e9))
    np.testing.assert_allclose(r.t, tr.t, rtol=0, atol=0.5e-9 if fmt == "rrd" else 0)
    for name in ("x", "u", "parts", "layers", "d"):
        np.testing.assert_array_equal(getattr(r, name), getattr(tr, name), err_msg=name)
    np.testing.assert_array_equal(r.surfaces, tr.surfaces)


@pytest.mark.parametrize("fmt", ["rrd", "mcap"])
def test_body_poses_are_mujocos_kinematics_of_the_recorded_state(fig3_run, fmt):
    report, rec, _ = fig3_run
    r = load(next(p for p in rec.paths if p.suffix == f".{fmt}"))
    plant = report.setup.stepped_plant
    model = plant.model
    data = mujoco.MjData(model)
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) for b in range(1, model.nbody)]
    assert r.body_names == names
    tol = 2e-6 if fmt == "rrd" else 1e-12  # Rerun stores transforms as float32
    for row in range(0, r.step.size, 97):
        plant.write_state(data, report.result.trajectory.x[row])
        mujoco.mj_kinematics(model, data)
        np.testing.assert_allclose(r.body_pos[row], data.xpos[1:], rtol=0, atol=tol)
        np.testing.assert_allclose(r.body_quat[row], data.xquat[1:], rtol=0, atol=tol)
    # the poses move: the rods swing and the cart travels
    assert np.ptp(r.body_pos[:, :, 0], axis=0).min() > 0.05


def test_metadata_and_embedded_scenario_parse_back(fig3_run):
    report, rec, resolved = fig3_run
    for path in rec.paths:
        r = load(path)
        assert r.resolved() == jsonable(resolved)
        assert read_meta(path) == r.meta
        m = r.meta
        assert (m["scenario"], m["seed"], m["versions"]) == ("paper_fig3", report.setup.scenario.seed, versions())
        assert m["status"] == report.result.status and m["passed"] == report.passed
        assert m["metrics"] == jsonable(report.metrics)
        assert m["end_time"] == report.result.end_time
        assert m["layer_names"] == list(report.setup.simulation.controller.layer_names)
        assert path.name.startswith(f"paper_fig3-{rec.run_id}.")
        # settling events at the times the metrics give
        settled = {text.split()[0]: t for t, _, text in r.events if "settled" in text}
        for k, v in settled.items():
            assert v == pytest.approx(report.metrics[f"settle_time.{k}"])


def test_a_recorded_run_is_judged_once_and_the_files_seal_the_report_it_returns(tmp_path, monkeypatch):
    """The metrics and expectations are computed once per run: the recorders seal the report
    the run returns (the same objects), not a second judgement of their own."""
    import hsmc_mj.analysis.expectations as expectations
    import hsmc_mj.analysis.metrics as metrics
    import hsmc_mj.scenario.runner as runner

    calls = []
    for module in (runner, metrics):  # wherever the recorders or the runner could reach it
        real = metrics.compute_metrics
        monkeypatch.setattr(module, "compute_metrics", lambda *a, _real=real, **k: calls.append("m") or _real(*a, **k))
    real_evaluate = expectations.evaluate
    for module in (runner, expectations):
        monkeypatch.setattr(module, "evaluate", lambda *a, **k: calls.append("e") or real_evaluate(*a, **k))
    report, rec, _ = run_in_process(FIG3, ["timing.duration=0.5"], tmp_path)
    assert calls == ["m", "e"]
    assert rec.info.metrics is report.metrics and rec.info.expectations is report.expectations
    for path in rec.paths:  # and what the files hold is that report
        meta = load(path).meta
        assert meta["metrics"] == jsonable(report.metrics) and meta["passed"] == report.passed


def test_a_run_without_actuator_chain_or_sensors_loads_without_u_cmd_and_y(fig3_run):
    _, rec, _ = fig3_run
    for path in rec.paths:
        r = load(path)
        assert r.u_cmd is None and r.y is None, path


def test_the_commanded_force_and_the_measured_state_are_in_the_csv_both_recordings_and_the_plot(tmp_path):
    from hsmc_mj.analysis.figures import run_figure

    out, csv = tmp_path / "rec", tmp_path / "trajectory.csv"
    proc = cli("run", SCENARIOS / "realism" / "saturation_100N.yaml", "--set", "timing.duration=0.3",
               "--set", "sensors={noise: {angle: 1.0e-3, rate: 1.0e-2, position: 1.0e-3}}",
               "--record", "rrd,mcap", "--out", out, "--trajectory", csv, "-q")
    assert proc.returncode in (0, 1), proc.stderr
    header = csv.read_text().splitlines()[0].split(",")
    xs, ys = [f"x{k}" for k in range(1, 7)], [f"y{k}" for k in range(1, 7)]
    assert header == ["t", *xs, "u", "u_cmd", *ys]
    table = np.loadtxt(csv, delimiter=",", skiprows=1)
    t, x, u, u_cmd, y = table[:, 0], table[:, 1:7], table[:, 7], table[:, 8], table[:, 9:]
    assert t.size == 301 and t[-1] == 0.3  # 300 control steps and the end row
    # the chain saturates at 100 N: the controller commands far more at the start
    assert np.max(np.abs(u)) <= 100 < np.max(np.abs(u_cmd))
    np.testing.assert_array_equal(u, np.clip(u_cmd, -100, 100))
    # the sensors: y is near x but not x; the end row was not measured
    assert 0 < np.max(np.abs(y[:-1, 0] - x[:-1, 0])) < 0.01 and np.all(np.isnan(y[-1]))
    assert u[-1] == u[-2] and u_cmd[-1] == u_cmd[-2]  # the forces held at the end
    for path in recorded(out, ".rrd") + recorded(out, ".mcap"):
        r = load(path)
        np.testing.assert_allclose(r.t, t, rtol=0, atol=1e-9)
        np.testing.assert_array_equal(r.u, u, err_msg=str(path))
        np.testing.assert_array_equal(r.u_cmd, u_cmd, err_msg=str(path))
        np.testing.assert_array_equal(r.y, y, err_msg=str(path))
        # `hsmc-mj plot`: the force panel shows the commanded beside the applied force
        fig = run_figure(r)
        axis = {ax.get_ylabel().split("\n")[0]: ax for ax in fig.axes}
        lines = {ln.get_label(): ln for ln in axis["force"].lines}
        np.testing.assert_array_equal(lines["u_cmd (commanded)"].get_ydata(), u_cmd)
        np.testing.assert_array_equal(lines["u (applied)"].get_ydata(), u)
        measured = [ln for ln in axis["angles"].lines if ln.get_label() == "y1 (measured)"]
        np.testing.assert_array_equal(measured[0].get_ydata(), y[:, 0])
    (rrd,) = recorded(out, ".rrd")
    verified = subprocess.run([sys.executable, "-m", "rerun_cli", "rrd", "verify", str(rrd)], env=ENV,
                              capture_output=True, text=True, timeout=120)
    assert verified.returncode == 0, verified.stderr
    views = {(cls, origin) for cls, origin, _ in blueprint_views(rrd)}
    # the measured state y in panels of one unit each, its positions' and its rates' (the layout's own
    # checks: tests/test_blueprint_layout.py)
    assert {("TimeSeries", "signals/measured/positions"), ("TimeSeries", "signals/measured/rates"),
            ("TimeSeries", "signals/control")} <= views
    done = cli("plot", rrd, "--out", tmp_path)
    assert done.returncode == 0 and (tmp_path / f"{rrd.stem}.png").stat().st_size > 0, done.stderr


def logged_rows(rows: int, every: int) -> np.ndarray:
    """The rows a recording logs of a run with ``rows`` rows (its end row last): every
    ``every``-th, and the end row whatever ``every``."""
    return np.array(sorted(set(range(0, rows, every)) | {rows - 1}))


def test_log_every_keeps_every_nth_row_and_the_end_row(tmp_path):
    report, rec, _ = run_in_process(FIG3, ["timing.duration=0.5"], tmp_path, log_every=7)
    tr = report.result.trajectory
    assert tr.closed and tr.length == 501 and 500 % 7 != 0
    for path in rec.paths:
        r = load(path)
        rows = logged_rows(tr.length, 7)
        np.testing.assert_array_equal(r.step, rows)
        np.testing.assert_array_equal(r.x, tr.x[rows])
        np.testing.assert_array_equal(r.u, tr.u[rows])
        # the last row is the state at t = duration: max |x| of the recording covers the final state
        assert r.t[-1] == pytest.approx(0.5, abs=1e-9) and np.array_equal(r.x[-1], report.result.final_state)
        assert np.all(np.nanmax(np.abs(r.x), axis=0) >= np.abs(report.result.final_state))


def test_the_scenario_sets_the_logging_rate_and_the_cli_overrides_it(tmp_path):
    for extra, every in ((["--set", "recording.log_every=5"], 5), (["--set", "recording.log_every=5", "--log-every", "3"], 3)):
        out = tmp_path / str(every)
        proc = cli("run", FIG3, "--set", "timing.duration=0.2", *extra, "--record", "rrd", "--out", out, "-q")
        assert proc.returncode in (0, 1), proc.stderr
        (path,) = recorded(out, ".rrd")
        np.testing.assert_array_equal(load(path).step, logged_rows(201, every))  # 200 control steps, the end row


def test_rrd_passes_rerun_verify_and_embeds_the_blueprint(fig3_run):
    _, rec, _ = fig3_run
    rrd = next(p for p in rec.paths if p.suffix == ".rrd")
    done = subprocess.run([sys.executable, "-m", "rerun_cli", "rrd", "verify", str(rrd)], env=ENV,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    views = blueprint_views(rrd)
    origins = {(cls, origin) for cls, origin, _ in views}
    assert ("3D", "world") in origins
    for origin in ("signals/state/positions", "signals/control", "signals/surfaces/layers",
                   "signals/surfaces/subsystems", "signals/disturbances/d"):
        assert ("TimeSeries", origin) in origins


def test_rrd_draws_every_geom_of_the_model(fig3_run):
    from rerun.chunk import RrdReader

    report, rec, _ = fig3_run
    rrd = next(p for p in rec.paths if p.suffix == ".rrd")
    model = report.setup.stepped_plant.model
    static = {c.entity_path: c.to_record_batch() for c in RrdReader(rrd).stream().to_chunks()
              if c.is_static and "/geoms/" in c.entity_path and "Transform3D:translation" in c.to_record_batch().schema.names}
    expected = {}
    for g in range(model.ngeom):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g)
        body = model.geom_bodyid[g]
        base = "/world" if body == 0 else f"/world/{mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body)}"
        expected[f"{base}/geoms/{name}"] = model.geom_pos[g]
    assert set(static) == set(expected)
    for path, pos in expected.items():
        got = np.asarray(static[path].column("Transform3D:translation").flatten().flatten(), dtype=float)
        np.testing.assert_allclose(got, pos, atol=1e-7)


def test_an_mcap_with_the_earlier_json_signals_still_loads(fig3_run, tmp_path):
    """Recordings made before /signals became protobuf hold JSON objects (unprefixed layer
    names, null for a non-finite value): the same file rewritten so loads the same arrays."""
    _, rec, _ = fig3_run
    path = next(p for p in rec.paths if p.suffix == ".mcap")
    legacy = tmp_path / "legacy.mcap"
    current = load(path)
    with open(path, "rb") as fh, open(legacy, "wb") as out:
        reader = make_reader(fh)
        summary = reader.get_summary()
        w = Writer(out)
        w.start()
        schemas = {sid: w.register_schema(s.name, s.encoding, s.data) for sid, s in summary.schemas.items()}
        json_schema = w.register_schema("hsmc_mj.Signals", "jsonschema", b'{"type": "object"}')
        channels = {}
        for cid, c in summary.channels.items():
            if c.topic == "/signals":
                channels[cid] = w.register_channel(c.topic, "json", json_schema)
            else:
                channels[cid] = w.register_channel(c.topic, c.message_encoding, schemas[c.schema_id])
        decoders = DecoderFactory()
        for schema, c, m in reader.iter_messages():
            data = m.data
            if c.topic == "/signals":
                msg = decoders.decoder_for(c.message_encoding, schema)(m.data)
                row = {f.name.removeprefix("layer_"): getattr(msg, f.name) for f in msg.DESCRIPTOR.fields}
                row = {k: (v if isinstance(v, int) or np.isfinite(v) else None) for k, v in row.items()}
                data = json.dumps({"step": msg.step, "t": msg.t, **row}).encode()
            w.add_message(channels[c.id], m.log_time, data, m.publish_time)
        for record in reader.iter_metadata():
            w.add_metadata(record.name, dict(record.metadata))
        w.finish()
    old = load(legacy)
    for name in ("step", "t", "x", "u", "parts", "layers", "surfaces", "d", "body_pos", "body_quat"):
        np.testing.assert_array_equal(getattr(old, name), getattr(current, name), err_msg=name)
    assert old.meta == current.meta and old.events == current.events


def test_mcap_summary_counts_and_foxglove_schemas(fig3_run):
    report, rec, _ = fig3_run
    path = next(p for p in rec.paths if p.suffix == ".mcap")
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        counted: dict[int, int] = {}
        for _, channel, _ in reader.iter_messages():
            counted[channel.id] = counted.get(channel.id, 0) + 1
    stats = summary.statistics
    assert stats.message_count == sum(counted.values())
    assert dict(stats.channel_message_counts) == counted
    topics = {ch.topic: ch for ch in summary.channels.values()}
    schema = {t: summary.schemas[ch.schema_id] for t, ch in topics.items()}
    assert {t: schema[t].name for t in ("/tf", "/scene", "/events")} == {
        "/tf": "foxglove.FrameTransforms", "/scene": "foxglove.SceneUpdate", "/events": "foxglove.Log"}
    assert (topics["/signals"].message_encoding, schema["/signals"].encoding, schema["/signals"].name) == (
        "protobuf", "protobuf", "hsmc_mj.Signals")
    (file,) = FileDescriptorSet.FromString(schema["/signals"].data).file
    props = [f.name for f in file.message_type[0].field]
    assert props[:2] == ["step", "t"]
    assert {"x1", "x6", "u", "u_compensator", "layer_S1", "layer_S3", "s1", "d3"} <= set(props)
    rows = report.result.trajectory.length
    for t in ("/signals", "/tf"):
        assert counted[topics[t].id] == rows
    assert counted[topics["/scene"].id] == 1
    assert summary.chunk_indexes and {c.compression for c in summary.chunk_indexes} == {"lz4"}
    # chunked: a chunk closes once it holds CHUNK_SIZE bytes (a row's messages are < 2 kB)
    from hsmc_mj.recorders.mcap_recorder import CHUNK_SIZE

    sizes = [c.uncompressed_size for c in summary.chunk_indexes]
    assert all(CHUNK_SIZE <= size < CHUNK_SIZE + 2048 for size in sizes[:-1]) and 0 < sizes[-1] < CHUNK_SIZE + 2048
    # Rerun, which replays MCAP too, finds no structural or timeline issue
    check = subprocess.run([sys.executable, "-m", "rerun_cli", "mcap", "check", str(path)], env=ENV,
                           capture_output=True, text=True, timeout=120)
    assert check.returncode == 0, check.stdout + check.stderr
    for topic in topics:
        (line,) = [ln for ln in check.stdout.splitlines() if f" {topic} " in ln]
        assert line.startswith("ok"), line
    # the scene holds one primitive per drawable geom (a capsule is a cylinder and two spheres)
    from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate

    with open(path, "rb") as fh:
        msg = next(m for _, ch, m in make_reader(fh).iter_messages(topics=["/scene"]))
    scene = SceneUpdate.FromString(msg.data)
    geoms = model_geoms(report.setup.stepped_plant.model)
    assert sum(len(e.cylinders) for e in scene.entities) == sum(g.kind in ("capsule", "cylinder") for g in geoms)
    assert sum(len(e.cubes) for e in scene.entities) == sum(g.kind in ("box", "plane") for g in geoms)


def test_a_diverged_run_leaves_readable_recordings_up_to_the_stop(tmp_path):
    scenario = SCENARIOS / "paper_single_layer_large.yaml"
    done = cli("run", scenario, "--out", tmp_path)
    assert done.returncode in (0, 1), done.stderr
    reference = run_in_process(scenario, [])[0].result  # a fresh run of the same deterministic scenario
    assert reference.status == "diverged"
    for suffix in (".rrd", ".mcap"):
        (path,) = recorded(tmp_path, suffix)
        r = load(path)
        assert r.meta["status"] == "diverged" and r.meta["end_time"] == pytest.approx(reference.end_time)
        np.testing.assert_array_equal(r.x, reference.trajectory.x)
        assert any(level == "ERROR" and "diverged" in text for _, level, text in r.events)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_sigint_part_way_leaves_readable_recordings(tmp_path):
    # far longer than the test: the writer processes (niced, writer.WRITER_NICENESS) may be starved behind other work
    # and write its first rows late, but never after a loop of 600 000 steps has ended
    proc = subprocess.Popen([*hsmc_mj_command(), "run", str(FIG3), "--set", "timing.duration=600", "--out", str(tmp_path)],
                            env=dict(ENV, HSMC_MJ_ENGINE="python"), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        wait_until(lambda: recording_rows_written(tmp_path), "the first rows in the recording", proc=proc)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 130, err
    files = {s: recorded(tmp_path, s) for s in (".rrd", ".mcap")}
    assert all(len(v) == 1 for v in files.values()), files
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary file left
    rrd, mcap = load(files[".rrd"][0]), load(files[".mcap"][0])
    assert rrd.meta["status"] == "interrupted" == mcap.meta["status"]
    k = rrd.step.size
    assert 100 < k < 600_000 and mcap.step.size == k
    np.testing.assert_array_equal(rrd.step, np.arange(k))
    # everything up to the stop: the same rows as a fresh run that ends there (the last row is
    # the state at the stop, as the end row of that run is its state at t = duration)
    assert mcap.t[-1] == mcap.meta["end_time"] == pytest.approx((k - 1) * 1e-3)
    reference = run_in_process(FIG3, [f"timing.duration={(k - 1) * 1e-3}"])[0].result.trajectory
    assert reference.length == k
    np.testing.assert_array_equal(rrd.x, reference.x)
    np.testing.assert_array_equal(mcap.u[:-1], reference.u[:-1])  # the last: computed, or held at the stop


def test_an_unwritable_out_is_an_error_before_the_run(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    done = cli("run", FIG3, "--out", blocker / "recordings")
    assert done.returncode == 2
    assert "--out" in done.stderr and "cannot write recordings" in done.stderr
    assert "PASSED" not in done.stdout and "FAILED" not in done.stdout  # nothing ran


def test_bad_record_and_log_every_are_usage_errors(tmp_path):
    assert cli("run", FIG3, "--record", "csv", "--out", tmp_path).returncode == 2
    assert cli("run", FIG3, "--log-every", "0", "--out", tmp_path).returncode == 2
    done = cli("run", FIG3, "--set", "timing.duration=0.1", "--record", "none", "--out", tmp_path)
    assert done.returncode in (0, 1) and not list(tmp_path.iterdir())


def test_two_runs_at_once_write_distinct_files(tmp_path):
    cmd = [*hsmc_mj_command(), "run", str(FIG3), "--set", "timing.duration=1", "--out", str(tmp_path), "-q"]
    procs = [subprocess.Popen(cmd, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE) for _ in range(2)]
    for p in procs:
        p.communicate(timeout=120)
        assert p.returncode in (0, 1)
    for suffix in (".rrd", ".mcap"):
        files = recorded(tmp_path, suffix)
        assert len(files) == 2
        ids = {read_meta(f)["run_id"] for f in files}
        assert len(ids) == 2 and all(f.name == f"paper_fig3-{read_meta(f)['run_id']}{suffix}" for f in files)


def test_runs_lists_scenario_date_duration_and_verdict(fig3_run):
    report, rec, _ = fig3_run
    done = cli("runs", rec.paths[0].parent)
    assert done.returncode == 0, done.stderr
    lines = [ln for ln in done.stdout.splitlines() if rec.run_id in ln]
    assert len(lines) == 2
    created = read_meta(rec.paths[0])["created"][:10]
    for ln in lines:
        assert "paper_fig3" in ln and created in ln and "completed" in ln
        assert ("pass" if report.passed else "FAIL") in ln


def test_replay_without_a_display_says_so_in_one_line(fig3_run):
    _, rec, _ = fig3_run
    for path in rec.paths:
        start = time.monotonic()
        done = cli("replay", path, timeout=60)
        assert time.monotonic() - start < 30
        assert done.returncode == 1
        lines = done.stderr.strip().splitlines()
        assert len(lines) == 1 and "no display" in lines[0] and f"replay {path}" in lines[0]
    assert cli("replay", rec.paths[0].with_name("missing.rrd")).returncode == 2


def test_replay_web_serves_the_web_viewer_headless(fig3_run, tmp_path):
    """`replay --web` needs no display: Rerun's web viewer is served over HTTP and its data
    server holds the recording (we can fetch the viewer's page; a browser does the rest)."""
    import re
    import socket
    import urllib.request

    _, rec, _ = fig3_run
    rrd = next(p for p in rec.paths if p.suffix == ".rrd")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    log = tmp_path / "replay.log"
    with log.open("w") as fh:
        # its own process group, as in a terminal, where Ctrl-C reaches the viewer it started too
        proc = subprocess.Popen([*hsmc_mj_command(), "replay", str(rrd), "--web", "--web-port", str(port)],
                                env=ENV, stdout=fh, stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        page, deadline = "", time.monotonic() + 60
        while time.monotonic() < deadline and proc.poll() is None:
            try:
                page = urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=2).read().decode()
                break
            except OSError:
                time.sleep(0.2)
        assert "<html" in page.lower() and "rerun" in page.lower(), log.read_text()
        text = log.read_text()
        assert f"http://127.0.0.1:{port}" in text
        assert re.search(r"Loading .*" + re.escape(rrd.name), text), text
    finally:
        os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            raise

    def viewer_stopped() -> bool:  # it stops with it
        try:
            urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=2)
        except OSError:
            return True
        return False

    wait_until(viewer_stopped, "the web viewer to stop", timeout=30)


def test_a_class_members_views_and_plot_carry_its_own_units_not_the_carts(tmp_path):
    """The ball and beam (models/ball_beam.xml: a motor torque on the beam's hinge, the ball a
    slide): the recording stores the kinds and what u is, and both Rerun's panels and `plot`'s
    axes say torque [N m], the ball's position [m], and no paper figure numbers (they are the
    cart's); the paper's own run keeps them (the first test above reads its views)."""
    from hsmc_mj.viewing.figures import run_figure

    done = subprocess.run([*hsmc_mj_command(), "run", str(SCENARIOS / "class" / "ball_beam_hsmc.yaml"), "--set",
                           "timing.duration=0.2", "--out", str(tmp_path), "-q"], capture_output=True, text=True, timeout=300)
    assert done.returncode in (0, 1), done.stderr  # a 0.2 s run cannot meet the scenario's settling claims
    rrd = next(tmp_path.glob("*.rrd"))
    for path in (rrd, rrd.with_suffix(".mcap")):
        meta = load(path).meta
        assert meta["coordinate_names"] == ["beam", "ball"] and meta["coordinate_kinds"] == ["angle", "position"]
        assert meta["input"] == {"quantity": "torque", "unit": "N m", "gear": 1.0, "target": "joint"}  # a motor on the beam's hinge
    names = {name for _, _, name in blueprint_views(rrd)}
    assert {"angles x1 beam [rad]", "positions x3 ball [m]", "control torque u and its parts [N m]",
            "d1 (beam) [rad/s²]", "d2 (ball) [m/s²]"} <= names
    assert not any("Fig." in name for name in names)
    labels = [ax.get_ylabel() for ax in run_figure(load(rrd)).axes]
    assert "ball position\n[m]" in labels and "torque\n[N m]" in labels


def test_the_papers_views_name_its_figures_and_a_force_in_newtons(fig3_run):
    _, rec, _ = fig3_run
    names = {name for _, _, name in blueprint_views(next(p for p in rec.paths if p.suffix == ".rrd"))}
    assert "control force u and its parts [N] (Fig. 4)" in names
    assert "positions x5 cart [m] (Fig. 3)" in names
    assert {"angles x1 lower, x3 upper [rad] (Fig. 3)", "d1 (lower) [rad/s²]", "d2 (upper) [rad/s²]",
            "d3 (cart) [m/s²]"} <= names  # the d's tabs show their titles whole (tests/test_blueprint_layout.py)


@pytest.mark.parametrize("actuator, title, note", [
    # dm_control's cart-pole drive: gear 10, gain 1: u is a command, the cart gets 10 u [N]
    ('<motor name="a" joint="slide" gear="10"/>', "command u [ctrl] and parts: joint gets 10 u [N]",
     "joint gets 10 u [N]"),
    # a gain: u is a command, the actuator's force 5 u, the cart's 2 * 5 u
    ('<general name="a" joint="slide" gear="2" gainprm="5"/>',
     "command u [ctrl] and parts: force 5 u [N], joint gets 10 u", "force 5 u [N], joint gets 10 u")])
def test_the_views_and_plot_say_what_the_joint_gets_from_u(tmp_path, actuator, title, note):
    """What the cart receives is gear * gain * u (MuJoCo's qfrc_actuator per unit ctrl, checked
    here): Rerun's force panel and the plot's peak say so. The Rerun title said "the joint gets
    2 u" for gear 2 and gain 5, and the plot "peak |u| 1.6 N" for 16 N on the cart."""
    import re

    from hsmc_mj.viewing.figures import run_figure

    xml = (SCENARIOS.parent / "models" / "cart_pendulum.xml").read_text()
    model_path = tmp_path / "geared.xml"
    model_path.write_text(re.sub(r"<actuator>.*</actuator>", f"<actuator>{actuator}</actuator>", xml, flags=re.S))
    model = mujoco.MjModel.from_xml_path(str(model_path))
    data = mujoco.MjData(model)
    data.ctrl[0] = 1.0
    mujoco.mj_forward(model, data)
    assert data.qfrc_actuator[model.jnt_dofadr[0]] == 10.0  # the independent figure the labels must give
    spec = tmp_path / "geared.yaml"
    spec.write_text(f"plant: {{model: {model_path}}}\ninitial_state: [0.1, 0, 0, 0]\ntiming: {{duration: 0.2}}\n"
                    "controller: {type: lqr, Q: [10, 1, 1, 1], R: 1}\ndisturbance: {enabled: false}\nexpect: {}\n")
    done = subprocess.run([*hsmc_mj_command(), "run", str(spec), "--out", str(tmp_path / "out"), "-q"],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    rrd = next((tmp_path / "out").glob("*.rrd"))
    assert title in {name for _, _, name in blueprint_views(rrd)} and len(title) <= 58  # a panel at 1600 px shows it whole (screenshot)
    figure = run_figure(load(rrd))
    said = [t.get_text() for ax in figure.axes for t in ax.texts]
    assert any(text.startswith("peak |u|") and f"({note})" in text for text in said), said


def test_an_rrd_with_each_state_in_one_entity_still_reads_back(tmp_path, monkeypatch):
    """Recordings from before :data:`hsmc_mj.recorders.rerun_entities.PER_COORDINATE` logged
    the state's (and the measured state's) n series in one entity: they read back as the .mcap
    of the same run does."""
    from rerun.chunk import RrdReader

    from hsmc_mj.recorders import rerun_recorder
    from hsmc_mj.recorders.rerun_entities import ENTITY

    monkeypatch.setattr(rerun_recorder, "_entities", lambda key, width: [(ENTITY[key], slice(0, width))])
    run_in_process(SCENARIOS / "realism" / "sensor_noise.yaml", ["timing.duration=0.2"], tmp_path)
    (rrd,), (mcap,) = recorded(tmp_path, ".rrd"), recorded(tmp_path, ".mcap")
    entities = {c.entity_path for c in RrdReader(rrd).stream().to_chunks() if not c.is_static}
    assert {"/" + ENTITY["positions"], "/" + ENTITY["y_rates"]} <= entities  # the old layout
    old, same = load(rrd), load(mcap)
    np.testing.assert_array_equal(old.x, same.x)
    np.testing.assert_array_equal(old.y, same.y)
