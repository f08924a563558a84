"""Executors: who runs a study's runs. In this process, on local processes, or on Ray.

All have one method, :meth:`Executor.imap`: rows come back as their runs finish, in any order
(a row carries its index, and a run's result depends on its spec alone, so the order does not
matter). At most a few chunks per worker are in flight, so memory stays flat for any study
size, and worker processes are reused across runs. No scheduler of our own: local processes
are a ``concurrent.futures.ProcessPoolExecutor``, the cluster is Ray's.

A run whose worker process dies (a plug-in that crashes in native code, calls ``os._exit``, or
is killed by the out-of-memory killer) does not end the study: it is a row with status
``error`` whose reason says so (:func:`worker_died`: the signal or the exit code), and the
other runs go on in fresh workers. A local pool loses every run in flight with the worker, so
those run again, each alone in a worker of its own, which finds the one that kills it.
"""

from __future__ import annotations

import os
import queue
import signal
import time
from collections.abc import Iterable, Iterator
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from itertools import islice
from multiprocessing import get_context
from typing import Any

from ..errors import ScenarioError
from ..loop import stops
from .plan import RunSpec
from .worker import Task, execute, execute_chunk, execute_chunk_quietly, quiet_mujoco

__all__ = ["Executor", "SerialExecutor", "ProcessExecutor", "HeldPool", "RayExecutor", "make_executor", "default_jobs", "follow_parent",
           "end_pool", "worker_died", "death_cause", "WORKER_DIED"]

Row = dict[str, Any]


def default_jobs() -> int:
    """All the cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


#: how every run (a study's row, a file of ``check``) whose worker process died begins its reason
WORKER_DIED = "its worker process died"


def worker_died(exitcode: int | None = None) -> str:
    """The reason of a run whose worker process died: how it ended (``exitcode`` as
    ``multiprocessing`` gives it: -N for signal N), or, not known, what usually ends one."""
    if exitcode is None or exitcode == 0:
        return f"{WORKER_DIED} (killed, or out of memory)"
    if exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = f"signal {-exitcode}"
        if name == "SIGKILL":
            return f"{WORKER_DIED} (killed by SIGKILL: out of memory, or killed)"
        return f"{WORKER_DIED} (killed by {name})"
    return f"{WORKER_DIED} (it exited with code {exitcode}: os._exit in the run's code?)"


def death_cause(reason: object) -> str | None:
    """How the worker died, from a row's stored reason (what :func:`worker_died` or Ray's
    wording put in its parentheses); None if the reason is not a dead worker's. The rows on
    disk keep the reason alone, so the cause is read back from the one place that writes it."""
    text = str(reason or "")
    if not text.startswith(WORKER_DIED):
        return None
    return text.removeprefix(WORKER_DIED).strip().removeprefix("(").removesuffix(")")


def died_row(spec: RunSpec, reason: str) -> Row:
    """The row of a run whose worker died: status ``error``, like a run that raised (no metrics)."""
    return {"index": spec.index, "seed": spec.seed, **spec.values, "status": "error", "error": reason,
            "success": False, "passed": False, "wall_s": None}


def _chunks(specs: Iterable[RunSpec], size: int) -> Iterator[list[RunSpec]]:
    it = iter(specs)
    while chunk := list(islice(it, size)):
        yield chunk


class Executor:
    """Runs specs and yields their rows as they finish; a context manager that frees workers."""

    workers: int = 1
    name: str = "executor"

    def imap(self, task: Task, specs: Iterable[RunSpec]) -> Iterator[Row]:
        raise NotImplementedError

    def close(self) -> None:
        pass

    def __enter__(self) -> "Executor":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class SerialExecutor(Executor):
    """Runs in this process, one after another: the reference for the others, and where a
    debugger reaches a plug-in (the CLI's ``--jobs 1`` is one worker: :func:`make_executor`)."""

    name = "serial"

    def imap(self, task: Task, specs: Iterable[RunSpec]) -> Iterator[Row]:
        for spec in specs:
            row = execute(task, spec)
            if row["status"] == "interrupted":  # the loop caught Ctrl-C: stop the study, drop the run
                raise KeyboardInterrupt
            yield row


def follow_parent(parent: int) -> None:
    """In a worker process: end with the parent, however it ends. Ctrl-C is the parent's (it
    stops submitting and ends the workers itself), SIGTERM and SIGHUP end the worker at once,
    and Linux's PR_SET_PDEATHSIG kills it if the parent dies first, even by SIGKILL (else the
    workers and the resource tracker would run on, holding memory and the output pipes). A
    parent already gone before that was set is seen by ``getppid``."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for name in ("SIGTERM", "SIGHUP"):
        if hasattr(signal, name):
            signal.signal(getattr(signal, name), signal.SIG_DFL)
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # not Linux: the pool's own checks of its parent remain
        pass
    if os.getppid() != parent:
        os._exit(1)


def _init_worker(parent: int) -> None:
    follow_parent(parent)
    quiet_mujoco()


def end_pool(pool: ProcessPoolExecutor) -> None:
    """End a pool's workers now, busy or not (their runs in progress are dropped: they are not
    finished), and wait until they are gone. The pool has no public way to end busy workers,
    hence its process table.

    It also waits for the pool's manager thread. ``shutdown(wait=False)`` forgets that thread
    without joining it, so a later ``shutdown(wait=True)`` cannot wait for it. If it is still
    closing its wake-up pipe when the process exits, ``concurrent.futures``' exit hook writes
    to that closing pipe (Python 3.11 does not lock it): OSError EBADF, and exit status 1
    instead of the stop's (a tune after SIGTERM, in CI)."""
    workers = list((getattr(pool, "_processes", None) or {}).values())
    manager = getattr(pool, "_executor_manager_thread", None)
    for proc in workers:
        proc.terminate()
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in workers:
        proc.join(10)
        if proc.is_alive():
            proc.kill()
            proc.join(5)
    pool.shutdown(wait=True, cancel_futures=True)
    if manager is not None:
        manager.join(10)  # it ends once it sees the workers gone (a broken pool) or the shutdown


class HeldPool:
    """A pool's calls made where a stop signal cannot cut its locks, and its results in the
    order they finish.

    A stop raises KeyboardInterrupt wherever the main thread is; ``concurrent.futures`` takes
    its locks in Python code (``concurrent.futures.wait`` takes the futures' locks one by one),
    and a KeyboardInterrupt between an acquire and its release left them taken: the pool's
    manager thread then waited forever and the process never ended (a sweep after SIGHUP, in
    CI). So every call into the pool runs in :func:`hsmc_mj.loop.stops.held`, and the wait
    for a result is in a C queue that the futures' done-callbacks fill, where a
    KeyboardInterrupt leaves nothing taken."""

    def __init__(self, pool: ProcessPoolExecutor, finished: queue.SimpleQueue | None = None):
        self.pool = pool
        #: where finished futures go (one queue may serve several pools: see ProcessExecutor._alone)
        self._finished: queue.SimpleQueue = queue.SimpleQueue() if finished is None else finished

    def submit(self, fn, *args) -> Future:
        """``pool.submit(fn, *args)``; the future comes out of :meth:`next` once finished."""
        with stops.held():
            fut = self.pool.submit(fn, *args)
            fut.add_done_callback(self._finished.put)
        return fut

    def next(self, timeout: float | None = None) -> Future:
        """The next submitted future to finish (waiting for it; TimeoutError after ``timeout`` s)."""
        try:
            return self._finished.get(timeout=timeout)
        except queue.Empty:
            raise TimeoutError(f"no result in {timeout} s") from None

    @staticmethod
    def result(fut: Future):
        """A finished future's result (or its exception, raised)."""
        with stops.held():
            return fut.result()

    def end(self, pending: Iterable[Future] = ()) -> None:
        """Cancel ``pending`` and end the workers now (:func:`end_pool`)."""
        with stops.held():
            for fut in pending:
                fut.cancel()
            end_pool(self.pool)

    def shutdown(self) -> None:
        """The pool's end once every future has finished (its manager thread ends at once)."""
        with stops.held():
            self.pool.shutdown(wait=True)


class ProcessExecutor(Executor):
    """A pool of ``jobs`` worker processes (spawned: no state inherited from a parent that may
    run threads, e.g. the progress bar's), reused for every run of the study. A worker that
    dies breaks the pool and every run in flight on it: the pool is replaced, and those runs
    run again each alone (:meth:`_alone`), so that the one that kills its worker is a row
    saying so (:func:`worker_died`) and the others get their rows."""

    name = "processes"

    def __init__(self, jobs: int, chunk: int = 2, window: int = 4):
        self.workers = jobs
        self.chunk = chunk
        self.window = window * jobs
        self._pool = self._new_pool(jobs)

    @staticmethod
    def _new_pool(workers: int) -> ProcessPoolExecutor:
        return ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn"), initializer=_init_worker,
                                   initargs=(os.getpid(),))

    def imap(self, task: Task, specs: Iterable[RunSpec]) -> Iterator[Row]:
        chunks = _chunks(specs, self.chunk)
        pending: dict[Future, list[RunSpec]] = {}
        calls = HeldPool(self._pool)
        try:
            while True:
                lost: list[RunSpec] = []  # the runs of a pool that broke (a worker died)
                while not lost and len(pending) < self.window and (chunk := next(chunks, None)) is not None:
                    try:
                        pending[calls.submit(execute_chunk, task, chunk)] = chunk
                    except BrokenProcessPool:
                        lost += chunk
                if not lost:
                    if not pending:
                        return
                    fut = calls.next()  # where a stop interrupts the wait
                    chunk = pending.pop(fut)
                    try:
                        rows = calls.result(fut)
                    except BrokenProcessPool:
                        lost += chunk
                    else:
                        yield from rows
                        continue
                # a worker died, and with it every run in flight on the pool: end it (then every
                # future is done), keep the chunks that finished before, run the others alone
                calls.end(pending)
                for fut, chunk in pending.items():
                    if not fut.cancelled() and fut.exception() is None:
                        yield from fut.result()
                    else:
                        lost += chunk
                pending.clear()
                self._pool = self._new_pool(self.workers)
                calls = HeldPool(self._pool)
                yield from self._alone(task, sorted(lost, key=lambda spec: spec.index))
        except BaseException:
            self._terminate(calls, pending)
            raise

    def _alone(self, task: Task, specs: list[RunSpec]) -> Iterator[Row]:
        """Each run in a one-worker pool of its own, ``workers`` at a time: a run whose worker
        dies is the only one that worker had, so it is that run's row (status error, the
        signal or exit code); a fresh worker takes the next run."""
        finished: queue.SimpleQueue = queue.SimpleQueue()
        todo = iter(specs)
        running: dict[Future, tuple[HeldPool, RunSpec, list]] = {}
        idle: list[HeldPool] = []
        try:
            while True:
                while len(running) < self.workers and (spec := next(todo, None)) is not None:
                    lane = idle.pop() if idle else HeldPool(self._new_pool(1), finished)
                    try:
                        fut = lane.submit(execute, task, spec)
                    except BrokenProcessPool:  # its idle worker was killed: a fresh one
                        lane.end()
                        lane = HeldPool(self._new_pool(1), finished)
                        fut = lane.submit(execute, task, spec)
                    # its worker, to read how it ended (the pool forgets its workers once broken)
                    running[fut] = (lane, spec, list((getattr(lane.pool, "_processes", None) or {}).values()))
                if not running:
                    return
                fut = finished.get()  # a C queue: a stop leaves nothing taken
                lane, spec, procs = running.pop(fut)
                try:
                    row = lane.result(fut)
                except BrokenProcessPool:
                    lane.end()
                    row = died_row(spec, worker_died(_exit_code(procs)))
                else:
                    idle.append(lane)
                yield row
        finally:
            for lane in idle + [lane for lane, _, _ in running.values()]:
                lane.end(list(running))

    def _terminate(self, calls: HeldPool, pending) -> None:
        calls.end(pending)

    def close(self) -> None:
        """Shut the pool down (its runs in flight finish), where a stop signal cannot cut its
        locks (:func:`hsmc_mj.loop.stops.held`): a stop that came just as ``shutdown`` took
        the pool's ``_shutdown_lock`` left it taken, and the pool's manager thread, waiting
        on it, kept the process from ever exiting (a tune stopped as its search ended, in CI)."""
        with stops.held():
            self._pool.shutdown(wait=True, cancel_futures=True)


def _exit_code(procs: list, within_s: float = 5.0) -> int | None:
    """How the one worker of a broken pool ended (None if not known within ``within_s``).

    The pool's own thread reaps a broken pool's workers too, sharing the Process object: when
    it has reaped the worker but not yet stored the code, our poll finds no child (ECHILD) and
    reads None. So poll again until the code is there (a dead worker's sentinel is closed:
    each join returns at once)."""
    deadline = time.monotonic() + within_s
    for proc in procs:
        while True:
            proc.join(0.05)
            if proc.exitcode is not None:
                return proc.exitcode
            if time.monotonic() > deadline:
                break
    return None


#: how many times Ray runs a task again whose worker died (a lost node, a preempted machine)
RAY_RETRIES = 2


class RayExecutor(Executor):
    """Ray tasks on a cluster (``address``: ``auto``, ``HOST:PORT`` or ``ray://HOST:PORT``) or,
    with no address, on a local Ray instance of ``jobs`` CPUs started here (and stopped by
    :meth:`close`). The workers need hsmc-mj installed and the base scenario at the same path."""

    name = "ray"

    def __init__(self, address: str | None = None, jobs: int | None = None, chunk: int = 2, window: int = 4):
        try:
            import ray
        except ImportError:
            raise ScenarioError("--executor", None, "ray is not installed: install hsmc-mj's ray extra, or pip install ray") from None
        self._ray = ray
        self._started = False
        if not ray.is_initialized():
            if address is not None:
                _probe(address)
            options: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False, "logging_level": "ERROR"}
            try:
                if address is None:
                    ray.init(num_cpus=jobs or default_jobs(), **options)
                else:
                    ray.init(address=address, **options)
            except (ConnectionError, RuntimeError, ValueError) as exc:
                raise ScenarioError("--address", None, f"cannot connect to the Ray cluster at {address!r}: {exc}") from None
            self._started = True
        self.workers = max(1, int(ray.cluster_resources().get("CPU", 1)))
        self.chunk = chunk
        self.window = window * self.workers
        self._remote = ray.remote(num_cpus=1, max_retries=RAY_RETRIES)(execute_chunk_quietly)

    def imap(self, task: Task, specs: Iterable[RunSpec]) -> Iterator[Row]:
        ray = self._ray
        died = (ray.exceptions.WorkerCrashedError, ray.exceptions.OutOfMemoryError)
        task_ref = ray.put(task)
        chunks = _chunks(specs, self.chunk)
        alone: list[RunSpec] = []  # the runs of a chunk whose worker died, to run one per task
        chunk_of: dict = {}
        pending: list = []
        try:
            while True:
                while len(pending) < self.window and (alone or (chunk := next(chunks, None)) is not None):
                    chunk = [alone.pop(0)] if alone else chunk
                    ref = self._remote.remote(task_ref, chunk)
                    chunk_of[ref] = chunk
                    pending.append(ref)
                if not pending:
                    return
                done, pending = ray.wait(pending, num_returns=1)
                for ref in done:
                    chunk = chunk_of.pop(ref)
                    try:
                        rows = ray.get(ref)
                    except died as exc:  # after Ray's retries: each run alone finds the one at fault
                        if len(chunk) > 1:
                            alone += chunk
                            continue
                        how = ("Ray's memory monitor killed it: out of memory" if isinstance(exc, ray.exceptions.OutOfMemoryError)
                               else "a crash, os._exit, or killed")
                        rows = [died_row(chunk[0], f"{WORKER_DIED} ({how}; in each of Ray's {1 + RAY_RETRIES} tries)")]
                    yield from rows
        except BaseException:
            for ref in pending:
                ray.cancel(ref, force=True)
            raise

    def close(self) -> None:
        if self._started:
            with stops.held():  # Ray's own locks, as the pool's (ProcessExecutor.close)
                self._ray.shutdown()
            self._started = False


#: how long a Ray address may take to accept a connection and to answer on it [s]
PROBE_TIMEOUT_S = 10.0
#: what an HTTP/2 client sends first (RFC 9113 3.4): the preface and an empty SETTINGS frame
_H2_PREFACE = b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n" + bytes([0, 0, 0, 4, 0, 0, 0, 0, 0])


def _probe(address: str, timeout: float = PROBE_TIMEOUT_S) -> None:
    """Fail within ``timeout``, in one line, if a ``HOST:PORT`` or ``ray://HOST:PORT`` address
    does not accept connections or does not answer on them (Ray itself retries for minutes,
    and waits forever on a server that accepts and never answers). Ray's GCS and its client
    server speak gRPC, whose HTTP/2 servers send their SETTINGS frame as soon as a client's
    preface arrives: any answer will do, silence is the error. (Not with RAY_USE_TLS, whose
    servers first wait for a TLS handshake: then only the connection is tried.)"""
    import socket

    target = address.removeprefix("ray://")
    host, sep, port = target.rpartition(":")
    if address == "auto" or not sep or not port.isdigit():
        return
    where = f"cannot connect to the Ray cluster at {address!r}"
    try:
        conn = socket.create_connection((host.strip("[]") or "127.0.0.1", int(port)), timeout=timeout)
    except OSError as exc:
        raise ScenarioError("--address", None, f"{where}: nothing accepts connections at {host}:{port} "
                            f"({exc.strerror or exc})") from None
    with conn:
        if os.environ.get("RAY_USE_TLS", "0").lower() in ("1", "true"):
            return
        try:
            conn.sendall(_H2_PREFACE)
            answer = conn.recv(1)
        except TimeoutError:
            answer = None
        except OSError as exc:
            raise ScenarioError("--address", None, f"{where}: the connection to {host}:{port} failed "
                                f"({exc.strerror or exc})") from None
    if not answer:
        said = "did not answer within" if answer is None else "closed the connection without answering within"
        raise ScenarioError("--address", None, f"{where}: {host}:{port} accepts connections but {said} "
                            f"{timeout:g} s (not a Ray cluster's port, or a hung server); check the address "
                            "(ray status prints it)")


def make_executor(kind: str, jobs: int | None = None, address: str | None = None) -> Executor:
    """``local`` (``jobs`` worker processes, default all cores) or ``ray``.

    ``--jobs 1`` is one worker process too, not this one: a run whose code crashes (a plug-in
    in native code, SIGSEGV) is then that run's row saying so and the study goes on, as with
    ``--jobs N`` (in this process the crash ended the command, exit 139 and no word, the runs
    since the last results part lost). The rows are the same bit for bit (a run's result
    depends on its spec alone); the cost is one worker's start. :class:`SerialExecutor` stays
    the in-process reference for the Python API (a debugger in a plug-in)."""
    if kind == "ray":
        return RayExecutor(None if address in (None, "local") else address, jobs)
    if kind != "local":
        raise ScenarioError("--executor", None, f"expected local or ray, got {kind!r}")
    if address is not None:
        raise ScenarioError("--address", None, "--address is for --executor ray")
    jobs = jobs or default_jobs()
    return ProcessExecutor(jobs)
