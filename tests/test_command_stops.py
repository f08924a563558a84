"""One stop contract for every command (issue 23 part 2): SIGINT, SIGTERM and SIGHUP end
``check``, ``sweep``, ``tune``, ``report``, ``replay --web`` and a paced ``run`` promptly with
exit 130/143/129; what finished is kept and said (``check``: the seeds that finished, not
judged); no process of ours is left (pool workers, the resource tracker, servers), even after
SIGKILL of the parent; no temporary file is left.

Real signals to real processes. Each signal is sent once something observable shows the
moment: a plug-in's file that says a seed has started, a results part on disk, a recording's
rows, the pacing sleep (``/proc/PID/wchan``), a printed URL. Every process the command had
is taken from ``/proc`` while it runs, and after it ends each must be gone.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from conftest import DATA, HELD, SCENARIOS, gated_law, hsmc_mj_command, wait_until

PLUGINS = DATA / "plugins"

FIG3 = str(SCENARIOS / "paper_fig3.yaml")
CODES = {signal.SIGINT: 130, signal.SIGTERM: 143, signal.SIGHUP: 129}
SIGNALS = [signal.SIGINT, signal.SIGTERM, signal.SIGHUP]
pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="uses /proc and PR_SET_PDEATHSIG")

#: a plug-in controller that says when it is built (once per seed) and takes its time per step
SLOW_PLUGIN = '''
import os, time
from pathlib import Path


class Slow:
    """u = 0, a pause per control step; each instance leaves a file built-<k>-<pid>."""

    needs_dynamics = False

    def __init__(self, context, folder, pause=0.002):
        self.pause = pause
        k = len(list(Path(folder).glob("built-*"))) + 1
        (Path(folder) / f"built-{k}-{os.getpid()}").touch()

    def compute(self, x, f, b):
        time.sleep(self.pause)
        return 0.0
'''


def _env() -> dict:
    env = dict(os.environ, CI="1", COLUMNS="200", NO_COLOR="1")
    env.pop("DISPLAY", None)
    env.pop("WAYLAND_DISPLAY", None)
    return env


class Command:
    """An hsmc-mj command in a session of its own (a terminal's process group), its output in files."""

    def __init__(self, tmp_path: Path, *args, env: dict | None = None):
        self.stdout, self.stderr = tmp_path / "stdout.txt", tmp_path / "stderr.txt"
        with open(self.stdout, "w") as out, open(self.stderr, "w") as err:
            self.proc = subprocess.Popen([*hsmc_mj_command(), *map(str, args)], cwd=tmp_path, env=dict(_env(), **(env or {})),
                                         stdout=out, stderr=err, start_new_session=True)
        self.seen: set[int] = set()  # every process of the command, as found while it ran

    def wait_for(self, what: str, condition, timeout: float = 240.0):
        def looking():
            self.seen |= descendants(self.proc.pid)
            return condition()
        return wait_until(looking, what, timeout=timeout, proc=self.proc, poll=0.02)

    def send(self, signum: int) -> None:
        self.seen |= descendants(self.proc.pid)
        if signum == signal.SIGINT:
            os.killpg(self.proc.pid, signum)  # Ctrl-C in a terminal reaches the whole group
        else:
            self.proc.send_signal(signum)

    def finish(self, timeout: float = 120.0) -> tuple[int, str, str]:
        try:
            code = self.proc.wait(timeout=timeout)
        finally:
            if self.proc.poll() is None:
                os.killpg(self.proc.pid, signal.SIGKILL)
        return code, self.stdout.read_text(), self.stderr.read_text()

    def assert_nothing_left(self) -> None:
        wait_until(lambda: not alive(self.seen), f"the command's processes {sorted(alive(self.seen))} to end",
                   timeout=60)


def _children() -> dict[int, int]:
    """pid -> parent pid of every process (from /proc)."""
    out = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            out[int(entry.name)] = int(stat.rsplit(")", 1)[1].split()[1])
    return out


def descendants(pid: int) -> set[int]:
    parents = _children()
    found, todo = set(), [pid]
    while todo:
        p = todo.pop()
        kids = [c for c, pp in parents.items() if pp == p and c not in found]
        found.update(kids)
        todo += kids
    return found


def alive(pids: set[int]) -> set[int]:
    """The pids that are still running (a zombie has ended)."""
    out = set()
    for pid in pids:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if state != "Z":
            out.add(pid)
    return out


def _claim(tmp_path: Path, name: str = "slowclaim", seeds: int = 4) -> Path:
    (tmp_path / "slow.py").write_text(SLOW_PLUGIN)
    body = {"name": name, "initial_state": ["pi/180", 0, 0, 0, 0, 0], "timing": {"duration": 0.5},
            "controller": {"type": "python", "target": "slow.py:Slow", "params": {"folder": str(tmp_path)}},
            "expect": {"over": {"seeds": seeds}, "status": "completed"}}
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(body, sort_keys=False))
    return path


def _built(tmp_path: Path) -> list[Path]:
    return sorted(tmp_path.glob("built-*"))


# ---------------------------------------------------------------------------------------------
# check


@pytest.mark.parametrize("signum", SIGNALS, ids=lambda s: signal.Signals(s).name)
def test_check_stops_every_seed_and_keeps_the_finished_ones_unjudged(tmp_path, signum):
    claim = _claim(tmp_path)
    cmd = Command(tmp_path, "check", claim, "--json", tmp_path / "check.json")
    # built-1 is the claim's own build, built-2 seed 1, built-3 seed 2: seed 1 has finished
    cmd.wait_for("the second seed to start", lambda: len(_built(tmp_path)) >= 3)
    cmd.send(signum)
    code, out, err = cmd.finish()
    assert code == CODES[signum], err
    assert "Traceback" not in err and "FAIL" not in out and "STOPPED" in out
    assert f"interrupted ({signal.Signals(signum).name})" in err
    doc = json.loads((tmp_path / "check.json").read_text())
    (scenario,) = doc["scenarios"]
    assert "not judged" in scenario["interrupted"] and scenario["passed"] is None
    finished = len(scenario["runs"])
    assert 1 <= finished < 4 and finished <= len(_built(tmp_path)) - 2
    assert doc["failed"] == 0
    assert len(_built(tmp_path)) < 1 + 4  # the seeds after the stop never started
    cmd.assert_nothing_left()


def test_check_with_jobs_ends_its_workers_on_sigterm(tmp_path):
    claims = [_claim(tmp_path / d, name=d, seeds=20) for d in ("a", "b") if (tmp_path / d).mkdir() is None]
    cmd = Command(tmp_path, "check", *claims, "--jobs", "2", "--json", tmp_path / "check.json")
    both = lambda: len({p.name.rsplit("-", 1)[1] for d in ("a", "b") for p in _built(tmp_path / d)}) >= 2  # noqa: E731
    cmd.wait_for("both workers to run a seed", both)
    cmd.send(signal.SIGTERM)
    code, out, err = cmd.finish()
    assert code == 143, err
    assert "Traceback" not in err and "interrupted (SIGTERM)" in err
    doc = json.loads((tmp_path / "check.json").read_text())
    assert doc["failed"] == 0 and doc["interrupted"]["signal"] == signal.SIGTERM
    assert len(cmd.seen) >= 2
    cmd.assert_nothing_left()


def test_check_workers_end_when_the_parent_is_killed(tmp_path):
    claims = [_claim(tmp_path / d, name=d, seeds=20) for d in ("a", "b") if (tmp_path / d).mkdir() is None]
    cmd = Command(tmp_path, "check", *claims, "--jobs", "2")
    both = lambda: len({p.name.rsplit("-", 1)[1] for d in ("a", "b") for p in _built(tmp_path / d)}) >= 2  # noqa: E731
    cmd.wait_for("both workers to run a seed", both)
    cmd.send(signal.SIGKILL)
    assert cmd.finish()[0] == -signal.SIGKILL
    assert len(cmd.seen) >= 2
    cmd.assert_nothing_left()  # the forked workers die with their parent (PR_SET_PDEATHSIG)


# ---------------------------------------------------------------------------------------------
# sweep and tune


def _sweep_study(tmp_path: Path, runs: int = 10, duration: float = 2.0) -> Path:
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump({"name": "stops", "base": FIG3, "set": {"timing.duration": duration, "expect": {}},
                                    "axes": [{"key": "seed", "values": list(range(1, runs + 1))}]}))
    return path


def _parts(out: Path) -> list[Path]:
    runs = out / "runs"
    return sorted(p for p in runs.iterdir() if p.name.startswith("part-")) if runs.is_dir() else []


def _temporary(folder: Path) -> list[Path]:
    return [p for p in folder.rglob("*") if p.name.endswith(".tmp")] if folder.exists() else []


@pytest.mark.parametrize("signum", SIGNALS, ids=lambda s: signal.Signals(s).name)
def test_sweep_stops_keeps_its_parts_and_leaves_no_worker(tmp_path, signum):
    out = tmp_path / "out"
    # 60 runs of 10 s: still running when the first part is on disk and the signal comes (a
    # worker reuses each variant's build and a compiled 10 s run takes ~0.1 s: 10 runs could
    # end in the time it takes to see the first part on a busy machine, and did once)
    study = _sweep_study(tmp_path, runs=60, duration=10.0)
    cmd = Command(tmp_path, "sweep", study, "--jobs", "2", "--out", out, "--part-rows", "1", "--no-progress")
    cmd.wait_for("a first results part", lambda: _parts(out))
    cmd.send(signum)
    code, stdout, err = cmd.finish()
    assert code == CODES[signum], err
    assert f"interrupted ({signal.Signals(signum).name}):" in err and "continue with --resume" in err
    assert "Traceback" not in err
    assert _parts(out) and not _temporary(out)
    assert len(cmd.seen) >= 3  # two workers and the resource tracker were there
    cmd.assert_nothing_left()
    if signum != signal.SIGINT:  # the parts a stop leaves do not depend on its signal: one resume
        return
    resumed = subprocess.run([*hsmc_mj_command(), "sweep", str(study), "--jobs", "2", "--out", str(out), "--resume",
                              "--no-progress"], cwd=tmp_path, env=_env(), capture_output=True, text=True, timeout=600)
    assert resumed.returncode == 0, resumed.stderr
    import pyarrow.parquet as pq

    assert sorted(pq.read_table(out / "runs").column("index").to_pylist()) == list(range(60))  # each run once


def test_a_stopped_sweep_ends_without_building_its_plugin_again(tmp_path):
    """A stop ends a sweep whose workers are inside a plug-in's slow build, at once: the report
    of a plug-in's engine and cost per run (which builds the controller once more, in the
    command's own process) is not made after a stop. It was, and the build never ended."""
    out = tmp_path / "out"
    # every build of the law once the first part is on disk waits for a go-ahead that never
    # comes: the workers' runs from there on, and a build in the command's process after them
    law = gated_law(tmp_path, out / "runs" / "part-000000.parquet", tmp_path / "never")
    study = tmp_path / "s.yaml"
    # 200 runs of 2 s on the Python engine (~10-30 ms each): far more than can end before the
    # first part is on disk, after which no run starts
    study.write_text(yaml.safe_dump({"name": "stuck", "base": FIG3, "set": {"timing.duration": 2.0, "expect": {}, "controller": law},
                                     "axes": [{"key": "initial_state.0", "grid": {"start": 0.0, "stop": 0.3, "num": 200}}]}))
    cmd = Command(tmp_path, "sweep", study, "--jobs", "2", "--out", out, "--part-rows", "1", "--no-progress", env=HELD)
    cmd.wait_for("a first results part", lambda: _parts(out))
    cmd.send(signal.SIGTERM)
    code, stdout, err = cmd.finish(timeout=120)
    assert code == 143, err
    assert "interrupted (SIGTERM):" in err and "continue with --resume" in err and "Traceback" not in err
    assert "ran on the" not in stdout  # no engine and cost line: no build after the stop
    assert 1 <= len(_parts(out)) < 200 and not _temporary(out)
    cmd.assert_nothing_left()


def test_sweep_workers_end_when_the_parent_is_killed(tmp_path):
    out = tmp_path / "out"
    cmd = Command(tmp_path, "sweep", _sweep_study(tmp_path, runs=60, duration=10.0), "--jobs", "2", "--out", out,
                  "--part-rows", "1", "--no-progress")
    cmd.wait_for("a first results part", lambda: _parts(out))
    cmd.wait_for("the workers and the resource tracker", lambda: len(descendants(cmd.proc.pid)) >= 3)
    cmd.send(signal.SIGKILL)
    assert cmd.finish()[0] == -signal.SIGKILL
    cmd.assert_nothing_left()  # PR_SET_PDEATHSIG: the workers die with it; the tracker sees its pipe close


def test_tune_stops_on_sigterm_and_leaves_no_worker(tmp_path):
    # long enough to be running when its first part is on disk (a worker reuses each case's build,
    # so 1 s runs finished the whole search before its first part was written): 5 s runs, tol 0
    study = {"name": "tune_stop", "type": "tune", "base": FIG3, "set": {"timing.duration": 5.0, "expect": {}},
             "tune": {"parameters": {"controller.k": [0.5, 3.0]}, "optimizer": {"maxiter": 200, "popsize": 4, "tol": 0}}}
    path = tmp_path / "t.yaml"
    path.write_text(yaml.safe_dump(study))
    out = tmp_path / "out"
    cmd = Command(tmp_path, "tune", path, "--jobs", "2", "--out", out)
    # its search running: the second of ~16 generations (then its population has converged).
    # A first part on disk was no sign of it: parts are written every 256 rows or 10 s, so on
    # a fast machine the first one was the search's last, and the signal came as it ended.
    cmd.wait_for("the search's second generation", lambda: "generation 2:" in cmd.stdout.read_text())
    cmd.send(signal.SIGTERM)
    code, stdout, err = cmd.finish()
    assert code == 143, err
    assert "interrupted (SIGTERM): the finished runs are kept; continue with --resume" in err, err
    assert "Traceback" not in err
    assert any(p.name.startswith("part-") for p in (out / "evaluations").iterdir())
    assert json.loads((out / "tune.json").read_text())["message"] == "interrupted"
    assert not _temporary(out)
    cmd.assert_nothing_left()


#: runs ``hsmc-mj`` (argv) with a SIGTERM sent to itself just before the function named by
#: HSMC_MJ_TEST_SIGNAL_IN first runs: the pool's close (the signal comes before it begins), the
#: pool's shutdown in it, or a tune's tune.json write
_LATE_SIGNAL = """
import os, signal, sys
from hsmc_mj.studies import executors, tune

where = os.environ["HSMC_MJ_TEST_SIGNAL_IN"]
owner, name = {"close": (executors.ProcessExecutor, "close"), "shutdown": (executors.ProcessPoolExecutor, "shutdown"),
               "answer": (tune, "write_text")}[where]
real = getattr(owner, name)
sent = []

def signalled(*args, **kwargs):
    if not sent:
        sent.append(True)
        os.kill(os.getpid(), signal.SIGTERM)
    return real(*args, **kwargs)

setattr(owner, name, signalled)
from hsmc_mj.cli.entry import script
sys.argv = ["hsmc-mj", *sys.argv[1:]]
script()
"""


@pytest.mark.parametrize("where", ["close", "shutdown", "answer"])
def test_a_stop_as_a_tune_ends_keeps_its_answer_and_ends(tmp_path, where):
    """A SIGTERM that comes once the search has ended, as its pool is closed or tune.json is
    written: the command ends (it did not, when the stop cut the pool's shutdown: CI), with
    tune.json whole, its summary printed, and the closing line saying the stop came after
    the search (exit 0: the search's own, as a run's after its loop). Before, a stop in
    tune.json's fsync left no tune.json, and one at the pool's close no summary; one just
    before the close left the pool open, and the exit then raced its manager thread (EBADF,
    exit 1, once)."""
    study = {"name": "tune_late", "type": "tune", "base": FIG3, "set": {"timing.duration": 0.2, "expect": {}},
             "tune": {"parameters": {"controller.k": [0.5, 3.0]}, "optimizer": {"maxiter": 1, "popsize": 2}}}
    path = tmp_path / "t.yaml"
    path.write_text(yaml.safe_dump(study))
    out = tmp_path / "out"
    done = subprocess.run([sys.executable, "-c", _LATE_SIGNAL, "tune", str(path), "--jobs", "1", "--out", str(out)],
                          env=dict(_env(), HSMC_MJ_TEST_SIGNAL_IN=where), capture_output=True, text=True, timeout=240)
    assert done.returncode == 0, done.stderr
    assert "interrupted (SIGTERM): it came after the search had ended" in done.stderr, done.stderr
    assert "Traceback" not in done.stderr
    assert "best cost" in done.stdout, done.stdout
    answer = json.loads((out / "tune.json").read_text())
    assert answer["message"] != "interrupted" and set(answer["best"]) == {"controller.k"}
    assert not _temporary(out)


@pytest.mark.parametrize("where", ["close", "shutdown"])
def test_a_stop_as_a_sweep_ends_prints_its_outcome_and_ends(tmp_path, where):
    """A SIGTERM that comes as a finished sweep's pool is closed: its outcome is printed and
    the closing line says the stop came after the study (exit 0, the study's own); every run
    is on disk. Before, the command ended there with exit 143 and no outcome."""
    study = _sweep_study(tmp_path, runs=2, duration=0.2)
    out = tmp_path / "out"
    done = subprocess.run([sys.executable, "-c", _LATE_SIGNAL, "sweep", str(study), "--jobs", "1", "--out", str(out),
                           "--no-progress"], env=dict(_env(), HSMC_MJ_TEST_SIGNAL_IN=where), capture_output=True,
                          text=True, timeout=240)
    assert done.returncode == 0, done.stderr
    assert "interrupted (SIGTERM): it came after the study had ended" in done.stderr, done.stderr
    assert "Traceback" not in done.stderr and "ran 2 runs" in done.stdout, done.stdout
    import pyarrow.parquet as pq

    assert sorted(pq.read_table(out / "runs").column("index").to_pylist()) == [0, 1]


# ---------------------------------------------------------------------------------------------
# run --realtime, report, replay --web


def _in_pacing_sleep(pid: int) -> bool:
    try:
        return "nanosleep" in Path(f"/proc/{pid}/wchan").read_text()
    except OSError:
        return False


def test_a_paced_run_stops_during_its_pacing_sleep(tmp_path):
    """At a factor of 1e-6 each 1 ms step is paced to 1000 s of wall time: the stop must not
    wait for the sleep to end."""
    report = tmp_path / "r.json"
    cmd = Command(tmp_path, "run", FIG3, "--set", "timing.duration=1", "--realtime", "1e-6", "--record", "none",
                  "--json", report)
    cmd.wait_for("the pacing sleep", lambda: _in_pacing_sleep(cmd.proc.pid))
    cmd.send(signal.SIGINT)
    code, out, err = cmd.finish(timeout=60)
    assert code == 130, err
    assert json.loads(report.read_text())["status"] == "interrupted"
    cmd.assert_nothing_left()


def _held_paper_scenarios(tmp_path: Path, marker: Path) -> Path:
    """The paper's scenarios for ``report``, its first (paper_fig3) held after 50 steps by the
    plug-in law that never returns (tests/data/plugins/faults.py:Stuck, which leaves
    ``marker``), the others as shipped: so the stop comes in the first run, however fast it is
    (waiting for its first rows, a fast machine could reach the second run first)."""
    folder = tmp_path / "scenarios"
    folder.mkdir()
    for name in ("paper_fig3_no_compensator", "paper_fig6_hsmc", "paper_fig6_single_layer"):
        body = yaml.safe_load((SCENARIOS / f"{name}.yaml").read_text())
        body["extends"] = FIG3
        (folder / f"{name}.yaml").write_text(yaml.safe_dump(body, sort_keys=False))
    held = {"extends": FIG3, "name": "paper_fig3", "initial_state": ["pi/180", 0, 0, 0, 0, 0],
            "controller": {"type": "python", "target": f"{PLUGINS / 'faults.py'}:Stuck",
                           "params": {"how": "sleep", "after": 50, "marker": str(marker)}}}
    (folder / "paper_fig3.yaml").write_text(yaml.safe_dump(held, sort_keys=False))
    return folder


def test_report_stops_keeps_the_finished_recording_and_discards_the_others(tmp_path):
    recordings, figures, marker = tmp_path / "rec", tmp_path / "fig", tmp_path / "held"
    cmd = Command(tmp_path, "report", "--recordings", recordings, "--out", figures, "--scenarios",
                  _held_paper_scenarios(tmp_path, marker), "--record", "mcap")
    cmd.wait_for("the first run held in its law", marker.exists)
    cmd.send(signal.SIGTERM)
    code, out, err = cmd.finish()
    assert code == 143, err
    assert "STOPPED" in out and "no figures drawn" in out and "Traceback" not in err
    published = [p for p in recordings.iterdir() if not p.name.startswith(".")]
    assert len(published) == 1 and published[0].suffix == ".mcap"
    from hsmc_mj.recorders.readback import load

    assert load(published[0]).meta["status"] == "interrupted"
    assert not _temporary(recordings) and not [p for p in recordings.iterdir() if p.name.startswith(".")]
    assert not figures.exists() or not list(figures.iterdir())
    cmd.assert_nothing_left()


@pytest.mark.parametrize("signum", SIGNALS, ids=lambda s: signal.Signals(s).name)
def test_replay_web_stops_and_its_server_with_it(tmp_path, signum):
    from conftest import recorded_paper_run

    rrd = recorded_paper_run(tmp_path / "rec", 0.1)["rrd"]
    cmd = Command(tmp_path, "replay", rrd, "--web", "--web-port", "0")
    cmd.wait_for("the URL", lambda: "http" in cmd.stdout.read_text())
    cmd.send(signum)
    code, out, err = cmd.finish()
    assert code == CODES[signum], err
    assert len(cmd.seen) >= 1  # Rerun's server
    cmd.assert_nothing_left()


def test_a_stop_whose_interrupt_a_finalizer_swallowed_still_stops_the_study(tmp_path, monkeypatch):
    """A stop signal's KeyboardInterrupt raised while a ``__del__`` runs is printed and dropped by
    Python (seen in CI: a sweep on SIGINT went on to its end, exit 0); the handler has noted the
    signal, and the study's loop stops at its next row all the same, its rows kept."""
    import gc

    from hsmc_mj.loop import stops
    from hsmc_mj.studies.engine import run_study
    from hsmc_mj.studies.executors import SerialExecutor
    from hsmc_mj.studies.schema import load_study

    monkeypatch.setattr(stops, "_command", [0])

    class Finalized:
        def __del__(self):
            stops._raise(int(signal.SIGINT), None)  # the handler, called as the signal came

    Finalized()
    gc.collect()
    assert stops.stopped()  # noted, though no KeyboardInterrupt reached anyone
    study, path = load_study(_sweep_study(tmp_path, runs=6, duration=0.2))
    outcome = run_study(study, str(path), tmp_path / "out", SerialExecutor(), progress=False, part_rows=1)
    assert outcome.interrupted and outcome.ran == 1


def test_a_stop_while_a_row_is_written_counts_the_row_it_keeps(tmp_path, monkeypatch):
    """A stop whose signal comes while a row is being written (after the writer took it): the
    row is kept, and the count the sweep prints ("ran N runs") counts it ("N of M runs kept"
    comes from the rows on disk; they were one apart, found by an audit)."""
    from hsmc_mj.loop import stops
    from hsmc_mj.studies import results
    from hsmc_mj.studies.engine import run_study
    from hsmc_mj.studies.executors import SerialExecutor
    from hsmc_mj.studies.schema import load_study

    monkeypatch.setattr(stops, "_command", [0])
    monkeypatch.setattr(stops, "_signals", [0])
    monkeypatch.setattr(stops, "_held", [0])
    write = results.ResultWriter.write
    seen = []

    def write_then_signal(self, row):
        write(self, row)
        seen.append(row["index"])
        if len(seen) == 2:  # the signal, as it comes just after the writer took the second row
            stops._raise(int(signal.SIGINT), None)

    monkeypatch.setattr(results.ResultWriter, "write", write_then_signal)
    study, path = load_study(_sweep_study(tmp_path, runs=6, duration=0.2))
    outcome = run_study(study, str(path), tmp_path / "out", SerialExecutor(), progress=False, part_rows=1)
    assert outcome.interrupted and outcome.summary["runs"] == 2 and outcome.ran == 2


def test_a_stop_that_came_while_a_finalizer_ran_prints_no_traceback():
    """The command's hook for exceptions Python cannot raise: a stop signal's KeyboardInterrupt
    in a ``__del__`` (seen in CI: a sweep's SIGTERM while pyarrow's ParquetWriter.__del__ ran
    printed "Exception ignored ... Traceback ... KeyboardInterrupt" above the stop's message)
    is not printed, and the stop is noted; any other exception in a finalizer still is, and so
    is a KeyboardInterrupt there when no stop signal came. A fresh process: the hook is the
    whole interpreter's."""
    import subprocess
    import sys

    code = """
import signal
from hsmc_mj.loop import stops
stops.raise_on_stop()
class Interrupted:
    def __del__(self):
        raise KeyboardInterrupt  # no stop signal came: printed as Python would
class Broken:
    def __del__(self):
        raise ValueError("a real error")
class Stopped:
    def __del__(self):
        stops._raise(int(signal.SIGTERM), None)  # the handler, called as the signal came
Interrupted()
Stopped()
print("stopped", stops.stopped(), stops.command_exit_code(), flush=True)
Broken()
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout == "stopped True 143\n"
    assert done.stderr.count("Exception ignored") == 2, done.stderr
    assert "ValueError: a real error" in done.stderr
    assert done.stderr.count("KeyboardInterrupt") == 1 and "Interrupted.__del__" in done.stderr, done.stderr


def test_a_stop_in_a_held_block_comes_at_its_end():
    """``stops.held``: a stop signal that comes in the block (the calls into concurrent.futures,
    whose Python-level locks a KeyboardInterrupt in the middle would leave taken) raises its
    KeyboardInterrupt when the outermost block ends, not inside, and is noted for the exit
    code; a block with no signal raises nothing; outside ``raise_on_stop`` (library use) the
    block changes nothing. Real signals to a fresh process (the handlers are the whole
    interpreter's)."""
    import subprocess
    import sys

    code = """
import os, signal
from hsmc_mj.loop import stops
with stops.held():
    pass
print("library: nothing held", flush=True)
stops.raise_on_stop()
with stops.held():
    print("quiet block", flush=True)
steps = []
try:
    with stops.held():
        with stops.held():
            os.kill(os.getpid(), signal.SIGHUP)
            steps.append("after the signal")
        steps.append("after the inner block")
    steps.append("after the outer block")
except KeyboardInterrupt:
    steps.append("KeyboardInterrupt")
print(steps, stops.command_exit_code(), flush=True)
try:
    os.kill(os.getpid(), signal.SIGTERM)
    signal.pause()
except KeyboardInterrupt:
    print("unheld: raised at once", flush=True)
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines() == [
        "library: nothing held", "quiet block",
        "['after the signal', 'after the inner block', 'KeyboardInterrupt'] 129",
        "unheld: raised at once"], done.stdout


def test_a_study_pool_survives_a_stop_at_any_point_of_its_waits():
    """A stop signal's KeyboardInterrupt at any bytecode of ``ProcessExecutor.imap`` (its
    submits, its waits, its results) leaves the pool's locks free: a pool kept after each stop
    still gives every row and shuts down (tests/interrupted_pool.py). Before, the waits used
    ``concurrent.futures.wait``, whose Python-level lock loop a KeyboardInterrupt could cut:
    the pool's manager thread then waited forever and a sweep did not end after SIGHUP (CI)."""
    import subprocess
    import sys

    script = Path(__file__).with_name("interrupted_pool.py")
    done = subprocess.run([sys.executable, str(script), "150"], capture_output=True, text=True, timeout=240)
    assert done.returncode == 0, done.stderr
    stopped, word = done.stdout.split()
    assert word == "ok" and int(stopped) >= 100, done.stdout


def test_a_study_pool_closes_and_the_process_exits_after_a_stop_at_any_point_of_its_shutdown():
    """A stop signal's KeyboardInterrupt at any bytecode of the pool's shutdown, from its start
    until it has let go of its lock (tests/interrupted_close.py), leaves the process free to
    exit. Before, ``ProcessExecutor.close`` was not held: a stop that came as the shutdown took
    its lock left it taken, the pool's manager thread waited on it, and so did the exit (a
    tune stopped as its search ended did not end, in CI)."""
    import subprocess
    import sys

    script = Path(__file__).with_name("interrupted_close.py")
    done = subprocess.run([sys.executable, str(script), "120"], capture_output=True, text=True, timeout=240)
    assert done.returncode == 0, done.stderr
    stopped, word = done.stdout.split()
    assert word == "ok" and int(stopped) >= 20, done.stdout


def test_a_stop_while_a_results_part_is_written_waits_for_the_whole_part(tmp_path):
    """A sweep's stop signal that comes while pyarrow writes a results part (here: as its
    writer begins to close) waits for the part's end: the part is whole on disk and counted,
    the stop comes after it, and nothing is printed (it came once inside pyarrow's writer,
    which then closed in its finalizer, on the closed file: "Exception ignored ... Traceback ...
    ValueError: write to closed file" under the stop's message). Real signals, a fresh process."""
    import subprocess
    import sys

    code = f"""
import gc, os, signal
from pathlib import Path
import pyarrow.parquet as pq
from hsmc_mj.loop import stops
from hsmc_mj.studies.results import ResultWriter, read_part
stops.raise_on_stop()
close, sent = pq.ParquetWriter.close, []
def closing(self, *args, **kwargs):
    if not sent:  # the signal as the part's writer begins to close
        sent.append(1)
        os.kill(os.getpid(), signal.SIGTERM)
    return close(self, *args, **kwargs)
pq.ParquetWriter.close = closing
folder = Path({str(tmp_path / "runs")!r})
columns = {{"index": "int", "value": "float"}}
writer = ResultWriter(folder, columns, fmt="parquet")
try:
    writer.write({{"index": 0, "value": 1.5}})
    writer.flush()
    print("not stopped", flush=True)
except KeyboardInterrupt:
    print("stopped after", writer.written, "row", flush=True)
gc.collect()
parts = sorted(folder.glob("part-*"))
print(len(parts), read_part(parts[0], columns), stops.command_exit_code(), flush=True)
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout == "stopped after 1 row\n1 [{'index': 0, 'value': 1.5}] 143\n", (done.stdout, done.stderr)
    assert done.stderr == "", done.stderr


def test_ending_a_busy_pool_waits_for_its_manager_thread(monkeypatch):
    # The exit after a stop runs concurrent.futures' hook, which writes to each live pool
    # manager's wake-up pipe; a manager still closing that pipe made the write EBADF and a tune
    # after SIGTERM exit 1 (CI). The manager is slowed here, so that it is surely still closing
    # when end_pool's own work is done: end_pool must wait for it.
    import time
    from concurrent.futures import ProcessPoolExecutor, process
    from multiprocessing import get_context

    from hsmc_mj.studies.executors import end_pool

    original = process._ExecutorManagerThread.join_executor_internals

    def slow_join(self):
        time.sleep(0.5)
        original(self)

    monkeypatch.setattr(process._ExecutorManagerThread, "join_executor_internals", slow_join)
    pool = ProcessPoolExecutor(1, mp_context=get_context("spawn"))
    pool.submit(time.sleep, 30)
    wait_until(lambda: pool._processes and all(p.is_alive() for p in pool._processes.values()), "the worker")
    manager, wakeup = pool._executor_manager_thread, pool._executor_manager_thread_wakeup
    end_pool(pool)
    assert not manager.is_alive() and wakeup._closed  # (this pool's: others of the worker are their tests')
