"""Seconds to physics steps: the one rule for a run's length and for when its events act.

``seconds / h`` carries a few ulps of rounding error (``0.0105 / 0.001`` is
``10.499999999999998``, ``0.002 / 0.001`` may come out as ``2.0000000000000004``), so both
rules judge it within ``TOLERANCE`` steps: a duration of 10.5 steps is 10.5 steps, whatever
its binary form.
"""

from __future__ import annotations

import math

__all__ = ["nearest_step", "first_step_at", "TOLERANCE"]

TOLERANCE = 1e-9  # in steps; far above a quotient's rounding error, far below one step


def nearest_step(seconds: float, h: float) -> int:
    """The whole number of steps nearest ``seconds / h``; a half rounds up (3.5 -> 4, 10.5 -> 11).

    Python's ``round`` rounds a half to even, and the binary quotient falls either side of the
    half, so ``round`` gave 0.0035 s 4 steps of 1 ms and 0.0105 s 10."""
    x = seconds / h
    n = math.floor(x)
    return n + 1 if x - n >= 0.5 - TOLERANCE else n


def first_step_at(seconds: float, h: float) -> int:
    """The first step k whose start k h is at or after ``seconds``: ceil(seconds / h)."""
    return math.ceil(seconds / h - TOLERANCE)
