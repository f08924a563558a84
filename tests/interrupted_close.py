"""A pool's close that outlives a stop at every bytecode of its shutdown (run as a script by
tests/test_command_stops.py).

With the command's stop handlers installed (``stops.raise_on_stop``), for k = 1, 2, ... a
fresh :class:`ProcessExecutor` (forked workers, so that each is cheap) gives its rows, and
then its :meth:`close` runs under a trace function that calls the SIGTERM handler at the k-th
bytecode once ``ProcessPoolExecutor.shutdown`` is entered, as the signal would if it came
there, for every k until the shutdown has let go of its lock. A stop that came just as ``shutdown`` took the
pool's ``_shutdown_lock`` left it taken: the pool's manager thread waited on it, and so did the
process's exit (a tune stopped as its search ended, in CI). The process must then exit before
the watchdog (argv[1] seconds) ends it with status 1 and every thread's traceback. Prints the
number of stops and "ok"."""

from __future__ import annotations

import faulthandler
import signal
import sys
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context

from hsmc_mj.loop import stops
from hsmc_mj.studies import executors


def chunk_rows(task, chunk):
    return [{"index": i} for i in chunk]


class Forked(executors.ProcessExecutor):
    @staticmethod
    def _new_pool(workers: int) -> ProcessPoolExecutor:
        return ProcessPoolExecutor(max_workers=workers, mp_context=get_context("fork"))


def close_stopped_at(k: int) -> bool:
    """Close a fresh pool, SIGTERM's handler called at the k-th bytecode from the start of
    ``ProcessPoolExecutor.shutdown``; returns whether that bytecode came after the shutdown
    had taken its ``_shutdown_lock`` and let go of it."""
    ex = Forked(1, chunk=1, window=1)
    assert sorted(r["index"] for r in ex.imap(None, range(2))) == [0, 1]
    lock = ex._pool._shutdown_lock
    count, taken, past = [0], [False], [False]
    handler = signal.getsignal(signal.SIGTERM)

    def local(frame, event, arg):
        if event == "opcode" and count[0] >= 0:
            count[0] += 1
            taken[0] = taken[0] or lock.locked()
            if count[0] == k:
                count[0] = -1
                past[0] = taken[0] and not lock.locked()
                handler(signal.SIGTERM, frame)
        return local

    def calls(frame, event, arg):
        if frame.f_code is ProcessPoolExecutor.shutdown.__code__ or count[0]:
            count[0] = count[0] or 0
            frame.f_trace_opcodes = True
            return local
        return calls if frame.f_code.co_name == "close" else None

    sys.settrace(calls)
    try:
        ex.close()
    except KeyboardInterrupt:
        pass
    finally:
        sys.settrace(None)
    return past[0]


def main() -> None:
    executors.execute_chunk = chunk_rows
    stops.raise_on_stop()
    faulthandler.dump_traceback_later(float(sys.argv[1]), exit=True)  # a stalled exit: status 1, with where
    k = 1
    while not close_stopped_at(k):
        k += 1
    print(k, "ok", flush=True)


if __name__ == "__main__":
    main()
