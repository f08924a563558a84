"""Stops never lose a run: SIGINT (to the process or its whole process group, once or twice),
SIGTERM or SIGHUP at any moment of a recorded run -- before its first step, while it
simulates, after its loop while the files are finished -- and the run prints its summary,
writes --json, exits 130/143/129 (its own code if its loop had completed) and leaves one
complete .rrd and .mcap holding every row up to the stop, which ``readback.load``, ``rerun rrd
verify`` and the mcap reader accept; no temporary file is left.

Every signal is sent once something observable shows the moment: the recordings' temporary
files exist (the run is about to start), the MCAP has rows (the run is simulating), the .rrd
starts growing when the files are written in-process (the loop has ended), or the run's
process sleeps waiting for its writer after rows were written (the loop has ended).
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from conftest import SCENARIOS, hsmc_mj_command, wait_until
from hsmc_mj.loop import stops
from hsmc_mj.recorders.readback import load

FIG3 = SCENARIOS / "paper_fig3.yaml"
RERUN = Path(sys.executable).with_name("rerun")
CODES = {signal.SIGINT: 130, signal.SIGTERM: 143, signal.SIGHUP: 129}
linux = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the forked writer and /proc are Linux's")


def _env(**extra) -> dict:
    env = dict(os.environ, CI="1", COLUMNS="200", NO_COLOR="1", **extra)
    env.pop("DISPLAY", None)
    env.pop("WAYLAND_DISPLAY", None)
    return env


class Run:
    """``hsmc-mj run`` of paper_fig3 in a session of its own (a terminal's process group)."""

    def __init__(self, tmp_path: Path, duration: float, *args: str, **env):
        self.out, self.report = tmp_path / "out", tmp_path / "report.json"
        cmd = [*hsmc_mj_command(), "run", str(FIG3), "--set", f"timing.duration={duration}", *args,
               "--out", str(self.out), "--json", str(self.report)]
        self.proc = subprocess.Popen(cmd, env=_env(**env), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                     text=True, start_new_session=True)

    def wait_for(self, what: str, condition, timeout: float = 180.0):
        """Poll ``condition`` until it holds (the run must still be going); its value."""
        return wait_until(condition, what, timeout=timeout, proc=self.proc, poll=0.01)

    def temporary(self, suffix: str) -> int | None:
        """Size of the recording's temporary file of this format (None while there is none)."""
        if not self.out.is_dir():
            return None
        for p in self.out.iterdir():
            if p.name.startswith(".") and p.name.endswith(".tmp") and f"{suffix}." in p.name:
                try:
                    return p.stat().st_size
                except FileNotFoundError:
                    return None
        return None

    def send(self, *signals: int, group: bool = True) -> None:
        for s in signals:  # back to back: the second comes while the first is being handled
            if group:
                os.killpg(self.proc.pid, s)
            else:
                self.proc.send_signal(s)

    def finish(self, timeout: float = 300.0) -> tuple[int, str, str]:
        try:
            out, err = self.proc.communicate(timeout=timeout)
        finally:
            if self.proc.poll() is None:
                os.killpg(self.proc.pid, signal.SIGKILL)
        return self.proc.returncode, out, err

    def children(self) -> list[int]:
        """The run's child processes (its writers)."""
        found = []
        for stat in Path("/proc").glob("[0-9]*/stat"):
            try:
                fields = stat.read_text().rsplit(")", 1)[1].split()
            except (FileNotFoundError, ProcessLookupError, IndexError):
                continue
            if int(fields[1]) == self.proc.pid:
                found.append(int(stat.parent.name))
        return found

    def sleeping(self) -> bool:
        """The run's process is asleep (waits for its writer), ten samples over 20 ms in a row
        (a simulating loop is never asleep that long: it only computes)."""
        for _ in range(10):
            try:
                stat = Path(f"/proc/{self.proc.pid}/stat").read_text()
            except FileNotFoundError:
                return False
            if stat.rsplit(")", 1)[1].split()[0] != "S":
                return False
            time.sleep(0.002)
        return True


def check_complete(run: Run, code: int, out: str, err: str, signum: int, stopped: bool) -> int:
    """The contract; returns the recordings' number of rows."""
    report = json.loads(run.report.read_text())
    assert report["status"] == ("interrupted" if stopped else "completed"), (report["status"], err)
    closing = f"interrupted ({signal.Signals(signum).name})"  # the last line, the same for every signal
    if stopped:
        assert report["reason"].startswith(f"{closing} at t = ")
        assert code == CODES[signum], err
        assert err.splitlines()[-1] == closing, err
    else:
        assert code == (0 if report["passed"] else 1), err
        assert err.splitlines()[-1] == f"{closing}: {stops.AFTER_THE_LOOP}", err
    assert f"paper_fig3: {'PASSED' if report['passed'] else 'FAILED'}" in out  # the summary
    assert "recorded " in out and "Traceback" not in err
    files = sorted(run.out.iterdir())
    assert not [p for p in files if p.name.startswith(".")], files  # no temporary file left
    (rrd,) = [p for p in files if p.suffix == ".rrd"]
    (mcap,) = [p for p in files if p.suffix == ".mcap"]
    verify = subprocess.run([str(RERUN), "rrd", "verify", str(rrd)], env=_env(), capture_output=True, text=True, timeout=300)
    assert verify.returncode == 0, verify.stderr
    with open(mcap, "rb") as fh:  # the mcap reader, every chunk's CRC checked
        messages = sum(1 for _ in make_reader(fh, validate_crcs=True).iter_messages())
    a, b = load(rrd), load(mcap)
    k = a.step.size
    assert b.step.size == k and messages >= 2 * k + 1  # /signals and /tf per row, the scene
    np.testing.assert_array_equal(a.step, np.arange(k))
    np.testing.assert_array_equal(a.x, b.x)
    assert a.meta["status"] == b.meta["status"] == report["status"]
    assert a.meta["end_time"] == pytest.approx(report["end_time"])
    if not stopped:
        assert k == round(report["end_time"] / 1e-3) + 1  # every row of the whole run, and its end row
    return k


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP], ids=["sigint", "sigterm", "sighup"])
def test_a_stop_before_the_first_step_leaves_empty_readable_recordings(tmp_path, signum):
    """A stop signal as soon as the recordings exist, before the loop: 0 rows, still whole files.
    The run is paced to a millionth of real time (each 1 ms step 1000 s of wall time), so that
    it is still at its first step when the signal comes, however late that is."""
    run = Run(tmp_path, 30, "--realtime", "1e-6")
    run.wait_for("the recordings' temporary files", lambda: run.temporary(".mcap") is not None)
    run.send(signum, group=False)
    code, out, err = run.finish()
    k = check_complete(run, code, out, err, signum, stopped=True)
    assert k <= 2  # at most the first step's row and the end row


@pytest.mark.parametrize("signals, group", [
    ((signal.SIGINT,), False),
    ((signal.SIGINT, signal.SIGINT), True),  # a terminal's double Ctrl-C
    ((signal.SIGTERM,), True),
    ((signal.SIGHUP, signal.SIGINT), True),
], ids=["sigint", "double-sigint-group", "sigterm-group", "sighup-then-sigint"])
def test_a_stop_while_simulating_keeps_every_row_so_far(tmp_path, signals, group):
    # a run far longer than the test: its rows on the disk (the MCAP's first chunk, ~2000
    # rows, after ~10 kB of header and schemas) show that it simulates
    run = Run(tmp_path, 300, HSMC_MJ_ENGINE="python")
    run.wait_for("rows in the MCAP", lambda: (run.temporary(".mcap") or 0) > 30_000)
    run.send(*signals, group=group)
    code, out, err = run.finish()
    # the first signal handled is the one the run names: sent back to back, two signals reach a
    # process of several threads in either order on a loaded machine (a thread the kernel gives
    # the first may not run before the main thread takes the second: seen once in CI)
    first = re.match(r"hsmc-mj: (SIG[A-Z]+): stopping the run", err)
    assert first and first.group(1) in {s.name for s in signals}, err
    if len(set(signals)) > 1:  # (two of one signal may merge into one: the kernel does not queue them)
        assert re.search(r"^hsmc-mj: SIG[A-Z]+: still finishing the recordings", err, re.M), err
    k = check_complete(run, code, out, err, signal.Signals[first.group(1)], stopped=True)
    assert 1000 < k < 300_000


@pytest.mark.usefixtures("compiled_engine")
def test_a_stop_reaches_the_compiled_loop(tmp_path):
    """The compiled loop checks for a stop between its chunks: a long run stops at once."""
    run = Run(tmp_path, 400, "--set", "timing.integrator=implicit", HSMC_MJ_ENGINE="compiled")
    run.wait_for("the recordings' temporary files", lambda: run.temporary(".mcap") is not None)
    run.send(signal.SIGINT, signal.SIGINT)
    code, out, err = run.finish()
    assert check_complete(run, code, out, err, signal.SIGINT, stopped=True) < 400_000


@pytest.mark.usefixtures("compiled_engine")
@pytest.mark.parametrize("signals", [(signal.SIGINT, signal.SIGINT), (signal.SIGTERM,)], ids=["double-sigint", "sigterm"])
def test_a_stop_after_the_loop_finishes_the_files_written_in_process(tmp_path, signals):
    """Written in this process, the files start only when the loop has ended: a stop then is
    too late to stop the run, and must not cut its files. 120 s of rows: writing them takes
    ~0.5 s, the window in which the signals must come (measured; 15 s of rows gave ~0.14 s)."""
    run = Run(tmp_path, 120, HSMC_MJ_RECORD_IN_PROCESS="1", HSMC_MJ_ENGINE="compiled")
    run.wait_for("the .rrd being written", lambda: (run.temporary(".rrd") or 0) > 0)
    assert run.temporary(".mcap") is not None, "the files were published before the signals could come"
    run.send(*signals)
    code, out, err = run.finish()
    assert check_complete(run, code, out, err, signals[0], stopped=False) == 120_001
    assert "max |x|" in out  # the whole summary
    assert "the run had ended already" in err and "stopping the run" not in err, err  # says what happens


@linux
@pytest.mark.usefixtures("compiled_engine")
def test_a_stop_after_the_loop_waits_for_the_writer_process(tmp_path):
    """The issue's case: a long run whose writer processes are still busy after the loop. The
    writers are held (SIGSTOP: a writer that has fallen behind, whatever the machine's speed:
    on a fast one they keep up with the loop) as soon as they are there, forked before the
    model is built: the job the run sends them (~9 kB) waits in their sockets, and they cannot
    end before the run's end message, so they are held whatever the timing (held once the MCAP
    had rows, they were sometimes ~0.3 s from done). The run's loop ends and its process sleeps
    waiting for them; a double Ctrl-C to the process group then comes while it waits, the
    writers go on (SIGCONT) and the files are finished."""
    run = Run(tmp_path, 60, "--set", "timing.integrator=implicit", HSMC_MJ_ENGINE="compiled")
    writers = run.wait_for("both writer processes", lambda: sorted(run.children()) if len(run.children()) == 2 else None)
    for pid in writers:
        os.kill(pid, signal.SIGSTOP)
    try:
        run.wait_for("the run waiting for its writers", run.sleeping)
        run.send(signal.SIGINT, signal.SIGINT)  # (the held writers ignore it, as they would running)
    finally:
        for pid in writers:
            os.kill(pid, signal.SIGCONT)
    code, out, err = run.finish()
    assert check_complete(run, code, out, err, signal.SIGINT, stopped=False) == 60_001
    assert "the run had ended already" in err and "stopping the run" not in err, err


def test_a_run_that_diverges_at_its_first_step_leaves_readable_recordings(tmp_path):
    """x1 = 2 rad is beyond the angle limit (pi/2) at t = 0: only the end row (the state at
    t = 0), and the recordings load with the run's column widths."""
    out = tmp_path / "out"
    done = subprocess.run([*hsmc_mj_command(), "run", str(FIG3), "--set", "initial_state=[2, 0, 0, 0, 0, 0]",
                           "--out", str(out)], env=_env(), capture_output=True, text=True, timeout=300)
    assert done.returncode == 1, done.stderr
    loaded = [load(p) for p in sorted(out.iterdir())]
    assert [r.format for r in loaded] == ["mcap", "rrd"]
    for r in loaded:
        assert r.meta["status"] == "diverged" and r.meta["end_time"] == 0
        assert (r.step.size, r.x.shape, r.u.shape, r.parts.shape, r.layers.shape, r.surfaces.shape, r.d.shape) == (
            1, (1, 6), (1,), (1, 3), (1, 3), (1, 3), (1, 3))
        assert r.x[0, 0] == 2.0


def test_a_recording_without_rows_loads_with_the_runs_widths(tmp_path):
    """A recording closed before any row (an .rrd then has no signal chunk to take the widths
    from: readback raised IndexError) loads as empty arrays of the run's widths."""
    from hsmc_mj.recorders import make_recorder
    from hsmc_mj.scenario.runner import prepare

    setup, resolved = prepare(FIG3, [])
    rec = make_recorder(setup, resolved, tmp_path, ("rrd", "mcap"))
    rec.info.status, rec.info.end_time = "interrupted", 0.0
    for sink in rec.sinks:
        sink.open(setup.simulation, rec.info)
        sink.close(rec.info, [])
        r = load(sink.publish())
        assert (r.step.size, r.x.shape, r.u.shape, r.parts.shape, r.layers.shape, r.surfaces.shape, r.d.shape) == (
            0, (0, 6), (0,), (0, 3), (0, 3), (0, 3), (0, 3))


def test_a_ctrl_c_while_the_command_line_loads_is_one_line_and_exit_130(monkeypatch, capsys):
    """A Ctrl-C in the few hundred ms the console script spends importing the command line
    (before any handler is installed) ends it like a stop: 'interrupted (SIGINT)', exit 130, no traceback.
    The import is made to be interrupted: a signal's timing could not choose that moment."""
    import types

    from hsmc_mj.cli import entry

    class Loading(types.ModuleType):
        def __getattr__(self, name):
            raise KeyboardInterrupt

    monkeypatch.setitem(sys.modules, "hsmc_mj.cli.app", Loading("hsmc_mj.cli.app"))
    with pytest.raises(SystemExit) as stop:
        entry.main()
    assert stop.value.code == 130
    assert capsys.readouterr().err == "interrupted (SIGINT)\n"


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP], ids=["sigterm", "sighup"])
def test_a_sigterm_or_sighup_while_the_command_line_loads_names_its_signal(monkeypatch, capsys, signum):
    """SIGTERM and SIGHUP before the command's own handlers (entry's): the closing line that
    Ctrl-C gives, naming the signal, and 128 + its number. The handler is called as Python
    calls it (a real signal could not choose that moment)."""
    from hsmc_mj.cli import entry

    installed = {}
    monkeypatch.setattr(signal, "signal", lambda s, handler: installed.setdefault(s, handler))
    entry._stop_signals_raise()
    with pytest.raises(SystemExit) as stop:
        installed[signum](signum, None)
    assert stop.value.code == CODES[signum]
    assert capsys.readouterr().err == f"interrupted ({signal.Signals(signum).name})\n"
