"""Switching functions for the reaching law: the paper's sgn, or a boundary layer of width phi.

:func:`switch` is the one definition both engines use (a :func:`~hsmc_mj.compilable.compilable`
function of a kind code, s and 1/phi); :func:`make_switching` gives it as a function of s.
"""

from __future__ import annotations

import math
from typing import Callable

from ..compilable import compilable

__all__ = ["SwitchingFunction", "make_switching", "switch", "SWITCHING_KINDS", "switching_kind"]

SwitchingFunction = Callable[[float], float]

#: the kind codes of :func:`switch`, by name
SWITCHING_KINDS = {"sign": 0, "sat": 1, "tanh": 2}


@compilable
def switch(kind: int, s: float, phi_inv: float) -> float:
    """sw(s) of the reaching law (15)-(17): kind 0 sgn(s) (-1, 0 or 1, the paper's), kind 1
    sat(s/phi) = clip(s/phi, -1, 1), kind 2 tanh(s/phi); ``phi_inv`` = 1/phi."""
    if kind == 0:
        return 1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)
    if kind == 1:
        return max(-1.0, min(1.0, s * phi_inv))
    return math.tanh(s * phi_inv)


def switching_kind(kind: str, phi: float = 0.0) -> tuple[int, float]:
    """(kind code, 1/phi) for :func:`switch`; ValueError for an unknown kind or a missing phi."""
    if kind not in SWITCHING_KINDS:
        raise ValueError(f"unknown switching function {kind!r} (sign, sat, tanh)")
    if kind == "sign":
        return 0, 0.0
    if phi <= 0.0:
        raise ValueError(f"switching {kind!r} needs a boundary-layer width phi > 0")
    return SWITCHING_KINDS[kind], 1.0 / phi


def make_switching(kind: str, phi: float = 0.0) -> SwitchingFunction:
    """``sign``: sgn(s); ``sat``: sat(s/phi) = clip(s/phi, -1, 1); ``tanh``: tanh(s/phi)."""
    code, inv = switching_kind(kind, phi)
    return lambda s: switch(code, s, inv)
