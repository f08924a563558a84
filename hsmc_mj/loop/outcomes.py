"""How a span of the closed loop ends, and the words for it: defined once for every driver.

The stepper (:func:`hsmc_mj.loop.stepper.closed_loop`) returns one of the codes below with
the index and value that explain it; :func:`hsmc_mj.loop.driver.run` (both engines),
:class:`hsmc_mj.loop.simulation.Simulation` (the final state) and :mod:`hsmc_mj.env` word
them with the functions here, so that a reason reads the same whoever stopped the run.
"""

from __future__ import annotations

__all__ = ["COMPLETED", "NOT_FINITE", "LIMIT", "UNDEFINED", "FORCE", "STOPPED",
           "NOT_FINITE_REASON", "FINAL_NOT_FINITE_REASON", "beyond", "force", "undefined"]

#: the span ran to its last step
COMPLETED = 0
#: sum_i |x_i| is not finite or beyond :data:`hsmc_mj.loop.limits.HUGE` (index -1, value: the sum)
NOT_FINITE = 1
#: x_index left its limit (value: x_index)
LIMIT = 2
#: the control law is undefined at the state (index: the law's status, value: its value)
UNDEFINED = 3
#: the law's force is not finite or beyond :data:`hsmc_mj.loop.limits.MAX_FORCE` (value: u)
FORCE = 4
#: a stop signal came (:mod:`hsmc_mj.loop.stops`), polled at a control step
STOPPED = 5

NOT_FINITE_REASON = "the state is not finite or beyond 1e10"
FINAL_NOT_FINITE_REASON = "the final state is not finite"


def beyond(i: int, value: float, limit: float) -> str:
    """Why a run whose x_{i+1} = value left its limit has diverged."""
    return f"|x{i + 1}| = {abs(value):.4g} exceeds the limit {limit:.4g}"


def force(u: float) -> str:
    """Why a run whose law returned the force u (not finite, or beyond 1e10) has failed."""
    return f"the control law returned u = {u}"


def undefined(exc: BaseException) -> str:
    """Why a run whose law raised ControlUndefined (``exc``, not a plug-in's failure) has failed."""
    return f"control law undefined: {exc}"
