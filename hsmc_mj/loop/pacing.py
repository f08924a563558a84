"""Real-time pacing: the loop waits so that sim time runs at ``factor`` times wall-clock time.

:class:`Pacer` is a per-step observer: it makes the run use the Python engine (the compiled
loop has no per-step hook; its ``engine_reason`` says why) and, after a control step that
is ahead of the wall clock, sleeps until the wall clock catches up. It sleeps only when at
least :data:`MIN_SLEEP_S` ahead, so a 1 kHz control loop costs one ``time.sleep`` every few
milliseconds, never a busy wait. A run that falls behind (a slow machine) is not made to
catch up faster than it can: pacing only ever slows a run down.
"""

from __future__ import annotations

import time

__all__ = ["Pacer", "MIN_SLEEP_S", "MIN_FACTOR"]

#: the slowest pacing [x wall-clock time]: at 1e-6 a 1 ms control step takes 1000 s of wall
#: time, far slower than any run anyone watches; a smaller factor (1e-300: each step would
#: last longer than the universe) is a typo, refused rather than run forever
MIN_FACTOR = 1e-6

#: the least lead worth a sleep [s] (shorter sleeps cost more than they pace)
MIN_SLEEP_S = 0.002


#: the longest single sleep [s]: a stop signal (which, in a guarded run, only sets a flag and
#: so does not cut a sleep short) ends the run within this, not after the whole lead
STOP_CHECK_S = 0.05


def _sleep(lead: float) -> float:
    """Sleep ``lead`` seconds, in slices, unless a stop signal comes (then return at once: the
    loop ends the run at this step); the time slept."""
    from . import stops

    start = time.perf_counter()
    end = start + lead
    while not stops.flag[0]:
        left = end - time.perf_counter()
        if left <= 0:
            break
        time.sleep(min(left, STOP_CHECK_S))
    return time.perf_counter() - start


class Pacer:
    """Paces ``sim``'s control steps to ``factor`` x wall-clock time (1: real time, 0.1: ten
    times slower). ``on_step(sim, row)``, if given, runs after each paced control step (the
    interactive viewer's sync); ``on_finish(sim, result)`` when the run ends, before the
    observers after it (the pacer goes first: the viewer's pushes reach the recorder)."""

    per_step = True

    def __init__(self, factor: float = 1.0, on_step=None, on_finish=None):
        if not (MIN_FACTOR <= factor < float("inf")):
            raise ValueError(f"the real-time factor must be at least {MIN_FACTOR:g} and finite, got {factor!r}")
        self.factor = float(factor)
        self.on_step, self.on_finish = on_step, on_finish
        self.engine_reason = f"--realtime {self.factor:g}: the Python engine paces each control step"
        self.slept = 0.0

    def start(self, sim) -> None:
        self._t0 = time.perf_counter()
        self._period = sim.control_period / self.factor  # wall seconds per row

    def control_step(self, sim, row: int) -> None:
        # row ``row``'s control acts over [row, row + 1) periods: hold until that period's end
        lead = self._t0 + (row + 1) * self._period - time.perf_counter()
        if lead >= MIN_SLEEP_S:
            self.slept += _sleep(lead)
        if self.on_step is not None:
            self.on_step(sim, row)

    def finish(self, sim, result) -> None:
        if self.on_finish is not None:
            self.on_finish(sim, result)
