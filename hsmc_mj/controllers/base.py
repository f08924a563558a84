"""The interface every controller implements, the failure of an undefined control law, and the
optional compiled law through which a controller runs on the compiled engine.

The compiled-law protocol
-------------------------
A controller may offer ``compiled_law() -> CompiledLaw | None``. The compiled engine
(:mod:`hsmc_mj.loop.kernel`) calls, at every control step,

    status, value = law(x, f, b, params, state, parts, layers, surfaces)

* ``law``: a :func:`hsmc_mj.compilable.compilable` function (a plain Python function the
  kernel compiles with numba, ``cache=True``) or a numba ``njit(cache=True)`` dispatcher; it
  must be a module-level function (not a closure: a closure's cache key differs in every
  process, so it would compile again in each).
* ``x`` (2n, the measured paper state), ``f``, ``b`` (n, the nominal model's at x; zeros when
  ``needs_dynamics`` is False): float64 arrays, read only.
* ``params``: the ``params`` tuple of the :class:`CompiledLaw` (numpy arrays and scalars,
  fixed for the run); ``state``: its float64 array, the law's memory between control steps
  (an integral, a filter), which the law updates in place and ``reset()`` restores.
* ``parts`` (3: PART_NAMES), ``layers`` (``len(layer_names)``), ``surfaces`` (n): float64
  arrays the law fills (they are the trajectory row's columns; write NaN where a value has no
  meaning).
* returns ``(LAW_OK, u)``, or ``(status > 0, value)`` when the law is undefined at x: the run
  then ends ``failed`` and the controller's own ``compute`` at the same state words the reason
  (it raises :class:`ControlUndefined`).

A controller without ``compiled_law`` (or returning None) runs on the Python engine; one with
it runs on either, with the same trajectory when its ``compute`` calls the same ``law`` (as
the built-in controllers do: :mod:`hsmc_mj.controllers.hsmc`, ``single_layer``, ``lqr``).
"""

from __future__ import annotations

from typing import Callable, NamedTuple, Protocol, Sequence

import numpy as np

__all__ = ["Controller", "ControlUndefined", "CompiledLaw", "PART_NAMES", "LAW_OK"]

#: The parts of u = equivalent + switching + compensator, in this order, for logging.
PART_NAMES = ("equivalent", "switching", "compensator")

#: the status of a law that is defined at the state (its value is u)
LAW_OK = 0


class ControlUndefined(RuntimeError):
    """The control law divides by (nearly) zero at this state: b_i = 0 or sum(w_r b_r) = 0."""


class CompiledLaw(NamedTuple):
    """What a controller's ``compiled_law()`` returns (see the module doc)."""

    law: Callable
    params: tuple
    state: np.ndarray


class Controller(Protocol):
    """A state-feedback law u(x) for eq. (1).

    ``compute(x, f, b)`` takes sequences of floats (x: the paper state, length 2n; f, b of the
    nominal model, length n, or None when ``needs_dynamics`` is False), returns u and refills
    the controller's own lists ``parts`` (the values of PART_NAMES), ``layers`` (the layer
    surfaces S_i; one entry for a single-layer surface) and ``surfaces`` (the subsystem
    surfaces s_i in the paper's coordinate order, NaN where a controller has none): read them
    before the next call, which refills them. Optional: ``compiled_law()`` (above).
    """

    needs_dynamics: bool
    layer_names: tuple[str, ...]
    parts: list[float]
    layers: list[float]
    surfaces: list[float]

    def compute(self, x: Sequence[float], f: Sequence[float] | None, b: Sequence[float] | None) -> float: ...
