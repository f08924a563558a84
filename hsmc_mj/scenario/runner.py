"""Run a scenario file end to end: load, build, simulate, measure, check expectations."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any


from ..base.versions import versions
from .build import RunSetup, build
from ..analysis.expectations import evaluate, verdict
from ..analysis.metrics import compute_metrics
from ..plant.model import input_facts, state_names
from ..errors import ScenarioError
from .compose import attribute_to_override
from .schema import load_scenario
from ..analysis.end_stops import end_stops
from ..loop.actuators import model_range
from ..loop.simulation import Observer, RunResult

__all__ = ["Report", "prepare", "run_setup", "judge", "run_file"]


@dataclass
class Report:
    """Everything a run produced: setup, result, metrics and the checked expectations."""

    setup: RunSetup
    resolved: dict[str, Any]
    result: RunResult
    metrics: dict[str, Any]
    expectations: list[dict[str, Any]]

    @property
    def passed(self) -> bool:
        """Every check this run decides holds (a claim that holds only as a rate over seeds
        is decided by :func:`hsmc_mj.scenario.claims.check_over_seeds`, not by one run)."""
        return verdict(self.expectations)

    @property
    def name(self) -> str:
        return self.setup.scenario.name

    @property
    def limits(self) -> list[float | None]:
        """|x_k| beyond which the run diverges, per paper state (None: no limit)."""
        lim = self.setup.simulation.limits
        return [lim.get(k) for k in range(2 * self.setup.nominal_plant.n)]

    @property
    def actuator_range(self) -> tuple[float, float] | None:
        """[lo, hi] of u that the model's actuator applies (ctrlrange, forcerange, ...), or None."""
        return model_range(self.setup.stepped_plant.model)

    @cached_property  # a pass over the rows; the printed line and --json both read it
    def end_stops(self) -> tuple[dict[str, Any], ...]:
        """The joints' and tendons' ranges the run reached (:func:`hsmc_mj.analysis.end_stops.end_stops`):
        MuJoCo's end stops acted there, a force the controller's f and b do not include."""
        return tuple(end_stops(self.setup.stepped_plant, self.result.trajectory))

    def to_json(self) -> dict[str, Any]:
        names = state_names(self.setup.nominal_plant.n)
        return {
            "scenario": self.name,
            "source": self.setup.source,
            "status": self.result.status,
            "reason": self.result.reason,
            # a plug-in's failure: the frames of the user's files (file, line, function, code)
            "traceback": self.result.traceback,
            "diverged": self.result.diverged,
            "end_time": self.result.end_time,
            "engine": self.result.engine,
            "engine_reason": self.result.engine_reason,
            "state_names": names,
            "coordinate_kinds": list(self.setup.nominal_plant.kinds),
            "limits": self.limits,
            # what u is (quantity, unit, gear, target; a command, unit ctrl, where the target
            # does not get u itself): the unit of max_abs_u, actuator_range and u's metrics
            **input_facts(self.setup.stepped_plant.model),
            "end_stops": [dict(stop) for stop in self.end_stops],
            "final_state": [float(v) for v in self.result.final_state],
            "max_abs_u": self.metrics["max_abs_u"],
            "metrics": self.metrics,
            "expectations": self.expectations,
            "passed": self.passed,
            "seed": self.setup.scenario.seed,
            "resolved_scenario": self.resolved,
            # what a built-in law runs with (c and lambdas designed from poles, LQR's K); None for a plug-in
            "controller_gains": _gains(self.setup.simulation.controller),
            "versions": versions(),
        }


def _gains(controller) -> dict | None:
    gains = getattr(controller, "gains", None)
    return gains() if callable(gains) else None


def prepare(path: str | Path, overrides: list[str] | None = None, observers: list[Observer] | None = None) -> tuple[RunSetup, dict]:
    """Load and build a scenario (raises ScenarioError on invalid input); nothing runs."""
    scenario, _, path = load_scenario(path, overrides)
    try:
        setup = build(scenario, str(path), path.resolve().parent, observers)
    except ScenarioError as exc:  # a --set that builds no run names --set, not the file
        raise attribute_to_override(exc, overrides) from None
    resolved = scenario.model_dump(mode="json", exclude={"extends"})
    return setup, resolved


def judge(setup: RunSetup, resolved: dict, result: RunResult) -> Report:
    """The run's report: its metrics (:func:`~hsmc_mj.analysis.metrics.compute_metrics` over
    the control period ``timing.period``) and its expectations checked against them, made once
    per run. The recorders seal it in their files as the run ends (inside
    ``simulation.run()``), and :func:`run_setup` returns that same report: a run is judged once."""
    made = setup.report
    if made is not None and made.result is result:
        return made
    t = setup.scenario.timing
    metrics = compute_metrics(setup.nominal_plant, result, t.period, t.duration, setup.tolerances)
    setup.report = Report(setup, resolved, result, metrics, evaluate(setup.checks, metrics, setup.over))
    return setup.report


def run_setup(setup: RunSetup, resolved: dict) -> Report:
    """Run a built scenario and return its report (:func:`judge`)."""
    report = judge(setup, resolved, setup.simulation.run())
    setup.report = None  # the caller's now: a setup built once for many runs keeps no run alive
    return report


def run_file(path: str | Path, overrides: list[str] | None = None, observers: list[Observer] | None = None) -> Report:
    setup, raw = prepare(path, overrides, observers)
    return run_setup(setup, raw)
