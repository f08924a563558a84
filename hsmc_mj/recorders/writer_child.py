"""The writer process's side (forked by :mod:`hsmc_mj.recorders.writer`): it ignores the stop
signals (the run tells it how to end), writes nothing to the terminal, imports its format's
libraries while the parent builds the run, then maps the run's shared trajectory
(:mod:`.shared_rows`) and appends each new batch of rows to its sink until the parent sends
the outcome (or a window handover, or goes away: then the files are discarded)."""

from __future__ import annotations

import gc
import mmap
import os
import signal
import socket
import sys
from multiprocessing.connection import Connection
from types import SimpleNamespace

from ..base.fileio import sync_file
from .buffer import MAX_BATCH_ROWS
from .shared_rows import HEADER, mapped_trajectory
from .sinks import make_sink, sink_class

__all__ = ["child", "serve", "keep_heap", "without_pandas", "BATCH_ROWS", "POLL_S"]

#: rows per appended batch: large enough that per-batch costs vanish, small enough that the
#: last batch (written after the run ends) is short
BATCH_ROWS = 256
#: the writer's polling period [s]
POLL_S = 0.002
#: the stop signals the writer leaves to its run (hsmc_mj.loop.stops.SIGNALS)
_STOPS = tuple(getattr(signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, n))

def child(kind: str, conn: Connection, niceness: int) -> None:
    # a stop signal is its run's business (hsmc_mj.loop.stops), even one sent to the whole
    # process group: the run tells the writer how to end
    for signum in _STOPS:
        signal.signal(signum, signal.SIG_IGN)
    # nothing to say on the terminal (errors go to the parent), and no hold on the parent's
    # pipes: whoever reads its output sees the end when the parent ends
    if niceness:
        try:
            os.nice(niceness)
        except OSError:  # not allowed here: the same priority as the run
            pass
    devnull = os.open(os.devnull, os.O_RDWR)
    for fd in (0, 1, 2):
        os.dup2(devnull, fd)
    gc.disable()  # short-lived; writing makes many small objects and no cycles
    keep_heap()
    without_pandas()
    sink_class(kind)  # the slow imports (Rerun's alone is ~0.3 s), while the parent works
    if kind == "rrd":
        from .rerun_blueprint import warm

        try:
            warm()  # and what Rerun does at its first use
        except Exception:  # noqa: BLE001 - only a head start: opening the file meets any real error
            pass
    from ..loop.trajectory import Trajectory

    try:
        job = conn.recv()
    except EOFError:  # the parent ended (or gave up recording) before its run
        return
    with socket.socket(fileno=os.dup(conn.fileno())) as sock:
        _, fds, _, _ = socket.recv_fds(sock, 1, 1)
    rows, width = job["shape"]
    mem = mmap.mmap(fds[0], HEADER + max(rows * width, 1) * 8)
    os.close(fds[0])
    trajectory = mapped_trajectory(Trajectory, mem, rows, width, job["n"], job["n_layers"], job["extras"], job["bodies"])
    sink = make_sink(kind, job["file"], job["source"], job.get("live"))
    view = SimpleNamespace(model=job["buffer"].model, trajectory=trajectory)  # what a sink's open reads
    serve(conn, sink, job["buffer"], view, job["info"], trajectory)


class _NoPandas:
    """An import finder for which pandas is not installed."""

    @staticmethod
    def find_spec(name, path=None, target=None):
        if name == "pandas" or name.startswith("pandas."):
            raise ModuleNotFoundError(f"No module named {name!r} (a writer process does without it)", name=name)
        return None


def without_pandas() -> bool:
    """Make pandas unimportable in this (writer) process, unless it is imported already: the
    writers hand Rerun and mcap only numpy arrays, but pyarrow imports pandas the first time it
    converts a Python list (to see whether it is a pandas object), which costs the .rrd writer
    ~0.2 s of CPU on the cores the run needs (bench/RESULTS.md, 2026-12-24). pyarrow takes a
    failed import as "no pandas". True if the finder was installed."""
    if "pandas" in sys.modules:  # the parent had it (the Python API): inherited, free
        return False
    if not any(isinstance(f, _NoPandas) for f in sys.meta_path):
        sys.meta_path.insert(0, _NoPandas())
    return True


#: glibc's mallopt parameters (malloc.h) and the largest mmap threshold it takes on 64 bits
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD, _MMAP_THRESHOLD_MAX = -1, -3, 32 << 20


def keep_heap() -> bool:
    """Let glibc's malloc serve the writer's batch arrays (a few MB each, made and freed every
    batch) from its heap and keep what is freed, instead of mapping fresh pages for each and
    unmapping them after, whose page faults cost the MCAP writer ~20% of its time a row
    (bench/RESULTS.md, 2026-12-24). True if set (glibc); elsewhere nothing changes."""
    import ctypes

    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):  # not glibc (or no C library to ask): its own defaults
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    mapped = mallopt(_M_MMAP_THRESHOLD, _MMAP_THRESHOLD_MAX)  # arrays below 32 MB from the heap
    trimmed = mallopt(_M_TRIM_THRESHOLD, 4 * _MMAP_THRESHOLD_MAX)  # and what is freed kept there
    return bool(mapped and trimmed)


def serve(conn: Connection, sink, buffer, sim, info, trajectory) -> None:
    progress = trajectory.progress
    done = 0  # the run's rows appended so far
    base = 0  # the run's row in block row 0 (a run that keeps a window moves it)
    idle = getattr(sink, "idle", _nothing)
    # a live stream (hsmc_mj.viewing.live) wants rows as they come, not in large batches
    batch = getattr(sink, "batch_rows", BATCH_ROWS)
    # a sink that sends rows in large pieces takes them so when it is behind (no batches to join)
    most = getattr(sink, "take_rows", MAX_BATCH_ROWS)
    try:
        sink.open(sim, info)
        while True:
            ready = int(progress[0])
            if ready - done >= batch:  # rows first: wait only when there are none
                stop = min(ready, done + most)
                sink.append(buffer.take(trajectory, done, stop, base))
                done = stop
                if not conn.poll(0):
                    continue
            else:
                idle()  # nothing new yet: do any deferred work now
                if not conn.poll(POLL_S):
                    continue
            try:
                message = conn.recv()
            except EOFError:  # the parent went away without an outcome
                message = ("abort",)
            if message[0] == "window":  # the block is full: take the rest of it, then it refills
                stop = message[1]
                for rows in buffer.batches(trajectory, done, stop, base, size=most):
                    sink.append(rows)
                done = base = stop
                conn.send(("taken", stop))
                continue
            break
        if message[0] != "end":
            sink.discard()
            return
        _, length, info, events = message
        for rows in buffer.batches(trajectory, done, length, base, info.end_time, size=most):
            sink.append(rows)
        sink.close(info, events)
        pending = getattr(sink, "file", None)
        if pending is not None:  # on the disk now, beside the other writer: publishing only links it
            sync_file(pending.tmp)
    except BaseException as exc:
        try:
            sink.discard()
        except Exception:  # noqa: BLE001 - already failing; keep the first error
            pass
        try:
            conn.send(("error", f"writing the recordings failed: {type(exc).__name__}: {exc}"))
        except OSError:
            pass
        raise
    conn.send(("closed", None))


def _nothing() -> None:
    pass
