"""Metrics of a run, computed from its trajectory (the rows the recorders log too).

All are plain numbers (or None) in a flat dict keyed by dotted paths, the names that
``expect:`` blocks use, e.g. ``settle_time.x1``, ``max_abs_u``, ``ise.angles``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..plant.model import Plant, state_names
from ..loop.simulation import RunResult

__all__ = ["compute_metrics", "metric_names", "metric_unit", "metric_of", "Metric", "METRICS", "ise_keys", "settle_time", "MetricsAccumulator", "DEFAULT_TOLERANCE"]

#: Settling tolerances by kind: 0.02 rad (1.15 deg), 0.05 m, 0.5 rad/s or m/s. In the paper's
#: run the eq. (39) disturbance keeps the angles wandering after settling with peaks up to
#: 0.012 rad (RMS 0.004 rad, seeds 0..39); 0.02 rad lies above that, so whether a run settles
#: does not depend on its seed (0.01 rad did: 15 of 40 seeds "never settled" in 4 s).
DEFAULT_TOLERANCE = {"angle": 0.02, "rotor": 0.05, "position": 0.05, "rate": 0.5}


@dataclass(frozen=True)
class Metric:
    """One metric of :func:`compute_metrics`, or a family of them: ``key`` is a name, or a
    pattern with ``{x}`` (one per state x1 .. x2n) or ``{q}`` (one per coordinate x1, x3, ..).
    ``unit``: how its unit follows from the plant: a unit itself ("s", "rad² s"), ``"u"`` (the
    input's), ``"u/s"``, ``"x"`` (the state's: a coordinate's by its kind, a rate's per
    second), ``"x² s"``, or None (a status or a flag); ``of``: the state a lone key is of
    (``max_abs_x5`` is x5's). ``type``: its column in a study's results. ``least``: the
    fewest coordinates a plant has for it to exist."""

    key: str
    unit: str | None = None
    type: str = "float"
    of: str | None = None
    least: int = 1

    def keys(self, states: list[str]) -> list[str]:
        """This metric's keys on a plant of these ``states`` (x1 .. x2n)."""
        if "{x}" in self.key:
            return [self.key.format(x=x) for x in states]
        if "{q}" in self.key:
            return [self.key.format(q=x) for x in states[0::2]]
        return [self.key] if len(states) >= 2 * self.least else []

    def state_of(self, key: str) -> str | None:
        """The state ``key`` (one of this metric's) is of, if it is of one."""
        head = self.key.split("{")[0]
        return key[len(head):] if "{" in self.key else self.of


#: every metric a run has, in the order :func:`metric_names` lists them (the lone keys, then
#: the per-state ones state by state, then the per-coordinate ones): the one table behind the
#: names ``expect:`` accepts, their units and a study's result columns
METRICS = (
    Metric("status", type="str"), Metric("diverged", type="bool"), Metric("diverged_time", "s"),
    Metric("failed", type="bool"), Metric("interrupted", type="bool"), Metric("end_time", "s"),
    Metric("max_abs_u", "u"), Metric("ise.angles", "rad² s"), Metric("ise.rotors", "rad² s"),
    Metric("ise.positions", "m² s"), Metric("ise.cart", "m² s"), Metric("chattering", "u/s"),
    Metric("chattering_late", "u/s"), Metric("max_abs_x5", "x", of="x5", least=3),
    Metric("settle_time.{x}", "s"), Metric("max_abs.{x}", "x"), Metric("late_max_abs.{x}", "x"),
    Metric("final.{x}", "x"), Metric("final_abs.{x}", "x"),
    Metric("ise.{q}", "x² s"),
)

#: a coordinate's unit by kind; where the kinds are not known (a study's summary over members)
_UNITS = {"angle": "rad", "rotor": "rad", "position": "m", None: "rad or m"}


def _state_unit(state: str, kinds: tuple[str, ...] | None, suffix: str = "") -> str:
    """x_k's unit: its coordinate's by kind (``kinds``; both alternatives if not known), per
    second for a rate (x2, x4, ..), then ``suffix`` ("² s")."""
    k = int(state[1:]) - 1
    base = _UNITS[kinds[k // 2] if kinds is not None and k // 2 < len(kinds) else None]
    rate = "/s" if k % 2 else ""
    return " or ".join(f"{b}{rate}{suffix}" for b in base.split(" or "))


def metric_of(key: str) -> Metric | None:
    """The :data:`METRICS` entry ``key`` is one of (None if it is not a metric's key)."""
    for metric in METRICS:
        if "{" not in metric.key:
            if key == metric.key:
                return metric
            continue
        head = metric.key.split("{")[0]
        tail = key[len(head):]
        if key.startswith(head) and tail[:1] == "x" and tail[1:].isdigit() and int(tail[1:]) >= 1:
            if "{q}" not in metric.key or int(tail[1:]) % 2 == 1:
                return metric
    return None


def metric_unit(key: str, kinds: tuple[str, ...] | None = None, u_unit: str | None = None) -> str | None:
    """The unit of the metric ``key`` (:data:`METRICS`): for the plant's coordinate ``kinds``
    and its input's unit (``input_quantity(model)["unit"]``: N, N m or ctrl) where given, else
    both alternatives ("rad or m", "N or N m"). None for a flag, a status, or a key that is
    not a metric's."""
    metric = metric_of(key)
    if metric is None or metric.unit is None:
        return None
    if metric.unit == "u":
        return u_unit or "N or N m"
    if metric.unit == "u/s":
        return f"{u_unit}/s" if u_unit else "(N or N m)/s"
    if metric.unit in ("x", "x² s"):
        return _state_unit(metric.state_of(key), kinds, "² s" if metric.unit == "x² s" else "")
    return metric.unit


def ise_keys(names, kinds) -> list[str]:
    """The ISE sums a plant of these coordinate ``names`` and ``kinds`` has, by kind:
    ``ise.angles``, ``ise.rotors``, and its positions' as ``ise.cart`` where it has a cart
    (the paper's name) or ``ise.positions`` (a ball's): no "ise.cart 0" without one."""
    positions = "ise.cart" if "cart" in names else "ise.positions"
    return [key for key, kind in (("ise.angles", "angle"), ("ise.rotors", "rotor"), (positions, "position")) if kind in kinds]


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
    """Every metric key a run of this plant produces (for validating ``expect:`` blocks), in
    :data:`METRICS`' order: the lone keys, the per-state ones state by state, then the
    per-coordinate ones."""
    states = state_names(plant.n)
    lone = [k for m in METRICS if "{" not in m.key for k in m.keys(states)]
    per_state = [m.key.format(x=x) for x in states for m in METRICS if "{x}" in m.key]
    per_coordinate = [k for m in METRICS if "{q}" in m.key for k in m.keys(states)]
    return lone + per_state + per_coordinate


class MetricsAccumulator:
    """The running sums, maxima and last band exits behind :func:`compute_metrics`, fed with
    consecutive rows (``t``, ``x``, ``u``) in one or more :meth:`update` calls, so that a run
    that keeps only a window of its trajectory (``timing.keep_rows``) still gets every metric
    of the whole run. Fed the whole trajectory at once, it does exactly what the single-pass
    formulas do (same numpy reductions, same order)."""

    def __init__(self, n_states: int, tolerances: list[float], duration: float):
        self.tolerances = [float(v) for v in tolerances]
        self.duration = float(duration)
        self.rows = 0
        self.t0: float | None = None
        self.max_abs_u = None
        self.max_abs = [None] * n_states
        self.late_max_abs = [None] * n_states  # over t >= duration / 2
        self.last_out = [-1] * n_states  # last row outside the settling band
        self.after_out: list[float | None] = [None] * n_states  # t of the row after it
        self.sq = [None] * n_states  # sum of x_k^2
        self.du = None  # sum |u_{j+1} - u_j|
        self.du_late = None
        self.last_u: float | None = None

    def copy(self) -> "MetricsAccumulator":
        new = MetricsAccumulator(len(self.max_abs), self.tolerances, self.duration)
        new.__dict__.update({k: (list(v) if isinstance(v, list) else v) for k, v in self.__dict__.items()})
        return new

    @staticmethod
    def _add(a, b):
        return b if a is None else a + b

    def update(self, t: np.ndarray, x: np.ndarray, u: np.ndarray, end_row: bool = False) -> None:
        """Add consecutive rows; ``end_row``: the last of them is the run's end row (a sample of
        the state for the maxima and the settling, no weight in the integral)."""
        k = t.shape[0]
        if k == 0:
            return
        first = self.rows
        if self.t0 is None:
            self.t0 = float(t[0])
        m = np.max(np.abs(u))
        self.max_abs_u = m if self.max_abs_u is None else max(self.max_abs_u, m)
        for j in range(x.shape[1]):
            col = x[:, j]
            m = np.max(np.abs(col))
            self.max_abs[j] = m if self.max_abs[j] is None else max(self.max_abs[j], m)
            late = col[t >= 0.5 * self.duration]
            if late.size:
                m = np.max(np.abs(late))
                self.late_max_abs[j] = m if self.late_max_abs[j] is None else max(self.late_max_abs[j], m)
            if self.last_out[j] == first - 1 and self.after_out[j] is None and first > 0:
                self.after_out[j] = float(t[0])  # the row after a band exit at the end of the last batch
            outside = np.flatnonzero(~(np.abs(col) <= self.tolerances[j]))
            if outside.size:
                last = int(outside[-1])
                self.last_out[j] = first + last
                self.after_out[j] = float(t[last + 1]) if last + 1 < k else None
            if j % 2 == 0:
                self.sq[j] = self._add(self.sq[j], np.sum((col[:-1] if end_row else col) ** 2))
        du = np.abs(np.diff(u)) if self.last_u is None else np.abs(np.diff(np.concatenate(([self.last_u], u))))
        lead = t[1:] if self.last_u is None else t
        if du.size:
            self.du = self._add(self.du, np.sum(du))
            self.du_late = self._add(self.du_late, np.sum(du[lead >= 0.5 * self.duration]))
        self.last_u = float(u[-1])
        self.rows += k

    def settle_time(self, j: int, completed: bool) -> float | None:
        """As :func:`settle_time` over every row fed."""
        if not completed or self.rows == 0:
            return None
        if self.last_out[j] < 0:
            return self.t0
        return None if self.last_out[j] + 1 >= self.rows else self.after_out[j]

    def metrics(self, plant: Plant, result: RunResult, control_period: float) -> dict[str, float | bool | str | None]:
        """The metrics of :func:`compute_metrics` from what was fed."""
        names = state_names(plant.n)
        completed = result.status == "completed"
        rows = self.rows
        m: dict[str, float | bool | str | None] = {
            "status": result.status,
            "diverged": result.status == "diverged",
            "failed": result.status == "failed",
            "interrupted": result.status == "interrupted",
            "diverged_time": result.end_time if result.status != "completed" else None,
            "end_time": result.end_time,
            "max_abs_u": float(self.max_abs_u) if rows else 0.0,
        }
        for k, name in enumerate(names):
            m[f"final.{name}"] = float(result.final_state[k])
            m[f"final_abs.{name}"] = abs(float(result.final_state[k]))
            m[f"max_abs.{name}"] = float(self.max_abs[k]) if rows else abs(float(result.final_state[k]))
            m[f"settle_time.{name}"] = self.settle_time(k, completed)
            late = self.late_max_abs[k]
            m[f"late_max_abs.{name}"] = float(late) if completed and late is not None else None
        if plant.n >= 3:
            m["max_abs_x5"] = m["max_abs.x5"]
        by_kind = {"angle": 0.0, "rotor": 0.0, "position": 0.0}
        for i, kind in enumerate(plant.kinds):
            ise = float((self.sq[2 * i] if rows else 0.0) * control_period)
            m[f"ise.{names[2 * i]}"] = ise
            by_kind[kind] += ise
        # by kind: a rotor turns freely (it has no band), so its angle is not summed with the
        # angles the law regulates (a TORA's ise.angles was its rotor's alone)
        m["ise.angles"], m["ise.rotors"], m["ise.positions"] = by_kind["angle"], by_kind["rotor"], by_kind["position"]
        m["ise.cart"] = m["ise.positions"]
        span = max(result.end_time, control_period)
        m["chattering"] = float(self.du / span) if self.du is not None else 0.0
        late_span = result.end_time - 0.5 * self.duration
        m["chattering_late"] = float((self.du_late if self.du_late is not None else 0.0) / late_span) if completed and late_span > 0 else None
        for key, value in m.items():
            if isinstance(value, float) and not math.isfinite(value):
                m[key] = None
        return m


def compute_metrics(
    plant: Plant, result: RunResult, control_period: float, duration: float, tolerances: list[float]
) -> dict[str, float | bool | str | None]:
    """The metrics of a run.

    * ``final.xk`` / ``final_abs.xk``: the state when the run ended (paper coordinates).
    * ``max_abs_u``: max |u|; ``max_abs.xk``: max |x_k| (``max_abs_x5``, the cart's, for n = 3),
      over every row, the end row (the state at the stop) included: max_abs >= final_abs.
      ``late_max_abs.xk``: max |x_k| over the run's second half (t >= T/2, the end row
      included), the residual after the transient; None unless the run completed.
    * ``settle_time.xk``: see :func:`settle_time`, with ``tolerances[k]``; the end row is a
      sample like the others (a state outside the band at t = duration has not settled).
    * ``ise.xk`` = int x_k^2 dt for each coordinate x1, x3, ... (x_k^2 times the control period
      summed over the control-step rows; the end row is the integral's endpoint, no term);
      ``ise.angles``, ``ise.rotors`` and ``ise.positions`` sum them by kind (angles, the
      freely turning rotors, positions; ``ise.cart`` is ``ise.positions``).
    * ``chattering``: total variation of u per second, sum |u_{j+1} - u_j| / T, over the run;
      ``chattering_late`` over its second half (the sliding phase, after the transient).
    * ``status``, ``diverged`` / ``failed`` and ``diverged_time``.

    A run that kept only a window of its rows carries the accumulator of the rows that left
    the window (``result.extra["metrics"]``); the window's rows are added to a copy of it.
    """
    tr = result.trajectory
    earlier = result.extra.get("metrics")
    if earlier is not None:
        if earlier.tolerances != [float(v) for v in tolerances]:
            raise ValueError("the run accumulated its metrics with other settling tolerances")
        acc = earlier.copy()
    else:
        acc = MetricsAccumulator(2 * plant.n, tolerances, duration)
    acc.update(tr.t, tr.x, tr.u, end_row=getattr(tr, "closed", False))
    return acc.metrics(plant, result, control_period)
