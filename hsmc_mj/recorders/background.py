"""The writer process: the recordings are written on another core while the run goes on.

Before the run, the recorder moves the run's trajectory into shared memory (an anonymous
shared mapping); when the run starts it forks this writer, which opens every file (static
data, blueprint, scene) at once and then polls ``trajectory.progress[0]``, the number of rows
the loop has stored, which the loop writes after the rows themselves. Each new batch of rows
is taken (poses by ``mj_kinematics``), encoded and appended to every file while the
simulation computes the next ones. When the run ends the parent sends the outcome (status,
metrics, expectations, events); the writer appends the last rows, closes and publishes the
files and answers with their paths. So the run's wall time grows only by the last batch and
the closing, not by the whole encoding; the CPU time is the same. A run that keeps a window
of rows (``timing.keep_rows``) asks the writer to take the block's rows before it refills it.

The writer ignores SIGINT, SIGTERM and SIGHUP (they stop the run, whose recorder then closes
the files as for any other end: :mod:`hsmc_mj.loop.stops`), discards its temporary files if the parent goes away without an outcome,
and never touches the parent's MuJoCo data. The parent itself never opens a recording stream,
so every fork starts from the same clean state.

By default on Linux only (macOS's frameworks are not fork-safe; ``HSMC_MJ_RECORD_IN_PROCESS=0``
forces it where ``os.fork`` exists); with ``HSMC_MJ_RECORD_IN_PROCESS=1``, or elsewhere, the recorder writes
the files in its own process when the run ends (same files, the old cost).
"""

from __future__ import annotations

import atexit
import gc
import mmap
import os
import signal
import sys
import time
from multiprocessing.connection import Connection, Pipe

import numpy as np

from ..loop import stops

__all__ = ["available", "shared_trajectory", "Writer", "BATCH_ROWS"]

#: rows per appended batch: large enough that per-batch costs vanish, small enough that the
#: last batch (written after the run ends) is short
BATCH_ROWS = 256
#: the writer's polling period [s]
POLL_S = 0.002
#: the writer's scheduling priority below the run's (see nice(2))
WRITER_NICENESS = 10
#: how long the parent waits for the writer, beyond which it gives up: the writer's backlog
#: is at most a few times the run's own time, so 2 minutes plus 10 times the run so far [s]
WAIT_BASE_S, WAIT_PER_RUN_S = 120.0, 10.0
#: how long an aborted writer gets to remove its files before it is killed [s]
ABORT_WAIT_S = 10.0


def available() -> bool:
    """Whether recordings are written by a forked writer process: on Linux unless
    ``HSMC_MJ_RECORD_IN_PROCESS=1``; elsewhere only with ``HSMC_MJ_RECORD_IN_PROCESS=0``
    (macOS's system frameworks are not safe to use in a forked child)."""
    if not hasattr(os, "fork"):
        return False
    flag = os.environ.get("HSMC_MJ_RECORD_IN_PROCESS", "").strip().lower()
    if flag in ("1", "true", "yes"):
        return False
    return sys.platform.startswith("linux") or flag in ("0", "false", "no")


def shared_trajectory(traj):
    """A copy of ``traj`` (empty, same shape) whose block and progress live in shared memory."""
    from ..loop.simulation import Trajectory

    rows, width = traj.block.shape
    header = 64  # progress counter, padded to a cache line
    mem = mmap.mmap(-1, header + max(rows * width, 1) * 8)  # anonymous, MAP_SHARED
    progress = np.frombuffer(mem, dtype=np.int64, count=1, offset=0)
    block = np.frombuffer(mem, dtype=np.float64, count=rows * width, offset=header).reshape(rows, width)
    shared = Trajectory(rows, traj.n, traj.n_layers, block=block, extras=traj.extras, progress=progress)
    shared._memory = mem  # keeps the mapping alive with the views
    return shared


class Writer:
    """The parent's handle on one writer process."""

    def __init__(self, sinks: list, buffer, sim, info, trajectory):
        _reap_exited()
        parent_end, child_end = Pipe(duplex=True)
        pid = os.fork()
        if pid == 0:  # the writer
            code = 0
            try:
                parent_end.close()
                # a stop signal is its run's business (hsmc_mj.loop.stops), even one sent to the
                # whole process group: the run tells the writer how to end
                for signum in stops.SIGNALS:
                    signal.signal(signum, signal.SIG_IGN)
                # background work: where it competes with the simulation for a core (its own
                # threads, Rerun's and the MCAP writer's), the simulation goes first
                os.nice(WRITER_NICENESS)
                gc.disable()  # short-lived; writing makes many small objects and no cycles
                _serve(child_end, sinks, buffer, sim, info, trajectory)
            except BaseException:  # noqa: BLE001 - reported to the parent by _serve
                code = 1
            finally:
                os._exit(code)
        child_end.close()
        self.pid, self.conn = pid, parent_end
        self.started = time.monotonic()

    def _send(self, message) -> None:
        """Send to the writer; if it has gone (it stops at its first error), raise its error."""
        try:
            self.conn.send(message)
        except OSError:
            reason = "the recording writer process died"
            try:
                if self.conn.poll(0):
                    kind, payload = self.conn.recv()
                    reason = payload if kind == "error" else reason
            except (EOFError, OSError):
                pass
            raise RuntimeError(reason) from None

    def _answer(self, expected: str):
        """The writer's answer to the message just sent (RuntimeError if it has none)."""
        timeout = WAIT_BASE_S + WAIT_PER_RUN_S * (time.monotonic() - self.started)
        try:
            if not self.conn.poll(timeout):
                raise RuntimeError(f"the recording writer gave no answer within {timeout:.0f} s")
            kind, payload = self.conn.recv()
        except (EOFError, OSError):
            raise RuntimeError("the recording writer process died") from None
        if kind != expected:
            raise RuntimeError(payload)
        return payload

    def finish(self, length: int, info, events) -> list:
        """Send the outcome; wait for the files. Raises RuntimeError with the writer's error."""
        try:
            self._send(("end", length, info, events))
            paths = self._answer("ok")
        except BaseException:  # no files from it (the recorder removes what it left)
            self._kill()
            raise
        self._reap(wait=False)
        return paths

    def take(self, stop: int) -> None:
        """A run that keeps a window is about to overwrite its block: wait until the writer has
        taken every row before ``stop`` (it then counts block rows from ``stop``)."""
        self._send(("window", stop))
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


atexit.register(_reap_exited, True)


def _serve(conn: Connection, sinks: list, buffer, sim, info, trajectory) -> None:
    progress = trajectory.progress
    done = 0  # the run's rows appended so far
    base = 0  # the run's row in block row 0 (a run that keeps a window moves it)
    # a live stream (hsmc_mj.recorders.live) wants rows as they come, not in large batches
    batch = min([BATCH_ROWS] + [getattr(sink, "batch_rows", BATCH_ROWS) for sink in sinks])
    try:
        for sink in sinks:
            sink.open(sim, info)
        while True:
            ready = int(progress[0])
            if ready - done >= batch:  # rows first: wait only when there are none
                _append(sinks, buffer.take(trajectory, done, ready, base))
                done = ready
                if not conn.poll(0):
                    continue
            else:
                for sink in sinks:  # nothing new yet: do any deferred work now
                    getattr(sink, "idle", _nothing)()
                if not conn.poll(POLL_S):
                    continue
            try:
                message = conn.recv()
            except EOFError:  # the parent went away without an outcome
                message = ("abort",)
            if message[0] == "window":  # the block is full: take the rest of it, then it refills
                stop = message[1]
                if stop > done:
                    _append(sinks, buffer.take(trajectory, done, stop, base))
                done = base = stop
                conn.send(("taken", stop))
                continue
            break
        if message[0] != "end":
            for sink in sinks:
                sink.discard()
            return
        _, length, info, events = message
        paths = close_sinks(sinks, info, events, buffer.take(trajectory, done, length, base, info.end_time) if length > done else None)
    except BaseException as exc:
        for sink in sinks:
            try:
                sink.discard()
            except Exception:  # noqa: BLE001 - already failing; keep the first error
                pass
        try:
            conn.send(("error", f"writing the recordings failed: {type(exc).__name__}: {exc}"))
        except OSError:
            pass
        raise
    conn.send(("ok", paths))


def close_sinks(sinks: list, info, events, rows=None) -> list:
    """Append the last ``rows`` (if any), close every sink, then publish every file; the paths
    in the sinks' order. Nothing is published until every file is complete, so a failed write
    in one leaves no file of the run under a final name. A sink that can hand its last work to
    threads of its own (Rerun's encoder) gets it first and finishes last, so that the others
    append and close meanwhile (the run is over: its core is free)."""
    early = [s for s in sinks if hasattr(s, "begin_close")]
    late = [s for s in sinks if s not in early]
    for sink in early:
        if rows is not None:
            sink.append(rows)
        sink.begin_close(info, events)
    for sink in late:
        if rows is not None:
            sink.append(rows)
        sink.close(info, events)
    for sink in early:
        sink.close(info, events)
    return [sink.publish() for sink in sinks]


def _append(sinks: list, rows) -> None:
    for sink in sinks:
        sink.append(rows)


def _nothing() -> None:
    pass
