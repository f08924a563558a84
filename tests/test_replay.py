"""`hsmc-mj replay`: the web viewer's servers (ports, address, stopping) and an MCAP shown
through an .rrd of the same rows and view. The browser itself: tests/test_web_viewer.py."""

from __future__ import annotations

import os
import re
import signal
import socket
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import hsmc_mj_command, recorded_paper_run, wait_until
from test_web_viewer import ENV, _lines, _next, listening
from hsmc_mj.recorders.readback import blueprint_views, load
from hsmc_mj.viewing.to_rrd import rrd_from, stepped_model

ANY_URL = re.compile(r"^http://(\S+?):(\d+)/\?url=rerun%2Bhttp%3A%2F%2F(\S+?)%3A(\d+)%2Fproxy$")


@pytest.fixture(scope="module")
def run_files(tmp_path_factory) -> dict[str, Path]:
    return recorded_paper_run(tmp_path_factory.mktemp("replay"), 0.5, ENV)


def _replay(*args) -> subprocess.CompletedProcess:
    return subprocess.run([*hsmc_mj_command(), "replay", *map(str, args)], env=ENV, capture_output=True, text=True,
                          timeout=120)


def test_bad_bind_and_ports_are_one_paragraph_errors_with_exit_2(run_files):
    rrd = run_files["rrd"]
    for bind in ("localhost:80", "203.0.113.7"):  # not an IP address; not one of this machine's
        done = _replay(rrd, "--web", "--bind", bind)
        assert done.returncode == 2, done.stderr
        assert "--bind" in done.stderr and bind in done.stderr and "Traceback" not in done.stderr
        assert len(done.stderr.strip().splitlines()) == 1
    with socket.socket() as taken:  # a port some other program listens on
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        for option in ("--web-port", "--grpc-port"):
            done = _replay(rrd, "--web", option, port)
            assert done.returncode == 2, done.stderr
            assert option in done.stderr and f"port {port}" in done.stderr and "Traceback" not in done.stderr
    done = _replay(rrd, "--web", "--web-port", 70000)
    assert done.returncode == 2 and "--web-port" in done.stderr


def _serve(rrd: Path, *args, env: dict | None = None) -> tuple[subprocess.Popen, str]:
    proc = subprocess.Popen([*hsmc_mj_command(), "replay", str(rrd), "--web", "--web-port", "0", *args], env=env or ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, start_new_session=True)
    url = _next(_lines(proc.stdout), ANY_URL.match, time.monotonic() + 120, "viewer URL")
    return proc, url


def _ipv6_loopback() -> bool:
    try:
        with socket.socket(socket.AF_INET6) as s:
            s.bind(("::1", 0))
        return True
    except OSError:
        return False


# (--bind, the host in the URL, the listening address as /proc/net/tcp* writes it)
BINDS = [("0.0.0.0", "127.0.0.1", "00000000"),
         pytest.param("::1", "[::1]", "00000000000000000000000001000000",
                      marks=pytest.mark.skipif(not _ipv6_loopback(), reason="no IPv6 loopback here"))]


@pytest.mark.parametrize("bind, host, address", BINDS)
def test_bind_then_sigterm_stops_both_servers(run_files, bind, host, address):
    """Both servers listen on --bind (every interface, or IPv6's loopback), the URL names a host
    a browser here can open; SIGTERM stops them, exit 143."""
    from urllib.parse import quote

    proc, url = _serve(run_files["rrd"], "--bind", bind)
    try:
        url_host, web, grpc_host, grpc = ANY_URL.match(url).groups()
        assert url_host == host and grpc_host == quote(host, safe="")
        for port in (int(web), int(grpc)):
            assert listening(port) == {address}
    finally:
        os.kill(proc.pid, signal.SIGTERM)
        code = proc.wait(timeout=60)
    assert code == 128 + signal.SIGTERM
    wait_until(lambda: not listening(int(web)) and not listening(int(grpc)), "both servers to stop", timeout=30)


def test_rerun_dies_with_a_killed_replay(run_files, tmp_path):
    """Even SIGKILL, which no handler sees, leaves no Rerun server behind (Linux), and a replay
    of an .rrd no temporary folder (it made an empty one that only its own end removed)."""
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    proc, url = _serve(run_files["rrd"], "--grpc-port", "0", env={**ENV, "TMPDIR": str(tmp)})
    _, web, _, grpc = ANY_URL.match(url).groups()
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    wait_until(lambda: not listening(int(web)) and not listening(int(grpc)), "Rerun to stop with its parent", timeout=30)
    assert not [p.name for p in tmp.iterdir() if p.name.startswith("hsmc-mj-")], list(tmp.iterdir())


def test_an_mcap_rewritten_as_rrd_has_the_rrds_arrays_blueprint_and_geometry(run_files, tmp_path):
    """What `replay RUN.mcap` serves: the MCAP's rows through RrdSink, so the same arrays load
    back, with the same views and the same bodies as the run's own .rrd."""
    from rerun.chunk import RrdReader

    mcap, rrd = load(run_files["mcap"]), load(run_files["rrd"])
    model, why = stepped_model(mcap)
    assert model is not None, why
    out = rrd_from(mcap, tmp_path / "from_mcap.rrd", model)
    again = load(out)  # verified: its sealed digest matches its rows
    for name in ("step", "x", "u", "parts", "layers", "surfaces", "d", "body_pos", "body_quat"):
        np.testing.assert_array_equal(getattr(again, name), getattr(rrd, name), err_msg=name)
    np.testing.assert_array_equal(again.t, rrd.t)
    assert again.events == rrd.events and again.body_names == rrd.body_names
    assert {k: again.meta[k] for k in ("scenario", "run_id", "status", "seed")} == \
           {k: rrd.meta[k] for k in ("scenario", "run_id", "status", "seed")}
    assert sorted(blueprint_views(out)) == sorted(blueprint_views(run_files["rrd"]))

    def geoms(path):
        return sorted(c.entity_path for c in RrdReader(path).stream().to_chunks() if c.is_static and "/geoms/" in c.entity_path)

    assert geoms(out) == geoms(run_files["rrd"]) and geoms(out)
    assert [p.name for p in tmp_path.iterdir()] == ["from_mcap.rrd"]  # no temporary file left


def test_replay_without_a_display_offers_rerun_itself_for_an_rrd_only(run_files):
    """Without a display, replay suggested `rerun X.mcap` as the same thing for an MCAP too; Rerun
    opens an MCAP as its raw topics, not the run's entities and blueprint that `hsmc-mj replay`
    shows through a temporary .rrd. The `rerun FILE` alternative is offered for an .rrd only."""
    for fmt, path in run_files.items():
        done = _replay(path)
        err = " ".join(done.stderr.split())
        assert done.returncode == 1 and "no display here" in err and f"`hsmc-mj replay {path}`" in err, done.stderr
        assert f"`hsmc-mj replay {path} --web`" in err
        assert ("`rerun " in err) == (fmt == "rrd"), err
