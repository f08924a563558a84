"""Faults around a sweep, through the real command line: a --figure that cannot take the map
(refused before anything runs, exit 2; written whole or not at all), and a run whose worker
process dies (a plug-in that crashes in native code, calls os._exit, or is killed like the
out-of-memory killer does): a row with status error saying how, while the other runs go on."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from conftest import GATED, HELD, ROOT, SCENARIOS, hsmc_mj_command, run_cli, wait_until

FIG3 = str(SCENARIOS / "paper_fig3.yaml")


def _roa_study(folder: Path, controller: dict | None = None) -> Path:
    """A 3 x 3 region-of-attraction map of 0.05 s runs."""
    sets = {"timing.duration": 0.05, "expect": {}}
    if controller is not None:
        sets["controller"] = controller
    study = {"name": "roa", "type": "roa", "base": FIG3, "set": sets,
             "axes": [{"key": "initial_state.0", "grid": {"start": -0.3, "stop": 0.3, "num": 3}},
                      {"key": "initial_state.2", "grid": {"start": -0.3, "stop": 0.3, "num": 3}}],
             "roa": {"x": "initial_state.0", "y": "initial_state.2"}}
    path = folder / "roa.yaml"
    path.write_text(yaml.safe_dump(study))
    return path


def _clean(proc: subprocess.CompletedProcess | tuple) -> str:
    said = proc.stdout + proc.stderr
    assert "Traceback" not in said and "internal error" not in said, said
    return said


def _nothing_ran(out: Path) -> bool:
    return not (out / "runs").exists() or not any((out / "runs").iterdir())


# ---------------------------------------------------------------------------------------------
# --figure


def _under_a_file(tmp: Path) -> tuple[str, str]:
    (tmp / "f").write_text("a file\n")
    return str(tmp / "f" / "x.png"), "is a file, not a folder"


@pytest.mark.parametrize("figure", [
    pytest.param(lambda tmp: (str(tmp), "is a folder"), id="a-folder"),
    pytest.param(_under_a_file, id="under-a-file"),
    pytest.param(lambda tmp: ("", "empty"), id="empty"),
    pytest.param(lambda tmp: (str(tmp / "roa.yaml"), "the study file"), id="the-study-file"),
    pytest.param(lambda tmp: (str(tmp / "out" / "roa.png"), "roa.png"), id="the-study's-own-map"),
])
def test_a_figure_that_cannot_take_the_map_is_refused_before_anything_runs(tmp_path, figure):
    study = _roa_study(tmp_path)
    before = study.read_text()
    path, why = figure(tmp_path)
    out = tmp_path / "out"
    proc = run_cli("sweep", study, "--out", out, "--jobs", "1", "--no-progress", "--figure", path)
    said = _clean(proc)
    assert proc.returncode == 2, said
    assert "error: --figure:" in proc.stderr and why in proc.stderr, said
    assert len(proc.stderr.strip().splitlines()) == 1, said  # one paragraph
    assert _nothing_ran(out) and not (out / "roa.png").exists()  # refused before the study ran
    assert study.read_text() == before


def test_a_figure_for_a_study_that_draws_no_map_is_refused(tmp_path):
    study = tmp_path / "s.yaml"
    study.write_text(yaml.safe_dump({"name": "s", "base": FIG3, "set": {"timing.duration": 0.05, "expect": {}},
                                     "axes": [{"key": "initial_state.0", "values": [0.0, 0.1]}]}))
    out = tmp_path / "out"
    proc = run_cli("sweep", study, "--out", out, "--jobs", "1", "--no-progress", "--figure", tmp_path / "map.png")
    said = _clean(proc)
    assert proc.returncode == 2, said
    assert "error: --figure:" in proc.stderr and "type: sweep" in proc.stderr, said
    assert _nothing_ran(out) and not (tmp_path / "map.png").exists()


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="no /dev/full")
def test_a_figure_that_fails_to_write_is_exit_2_and_keeps_the_results(tmp_path):
    """/dev/full takes no byte (ENOSPC, as a full disk): the map's copy fails after the study."""
    out = tmp_path / "out"
    proc = run_cli("sweep", _roa_study(tmp_path), "--out", out, "--jobs", "1", "--no-progress", "--figure", "/dev/full")
    said = _clean(proc)
    assert proc.returncode == 2, said
    assert "error: --figure: cannot write /dev/full" in proc.stderr and "kept in" in proc.stderr, said
    assert (out / "roa.png").is_file() and json.loads((out / "summary.json").read_text())["runs"] == 9


def test_a_figure_is_written_whole_or_not_at_all(tmp_path):
    """--figure's name is taken by a folder after the check and before the copy (the study's
    build waits for the test, a file it watches): exit 2 naming --figure, and no file under the
    name or beside it (the copy goes through a temporary file, renamed over the name)."""
    watch, gate = tmp_path / "watch", tmp_path / "gate"
    watch.touch()
    (tmp_path / "gated.py").write_text(GATED)
    law = {"type": "python", "target": f"{tmp_path / 'gated.py'}:Gated", "params": {"watch": str(watch), "gate": str(gate)}}
    study = _roa_study(tmp_path, law)
    figures = tmp_path / "figures"
    figure = figures / "map.png"
    out = tmp_path / "out"
    env = dict(os.environ, COLUMNS="200", NO_COLOR="1", CI="1", **HELD)
    proc = subprocess.Popen([*hsmc_mj_command(), "sweep", str(study), "--out", str(out), "--jobs", "1", "--no-progress",
                             "--figure", str(figure)], cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        wait_until(figures.is_dir, "the check of --figure (it makes the figure's folder)", proc=proc)
        figure.mkdir()  # the name is a folder now: the copy must fail
        gate.touch()
        stdout, stderr = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    said = stdout + stderr
    assert "Traceback" not in said and "internal error" not in said, said
    assert proc.returncode == 2, said
    assert f"error: --figure: cannot write {figure}" in stderr and "kept in" in stderr, said
    assert figure.is_dir() and not any(figure.iterdir())
    assert [p.name for p in figures.iterdir()] == ["map.png"]  # no temporary file left beside it
    assert (out / "roa.png").is_file()


# ---------------------------------------------------------------------------------------------
# a worker process that dies

#: a plug-in law that ends its worker process as told
DYING = """
import os, signal

class Dying:
    needs_dynamics = False

    def __init__(self, context, how="none"):
        self.how = how

    def compute(self, x, f, b):
        if self.how == "segv":
            os.kill(os.getpid(), signal.SIGSEGV)
        if self.how == "kill":  # as the out-of-memory killer does
            os.kill(os.getpid(), signal.SIGKILL)
        if self.how == "exit":
            os._exit(3)
        return 0.0
"""

REASONS = {"segv": "its worker process died (killed by SIGSEGV)",
           "kill": "its worker process died (killed by SIGKILL: out of memory, or killed)",
           "exit": "its worker process died (it exited with code 3: os._exit in the run's code?)"}


def _dying_study(folder: Path, hows: list[str], starts: tuple[float, ...] = (0.0, 0.1)) -> Path:
    """A study of :data:`DYING`, each ``how`` from each start (the runs of the k-th how follow those of the k-1-th)."""
    (folder / "dying.py").write_text(DYING)
    study = folder / "s.yaml"
    study.write_text(yaml.safe_dump({
        "name": "dying", "base": FIG3,
        "set": {"timing.duration": 0.05, "expect": {}, "controller": {"type": "python", "target": f"{folder / 'dying.py'}:Dying"}},
        "axes": [{"key": "controller.params.how", "values": hows},
                 {"key": "initial_state.0", "values": list(starts)}]}))
    return study


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="signals as on Linux")
def test_a_run_whose_worker_dies_is_an_error_row_and_the_others_run(tmp_path):
    study = _dying_study(tmp_path, ["none", "segv", "exit", "kill"])
    out = tmp_path / "out"
    proc = run_cli("sweep", study, "--out", out, "--jobs", "2", "--part-rows", "1", "--no-progress")
    said = _clean(proc)
    assert proc.returncode == 0, said
    assert "warning: 6 runs of the study lost their worker process" in proc.stderr, said
    import pyarrow.parquet as pq

    rows = pq.read_table(out / "runs").to_pylist()
    assert sorted(r["index"] for r in rows) == list(range(8))  # every run once
    for r in rows:
        how = r["controller.params.how"]
        if how == "none":
            assert r["status"] == "completed" and r["error"] is None, r
        else:
            assert r["status"] == "error" and r["error"] == REASONS[how], r
    summary = json.loads((out / "summary.json").read_text())
    # a group per values of the two axes (the plug-in's behaviour, the start)
    status = {s: sum(g["status"][s] for g in summary["groups"].values()) for s in ("error", "completed")}
    assert summary["runs"] == 8 and len(summary["groups"]) == 8 and status == {"error": 6, "completed": 2}
    # the study is whole: --resume has nothing left to run
    again = run_cli("sweep", study, "--out", out, "--jobs", "2", "--no-progress", "--resume")
    assert again.returncode == 0 and "ran 0 runs" in again.stdout, _clean(again)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="signals as on Linux")
def test_jobs_1_runs_in_a_worker_so_a_crashing_run_is_a_row_and_the_study_goes_on(tmp_path):
    """``--jobs 1`` ran the study in the command's own process: a plug-in's SIGSEGV ended the
    command (exit 139, not a word, the runs since the last results part lost). It is one worker
    process now, so the crash is that run's row and the warning, as with ``--jobs 2``."""
    study = _dying_study(tmp_path, ["none", "segv"], starts=(0.0,))
    out = tmp_path / "out"
    proc = run_cli("sweep", study, "--out", out, "--jobs", "1", "--part-rows", "1", "--no-progress")
    said = _clean(proc)
    assert proc.returncode == 0, said
    assert "2 runs on 1 worker(s) (processes)" in proc.stdout, said
    assert ("warning: 1 run of the study lost its worker process (run 1: killed by SIGSEGV); each is a row "
            "with status error") in proc.stderr, said
    import pyarrow.parquet as pq

    rows = sorted(pq.read_table(out / "runs").to_pylist(), key=lambda r: r["index"])
    assert [(r["status"], r["error"]) for r in rows] == [("completed", None), ("error", REASONS["segv"])]
    again = run_cli("sweep", study, "--out", out, "--jobs", "1", "--no-progress", "--resume")
    assert again.returncode == 0 and "ran 0 runs" in again.stdout, _clean(again)


#: a plug-in law that crashes in native code on its 50th call: a NULL read
NULL_READ = """
import ctypes


class NullRead:
    needs_dynamics = False

    def __init__(self, context):
        self.calls = 0

    def compute(self, x, f, b):
        self.calls += 1
        if self.calls == 50:
            ctypes.string_at(0)
        return 0.0
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="signals as on Linux")
def test_a_run_whose_plugin_crashes_in_native_code_says_where(tmp_path):
    """`run` with a plug-in that segfaults ended with exit 139 and not a word; the fault
    handler now says which fault and where: the plug-in's file, line and function."""
    law = tmp_path / "null_read.py"
    law.write_text(NULL_READ)
    scenario = tmp_path / "crash.yaml"
    scenario.write_text(yaml.safe_dump({"extends": FIG3, "name": "crash", "timing": {"duration": 0.2}, "expect": {},
                                        "controller": {"type": "python", "target": f"{law}:NullRead"}}))
    proc = run_cli("run", scenario, "--record", "none")
    assert proc.returncode == -11, proc.stderr  # killed by SIGSEGV, as before
    assert "Fatal Python error: Segmentation fault" in proc.stderr, proc.stderr
    line = next(i for i, text in enumerate(NULL_READ.splitlines(), 1) if "string_at" in text)
    assert f'File "{law}", line {line} in compute' in proc.stderr, proc.stderr


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="signals as on Linux")
def test_a_recorded_run_that_crashes_in_native_code_leaves_no_file(tmp_path):
    """A recording is complete or absent, even when its run dies of SIGSEGV: the writer
    processes (forked at start-up, importing their formats) see their parent gone and remove
    their hidden temporary files. Right after the crash the .rrd's may still be there (its
    writer is still importing Rerun): it must be gone once the writer has ended."""
    law = tmp_path / "null_read.py"
    law.write_text(NULL_READ)
    scenario = tmp_path / "crash.yaml"
    scenario.write_text(yaml.safe_dump({"extends": FIG3, "name": "crash", "timing": {"duration": 0.2}, "expect": {},
                                        "controller": {"type": "python", "target": f"{law}:NullRead"}}))
    out = tmp_path / "out"
    proc = run_cli("run", scenario, "--out", out, "--record", "rrd,mcap")
    assert proc.returncode == -11, proc.stderr
    wait_until(lambda: out.is_dir() and not any(out.iterdir()), f"the writers to remove their files from {out}",
               timeout=60)
