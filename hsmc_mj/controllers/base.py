"""The interface every controller implements, and the failure of an undefined control law."""

from __future__ import annotations

from typing import Protocol

import numpy as np

__all__ = ["Controller", "ControlUndefined", "PART_NAMES"]

#: The parts of u = equivalent + switching + compensator, in this order, for logging.
PART_NAMES = ("equivalent", "switching", "compensator")


class ControlUndefined(RuntimeError):
    """The control law divides by (nearly) zero at this state: b_i = 0 or sum(w_r b_r) = 0."""


class Controller(Protocol):
    """A state-feedback law u(x) for eq. (1).

    ``compute`` returns u and fills the controller's preallocated arrays ``parts`` (the values of
    PART_NAMES), ``layers`` (the layer surfaces S_i; one entry for a single-layer surface) and
    ``surfaces`` (the subsystem surfaces s_i, in the paper's coordinate order).
    """

    needs_dynamics: bool
    layer_names: tuple[str, ...]
    parts: np.ndarray
    layers: np.ndarray
    surfaces: np.ndarray

    def compute(self, x: np.ndarray, f: np.ndarray | None, b: np.ndarray | None) -> float: ...
