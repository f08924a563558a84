"""The interface every controller implements, and the failure of an undefined control law."""

from __future__ import annotations

from typing import Protocol, Sequence

__all__ = ["Controller", "ControlUndefined", "PART_NAMES"]

#: The parts of u = equivalent + switching + compensator, in this order, for logging.
PART_NAMES = ("equivalent", "switching", "compensator")


class ControlUndefined(RuntimeError):
    """The control law divides by (nearly) zero at this state: b_i = 0 or sum(w_r b_r) = 0."""


class Controller(Protocol):
    """A state-feedback law u(x) for eq. (1).

    ``compute(x, f, b)`` takes sequences of floats (x: the paper state, length 2n; f, b of the
    nominal model, length n, or None when ``needs_dynamics`` is False), returns u and refills
    the controller's own lists ``parts`` (the values of PART_NAMES), ``layers`` (the layer
    surfaces S_i; one entry for a single-layer surface) and ``surfaces`` (the subsystem
    surfaces s_i in the paper's coordinate order, NaN where a controller has none).
    """

    needs_dynamics: bool
    layer_names: tuple[str, ...]
    parts: list[float]
    layers: list[float]
    surfaces: list[float]

    def compute(self, x: Sequence[float], f: Sequence[float] | None, b: Sequence[float] | None) -> float: ...
