"""Plug-in controllers that misbehave cannot corrupt a run, and say where they went wrong.

Real plug-in files (tests/data/plugins/faults.py and the modules beside it) through the real
command line: a plug-in raising at a known line shows that file:line in the run's summary, its
--json and ``check --json`` (per failing seed); it imports the modules beside it; np.array([u])
is a force; writing into its x changes nothing recorded; every BaseException it raises
(SystemExit, KeyboardInterrupt, GeneratorExit, its own) ends the run ``failed`` with its summary,
--json and complete recordings, exit 1; hostile values (u = 10**400, a __str__ that raises, a
property that raises, a 10 MB message with terminal escapes) are its failures, never exit 3;
targets that are not controllers are refused; a compute that never returns is ended by a
second Ctrl-C or a SIGTERM (real signals), keeping every row so far.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
from pathlib import Path

import numpy as np
import pytest
import yaml

from conftest import DATA, hsmc_mj_command, run_cli, wait_until
from hsmc_mj.recorders.readback import load
from hsmc_mj.scenario.runner import run_file

PLUGINS = DATA / "plugins"
FILES = ("faults.py", "faults_helper.py", "lqr_plugin.py")


def line_of(tag: str, file: str = "faults.py") -> int:
    """The line of ``file`` marked ``# LINE: tag`` (where that plug-in raises)."""
    for i, text in enumerate((PLUGINS / file).read_text().splitlines(), 1):
        if text.rstrip().endswith(f"# LINE: {tag}"):
            return i
    raise AssertionError(f"no line tagged {tag!r} in {file}")


def scenario(folder: Path, target: str, params: dict | None = None, name: str = "plug", **extra) -> Path:
    """A 0.2 s scenario in ``folder`` with plug-in ``faults.py:<target>`` (its files copied beside)."""
    folder.mkdir(parents=True, exist_ok=True)
    for f in FILES:
        shutil.copy(PLUGINS / f, folder / f)
    body = {"name": name, "initial_state": ["pi/18", 0, "pi/36", 0, 0, 0], "timing": {"duration": 0.2},
            "controller": {"type": "python", "target": f"faults.py:{target}", "params": params or {}}, **extra}
    path = folder / f"{name}.yaml"
    path.write_text(yaml.safe_dump(body, sort_keys=False))
    return path


def csv(path: Path) -> np.ndarray:
    return np.loadtxt(path, delimiter=",", skiprows=1)


# ---------------------------------------------------------------------------------------------
# where it went wrong: file:line in the run, its JSON and check --json


def test_a_plugin_raising_at_a_known_line_shows_it_in_run_json_and_check(tmp_path):
    path = scenario(tmp_path / "scen", "RaisesInHelper")
    elsewhere = tmp_path / "elsewhere"  # the plug-in imports its sibling from any working folder
    elsewhere.mkdir()
    out = run_cli("run", path, "--record", "none", "--json", tmp_path / "r.json", "--debug", cwd=elsewhere)
    assert out.returncode == 1, out.stdout + out.stderr
    helper, caller = line_of("helper raises", "faults_helper.py"), line_of("compute calls helper")
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["status"] == "failed"
    assert report["reason"].startswith("plug-in controller faults.py:RaisesInHelper: compute raised RuntimeError: "
                                       "the law broke (at ")
    assert f"faults_helper.py:{helper} in fail: raise RuntimeError(message)" in report["reason"]
    frames = [(Path(f["file"]).name, f["line"], f["function"]) for f in report["traceback"]]
    assert frames == [("faults.py", caller, "compute"), ("faults_helper.py", helper, "fail")]
    assert report["traceback"][0]["file"] == str((tmp_path / "scen" / "faults.py").resolve())
    summary = out.stdout.replace("\n", " ")
    assert f"faults.py:{caller} in compute" in summary and f"faults_helper.py:{helper} in fail" in summary
    # which engine ran, and the one line that says how to compile a plug-in
    assert ("engine: python (engine: python was asked for); to run it compiled, give the class a compiled_law() "
            "returning hsmc_mj.CompiledLaw(law, params, state)") in " ".join(out.stdout.split())
    # --debug: the whole traceback, hsmc-mj's frame included; never a traceback without it
    assert "Traceback (most recent call last)" in out.stderr and "RuntimeError: the law broke" in out.stderr
    assert 'kinds/plugin_controller.py", line' in out.stderr
    quiet = run_cli("run", path, "--record", "none", cwd=elsewhere)
    assert quiet.returncode == 1 and "Traceback" not in quiet.stderr + quiet.stdout

    # check: the single run's row and a claim over seeds, each failing seed with its frames
    claim = scenario(tmp_path / "scen", "RaisesInHelper", name="claim", expect={"over": {"seeds": 2}})
    checked = run_cli("check", path, claim, "--json", tmp_path / "c.json", cwd=elsewhere)
    assert checked.returncode == 1, checked.stdout + checked.stderr
    doc = json.loads((tmp_path / "c.json").read_text())
    one, over = doc["scenarios"]
    assert one["status"] == "failed" and f"faults_helper.py:{helper}" in one["reason"]
    assert [(Path(f["file"]).name, f["line"]) for f in one["traceback"]] == [("faults.py", caller),
                                                                            ("faults_helper.py", helper)]
    assert len(over["runs"]) == 2
    for run in over["runs"]:
        assert run["status"] == "failed" and f"faults_helper.py:{helper}" in run["reason"]
        assert [f["line"] for f in run["traceback"]] == [caller, helper]
    table = checked.stdout.replace("\n", " ")
    assert f"plug (seed 0): failed: plug-in controller faults.py:RaisesInHelper" in table
    for run in over["runs"]:
        assert f"claim seed {run['seed']}: failed" in table
    assert f"faults_helper.py:{helper} in fail" in table


# ---------------------------------------------------------------------------------------------
# what a plug-in may return, and what it may not change


def test_numpy_forces_and_a_sibling_import_run_as_a_float_does(tmp_path):
    runs = {form: run_file(scenario(tmp_path / form, "Linear", {"form": form})) for form in
            ("float", "array1", "array11", "scalar")}
    ref = runs["float"].result.trajectory
    assert runs["float"].result.status == "completed"
    assert np.abs(ref.u).max() > 1.0  # the law acts: the comparison means something
    for form, report in runs.items():
        assert report.result.status == "completed", (form, report.result.reason)
        np.testing.assert_array_equal(report.result.trajectory.x, ref.x)
        np.testing.assert_array_equal(report.result.trajectory.u, ref.u)


def test_writing_into_x_changes_nothing_recorded(tmp_path):
    clean_run = scenario(tmp_path / "a", "Linear")
    scribbler = scenario(tmp_path / "b", "WritesIntoX")
    for path in (clean_run, scribbler):
        out = run_cli("run", path, "--out", path.parent / "rec", "--json", path.parent / "r.json",
                      "--trajectory", path.parent / "t.csv", "-q", cwd=path.parent)
        assert out.returncode == 0, out.stdout + out.stderr
    a, b = csv(tmp_path / "a" / "t.csv"), csv(tmp_path / "b" / "t.csv")
    np.testing.assert_array_equal(b, a)
    assert np.abs(b[:, 1]).max() < 1.0  # never the 123 it wrote
    ra, rb = (json.loads((tmp_path / d / "r.json").read_text()) for d in "ab")
    assert rb["metrics"] == ra["metrics"] and rb["final_state"] == ra["final_state"]
    for rec in (tmp_path / "b" / "rec").iterdir():
        np.testing.assert_array_equal(load(rec).x, a[:, 1:7])


# ---------------------------------------------------------------------------------------------
# every exception of the plug-in's fails the run, with everything a run leaves


@pytest.mark.parametrize("kind,where", [("SystemExit", "compute"), ("KeyboardInterrupt", "compute"),
                                        ("GeneratorExit", "compute"), ("Custom", "compute"),
                                        ("SystemExit", "reset")])
def test_every_base_exception_fails_the_run_with_its_files(tmp_path, kind, where):
    tag = {"SystemExit": "sys.exit"}.get(kind, kind)
    path = scenario(tmp_path, "Exits", {"kind": kind, "where": where})
    out = run_cli("run", path, "--out", tmp_path / "rec", "--json", tmp_path / "r.json", cwd=tmp_path)
    assert out.returncode == 1, out.stdout + out.stderr
    assert "Traceback" not in out.stderr + out.stdout and "interrupted" not in out.stdout
    report = json.loads((tmp_path / "r.json").read_text())
    what = "reset()" if where == "reset" else "compute"
    assert report["status"] == "failed"
    assert report["reason"].startswith(f"plug-in controller faults.py:Exits: {what} raised {kind}")
    assert f"faults.py:{line_of(tag)} in raise_it" in report["reason"]
    assert "plug: FAILED" in out.stdout  # the summary
    rows = 1 if where == "reset" else 6  # reset: fails at its first step; compute: at its 6th call
    assert report["end_time"] == pytest.approx((rows - 1) * 1e-3)
    files = sorted((tmp_path / "rec").iterdir())
    assert sorted(p.suffix for p in files) == [".mcap", ".rrd"]
    for rec in map(load, files):
        assert rec.step.size == rows and rec.meta["status"] == "failed"


@pytest.mark.parametrize("kind", ["SystemExit", "KeyboardInterrupt"])
def test_a_base_exception_while_building_is_exit_2_at_its_line(tmp_path, kind):
    path = scenario(tmp_path, "Exits", {"kind": kind, "where": "init"})
    out = run_cli("run", path, "--record", "none", cwd=tmp_path)
    assert out.returncode == 2, out.stdout + out.stderr
    said = out.stderr.replace("\n", " ")
    assert f"{path}: controller.params:" in said and f"raised {kind}" in said
    assert f"faults.py:{line_of({'SystemExit': 'sys.exit'}.get(kind, kind))}" in said
    assert "Traceback" not in said


@pytest.mark.parametrize("what,words", [
    ("huge_u", "compute returned u = 1000"),
    ("bad_str", "compute raised BadStr: <its str() raised RuntimeError>"),
    ("huge_message", "compute raised ValueError: red alert yyy"),
    ("array", "compute returned an array of shape (3,)"),
    ("property", "reading its parts raised AttributeError: parts are not ready"),
    ("layers", "layers must hold 1 value, got 2"),
])
def test_hostile_plugins_are_their_own_failures_never_internal_errors(tmp_path, what, words):
    path = scenario(tmp_path, "Hostile", {"what": what})
    out = run_cli("run", path, "--record", "none", "--json", tmp_path / "r.json", cwd=tmp_path, timeout=120)
    assert out.returncode == 1, out.stdout + out.stderr  # never 3 (internal error)
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["status"] == "failed" and report["reason"].startswith("plug-in controller faults.py:Hostile: ")
    assert words in report["reason"]
    assert len(report["reason"]) < 1200 and len(out.stdout) < 20_000  # bounded, whatever it raised
    assert not re.search(r"[\x00-\x08\x0b-\x1f\x7f]", out.stdout + report["reason"])  # no terminal controls
    if what in ("bad_str", "huge_message", "property"):
        assert f"faults.py:{line_of(what)}" in report["reason"]
    if what == "huge_message":
        said = re.search(r"… \((\d+) characters in all\)", report["reason"])
        assert said and int(said.group(1)) > 10_000_000  # cut, saying how long it was


def test_a_compiled_law_that_raises_fails_the_run(tmp_path, compiled_engine):
    path = scenario(tmp_path, "CompiledLawRaises")
    out = run_cli("run", path, "--record", "none", "--json", tmp_path / "r.json", cwd=tmp_path)
    assert out.returncode == 1, out.stdout + out.stderr
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["status"] == "failed" and report["end_time"] == 0.0 and report["engine"] == "python"
    assert report["reason"].startswith("plug-in controller faults.py:CompiledLawRaises: compiled_law() raised "
                                       "NotImplementedError: no numba here")
    assert f"faults.py:{line_of('compiled_law')}" in report["reason"]


@pytest.mark.parametrize("what, words", [
    ("number", "compiled_law() returned 42, not CompiledLaw(law, params, state)"),
    ("lambda", "that is neither @hsmc_mj.compilable.compilable nor a numba njit function"),
    ("state", "returned state [0.0], not a 1-D float64 numpy array"),
    ("returns_a_float", "its compiled law does not compile with numba (")])
def test_a_compiled_law_the_kernel_cannot_take_fails_the_run(tmp_path, compiled_engine, what, words):
    """What compiled_law() returns is checked before the kernel takes it, and a law numba cannot
    type (one returning a float, not (status, u)) fails the run with numba's reason: the
    plug-in's fault, exit 1, never an internal error (each was exit 3)."""
    path = scenario(tmp_path, "CompiledLawWrong", {"what": what})
    out = run_cli("run", path, "--record", "none", "--json", tmp_path / "r.json", cwd=tmp_path)
    assert out.returncode == 1, out.stdout + out.stderr
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["status"] == "failed" and report["end_time"] == 0.0, report["reason"]
    assert words in report["reason"] and "Compiled laws" in report["reason"], report["reason"]
    assert "internal error" not in out.stdout + out.stderr and not re.search(r"\x1b", report["reason"])


@pytest.mark.parametrize("target", ["sys:exit", "os:_exit", "builtins:print", "builtins:SystemExit"])
def test_targets_that_are_not_controllers_are_refused(tmp_path, target):
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump({"name": "t", "controller": {"type": "python", "target": target}}))
    out = run_cli("run", path, "--record", "none", cwd=tmp_path)
    assert out.returncode == 2, out.stdout + out.stderr
    said = out.stderr.replace("\n", " ")
    assert f"{path}: controller.target: plug-in controller {target} is " in said
    assert "not a class or function to build a controller with" in said


# ---------------------------------------------------------------------------------------------
# a compute that never returns: real signals end it, and the run keeps what ran


class Stderr:
    """The run's stderr: a file, or a terminal (a real pseudo-terminal, read as it comes)."""

    def __init__(self, path: Path, tty: bool):
        self.path, self.tty, self.seen = path, tty, b""
        if tty:
            import pty

            self.master, self.slave = pty.openpty()
        else:
            self.file = open(path, "w")

    def target(self):
        return self.slave if self.tty else self.file

    def started(self):  # the child holds its end now
        if self.tty:
            os.close(self.slave)
        else:
            self.file.close()

    def close(self):
        if self.tty:
            self.text()  # what is left
            os.close(self.master)

    def text(self) -> str:
        if not self.tty:
            return self.path.read_text()
        import select

        while select.select([self.master], [], [], 0)[0]:
            try:
                chunk = os.read(self.master, 65536)
            except OSError:  # the child has gone: EIO
                break
            if not chunk:
                break
            self.seen += chunk
        return self.seen.decode(errors="replace")


@pytest.mark.parametrize("how,signals,code,tty", [("sleep", (signal.SIGINT, signal.SIGINT), 130, False),
                                                  ("spin", (signal.SIGTERM,), 143, True)])
def test_a_stuck_compute_is_ended_by_a_second_ctrl_c_or_a_sigterm(tmp_path, how, signals, code, tty):
    marker = tmp_path / "stuck"
    path = scenario(tmp_path, "Stuck", {"how": how, "after": 50, "marker": str(marker)})
    err = Stderr(tmp_path / "err.txt", tty)
    env = dict(os.environ, CI="1", COLUMNS="200", NO_COLOR="1")
    proc = subprocess.Popen([*hsmc_mj_command(), "run", str(path), "--out", str(tmp_path / "rec"),
                             "--json", str(tmp_path / "r.json")], cwd=tmp_path, env=env,
                            stdout=subprocess.PIPE, stderr=err.target(), text=True, start_new_session=True)
    err.started()
    try:
        wait_until(marker.exists, "the plug-in's compute to get stuck", proc=proc)
        # a run this slow says so: in a log a line every few seconds, on a terminal one line
        # rewritten in place
        if tty:
            wait_until(lambda: err.text().count("\r\x1b[Khsmc-mj: t = 0.05 s of 0.2 s simulated in") >= 2,
                       "the progress line, twice", proc=proc)
        else:
            wait_until(lambda: "slower than real time" in err.text(), "the slow-run line", proc=proc)
        for i, s in enumerate(signals):
            os.kill(proc.pid, s)
            if i + 1 < len(signals):  # the next once this one was handled (signals do not queue)
                wait_until(lambda: "stopping the run" in err.text(), "the first stop", proc=proc)
        out, _ = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        said = err.text()
        err.close()
    assert proc.returncode == code, out + said
    assert "ending the plug-in controller's code now" in said and "Traceback" not in said
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["status"] == "interrupted" and report["end_time"] == pytest.approx(0.05)
    assert "plug: FAILED" in out and "recorded " in out
    files = sorted((tmp_path / "rec").iterdir())
    assert sorted(p.suffix for p in files) == [".mcap", ".rrd"]  # finished, no temporary file left
    for rec in map(load, files):
        assert rec.step.size == 51 and rec.meta["status"] == "interrupted"  # 50 control steps and the end row
