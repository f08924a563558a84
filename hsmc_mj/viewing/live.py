"""Live viewing: the run's Rerun recording streamed to a viewer while the run goes on.

The stream carries the .rrd's data: :class:`.rerun_recorder.RrdSink` logs the same entities,
blueprint and timelines to two recording streams of one recording id, the file's (rows in
chunks of thousands, as without a viewer: the file is the same) and the viewer's (a gRPC
connection), whose rows go in batches: every ``rerun_recorder.LIVE_SEND_S`` (0.1 s) of wall
time once ``LIVE_MIN_ROWS`` wait, at the latest every ``LIVE_MAX_WAIT_S`` (0.25 s), at once when
``LIVE_SEND_ROWS`` wait. At real time a viewer stays about 0.1 s behind, and the streamed data
within about 1.5x of the file (bench/live_latency.py, docs/viewing.md). A
server (``--serve-web``, ``rerun --serve``) keeps every message, so a viewer that opens late or
reconnects gets the whole run. With ``--record none`` only the stream is written (:func:`stream_sink`).

Where the stream goes (:class:`Live`): ``--connect URL`` (a running viewer or server),
``--spawn`` (Rerun's native viewer, started as ``rr.spawn`` does) or ``--serve-web`` (the
Rerun CLI serving its gRPC proxy and the web viewer on 127.0.0.1, in a process of its own
that outlives the run until the user stops it). A viewer that goes away mid-run costs only
the stream: Rerun's gRPC sink logs the failure, the file sink and the run go on.
"""

from __future__ import annotations

import collections
import re
import shutil
import socket
import subprocess
import threading
import time
from dataclasses import dataclass

from ..base.net import reachable, split_url  # (reachable also as live.reachable, for the CLI)
from ..errors import ScenarioError
from .web_viewer import START_TIMEOUT_S, _die_with_parent, check_port, server_env, viewer_url

__all__ = ["Live", "stream_sink", "DEFAULT_URL", "grpc_url", "WebServer",
           "spawn_viewer", "rerun_binary"]

DEFAULT_URL = "rerun+http://127.0.0.1:9876/proxy"
#: Rerun's default viewer port (``rr.spawn``)
SPAWN_PORT = 9876
#: how long a started server or viewer gets to listen [s] (as long as replay's web viewer)
START_WAIT_S = START_TIMEOUT_S


#: lines of a started server's or viewer's stderr kept for the message if it fails to start
TAIL_LINES = 6
#: lines of a server's stderr held while it runs (the reason is among the last)
HELD_LINES = 40


def grpc_url(port: int, host: str = "127.0.0.1") -> str:
    return f"rerun+http://{host}:{port}/proxy"


@dataclass
class Live:
    """Where a run's recording is streamed: ``url`` of a gRPC proxy (viewer or server)."""

    url: str
    what: str  # "connect" | "spawn" | "serve-web", for messages


def check_url(url: str) -> str:
    """``url`` if Rerun can connect to it (rerun://, rerun+http(s)://, a host, a port in
    1-65535 if one is given, path /proxy), else ScenarioError naming --connect: a port out of
    range or a missing host would otherwise fail later inside :func:`reachable` or Rerun."""
    expected = (f"expected a Rerun gRPC URL such as {DEFAULT_URL} (scheme rerun://, rerun+http:// or "
                f"rerun+https://, a host, an optional port in 1-65535, path /proxy)")
    ok = url.startswith(("rerun://", "rerun+http://", "rerun+https://")) and url.rstrip("/").endswith("/proxy")
    if not ok:
        raise ScenarioError("--connect", None, f"{expected}; got {url!r}")
    try:
        parts = split_url(url)
    except ValueError as exc:  # an unclosed [IPv6 address]
        raise ScenarioError("--connect", None, f"{expected}; got {url!r} ({exc})") from None
    try:
        port = parts.port
    except ValueError:  # not a number, or beyond 65535
        port = -1
    if not parts.hostname:
        raise ScenarioError("--connect", None, f"{expected}; got {url!r}, which names no host")
    if port is not None and not 1 <= port <= 65535:
        raise ScenarioError("--connect", None, f"{expected}; got {url!r}, whose port "
                            f"{parts.netloc.rpartition(':')[2]!r} is not a number in 1-65535")
    return url


def rerun_binary() -> str:
    """The Rerun CLI/viewer executable (:func:`.commands.rerun_executable`, the real binary where
    there is one: a signal to a Python wrapper would orphan its child)."""
    from .commands import rerun_executable

    cmd = rerun_executable()
    return cmd[0] if len(cmd) == 1 else (shutil.which("rerun") or "rerun")


def free_port(host: str = "127.0.0.1") -> int:
    with socket.socket() as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def wait_listening(port: int, deadline: float, proc: subprocess.Popen | None = None, host: str = "127.0.0.1") -> bool:
    """Poll until ``host:port`` accepts a connection (False at the deadline or if ``proc`` exits)."""
    while time.monotonic() < deadline:
        if proc is not None and proc.poll() is not None:
            return False
        try:
            socket.create_connection((host, port), 0.2).close()
            return True
        except OSError:
            time.sleep(0.05)
    return False


#: how rr.spawn (rerun-sdk 0.41) starts the native viewer, beyond ``--port=P``
SPAWN_ARGS = ("--memory-limit=75%", "--server-memory-limit=1GiB", "--expect-data-soon", "--hide-welcome-screen")
#: how long a viewer that listens without a display gets to fail to open its window [s] (it
#: takes milliseconds; a stand-in that does not need one is not held longer than this)
SPAWN_SETTLE_S = 10.0


def no_display() -> bool:
    """Whether a native window cannot open here by winit's own test (Linux and the BSDs: none of
    DISPLAY, WAYLAND_DISPLAY, WAYLAND_SOCKET is set). Rerun's viewer then binds its gRPC port
    and exits a moment later with winit's EventLoopError."""
    import os
    import sys

    return (sys.platform.startswith(("linux", "freebsd", "openbsd", "netbsd"))
            and not any(os.environ.get(v) for v in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET")))


def spawn_viewer(port: int = SPAWN_PORT, warn=None) -> Live | None:
    """Start Rerun's native viewer listening on ``port`` as ``rr.spawn`` does (same arguments,
    detached: it outlives the run; a viewer already listening there is reused), and return
    where to stream. A ``rerun`` on PATH is used if there is one (``rr.spawn``'s lookup), else
    the binary in the rerun-sdk wheel.

    Started here rather than by ``rr.spawn``, which waits 6 s for a viewer that has died and
    says so only in Rerun's words. A viewer that exits before it listens, or (without a display,
    :func:`no_display`) within :data:`SPAWN_SETTLE_S` of listening, is noticed: ``warn`` gets
    one paragraph in hsmc-mj's words with Rerun's reason, and None is returned (the run goes
    on, recorded, with no stream to wait for). Its stderr goes to an unlinked temporary file:
    Rerun's lines are not what the user reads (its reason is quoted)."""
    import tempfile

    if reachable(grpc_url(port)):  # one already there (rr.spawn reuses it too)
        return Live(grpc_url(port), "spawn")
    exe = shutil.which("rerun") or rerun_binary()
    log = tempfile.TemporaryFile()
    try:
        proc = subprocess.Popen([exe, f"--port={port}", *SPAWN_ARGS], stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                stderr=log, start_new_session=True)
    except OSError as exc:
        log.close()
        raise ScenarioError("--spawn", None, f"could not start Rerun's viewer ({exe}) on port {port}: "
                            f"{exc.strerror or exc}") from None
    with log:
        if wait_listening(port, time.monotonic() + START_WAIT_S, proc) and no_display():
            try:  # it binds first, then fails to open its window
                proc.wait(SPAWN_SETTLE_S)
            except subprocess.TimeoutExpired:
                pass
        if proc.poll() is None:
            return Live(grpc_url(port), "spawn")  # listening (or still starting: the stream waits for it)
        log.seek(max(0, log.seek(0, 2) - 16384))
        said = reason(log.read().decode(errors="replace").splitlines())
    (warn or print)(f"hsmc-mj: warning: --spawn: Rerun's native viewer could not start (it exited with code "
                    f"{proc.returncode}: {said}){', likely because there is no display here' if no_display() else ''}; "
                    "the run goes on without a viewer. Use --serve-web instead and open the URL it prints in a browser.")
    return None


#: Rerun's informational log lines (telemetry, "serving at"): never the reason it failed
_CHATTER = re.compile(r"\S+Z\s+(INFO|DEBUG|TRACE)\s")
#: colours, and where in Rerun's Rust sources an error was raised (" at /.../mod.rs:765")
_NOISE = re.compile(r"\x1b\[[0-9;]*[A-Za-z]| at /\S+\.rs:\d+")


def reason(lines) -> str:
    """What a Rerun process said about why it failed, from its stderr ``lines``, as one
    paragraph: its last error lines (else its last lines), colours and INFO chatter dropped."""
    kept = [line[:300] for line in (_NOISE.sub("", raw).strip() for raw in lines) if line and not _CHATTER.match(line)]
    errors = [line for line in kept if "error" in line.lower()]
    return " / ".join((errors or kept)[-TAIL_LINES:]) or "nothing on its stderr"


class StderrTail:
    """The last :data:`HELD_LINES` lines a child process writes to its stderr ``pipe``: Rerun's
    own reason when it fails to start, for hsmc-mj's message (its log lines are not shown
    otherwise). A daemon thread drains the pipe for as long as the child runs, so a server that
    serves for hours never blocks on a full pipe, and what is kept stays bounded."""

    def __init__(self, pipe, name: str):
        self.lines: collections.deque[str] = collections.deque(maxlen=HELD_LINES)
        self._thread = threading.Thread(target=self._drain, args=(pipe,), name=f"{name} stderr", daemon=True)
        self._thread.start()

    def _drain(self, pipe) -> None:
        with pipe:
            for raw in iter(lambda: pipe.readline(4096), b""):
                self.lines.append(raw.decode(errors="replace"))

    def text(self, wait: float = 2.0) -> str:
        """Its :func:`reason` (after the child exited: its last lines come within ``wait``)."""
        self._thread.join(wait)
        return reason(list(self.lines))


class WebServer:
    """``rerun --serve-web`` on 127.0.0.1: its gRPC proxy takes the stream and keeps every
    message for viewers that open later; its HTTP server serves the web viewer. Its own
    session: a Ctrl-C that stops the run does not stop the server (:meth:`stop` does)."""

    def __init__(self, web_port: int = 0, grpc_port: int = 0):
        from .commands import rerun_executable

        if web_port and web_port == grpc_port:  # Rerun would refuse it, out of sight, after a second or two
            raise ScenarioError("--web-port", None, f"--web-port and --grpc-port are both {web_port}; expected two "
                                "different ports (the web viewer's HTTP server and the gRPC proxy each listen on "
                                "their own), or 0 for any free port")
        for port, option in ((web_port, "--web-port"), (grpc_port, "--grpc-port")):
            if port:
                check_port("127.0.0.1", port, option)
        self.web_port = web_port or free_port()
        self.grpc_port = grpc_port or free_port()
        cmd = [*rerun_executable(), "--serve-web", "--bind", "127.0.0.1", "--port", str(self.grpc_port),
               "--web-viewer-port", str(self.web_port), "--hide-welcome-screen"]
        env = server_env()  # Rerun's own analytics off (the page's: docs/viewing.md)
        self.proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                     start_new_session=True, env=env,
                                     preexec_fn=_die_with_parent())
        self.stderr = StderrTail(self.proc.stderr, "rerun --serve-web")
        deadline = time.monotonic() + START_WAIT_S
        if not (wait_listening(self.grpc_port, deadline, self.proc) and wait_listening(self.web_port, deadline, self.proc)):
            ports = f"127.0.0.1 ports {self.web_port} (HTTP) and {self.grpc_port} (gRPC)"
            code = self.proc.poll()
            self.stop()
            if code is not None:  # it gave up: its own reason, not a timeout that did not happen
                raise ScenarioError("--serve-web", None, f"Rerun's web viewer exited with code {code} before serving on "
                                    f"{ports}; it said: {self.stderr.text()}")
            raise ScenarioError("--serve-web", None, f"Rerun's web viewer did not start serving on {ports} within "
                                f"{START_WAIT_S:.0f} s")
        self.live = Live(grpc_url(self.grpc_port), "serve-web")
        self.url = viewer_url("127.0.0.1", self.web_port, self.grpc_port)

    def wait(self) -> None:
        """Serve until the server exits or the user interrupts (KeyboardInterrupt is the caller's)."""
        while self.proc.poll() is None:
            try:
                self.proc.wait(1.0)
            except subprocess.TimeoutExpired:
                pass

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


def stream_sink(live: Live):
    """The stream alone (``--record none`` with a live option): an :class:`RrdSink` without a file."""
    from ..recorders.rerun_recorder import RrdSink

    return RrdSink(None, live.what, live=live)
