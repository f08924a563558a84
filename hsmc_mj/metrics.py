"""Metrics of a run, computed from its trajectory (the rows the recorders log too).

All are plain numbers (or None) in a flat dict keyed by dotted paths, the names that
``expect:`` blocks use, e.g. ``settle_time.x1``, ``max_abs_u``, ``ise.angles``.
"""

from __future__ import annotations

import math

import numpy as np

from .plant import Plant, state_names
from .simulation import RunResult

__all__ = ["compute_metrics", "metric_names", "settle_time", "DEFAULT_TOLERANCE"]

#: Settling tolerances by kind: 0.01 rad (0.57 deg), 0.05 m, 0.5 rad/s or m/s. In the paper's
#: run these bands lie well above the steady chattering and away from late overshoot peaks, so
#: settling times are well conditioned (they move < 3% when the timestep is halved).
DEFAULT_TOLERANCE = {"angle": 0.01, "position": 0.05, "rate": 0.5}


def settle_time(t: np.ndarray, v: np.ndarray, tol: float, completed: bool) -> float | None:
    """First time after which |v| stays within tol to the end of the run; None if it never does
    (or if the run did not complete: a state that is within tol when a run dies has not settled)."""
    if not completed or v.size == 0:
        return None
    outside = np.flatnonzero(~(np.abs(v) <= tol))
    if outside.size == 0:
        return float(t[0])
    last = outside[-1]
    return None if last + 1 >= t.size else float(t[last + 1])


def metric_names(plant: Plant, n_layers: int | None = None) -> list[str]:
    """Every metric key a run of this plant produces (for validating ``expect:`` blocks)."""
    names = state_names(plant.n)
    keys = ["status", "diverged", "diverged_time", "failed", "interrupted", "end_time", "max_abs_u",
            "ise.angles", "ise.positions", "ise.cart", "chattering", "chattering_late"]
    if plant.n >= 3:
        keys.append("max_abs_x5")
    for x in names:
        keys += [f"settle_time.{x}", f"max_abs.{x}", f"final.{x}", f"final_abs.{x}"]
    keys += [f"ise.{x}" for x in names[0::2]]
    return keys


def compute_metrics(
    plant: Plant, result: RunResult, control_period: float, duration: float, tolerances: list[float]
) -> dict[str, float | bool | str | None]:
    """The metrics of a run.

    * ``final.xk`` / ``final_abs.xk``: the state when the run ended (paper coordinates).
    * ``max_abs_u``: max |u|; ``max_abs.xk``: max |x_k| (``max_abs_x5``, the cart's, for n = 3).
    * ``settle_time.xk``: see :func:`settle_time`, with ``tolerances[k]``.
    * ``ise.xk`` = int x_k^2 dt over the position coordinates; ``ise.angles`` and
      ``ise.positions`` sum them by kind (``ise.cart`` is ``ise.positions``).
    * ``chattering``: total variation of u per second, sum |u_{j+1} - u_j| / T, over the run;
      ``chattering_late`` over its second half (the sliding phase, after the transient).
    * ``status``, ``diverged`` / ``failed`` and ``diverged_time``.
    """
    tr = result.trajectory
    names = state_names(plant.n)
    completed = result.status == "completed"
    m: dict[str, float | bool | str | None] = {
        "status": result.status,
        "diverged": result.status == "diverged",
        "failed": result.status == "failed",
        "interrupted": result.status == "interrupted",
        "diverged_time": result.end_time if result.status != "completed" else None,
        "end_time": result.end_time,
        "max_abs_u": float(np.max(np.abs(tr.u))) if tr.length else 0.0,
    }
    x = tr.x
    for k, name in enumerate(names):
        col = x[:, k]
        m[f"final.{name}"] = float(result.final_state[k])
        m[f"final_abs.{name}"] = abs(float(result.final_state[k]))
        m[f"max_abs.{name}"] = float(np.max(np.abs(col))) if tr.length else abs(float(result.final_state[k]))
        m[f"settle_time.{name}"] = settle_time(tr.t, col, tolerances[k], completed)
    if plant.n >= 3:
        m["max_abs_x5"] = m["max_abs.x5"]
    ise_angles = ise_positions = 0.0
    for i, kind in enumerate(plant.kinds):
        ise = float(np.sum(x[:, 2 * i] ** 2) * control_period)
        m[f"ise.{names[2 * i]}"] = ise
        if kind == "angle":
            ise_angles += ise
        else:
            ise_positions += ise
    m["ise.angles"] = ise_angles
    m["ise.positions"] = ise_positions
    m["ise.cart"] = ise_positions
    du = np.abs(np.diff(tr.u))
    span = max(result.end_time, control_period)
    m["chattering"] = float(np.sum(du) / span) if du.size else 0.0
    late = tr.t[1:] >= 0.5 * duration
    late_span = result.end_time - 0.5 * duration
    m["chattering_late"] = float(np.sum(du[late]) / late_span) if completed and late_span > 0 else None
    for key, value in m.items():
        if isinstance(value, float) and not math.isfinite(value):
            m[key] = None
    return m
