"""A pool that outlives stops at every point of its waits (run as a script by
tests/test_command_stops.py).

With the command's stop handlers installed (``stops.raise_on_stop``), ``ProcessExecutor.imap``
is consumed under a trace function that calls the SIGHUP handler at the k-th bytecode the
main thread runs, as the signal would if it came there, for k every STEP bytecodes across
the whole consumption (submits, waits, results). The pool is kept after each (``_terminate``
does nothing here), so a lock that an interrupted call left taken stalls the pool's manager
thread. Then one whole imap on the same pool must give every row, and the pool must shut
down, before the watchdog (argv[1] seconds) ends the process with status 1 and every
thread's traceback. Prints the number of stops and "ok"."""

from __future__ import annotations

import faulthandler
import signal
import sys

from hsmc_mj.loop import stops
from hsmc_mj.studies import executors

ROWS = 8
STEP = 40  # the unsafe window of concurrent.futures.wait (before) is ~60 bytecodes a wait


def chunk_rows(task, chunk):
    return [{"index": i} for i in chunk]


class Kept(executors.ProcessExecutor):
    def _terminate(self, calls, pending) -> None:  # the pool outlives the interrupted imap
        pass


def consume(ex: Kept, k: int) -> int:
    """One imap consumed, SIGHUP's handler called at its k-th bytecode (0: never); returns
    the bytecodes counted."""
    count = [0]
    handler = signal.getsignal(signal.SIGHUP)

    def local(frame, event, arg):
        if event == "opcode":
            count[0] += 1
            if count[0] == k:
                sys.settrace(None)
                handler(signal.SIGHUP, frame)
        return local

    def calls(frame, event, arg):
        frame.f_trace_opcodes = True
        return local

    rows = ex.imap(None, range(ROWS))
    sys.settrace(calls)
    try:
        for _ in rows:
            pass
    except KeyboardInterrupt:
        pass
    finally:
        sys.settrace(None)
        rows.close()
    return count[0]


def main() -> None:
    executors.execute_chunk = chunk_rows
    stops.raise_on_stop()
    faulthandler.dump_traceback_later(float(sys.argv[1]), exit=True)  # a stalled pool: exit 1, with where
    ex = Kept(2, chunk=1, window=4)
    total = consume(ex, 0)
    interrupted = 0
    for k in range(1, total, STEP):
        consume(ex, k)
        interrupted += 1
    rows = sorted(r["index"] for r in ex.imap(None, range(4 * ROWS)))
    assert rows == list(range(4 * ROWS)), rows
    ex.close()
    print(interrupted, "ok", flush=True)


if __name__ == "__main__":
    main()
