"""Studies never mix or duplicate results (issue 11, section 7), through the real CLI where a
user would meet it: a resumed study whose model (or a file the model includes) was edited is
refused; a second study into a folder in use is refused while the first finishes alone; a
damaged results part is named and its runs run again on --resume; a write that fails mid-study
(a real EFBIG from a file-size limit, as a full disk would) is exit 2 and keeps every part
already written, which --resume completes; a failed write never leaves a part under its
final name."""

from __future__ import annotations

import json
import os
import resource
import shutil
import subprocess
import sys
from pathlib import Path

import pyarrow.parquet as pq
import pytest
import yaml

from conftest import HELD, MODEL, ROOT, gated_law, hsmc_mj_command, run_cli, wait_until
from hsmc_mj.errors import ScenarioError
from hsmc_mj.studies.engine import run_study
from hsmc_mj.studies.executors import SerialExecutor
from hsmc_mj.studies.lock import LOCK_NAME, hold_out
from hsmc_mj.studies.results import DamagedPart, ResultWriter, read_part, read_rows, write_atomic
from hsmc_mj.studies.schema import load_study

BASE = str(ROOT / "scenarios" / "paper_fig3.yaml")
CART = '<inertial pos="0 0 0" mass="1" diaginertia="0.001 0.001 0.001"/>'


def write_study(tmp_path: Path, runs: int, duration: float = 0.1, name: str = "integrity", **set_) -> Path:
    study = {"name": name, "base": BASE, "seed": 3, "set": {"timing.duration": duration, "expect": {}, **set_},
             "axes": [{"key": "initial_state.0", "grid": {"start": 0.05, "stop": 0.3, "num": runs}}]}
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(study, sort_keys=False))
    return path


def api_run(path: Path, out: Path, **kw):
    study, p = load_study(path)
    return run_study(study, str(p), out, SerialExecutor(), progress=False, **kw)


def indices(out: Path) -> list[int]:
    return sorted(r["index"] for r in pq.read_table(out / "runs").to_pylist())


def without_wall(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]


def popen(*args: str, env: dict | None = None, **kw) -> subprocess.Popen:
    env = dict(os.environ, COLUMNS="200", NO_COLOR="1", CI="1", **(env or {}))
    return subprocess.Popen([*hsmc_mj_command(), *map(str, args)], cwd=ROOT, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kw)


# ---------------------------------------------------------------------------------------------
# the model is part of the study's identity


def test_resume_refuses_a_study_whose_model_file_changed(tmp_path):
    model = tmp_path / "plant.xml"
    shutil.copyfile(MODEL, model)
    path = write_study(tmp_path, runs=2, **{"plant.model": str(model)})
    out = tmp_path / "out"
    first = api_run(path, out)
    assert first.ran == 2
    # a comment is not the plant: the compiled model is the same, so the study still resumes
    model.write_text(model.read_text().replace("<mujoco ", "<!-- reviewed -->\n<mujoco ", 1))
    assert api_run(path, out, resume=True).ran == 0
    text = model.read_text()
    assert CART in text
    model.write_text(text.replace(CART, CART.replace('mass="1"', 'mass="1.5"')))  # a heavier cart
    proc = run_cli("sweep", path, "--out", out, "--resume", "--jobs", "1", "--no-progress")
    assert proc.returncode == 2, proc.stdout + proc.stderr
    message = " ".join(proc.stderr.split())
    assert str(out) in message and f"the model file {model} was edited" in message
    assert "Traceback" not in proc.stderr
    assert indices(out) == [0, 1]  # nothing was run or written


def test_resume_refuses_a_study_whose_included_model_file_changed(tmp_path):
    """An edit in a file the model <include>s is a different plant under the same model name."""
    text = MODEL.read_text()
    option = text[text.index("  <option"):text.index("</option>") + len("</option>")]
    (tmp_path / "physics.xml").write_text(f"<mujoco>\n{option}\n</mujoco>\n")
    model = tmp_path / "plant.xml"
    model.write_text(text.replace(option, '  <include file="physics.xml"/>'))
    path = write_study(tmp_path, runs=2, **{"plant.model": str(model)})
    out = tmp_path / "out"
    assert api_run(path, out).ran == 2
    physics = tmp_path / "physics.xml"
    physics.write_text(physics.read_text().replace('gravity="0 0 -9.81"', 'gravity="0 0 -9.7"'))
    with pytest.raises(ScenarioError) as err:
        api_run(path, out, resume=True)
    message = str(err.value)
    assert str(out) in message and f"the model {model.resolve()} changed: edited {physics.resolve()};" in message


def test_resume_refuses_a_changed_model_chosen_by_an_axis(tmp_path):
    """Every model a study's axes name is in its identity, not only the first run's."""
    a, b = tmp_path / "a.xml", tmp_path / "b.xml"
    shutil.copyfile(MODEL, a)
    shutil.copyfile(MODEL, b)
    study = {"name": "models", "base": BASE, "set": {"timing.duration": 0.1, "expect": {}},
             "axes": [{"key": "plant.model", "values": [str(a), str(b)]}]}
    path = tmp_path / "models.yaml"
    path.write_text(yaml.safe_dump(study))
    out = tmp_path / "out"
    assert api_run(path, out).ran == 2
    b.write_text(b.read_text().replace(CART, CART.replace('mass="1"', 'mass="2"')))
    with pytest.raises(ScenarioError, match=f"the model file {b} was edited"):
        api_run(path, out, resume=True)


def test_resume_refuses_results_of_another_code_version_and_says_which(tmp_path):
    """The versions of hsmc-mj and MuJoCo are part of the identity; a folder from before the
    identity was recorded is refused too (its model is unknown)."""
    import json

    from hsmc_mj import __version__
    from hsmc_mj.studies.identity import fingerprint_of

    path = write_study(tmp_path, runs=2)
    out = tmp_path / "out"
    assert api_run(path, out).ran == 2
    meta_path = out / "study.json"
    meta = json.loads(meta_path.read_text())
    old = json.loads(json.dumps(meta["identity"]))
    old["versions"]["hsmc-mj"] = "0.0.9"
    meta_path.write_text(json.dumps({**meta, "identity": old, "fingerprint": fingerprint_of(old)}))
    with pytest.raises(ScenarioError, match=rf"hsmc-mj is now version {__version__} \(the results were run with 0.0.9\)"):
        api_run(path, out, resume=True)
    meta_path.write_text(json.dumps({k: v for k, v in meta.items() if k != "identity"} | {"fingerprint": "0" * 16}))
    with pytest.raises(ScenarioError, match="written by an older hsmc-mj"):
        api_run(path, out, resume=True)
    meta_path.write_text(json.dumps(meta))  # the folder as written: it resumes (nothing left to run)
    assert api_run(path, out, resume=True).ran == 0


# ---------------------------------------------------------------------------------------------
# one study per folder


def test_a_second_sweep_into_a_folder_in_use_is_refused_and_the_first_finishes_alone(tmp_path):
    out, gate = tmp_path / "out", tmp_path / "go"
    lock = out / LOCK_NAME
    # the first sweep's runs wait while it holds the lock, until the others were refused (they
    # build the same law, unheld): it cannot end while they try
    path = write_study(tmp_path, runs=10, controller=gated_law(tmp_path, lock, gate))
    first = popen("sweep", path, "--out", out, "--jobs", "1", "--part-rows", "2", "--no-progress", env=HELD)
    try:
        # the lock file names its holder once the lock is held
        wait_until(lambda: lock.exists() and f"pid {first.pid}," in lock.read_text(), "the first sweep's lock", timeout=180, proc=first)
        try:
            seconds = [popen("sweep", path, "--out", out, "--jobs", "1", "--no-progress", *extra)
                       for extra in (["--resume"], ["--overwrite"], [])]  # all at once: one wait
            for second in seconds:
                stdout, stderr = second.communicate(timeout=300)
                assert second.returncode == 2, stdout + stderr
                message = " ".join(stderr.split())
                assert f"{out} is in use by another study" in message and f"pid {first.pid}" in message
                assert "Traceback" not in stderr
        finally:
            gate.touch()
        stdout, stderr = first.communicate(timeout=300)
    finally:
        if first.poll() is None:
            first.kill()
    assert first.returncode == 0, stdout + stderr
    assert indices(out) == list(range(10))  # exactly the planned rows, none twice


def test_a_tune_into_a_folder_in_use_is_refused(tmp_path):
    """The gain search takes the same lock (here held by this test process)."""
    study = {"name": "tune_lock", "type": "tune", "base": BASE, "set": {"timing.duration": 0.1, "expect": {}},
             "tune": {"parameters": {"controller.k": [0.5, 3.0]}, "optimizer": {"maxiter": 1, "popsize": 1}}}
    path = tmp_path / "tune_lock.yaml"
    path.write_text(yaml.safe_dump(study))
    out = tmp_path / "out"
    with hold_out(out):
        proc = run_cli("tune", path, "--out", out, "--jobs", "1")
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert f"{out} is in use by another search" in " ".join(proc.stderr.split()) and "Traceback" not in proc.stderr
    assert sorted(p.name for p in out.iterdir()) == [LOCK_NAME]  # it wrote nothing


def test_the_lock_goes_with_a_killed_process(tmp_path):
    """A study killed with SIGKILL leaves no stale lock: the next one takes the folder."""
    code = ("import sys, time; from pathlib import Path; from hsmc_mj.studies.lock import hold_out\n"
            "with hold_out(Path(sys.argv[1])):\n    print('held', flush=True); time.sleep(600)\n")
    holder = subprocess.Popen([sys.executable, "-c", code, str(tmp_path)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(ScenarioError, match="in use by another study"):
            with hold_out(tmp_path):
                pass
    finally:
        holder.kill()
        holder.wait(timeout=60)
    with hold_out(tmp_path) as lock:  # taken at once, and re-entrant within this process
        with hold_out(tmp_path):
            assert lock.exists() and f"pid {os.getpid()}," in lock.read_text()


# ---------------------------------------------------------------------------------------------
# damaged parts


def test_a_damaged_part_is_named_on_load_and_resume_runs_its_runs_again(tmp_path):
    path = write_study(tmp_path, runs=6)
    whole = api_run(path, tmp_path / "whole")
    out = tmp_path / "out"
    api_run(path, out, part_rows=2)
    parts = sorted((out / "runs").glob("part-*.parquet"))
    assert len(parts) == 3
    data = parts[1].read_bytes()
    parts[1].write_bytes(data[: len(data) // 2])  # cut short, as a bad copy would
    parts[2].write_bytes(b"")  # emptied
    with pytest.raises(ScenarioError, match=f"{parts[1]}: this results part is not a readable parquet file"):
        read_rows(out / "runs", {})
    with pytest.raises(DamagedPart, match="is empty"):
        read_part(parts[2], {})
    proc = run_cli("sweep", path, "--out", out, "--resume", "--jobs", "1", "--no-progress")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    warnings = " ".join(proc.stderr.split())
    for bad in parts[1:]:
        assert f"the results part {bad}" in warnings and "will run again" in warnings
    assert "ran 4 runs" in proc.stdout  # the runs of the two damaged parts, and only those
    rows = pq.read_table(out / "runs").to_pylist()
    assert without_wall(sorted(rows, key=lambda r: r["index"])) == without_wall(whole.rows)
    assert sorted(p.name for p in (out / "damaged").iterdir()) == ["part-000001.parquet", "part-000002.parquet"]


def test_a_part_holding_runs_the_study_does_not_have_is_set_aside_on_resume(tmp_path):
    """A part with the study's columns but run indices outside it (10**12, -5: copied in from
    elsewhere, or forged) is not this study's: resume moves it aside and the summary counts the
    study's own runs (it said "4 of 2 runs", the rows mixed)."""
    import pyarrow as pa

    path = write_study(tmp_path, runs=2)
    out = tmp_path / "out"
    api_run(path, out)
    [part] = (out / "runs").glob("part-*.parquet")
    table = pq.read_table(part)
    forged = table.set_column(table.schema.get_field_index("index"), "index", pa.array([10**12, -5], pa.int64()))
    pq.write_table(forged, out / "runs" / "part-000099.parquet")
    proc = run_cli("sweep", path, "--out", out, "--resume", "--jobs", "1", "--no-progress")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    said = " ".join(proc.stderr.split())
    assert "part-000099.parquet has a row of run 1000000000000, which this study of 2 runs does not have" in said, said
    assert indices(out) == [0, 1] and [p.name for p in (out / "damaged").iterdir()] == ["part-000099.parquet"]
    assert json.loads((out / "summary.json").read_text())["runs"] == 2


def test_damaged_csv_parts_are_detected(tmp_path):
    columns = {"index": "int", "x": "float", "ok": "bool"}
    with ResultWriter(tmp_path, columns, "csv") as w:
        for i in range(3):
            w.write({"index": i, "x": 0.5 + i, "ok": True})
    part = next(tmp_path.glob("part-*.csv"))
    assert [r["index"] for r in read_part(part, columns)] == [0, 1, 2]
    text = part.read_bytes()
    for cut, reason in ((len(text) - 3, "last line is incomplete"), (0, "is empty")):
        part.write_bytes(text[:cut])
        with pytest.raises(DamagedPart, match=reason):
            read_part(part, columns)
    part.write_bytes(text.replace(b"0.5,True", b"0.5"))  # a row that lost a field
    with pytest.raises(DamagedPart, match="fewer fields"):
        read_part(part, columns)


# ---------------------------------------------------------------------------------------------
# a full disk, and atomic parts


def test_a_failed_write_mid_study_is_exit_2_keeps_the_parts_and_resume_completes(tmp_path):
    """A real write failure: once the first part is on disk, the sweep's file-size limit drops
    below a part's size (prlimit), so its next write fails with EFBIG, as on a full disk. The
    runs that start after the first part wait for the limit (a plug-in law, :data:`GATED`)."""
    out, gate = tmp_path / "out", tmp_path / "go"
    first = out / "runs" / "part-000000.parquet"
    path = write_study(tmp_path, runs=12, controller=gated_law(tmp_path, first, gate))
    proc = popen("sweep", path, "--out", out, "--jobs", "1", "--part-rows", "2", "--no-progress", env=HELD)
    try:
        wait_until(first.exists, "the first results part", timeout=180, proc=proc)
        resource.prlimit(proc.pid, resource.RLIMIT_FSIZE, (1024, 1024))  # Python ignores SIGXFSZ: writes fail
        gate.touch()
        stdout, stderr = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 2, stdout + stderr
    message = " ".join(stderr.split())
    assert f"cannot write the results to {out} (File too large; is the disk full?)" in message, message
    assert "--resume" in message and "Traceback" not in stderr
    parts = sorted((out / "runs").iterdir())
    assert parts and all(p.name.startswith("part-") for p in parts)  # no temporary file left behind
    kept = [r["index"] for p in parts for r in read_part(p, {})]  # every part whole
    assert f"The {len(kept)} finished runs on disk are kept" in message
    assert 1 <= len(kept) < 12 and sorted(kept) == list(range(len(kept)))
    before = {r["index"]: r for r in pq.read_table(out / "runs").to_pylist()}
    resumed = run_cli("sweep", path, "--out", out, "--resume", "--jobs", "1", "--no-progress")
    assert resumed.returncode == 0, resumed.stdout + resumed.stderr
    assert f"ran {12 - len(kept)} runs" in resumed.stdout
    rows = pq.read_table(out / "runs").to_pylist()
    assert sorted(r["index"] for r in rows) == list(range(12))  # exactly the planned rows
    assert all(before[r["index"]] == r for r in rows if r["index"] in before)  # the kept ones untouched


def test_a_failed_write_leaves_no_partial_file_under_the_final_name(tmp_path):
    target = tmp_path / "part-000000.parquet"
    target.write_bytes(b"the previous, whole content")

    def half_then_fail(fh):
        fh.write(b"half of a part")
        raise OSError(28, "No space left on device")

    with pytest.raises(OSError, match="No space left"):
        write_atomic(target, half_then_fail)
    assert target.read_bytes() == b"the previous, whole content"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["part-000000.parquet"]  # the temporary file is gone
    write_atomic(target, lambda fh: fh.write(b"new"))
    assert target.read_bytes() == b"new" and sorted(p.name for p in tmp_path.iterdir()) == ["part-000000.parquet"]
