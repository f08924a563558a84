"""Never publish a broken file, never print PASSED over a failed write.

The failures are real: the CLI runs under a file-size limit (RLIMIT_FSIZE, with SIGXFSZ
ignored, so a write past the limit fails with EFBIG as on a full disk), writes to /dev/full
(ENOSPC), or is given a folder where a file belongs. Then: exit 2 with the reason, naming the
option; no file under the final name, no temporary file left. Files that are written are
synced before they get their name, never replace another recording, and have the mode the
umask gives.
"""

from __future__ import annotations

import json
import os
import resource
import signal
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import SCENARIOS, hsmc_mj_command
from hsmc_mj.recorders import fileio
from hsmc_mj.recorders.readback import load
from hsmc_mj.recorders import files as recorder_files
from hsmc_mj.recorders import make_recorder, pipe_file, rerun_recorder
from hsmc_mj.scenario.runner import prepare, run_setup

FIG3 = SCENARIOS / "paper_fig3.yaml"
SHORT = ("--set", "timing.duration=2")
linux = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="uses Linux's /dev/full")


def cli(*args, fsize: int | None = None, umask: int | None = None, timeout: float = 300, **env) -> subprocess.CompletedProcess:
    """The real CLI; ``fsize``: no file may grow beyond this many bytes (writes fail with EFBIG)."""

    def limits():
        if fsize is not None:
            signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # the write fails instead of killing us
            resource.setrlimit(resource.RLIMIT_FSIZE, (fsize, fsize))
        if umask is not None:
            os.umask(umask)

    full_env = dict(os.environ, CI="1", COLUMNS="200", NO_COLOR="1", **env)
    return subprocess.run([*hsmc_mj_command(), *map(str, args)], env=full_env, capture_output=True, text=True,
                          timeout=timeout, preexec_fn=limits)


def assert_nothing_published(folder: Path) -> None:
    left = sorted(p.name for p in folder.iterdir()) if folder.exists() else []
    assert left == [], left


@pytest.mark.parametrize("record, in_process", [("rrd", "0"), ("mcap", "0"), ("rrd", "1"), ("rrd,mcap", "0")],
                         ids=["rrd-writer", "mcap-writer", "rrd-in-process", "both-writer"])
def test_a_recording_that_hits_a_full_disk_is_an_error_and_no_file(tmp_path, record, in_process):
    """Before: Rerun's file sink logged the error, the truncated .rrd was published and the run
    said PASSED with exit 0. A 2 s run's .rrd is ~0.9 MB and its .mcap ~0.6 MB: 500 kB is too little.
    (The limit covers the writer processes' shared memory file too: the trajectory's 320 kB fit.)"""
    out = tmp_path / "out"
    done = cli("run", FIG3, *SHORT, "--out", out, "--record", record, fsize=500_000, HSMC_MJ_RECORD_IN_PROCESS=in_process)
    assert done.returncode == 2, (done.stdout, done.stderr)
    assert "--out" in done.stderr and "writing the recordings failed" in done.stderr
    assert "File too large" in done.stderr and "Traceback" not in done.stderr
    assert "PASSED" not in done.stdout and "FAILED" not in done.stdout
    assert_nothing_published(out)


def test_a_file_size_limit_below_the_trajectory_records_in_process_and_fails_cleanly(tmp_path):
    """Under 200 kB not even the writer's shared memory file fits: the recording is written in
    this process, and its write fails as clearly."""
    out = tmp_path / "out"
    done = cli("run", FIG3, *SHORT, "--out", out, fsize=200_000)
    assert done.returncode == 2, (done.stdout, done.stderr)
    assert "writing the recordings failed" in done.stderr and "File too large" in done.stderr
    assert "Traceback" not in done.stderr and "PASSED" not in done.stdout
    assert_nothing_published(out)


def test_the_same_run_without_the_limit_records_normally(tmp_path):
    """The control for the test above: the limit, not the run, makes it fail."""
    out = tmp_path / "out"
    done = cli("run", FIG3, *SHORT, "--out", out, "--record", "rrd", fsize=50_000_000)
    assert done.returncode in (0, 1), done.stderr
    (rrd,) = out.iterdir()
    assert load(rrd).step.size == 2001  # every control step and the end row


@pytest.mark.parametrize("option", ["--json", "--trajectory"])
def test_a_folder_given_as_the_output_file_is_refused_before_the_run(tmp_path, option):
    folder = tmp_path / "a_folder"
    folder.mkdir()
    out = tmp_path / "out"
    done = cli("run", FIG3, *SHORT, "--out", out, option, folder)
    assert done.returncode == 2
    assert f"{option}: {folder} is a folder" in done.stderr and "Traceback" not in done.stderr
    assert "PASSED" not in done.stdout and "FAILED" not in done.stdout  # nothing ran
    assert_nothing_published(out)
    assert list(folder.iterdir()) == []


@pytest.mark.parametrize("option", ["--json", "--trajectory"])
def test_an_output_file_below_a_file_is_refused_before_the_run(tmp_path, option):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    done = cli("run", FIG3, *SHORT, "--record", "none", option, blocker / "x.out")
    assert done.returncode == 2
    assert f"{option}: cannot write {blocker / 'x.out'}" in done.stderr
    assert "PASSED" not in done.stdout and "FAILED" not in done.stdout


@linux
@pytest.mark.parametrize("option", ["--json", "--trajectory"])
def test_an_output_file_on_a_full_disk_is_an_error(tmp_path, option):
    """/dev/full refuses every write with ENOSPC, like a full disk; the report is not printed
    as if all went well."""
    done = cli("run", FIG3, *SHORT, "--record", "none", option, "/dev/full")
    assert done.returncode == 2, done.stderr
    assert f"{option}: writing /dev/full failed: No space left on device" in done.stderr
    assert "Traceback" not in done.stderr and "internal error" not in done.stderr
    assert "PASSED" not in done.stdout and "FAILED" not in done.stdout


def test_a_trajectory_beyond_the_file_size_limit_leaves_the_old_file(tmp_path):
    """A 2 s trajectory is ~320 kB: under a 100 kB limit its write fails part way. The CSV
    already there is kept whole, and no temporary file is left."""
    csv = tmp_path / "run.csv"
    csv.write_text("an earlier run\n")
    done = cli("run", FIG3, *SHORT, "--record", "none", "--trajectory", csv, fsize=100_000)
    assert done.returncode == 2, done.stderr
    assert f"--trajectory: writing {csv} failed: File too large" in done.stderr
    assert "PASSED" not in done.stdout and "FAILED" not in done.stdout
    assert csv.read_text() == "an earlier run\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.csv"]


def _mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


@pytest.mark.parametrize("umask", [0o022, 0o027], ids=["umask-022", "umask-027"])
def test_output_files_follow_the_umask(tmp_path, umask):
    out = tmp_path / "out"
    done = cli("run", FIG3, *SHORT, "--out", out, "--json", tmp_path / "r.json", "--trajectory", tmp_path / "t.csv",
               umask=umask)
    assert done.returncode in (0, 1), done.stderr
    recordings = sorted(out.iterdir())
    plotted = cli("plot", recordings[0], "--out", tmp_path / "png", umask=umask)
    assert plotted.returncode == 0, plotted.stderr
    written = [tmp_path / "r.json", tmp_path / "t.csv", *recordings, *(tmp_path / "png").iterdir()]
    assert len(written) == 5 and {p.suffix for p in written} == {".json", ".csv", ".rrd", ".mcap", ".png"}
    assert {p.name: oct(_mode(p)) for p in written} == {p.name: oct(0o666 & ~umask) for p in written}


# -- publishing a finished file ------------------------------------------------------------------
def _pending(folder: Path, data: bytes) -> recorder_files.PendingFile:
    pending = recorder_files.PendingFile(folder / "run-1.rrd", "test")
    pending.tmp.write_bytes(data)
    return pending


def test_a_taken_name_is_never_replaced_nor_returned(tmp_path):
    (tmp_path / "run-1.rrd").write_bytes(b"someone else's")
    first = _pending(tmp_path, b"new data")
    assert first.commit() == tmp_path / "run-1-1.rrd"
    second = _pending(tmp_path, b"more new data")
    assert second.commit() == tmp_path / "run-1-2.rrd"
    assert (tmp_path / "run-1.rrd").read_bytes() == b"someone else's"
    assert (tmp_path / "run-1-1.rrd").read_bytes() == b"new data"
    assert (tmp_path / "run-1-2.rrd").read_bytes() == b"more new data"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_when_every_name_is_taken_the_data_is_kept_and_the_error_says_where(tmp_path, monkeypatch):
    """Before: after 1000 tries the new data was deleted and an existing file returned as the
    recording."""
    monkeypatch.setattr(fileio, "NAME_VARIANTS", 2)
    monkeypatch.setattr(fileio, "RANDOM_VARIANTS", 2)
    monkeypatch.setattr(fileio.secrets, "token_hex", lambda n: "cafe")  # the planted names
    for name in ("run-1.rrd", "run-1-1.rrd", "run-1-2.rrd", "run-1-cafe.rrd"):
        (tmp_path / name).write_bytes(b"planted")
    pending = _pending(tmp_path, b"new data")
    with pytest.raises(fileio.PublishError) as err:
        pending.commit()
    assert str(pending.tmp) in str(err.value) and "every name for run-1.rrd is taken" in str(err.value)
    pending.discard()  # what a failing writer does next: the data stays all the same
    assert pending.tmp.read_bytes() == b"new data"
    assert {p.read_bytes() for p in tmp_path.iterdir() if not p.name.startswith(".")} == {b"planted"}


def test_a_file_is_synced_before_it_gets_its_name(tmp_path, monkeypatch):
    events = []
    real_fsync, real_link = os.fsync, os.link

    def fsync(fd):
        events.append(("fsync", os.path.realpath(f"/proc/self/fd/{fd}") if os.path.isdir("/proc/self/fd") else fd))
        real_fsync(fd)

    def link(src, dst):
        events.append(("link", str(src)))
        real_link(src, dst)

    monkeypatch.setattr(fileio.os, "fsync", fsync)
    monkeypatch.setattr(fileio.os, "link", link)
    pending = _pending(tmp_path, b"data")
    tmp = str(pending.tmp)
    pending.commit()
    assert [e[0] for e in events][:2] == ["fsync", "link"] and events[1] == ("link", tmp)
    if os.path.isdir("/proc/self/fd"):
        assert events[0] == ("fsync", tmp)
    assert ("fsync", str(tmp_path)) in events[2:] or not os.path.isdir("/proc/self/fd")  # the new name too


def test_a_failed_write_atomic_keeps_the_old_file(tmp_path):
    target = tmp_path / "report.json"
    target.write_text('{"old": true}')

    def failing(fh):
        fh.write('{"new": ')
        raise OSError(28, "No space left on device")

    with pytest.raises(OSError):
        fileio.write_atomic(target, failing)
    assert json.loads(target.read_text()) == {"old": True}
    assert [p.name for p in tmp_path.iterdir()] == ["report.json"]


def test_without_a_named_pipe_rerun_writes_the_file_and_its_end_is_checked(tmp_path, monkeypatch):
    """Where no pipe can be opened by name, Rerun's file sink writes the .rrd itself; closing
    checks that the file ends with the stream's footer (a write that failed leaves none)."""
    monkeypatch.setenv("HSMC_MJ_RECORD_IN_PROCESS", "1")
    monkeypatch.setattr(pipe_file, "available", lambda: False)
    setup, resolved = prepare(FIG3, ["timing.duration=0.5"])
    rec = make_recorder(setup, resolved, tmp_path, ("rrd",))
    run_setup(setup, resolved)
    (path,) = rec.paths
    assert load(path).step.size == 501
    truncated = tmp_path / "truncated.rrd"
    truncated.write_bytes(path.read_bytes()[:-100])
    with pytest.raises(OSError, match="no footer"):
        rerun_recorder._check_footer(truncated)


def test_a_figure_that_cannot_be_written_is_an_error_and_no_file(tmp_path):
    """A run's PNG is ~100 kB: under a 20 kB limit its write fails; exit 2 naming --out and the
    file, nothing left in the folder."""
    out = tmp_path / "out"
    assert cli("run", FIG3, *SHORT, "--out", out, "--record", "mcap").returncode in (0, 1)
    (recording,) = out.iterdir()
    png = tmp_path / "png"
    done = cli("plot", recording, "--out", png, fsize=20_000)
    assert done.returncode == 2, done.stderr
    assert f"--out: writing {png / (recording.stem + '.png')} failed: File too large" in done.stderr
    assert "Traceback" not in done.stderr and "internal error" not in done.stderr
    assert list(png.iterdir()) == []
