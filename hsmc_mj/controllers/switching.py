"""Switching functions for the reaching law: the paper's sgn, or a boundary layer of width phi."""

from __future__ import annotations

import math
from typing import Callable

__all__ = ["SwitchingFunction", "make_switching"]

SwitchingFunction = Callable[[float], float]


def _sign(s: float) -> float:
    """sgn(s) as in eqs. (15)-(17): -1, 0 or 1."""
    return 1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)


def make_switching(kind: str, phi: float = 0.0) -> SwitchingFunction:
    """``sign``: sgn(s); ``sat``: sat(s/phi) = clip(s/phi, -1, 1); ``tanh``: tanh(s/phi)."""
    if kind == "sign":
        return _sign
    if phi <= 0.0:
        raise ValueError(f"switching {kind!r} needs a boundary-layer width phi > 0")
    inv = 1.0 / phi
    if kind == "sat":
        return lambda s: max(-1.0, min(1.0, s * inv))
    if kind == "tanh":
        return lambda s: math.tanh(s * inv)
    raise ValueError(f"unknown switching function {kind!r} (sign, sat, tanh)")
