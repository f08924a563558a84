"""A run much slower than real time says so while it runs (``hsmc-mj run``).

A slow controller (a plug-in that takes a second per call, say) would otherwise run silently
for minutes. A daemon thread wakes every few seconds and reads the simulated time from the
plant's ``MjData`` (one float; the loops pay nothing per step): once the run has taken
:data:`AFTER` seconds of wall time and simulates slower than :data:`FACTOR` times real time,
it prints where the run is on stderr: on a terminal one progress line rewritten in place, in a
log (no terminal: CI) a line every :data:`EVERY_LOG` seconds. A paced run (``--realtime``) is
slow on purpose and says nothing. Only the simulation is timed: once its loop has ended (an
observer's ``finish``, before the recorders'), the wait for the recordings' writers and a live
stream is not the simulation's slowness, and the notice says no more.
"""

from __future__ import annotations

import sys
import threading
import time
from contextlib import contextmanager

__all__ = ["slow_run_notice", "AFTER", "FACTOR", "EVERY_LOG", "EVERY_TTY"]

#: wall seconds before a run can be called slow
AFTER = 3.0
#: slower than this many times real time (simulated s per wall s below 1 / FACTOR) is slow:
FACTOR = 10.0  # "by a large factor": a loaded machine runs the paper loop near real time
#: seconds between two lines in a log, and between two updates of a terminal's line
EVERY_LOG, EVERY_TTY = 5.0, 0.5


def _line(sim, elapsed: float) -> str:
    t = float(sim.data.time)
    period = sim.control_period
    steps = t / period if period > 0 else 0.0
    per_step = f"; {elapsed / steps:.3g} s of wall time per control step" if steps >= 1 else ""
    slower = f"{elapsed / t:.3g}x slower than real time" if t > 0 else "no simulated time yet"
    if t == 0 and (getattr(sim, "_engine", None) or ("",))[0] == "compiled":  # numba's first build of the law
        slower += " (numba is compiling the law for the compiled engine: once, then cached)"
    who = getattr(sim.controller, "label", None)
    hint = f" (is {who} the slow part?)" if who and steps >= 1 else ""
    return (f"hsmc-mj: t = {t:.4g} s of {sim.steps * sim.timestep:g} s simulated in {elapsed:.1f} s: "
            f"{slower}{per_step}{hint}")


class _Ended:
    """An observer that marks the end of the run's loop (first among the observers: before the
    recorders' ``finish``, which waits for the writers). Not per step: the compiled loop stays."""

    per_step = False

    def __init__(self):
        self.event = threading.Event()

    def start(self, sim) -> None:
        pass

    def control_step(self, sim, row: int) -> None:
        pass

    def finish(self, sim, result) -> None:
        self.event.set()


@contextmanager
def slow_run_notice(sim, stream=None):
    """While the block runs ``sim``, tell ``stream`` (stderr) when the run is slow (see above)."""
    stream = stream or sys.stderr
    try:
        tty = stream.isatty()
    except (AttributeError, ValueError, OSError):
        tty = False
    done = threading.Event()
    ended = _Ended()
    wrote = [False]

    def watch() -> None:
        start = time.monotonic()
        last = -1e9
        while not done.wait(EVERY_TTY if tty else 1.0):
            if ended.event.is_set():
                return
            elapsed = time.monotonic() - start
            if elapsed < AFTER or float(sim.data.time) * FACTOR >= elapsed:
                continue
            if not tty and elapsed - last < EVERY_LOG:
                continue
            last = elapsed
            text = _line(sim, elapsed)
            try:
                stream.write(("\r\x1b[K" + text) if tty else text + "\n")
                stream.flush()
                wrote[0] = True
            except (OSError, ValueError):
                return

    thread = threading.Thread(target=watch, name="hsmc-mj slow-run notice", daemon=True)
    sim.observers.insert(0, ended)
    thread.start()
    try:
        yield
    finally:
        done.set()
        if ended in sim.observers:
            sim.observers.remove(ended)
        if thread.is_alive():
            thread.join(timeout=2.0)
        if tty and wrote[0]:
            try:
                stream.write("\n")
                stream.flush()
            except (OSError, ValueError):
                pass
