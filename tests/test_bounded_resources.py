"""Bounded resources (issue 23 part 5): ``--jobs`` capped by the cores this process may use
(``taskset`` narrows them for real), by the runs there are and by the memory available, with
a note; a study that would not fit in memory refused before it starts; a Ray address that
accepts connections and never answers a clear error within a bound (a real local TCP server);
a recordings' writer process that stops answering (SIGSTOP) named, and the run ended.
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
from pathlib import Path

import pytest
import yaml

from hsmc_mj.errors import ScenarioError
from hsmc_mj.studies.resources import WORKER_BYTES, available_memory, plan_jobs

from conftest import SCENARIOS, hsmc_mj_command
from test_command_stops import descendants
from test_hostile_input import assert_clear_error, bounded_cli

FIG3 = str(SCENARIOS / "paper_fig3.yaml")


def _study(tmp_path: Path, runs: int, **extra) -> Path:
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump({"name": "bounded", "base": FIG3, "set": {"timing.duration": 0.01, "expect": {}},
                                    "axes": [{"key": "seed", "values": list(range(1, runs + 1))}], **extra}))
    return path


def _cores() -> int:
    return len(os.sched_getaffinity(0))


@pytest.mark.parametrize("runs", [1, 3])
def test_jobs_1000_is_capped_by_cores_and_runs_with_a_note(tmp_path, runs):
    proc = bounded_cli("sweep", _study(tmp_path, runs), "--jobs", "1000", "--no-progress", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    expected = min(_cores(), runs)
    assert f"note: --jobs 1000 capped to {expected} by" in proc.stderr
    assert f"{runs} runs on {expected} worker(s)" in proc.stdout


@pytest.mark.skipif(shutil.which("taskset") is None, reason="needs taskset (util-linux)")
def test_jobs_are_capped_by_the_cpu_affinity_taskset_gives(tmp_path):
    env = {**os.environ, "COLUMNS": "200", "NO_COLOR": "1", "CI": "1"}
    proc = subprocess.run(["taskset", "-c", "0", *hsmc_mj_command(), "sweep", str(_study(tmp_path, 4)), "--jobs", "8",
                           "--no-progress"], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "capped to 1 by the 1 core(s)" in proc.stderr
    assert "4 runs on 1 worker(s) (processes)" in proc.stdout


def test_check_jobs_are_capped_by_the_files(tmp_path):
    proc = bounded_cli("check", FIG3, "--set", "timing.duration=0.01", "--jobs", "64", cwd=tmp_path)
    assert proc.returncode in (0, 1), proc.stderr
    assert "note: --jobs 64 capped to 1 by" in proc.stderr


def test_a_study_whose_one_worker_would_not_fit_in_memory_is_refused():
    free = available_memory()
    assert free is not None
    with pytest.raises(ScenarioError) as info:
        plan_jobs(2, 10, 2 * free, print)  # a run's trajectory twice the memory available now
    assert str(info.value).startswith("--jobs") and "available now" in str(info.value)


def test_workers_are_capped_to_what_memory_holds(tmp_path):
    free = available_memory()
    notes: list[str] = []
    per_run = int(free * 0.6) - WORKER_BYTES  # one worker fits with room to spare, two do not
    assert plan_jobs(2, 10, per_run, notes.append) == 1
    assert "of memory available" in notes[0]


def test_a_ray_address_that_accepts_and_never_answers_is_a_clear_error(tmp_path):
    pytest.importorskip("ray", reason="ray is not installed (pip install 'hsmc-mj[ray]')")
    server = socket.create_server(("127.0.0.1", 0))
    port = server.getsockname()[1]
    held: list[socket.socket] = []
    stop = threading.Event()

    def accept_and_hold():  # accepts every connection and never sends a byte
        server.settimeout(0.2)
        while not stop.is_set():
            try:
                held.append(server.accept()[0])
            except TimeoutError:
                continue

    thread = threading.Thread(target=accept_and_hold, daemon=True)
    thread.start()
    try:
        proc = bounded_cli("sweep", _study(tmp_path, 2), "--executor", "ray", "--address", f"127.0.0.1:{port}",
                           "--no-progress", cwd=tmp_path, timeout=120)
    finally:
        stop.set()
        thread.join(5)
        for conn in held:
            conn.close()
        server.close()
    assert held, "the command never connected"
    assert_clear_error(proc, "--address", f"127.0.0.1:{port}", "accepts connections but did not answer")
    assert not (tmp_path / "study-results").exists()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the forked writers and /proc are Linux's")
def test_a_writer_process_that_stops_answering_is_named_and_the_run_ends(tmp_path):
    """SIGSTOP one of the recordings' writer processes while the run records: the run ends
    within a bound (here: the writer seen stopped for 10 s) with exit 2 naming that writer, no
    file of the run under a final name and no temporary file, and no process left."""
    from test_command_stops import Command, alive

    out = tmp_path / "out"
    cmd = Command(tmp_path, "run", FIG3, "--set", "timing.duration=20", "--out", out, "-q")
    # one writer held as soon as both are there (forked before the model is built; the job
    # waits in its socket, and it cannot end before the run's end message): held only once
    # the MCAP had rows, a writer could have written them all and ended first (~0.3 s margin)
    writers = cmd.wait_for("both writer processes", lambda: len(found := descendants(cmd.proc.pid)) == 2 and sorted(found))
    os.kill(writers[0], signal.SIGSTOP)
    try:
        code, stdout, err = cmd.finish(timeout=600)
    finally:
        if alive({writers[0]}):
            os.kill(writers[0], signal.SIGCONT)
    assert code == 2, err
    message = " ".join(err.split())
    assert f"writer process (pid {writers[0]})" in message and "stopped" in message and "Traceback" not in err
    assert list(out.iterdir()) == []
    cmd.assert_nothing_left()
