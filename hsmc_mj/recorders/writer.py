"""The writer process: the recordings are written on another core while the run goes on.

What a user waits for is the whole command. Importing Rerun, mcap and protobuf takes about
half a second, as long as the paper's run itself, so they are never imported by the process
that runs the simulation: ``hsmc-mj run`` calls :func:`prestart` first thing, which forks a
writer that imports them while the parent imports MuJoCo, builds the model and runs. (A
recorder made without it, from Python, forks its writer when the run starts; the writer
imports them then.)

When the run starts, the recorder sends the writer its job (pickled: the stepped model and
plant, the run's identity, the temporary files) and the run's trajectory, which lives in a
shared memory file (``memfd``) whose descriptor goes over the same socket. The writer opens
every file (static data, blueprint, scene) and then polls ``trajectory.progress[0]``, the
number of rows the loop has stored (written after the rows themselves). Each new batch is
taken (poses by ``mj_kinematics``) and appended to every file while the simulation computes
the next ones. When the run ends the parent sends the outcome (status, metrics,
expectations, events); the writer appends the last rows, closes and publishes the files and
answers with their paths. A run that keeps a window of rows (``timing.keep_rows``) asks the
writer to take the block's rows before it refills it.

The writer ignores SIGINT, SIGTERM and SIGHUP (they stop the run, whose recorder then closes
the files as for any other end: :mod:`hsmc_mj.loop.stops`), discards its temporary files if
the parent goes away without an outcome, and writes nothing to the terminal (its errors go
to the parent). By default on Linux only (macOS's frameworks are not fork-safe;
``HSMC_MJ_RECORD_IN_PROCESS=0`` forces it where ``os.fork`` exists); with
``HSMC_MJ_RECORD_IN_PROCESS=1``, or elsewhere, the recorder writes the files in its own
process when the run ends (same files).
"""

from __future__ import annotations

import atexit
import os
import signal
import socket
import sys
import time
from multiprocessing.connection import Connection, Pipe

# the shared trajectory, the sinks and the child's side live in modules of their own; their
# names stay importable from here
from .shared_rows import release, shared_trajectory  # noqa: F401
from .sinks import close_sinks, make_sink, make_sinks  # noqa: F401
from .writer_child import BATCH_ROWS, child as _child  # noqa: F401

__all__ = ["available", "prestart", "shared_trajectory", "release", "Writer", "make_sink", "make_sinks", "close_sinks", "BATCH_ROWS"]

#: how long the parent waits for the writer, beyond which it gives up: the writer's backlog
#: is at most a few times the run's own time, so 2 minutes plus 10 times the run so far [s]
WAIT_BASE_S, WAIT_PER_RUN_S = 120.0, 10.0
#: how long the parent waits for a writer that is stopped (state T: SIGSTOP, a debugger) [s]
STOPPED_S = 10.0
#: how long an aborted writer gets to remove its files before it is killed [s]
ABORT_WAIT_S = 10.0
#: each writer's scheduling priority (nice(2)), for where the run and two writers share two
#: cores. The MCAP writer has its work while the run goes on (each row's poses, its messages
#: encoded in batches, the chunks compressed: a few microseconds a row), so it keeps the run's
#: priority; Rerun's mostly imports Rerun (~0.3 s), which has until the run ends, so it yields a little.
#: Only a little: niceness also yields to every other program, and on a busy machine a writer
#: at nice 10 or more waits seconds for its share (bench/record_overhead.py --busy 2:
#: 4.6x at nice 10 for both, 1.7-2.0x with these; docs/performance.md). A streamed run's Rerun
#: writer is what a person is watching: it keeps the run's priority (STREAMED_NICENESS).
WRITER_NICENESS = {"mcap": 0, "rrd": 4}
STREAMED_NICENESS = 0


def available() -> bool:
    """Whether recordings are written by a forked writer process: on Linux unless
    ``HSMC_MJ_RECORD_IN_PROCESS=1``; elsewhere only with ``HSMC_MJ_RECORD_IN_PROCESS=0``
    (macOS's system frameworks are not safe to use in a forked child)."""
    if not hasattr(os, "fork") or not hasattr(socket, "send_fds"):
        return False
    flag = os.environ.get("HSMC_MJ_RECORD_IN_PROCESS", "").strip().lower()
    if flag in ("1", "true", "yes"):
        return False
    return sys.platform.startswith("linux") or flag in ("0", "false", "no")


# -- the process -------------------------------------------------------------------------------
#: writers forked by prestart() that have no job yet: format -> (pid, connection)
_spares: dict[str, tuple[int, Connection]] = {}


def prestart(kinds=("rrd", "mcap"), streamed: bool = False) -> None:
    """Fork a writer per format now (where :func:`available`), so that each imports what
    writing its format needs while this process builds and runs the simulation; the next
    :class:`Writer` of that format takes it. ``streamed``: the .rrd's writer also streams
    the run live (its priority, :data:`STREAMED_NICENESS`)."""
    if not available():
        return
    for kind in kinds:
        if kind not in _spares:
            try:
                _spares[kind] = _fork(kind, STREAMED_NICENESS if streamed and kind == "rrd" else None)
            except OSError:  # no process to spare: a Writer tries again, or the files are written here
                return


def _fork(kind: str, niceness: int | None = None) -> tuple[int, Connection]:
    """A writer of ``kind`` at ``niceness`` (default :data:`WRITER_NICENESS`)."""
    niceness = WRITER_NICENESS[kind] if niceness is None else niceness
    _reap_exited()
    parent_end, child_end = Pipe(duplex=True)  # a socket pair: it carries the trajectory's descriptor too
    pid = os.fork()
    if pid == 0:  # the writer
        code = 0
        try:
            parent_end.close()
            for _, other in _spares.values():  # the other writers' pipes are not this one's
                other.close()
            _child(kind, child_end, niceness)
        except BaseException:  # noqa: BLE001 - reported to the parent by _serve
            code = 1
        finally:
            os._exit(code)
    child_end.close()
    return pid, parent_end


class Writer:
    """The parent's handle on the writer process of one format ``kind``, given its job:
    ``job`` (picklable: the ``buffer``, ``info``, ``file``, ``source``) and the shared
    ``trajectory``. One process per format: when the run ends, its core is free, and the
    formats' last rows and closing go on side by side."""

    def __init__(self, kind: str, job: dict, trajectory):
        spare = _spares.pop(kind, None)
        self.kind = kind
        self.pid, self.conn = spare if spare is not None else _fork(kind)
        self.name = f"the .{kind} recording's writer process (pid {self.pid})"
        self.started = time.monotonic()
        job = dict(job, shape=trajectory.block.shape, n=trajectory.n, n_layers=trajectory.n_layers,
                   extras=tuple(trajectory.extras), bodies=trajectory.bodies)
        try:
            self._send_within(job, WAIT_BASE_S)
            with socket.socket(fileno=os.dup(self.conn.fileno())) as sock:
                socket.send_fds(sock, [b"m"], [trajectory._fd])
        except OSError:
            self._kill()
            raise

    def _wait(self, ready, timeout: float, what: str) -> None:
        """Wait until ``ready(slice_s)`` (which waits up to slice_s itself) is true, at most
        ``timeout``; RuntimeError naming this writer if it is not, or as soon as the writer
        has been stopped (SIGSTOP, a debugger: it cannot answer until someone resumes it) for
        :data:`STOPPED_S`."""
        deadline = time.monotonic() + timeout
        stopped_since = None
        while not ready(min(1.0, max(0.0, deadline - time.monotonic()))):
            now = time.monotonic()
            if now >= deadline:
                raise RuntimeError(f"{self.name} {what} within {timeout:.0f} s (hung?)")
            if _is_stopped(self.pid):
                stopped_since = stopped_since or now
                if now - stopped_since >= STOPPED_S:
                    raise RuntimeError(f"{self.name} {what}: it has been stopped (SIGSTOP or a debugger) for "
                                       f"{STOPPED_S:g} s")
            else:
                stopped_since = None

    def _bound(self) -> float:
        """How long the writer may take to take a message or to answer one [s]."""
        return WAIT_BASE_S + WAIT_PER_RUN_S * (time.monotonic() - self.started)

    def _send_within(self, message, timeout: float) -> None:
        """``conn.send`` that gives up after ``timeout``: a writer that stopped reading (stopped
        by SIGSTOP, hung) would block a large message's send forever. The send runs on a thread;
        if it has not finished in time the writer is killed, which ends the send."""
        import threading

        failed: list[BaseException] = []

        def send():
            try:
                self.conn.send(message)
            except BaseException as exc:  # noqa: BLE001 - raised below, in the caller's thread
                failed.append(exc)

        thread = threading.Thread(target=send, name=f"send to {self.name}", daemon=True)
        thread.start()
        try:
            self._wait(lambda s: (thread.join(s), not thread.is_alive())[1], timeout, "took no message")
        except RuntimeError:
            try:  # its end of the socket closes: the send fails (EPIPE) and the thread ends
                os.kill(self.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            thread.join(5)
            self._kill()
            raise
        if failed:
            raise failed[0]

    def _send(self, message) -> None:
        """Send to the writer; if it has gone (it stops at its first error), raise its error."""
        try:
            self._send_within(message, self._bound())
        except OSError:
            reason = f"{self.name} died"
            try:
                if self.conn.poll(0):
                    kind, payload = self.conn.recv()
                    reason = payload if kind == "error" else reason
            except (EOFError, OSError):
                pass
            raise RuntimeError(reason) from None

    def _answer(self, expected: str):
        """The writer's answer to the message just sent (RuntimeError if it has none)."""
        try:
            self._wait(self.conn.poll, self._bound(), "gave no answer")
            kind, payload = self.conn.recv()
        except (EOFError, OSError):
            raise RuntimeError(f"{self.name} died") from None
        if kind != expected:
            raise RuntimeError(payload)
        return payload

    def end(self, length: int, info, events) -> None:
        """Send the outcome (the writer appends the last rows and closes its file)."""
        try:
            self._send(("end", length, info, events))
        except BaseException:
            self._kill()
            raise

    def closed(self) -> None:
        """Wait until the file is complete (then the caller publishes it). RuntimeError with
        the writer's error if it failed."""
        try:
            self._answer("closed")
        except BaseException:  # no file from it (the recorder removes what it left)
            self._kill()
            raise
        self._reap(wait=False)

    def take(self, stop: int) -> None:
        """A run that keeps a window is about to overwrite its block: the writer is to take
        every row before ``stop`` (it then counts block rows from ``stop``); :meth:`taken` waits."""
        self._send(("window", stop))

    def taken(self) -> None:
        self._answer("taken")

    def abort(self) -> None:
        """Stop the writer; it removes its temporary files (killed if it does not stop soon)."""
        if self.pid is None:
            return
        try:
            self.conn.send(("abort",))
        except OSError:
            pass
        deadline = time.monotonic() + ABORT_WAIT_S
        while time.monotonic() < deadline:
            try:
                done, _ = os.waitpid(self.pid, os.WNOHANG)
            except ChildProcessError:
                done = self.pid
            if done:
                self.conn.close()
                self.pid = None
                return
            time.sleep(0.01)
        self._kill()

    def _kill(self) -> None:
        if self.pid is not None:
            try:
                os.kill(self.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            self._reap(wait=True)

    def _reap(self, wait: bool = True) -> None:
        if self.pid is None:
            return
        self.conn.close()
        if wait:
            try:
                os.waitpid(self.pid, 0)
            except ChildProcessError:
                pass
        else:  # it is exiting (tearing down its copy of the address space takes a few ms)
            _exiting.append(self.pid)
        self.pid = None


def _is_stopped(pid: int | None) -> bool:
    """Whether the process is stopped (Linux's /proc state T or t); False where unknown."""
    if pid is None:
        return False
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:
            return fh.read().rsplit(b")", 1)[1].split()[0] in (b"T", b"t")
    except (OSError, IndexError):
        return False


#: writers that answered and are exiting, reaped without waiting at the next fork or at exit
_exiting: list[int] = []


def _reap_exited(block: bool = False) -> None:
    for pid in list(_exiting):
        try:
            done, _ = os.waitpid(pid, 0 if block else os.WNOHANG)
        except ChildProcessError:
            done = pid
        if done:
            _exiting.remove(pid)


def _at_exit() -> None:
    # an unused spare ends when it reads the end of its pipe (it may still be importing: not waited for)
    for _, conn in _spares.values():
        conn.close()
    _reap_exited(True)


atexit.register(_at_exit)


