"""Live viewing through the real CLI: runs streamed to Rerun (--connect, --spawn, --serve-web)
and compared with the .rrd they also write, a viewer killed mid-run, and --realtime pacing.

The receiving end is Rerun's own CLI, ``rerun --save OUT.rrd --port P --bind 127.0.0.1``: it
listens as a viewer does and writes what it receives, which is then read back with Rerun's
reader (``rerun.chunk.RrdReader``) and with ``hsmc_mj.recorders.readback``."""

from __future__ import annotations

import json
import os
import re
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from hsmc_mj.recorders import readback
from hsmc_mj.viewing.live import free_port, rerun_binary

from conftest import ROOT, SCENARIOS, hsmc_mj_command, run_cli, wait_until

SCENARIO = SCENARIOS / "paper_fig3.yaml"
ENV = dict(os.environ, COLUMNS="200", NO_COLOR="1", CI="1")


def _listening(port: int) -> bool:
    try:
        socket.create_connection(("127.0.0.1", port), 0.2).close()
        return True
    except OSError:
        return False


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)  # a background job may have inherited SIG_IGN


def _saving_server(out: Path, port: int) -> subprocess.Popen:
    """Rerun's CLI saving what it receives on ``port`` to ``out`` (stopped with SIGINT)."""
    proc = subprocess.Popen([rerun_binary(), "--save", str(out), "--port", str(port), "--bind", "127.0.0.1"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=ENV, preexec_fn=_default_sigint)
    wait_until(lambda: _listening(port), f"rerun --save listening on {port}", timeout=60, proc=proc)
    return proc


def _stop(proc: subprocess.Popen, sig=signal.SIGINT) -> None:
    if proc.poll() is None:
        proc.send_signal(sig)
        try:
            proc.wait(60)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(10)


def _entities(path: Path) -> set[str]:
    from rerun.chunk import RrdReader

    return {c.entity_path for c in RrdReader(path).stream()}


def _whole(received: Path) -> Path:
    """What ``rerun --save`` received, as a whole .rrd: stopped by Ctrl-C, it leaves its stream
    without Rerun's footer (which readback requires of a finished file); ``rerun rrd merge``
    reads it with Rerun's own reader and writes it whole (its chunks compacted: the arrays, not
    the batching, are compared here; the batches are counted on the file as received)."""
    whole = received.with_name(received.stem + "-whole.rrd")
    done = subprocess.run([rerun_binary(), "rrd", "merge", str(received), "-o", str(whole)], env=ENV,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    return whole


def _assert_same_recording(received: Path, written: Path) -> None:
    """The stream a viewer got holds the file's entities, blueprint and arrays."""
    from rerun.chunk import RrdReader

    assert _entities(received) == _entities(written)
    assert len(RrdReader(received).blueprints()) == len(RrdReader(written).blueprints()) == 1
    a, b = readback.load(_whole(received)), readback.load(written)  # readback also checks the sealed digests
    for name in ("step", "t", "x", "u", "parts", "layers", "surfaces", "d", "body_pos", "body_quat"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert a.events == b.events and a.meta["run_id"] == b.meta["run_id"]


def test_connect_streams_the_same_recording_as_the_file(tmp_path):
    port = free_port()
    server = _saving_server(tmp_path / "received.rrd", port)
    try:
        proc = run_cli("run", SCENARIO, "--set", "timing.duration=1", "--out", tmp_path / "rec",
                       "--connect", f"rerun+http://127.0.0.1:{port}/proxy", "--json", tmp_path / "r.json")
    finally:
        _stop(server)
    assert proc.returncode in (0, 1), proc.stdout + proc.stderr
    written = next((tmp_path / "rec").glob("*.rrd"))
    assert len(list((tmp_path / "rec").glob("*.mcap"))) == 1  # the files are still written
    _assert_same_recording(tmp_path / "received.rrd", written)
    assert len(readback.load(written).t) == 1001  # 1000 control steps and the end row


def _rows_per_chunk(path: Path) -> tuple[int, float]:
    """The chunks of the control force's entity in an .rrd and their mean number of rows."""
    from rerun.chunk import RrdReader

    sizes = [c.to_record_batch().num_rows for c in RrdReader(path).stream().to_chunks()
             if c.entity_path == "/signals/control/u" and not c.is_static]
    return len(sizes), sum(sizes) / max(len(sizes), 1)


def test_a_real_time_stream_goes_in_batches_and_its_file_is_compacted_as_a_plain_one(tmp_path):
    """At real time, rows come one a millisecond: the viewer gets them in batches (tens of rows
    a chunk, not one or two), and the run's own .rrd is written as a run without a viewer
    writes it (chunks of hundreds of rows or more), within 10% of the plain run's size."""
    port = free_port()
    server = _saving_server(tmp_path / "received.rrd", port)
    try:
        proc = run_cli("run", SCENARIO, "--set", "timing.duration=2", "--out", tmp_path / "rec", "--record", "rrd",
                       "--realtime", "--connect", f"rerun+http://127.0.0.1:{port}/proxy")
    finally:
        _stop(server)
    assert proc.returncode in (0, 1), proc.stdout + proc.stderr
    plain = run_cli("run", SCENARIO, "--set", "timing.duration=2", "--out", tmp_path / "plain", "--record", "rrd")
    assert plain.returncode in (0, 1), plain.stdout + plain.stderr
    written, alone = next((tmp_path / "rec").glob("*.rrd")), next((tmp_path / "plain").glob("*.rrd"))
    _assert_same_recording(tmp_path / "received.rrd", written)
    chunks, rows = _rows_per_chunk(tmp_path / "received.rrd")
    assert rows >= 20, (chunks, rows)  # 2001 rows in batches, not ~2 rows a chunk
    assert _rows_per_chunk(written)[1] >= 256, _rows_per_chunk(written)
    assert written.stat().st_size <= 1.1 * alone.stat().st_size, (written.stat().st_size, alone.stat().st_size)


def test_record_none_with_connect_streams_only(tmp_path):
    port = free_port()
    server = _saving_server(tmp_path / "received.rrd", port)
    try:
        proc = run_cli("run", SCENARIO, "--set", "timing.duration=0.5", "--out", tmp_path / "rec", "--record", "none",
                       "--connect", f"rerun+http://127.0.0.1:{port}/proxy")
    finally:
        _stop(server)
    assert proc.returncode in (0, 1), proc.stdout + proc.stderr
    assert not (tmp_path / "rec").exists() or not any((tmp_path / "rec").iterdir())
    rec = readback.load(_whole(tmp_path / "received.rrd"))
    assert len(rec.t) == 501 and rec.meta["status"] == "completed"


def test_connect_with_nothing_listening_costs_the_run_no_wait_and_writes_the_whole_file(tmp_path):
    """Nothing ever listens at the --connect URL: the stream is dropped at the end rather than
    flushed into the void (Rerun 0.41 waits 5 s to connect and 5 s more to disconnect: the
    command took 10 s more than the run and the slow-run notice blamed the simulation). The
    file is whole and sealed; the command takes about as long as the run."""
    port = free_port()  # free, and nobody listens there: the run's own check finds it so too
    args = ("run", SCENARIO, "--set", "timing.duration=1", "--set", "expect={}", "--record", "rrd", "-q")

    def timed(*extra):
        start = time.monotonic()
        return run_cli(*args, *extra), time.monotonic() - start

    _, plain = timed("--out", tmp_path / "plain")  # the same command without --connect, on the same machine now
    proc, wall = timed("--out", tmp_path / "rec", "--connect", f"rerun+http://127.0.0.1:{port}/proxy")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "nothing listens" in proc.stderr and "slower than real time" not in proc.stderr, proc.stderr
    rec = readback.load(next((tmp_path / "rec").glob("*.rrd")))  # checks the footer and the sealed digests
    assert len(rec.t) == 1001 and rec.meta["status"] == "completed"
    # without the fix Rerun's two 5 s waits added 10 s to the command (not a speed figure: a
    # wait of fixed length, against the same command measured just before, half of it as margin)
    assert wall < plain + 5.0, f"{wall:.1f} s with --connect, {plain:.1f} s without"


def test_viewer_killed_mid_run_leaves_the_run_and_its_files_whole(tmp_path):
    """The receiving server is killed while the (paced) run streams into it: the run goes on
    to its end and writes complete files."""
    port = free_port()
    received = tmp_path / "received.rrd"
    server = _saving_server(received, port)
    cmd = [*hsmc_mj_command(), "run", str(SCENARIO), "--set", "timing.duration=2", "--out", str(tmp_path / "rec"),
           "--connect", f"rerun+http://127.0.0.1:{port}/proxy", "--realtime", "--json", str(tmp_path / "r.json")]
    run = subprocess.Popen(cmd, cwd=ROOT, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        # rows have reached the server: its file grows past the static data and blueprint
        wait_until(lambda: received.exists() and received.stat().st_size > 200_000, "rows streamed to the server",
                   timeout=120, proc=run)
        server.kill()
        server.wait(30)
        out, err = run.communicate(timeout=300)
    finally:
        _stop(server, signal.SIGKILL)
        if run.poll() is None:
            run.kill()
    assert run.returncode in (0, 1), out + err
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["status"] == "completed" and report["end_time"] == 2.0
    rec = readback.load(next((tmp_path / "rec").glob("*.rrd")))
    assert len(rec.t) == 2001 and rec.meta["status"] == "completed"
    readback.load(next((tmp_path / "rec").glob("*.mcap")))


FAKE_RERUN = """#!{python}
# stands in for Rerun's native viewer (which cannot render here): it listens where the
# viewer would, as `rerun --save`, so what the viewer would have received is kept
import os, signal, sys
args = sys.argv[1:]
port = next(a.split("=", 1)[1] if "=" in a else args[i + 1] for i, a in enumerate(args) if a.split("=")[0] == "--port")
with open({argv!r}, "w") as fh:
    fh.write(" ".join(args) + "\\n" + str(os.getpid()))
signal.signal(signal.SIGINT, signal.SIG_DFL)
os.execv({binary!r}, [{binary!r}, "--save", {out!r}, "--port", port, "--bind", "127.0.0.1"])
"""


def test_spawn_starts_the_viewer_as_rr_spawn_does_and_streams_to_it(tmp_path):
    """--spawn runs ``rerun`` from PATH as ``rr.spawn`` does (here a stand-in that saves what it
    gets: the native viewer does not render on this machine) and streams the run into it."""
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    argv, received = tmp_path / "argv.txt", tmp_path / "received.rrd"
    fake = bin_dir / "rerun"
    fake.write_text(FAKE_RERUN.format(python=sys.executable, argv=str(argv), binary=rerun_binary(), out=str(received)))
    fake.chmod(0o755)
    port = free_port()
    # a display, as where a viewer opens its window (the stand-in needs none)
    env = dict(ENV, PATH=f"{bin_dir}{os.pathsep}{ENV['PATH']}", DISPLAY=":0")
    # output to files: the detached viewer inherits them and keeps them open after the run
    with open(tmp_path / "out.txt", "w") as out, open(tmp_path / "err.txt", "w") as err:
        try:
            code = subprocess.run([*hsmc_mj_command(), "run", str(SCENARIO), "--set", "timing.duration=0.5", "--out",
                                   str(tmp_path / "rec"), "--spawn", "--grpc-port", str(port)],
                                  cwd=ROOT, env=env, stdout=out, stderr=err, timeout=300).returncode
        finally:
            pid = int(argv.read_text().split("\n")[1]) if argv.exists() else None
            if pid is not None:
                os.kill(pid, signal.SIGINT)  # it saves what it got and exits
    said = (tmp_path / "out.txt").read_text() + (tmp_path / "err.txt").read_text()
    assert pid is not None and code in (0, 1), said
    assert re.search(rf"--port[ =]{port}\b", argv.read_text()), argv.read_text()
    wait_until(lambda: _pid_gone(pid), "the stand-in viewer to exit", timeout=60)
    _assert_same_recording(received, next((tmp_path / "rec").glob("*.rrd")))


def test_spawn_without_a_display_warns_in_its_own_words_and_the_run_goes_on(tmp_path):
    """Rerun's real native viewer on a machine without a display (DISPLAY and Wayland unset)
    binds its port and dies (winit's EventLoopError): hsmc-mj says so in one paragraph with the
    cause and what to do instead (--serve-web), Rerun's own lines are not shown, and the run
    is recorded whole without waiting on the dead viewer."""
    env = {k: v for k, v in ENV.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET")}
    proc = subprocess.run([*hsmc_mj_command(), "run", str(SCENARIO), "--set", "timing.duration=0.5", "--out",
                           str(tmp_path / "rec"), "--spawn", "--grpc-port", str(free_port())],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode in (0, 1), proc.stdout + proc.stderr
    err = " ".join(proc.stderr.split())
    assert "--spawn: Rerun's native viewer could not start" in err and "no display" in err, proc.stderr
    assert "DISPLAY is set" in err and "--serve-web" in err, proc.stderr  # the cause, the way out
    assert not re.search(r"^(Error:|\S*\d{4}-\d\d-\d\dT)", proc.stderr, re.M), proc.stderr  # none of Rerun's lines
    assert "did not bind" not in err and "slower than real time" not in err, proc.stderr
    rec = readback.load(next((tmp_path / "rec").glob("*.rrd")))
    assert len(rec.t) == 501 and rec.meta["status"] == "completed"


def _pid_gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    try:  # our own child would be a zombie until reaped; it is not ours (detached)
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().split(")")[1].split()[0] == "Z"
    except OSError:
        return True


def test_serve_web_prints_the_url_that_opens_the_live_run_and_serves_on(tmp_path):
    cmd = [*hsmc_mj_command(), "run", str(SCENARIO), "--set", "timing.duration=0.5", "--out", str(tmp_path / "rec"),
           "--serve-web"]
    run = subprocess.Popen(cmd, cwd=ROOT, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                           preexec_fn=_default_sigint)
    lines: list[str] = []
    try:
        def said(pattern):
            line = run.stdout.readline()
            lines.append(line)
            return re.search(pattern, " ".join(lines))

        m = wait_until(lambda: said(r"http://127\.0\.0\.1:(\d+)/\?url=rerun%2Bhttp%3A%2F%2F127\.0\.0\.1%3A(\d+)%2Fproxy"),
                       "the web viewer's URL", timeout=120, proc=run)
        web, grpc = int(m.group(1)), int(m.group(2))
        assert web != 0 and grpc != 0 and _listening(web) and _listening(grpc)
        page = urllib.request.urlopen(f"http://127.0.0.1:{web}/", timeout=30).read().decode()
        assert "<html" in page.lower()
        wait_until(lambda: said(r"still serving it at"), "the run's end", timeout=120, proc=run)
        assert _listening(web) and _listening(grpc)  # serving on after the run
        assert any("recorded" in line for line in lines)
        run.send_signal(signal.SIGINT)
        run.wait(60)
    finally:
        if run.poll() is None:
            run.kill()
            run.wait()
    assert run.returncode in (0, 1), "".join(lines) + run.stderr.read()
    wait_until(lambda: not _listening(web) and not _listening(grpc), "the servers to stop", timeout=60)


def test_serve_web_with_one_port_for_both_is_refused_up_front():
    port = free_port()
    proc = run_cli("run", SCENARIO, "--record", "none", "--serve-web", "--web-port", port, "--grpc-port", port)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "--web-port" in proc.stderr and "--grpc-port" in proc.stderr and "within" not in proc.stderr
    assert "Traceback" not in proc.stderr


def test_serve_web_whose_server_exits_at_once_says_so_with_its_reason(tmp_path):
    """A Rerun CLI that exits before serving (a stand-in: $RERUN_CLI_PATH) is reported with its
    exit code and its own last words, at once, not as a start that timed out."""
    fake = tmp_path / "rerun"
    fake.write_text("#!/bin/sh\nprintf '\\033[31mError:\\033[0m the stand-in cannot serve\\n' >&2\nexit 3\n")
    fake.chmod(0o755)
    proc = subprocess.run([*hsmc_mj_command(), "run", str(SCENARIO), "--record", "none", "--serve-web"], cwd=ROOT,
                          env=dict(ENV, RERUN_CLI_PATH=str(fake)), capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    err = " ".join(proc.stderr.split())
    assert "--serve-web" in err and "exited with code 3" in err, err
    assert "Error: the stand-in cannot serve" in err and "within" not in err and "\x1b" not in err, err


@pytest.mark.parametrize("pace", [["--realtime-factor", "0.5"], ["--realtime", "0.5"], ["--realtime=0.5"]])
def test_realtime_paces_the_run_to_the_wall_clock(tmp_path, monkeypatch, pace):
    """0.6 s of sim time at factor 0.5 takes at least 1.2 s of wall time (a slow machine can
    only make it longer), however the factor is given (``--realtime [FACTOR]``); asked for the
    compiled engine, the JSON says the Python one paced it and why."""
    monkeypatch.setenv("HSMC_MJ_ENGINE", "compiled")
    start = time.monotonic()
    proc = run_cli("run", SCENARIO, "--set", "timing.duration=0.6", "--record", "none", *pace,
                   "--json", tmp_path / "r.json")
    wall = time.monotonic() - start
    assert proc.returncode in (0, 1), proc.stdout + proc.stderr
    assert wall >= 0.6 / 0.5 - 0.02
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["status"] == "completed" and report["engine"] == "python"
    assert "--realtime 0.5" in report["engine_reason"]


@pytest.mark.parametrize("args, option", [
    (["--realtime-factor", "0"], "--realtime-factor"),
    (["--connect", "http://127.0.0.1:9876"], "--connect"),
    (["--connect", "rerun+http://localhost:99999/proxy"], "--connect"),  # port out of range
    (["--connect", "rerun+http://localhost:abc/proxy"], "--connect"),  # port not a number
    (["--connect", "rerun+http:///proxy"], "--connect"),  # no host
    (["--connect", "rerun+http://[::1:9876/proxy"], "--connect"),  # an unclosed IPv6 address
    (["--spawn", "--serve-web"], "--serve-web"),
    (["--web-port", "9090"], "--web-port"),
])
def test_live_options_bad_input_is_one_paragraph_and_exit_2(args, option):
    proc = run_cli("run", SCENARIO, "--record", "none", *args)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert option in proc.stderr and "Traceback" not in proc.stderr


def test_the_slow_run_notice_says_nothing_once_the_run_loop_has_ended(monkeypatch):
    """What follows the loop (the recordings' writers, a live stream's last flush) is not the
    simulation's slowness: once the observers' finish has come, the notice ends silent."""
    import io
    import threading
    from types import SimpleNamespace

    from hsmc_mj.cli import slow

    monkeypatch.setattr(slow, "AFTER", 0.0)
    sim = SimpleNamespace(data=SimpleNamespace(time=0.001), control_period=0.001, steps=1000, timestep=0.001,
                          controller=None, observers=[])
    said = io.StringIO()
    with slow.slow_run_notice(sim, said):
        for obs in list(sim.observers):  # the loop ends (slower than 10x real time so far)
            obs.finish(sim, None)

        def watching():
            return any(t.name == "hsmc-mj slow-run notice" for t in threading.enumerate())

        wait_until(lambda: said.getvalue() or not watching(), "the notice to end or to speak", timeout=60)
        assert said.getvalue() == ""
    assert sim.observers == []
