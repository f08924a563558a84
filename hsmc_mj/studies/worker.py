"""One run of a study, as a worker executes it: build, simulate, measure, flatten to a row.

Runs never raise: a run whose overrides are invalid is a row with status ``invalid`` and the
message; an unexpected exception is a row with status ``error``; a run that diverges is a row
like any other (status ``diverged``). Nothing is recorded (no recorders are attached), so a
worker's memory stays flat however many runs it executes.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

from ..errors import ScenarioError
from ..analysis.expectations import Check, evaluate, parse_expectations
from ..analysis.metrics import metric_names, metric_of
from ..plant.model import Plant
from ..scenario.runner import prepare, run_setup
from .plan import RunSpec
from .reuse import setup_for

__all__ = ["Task", "execute", "execute_chunk", "execute_chunk_quietly", "quiet_mujoco", "row_columns", "metric_columns", "FIXED_COLUMNS"]

#: The columns every row has besides its axes and metrics (wall_s is the only one that is not
#: reproducible: it is the run's wall-clock time).
FIXED_COLUMNS = {"index": "int", "seed": "int", "status": "str", "error": "str", "success": "bool", "passed": "bool", "wall_s": "float"}


@dataclass(frozen=True)
class Task:
    """What every run of a study shares: the base scenario (absolute path) and the success checks."""

    base: str
    success: dict[str, Any] = field(default_factory=dict)
    # a worker amortizes loading the compiled loop (hsmc_mj.loop.kernel) over its runs; the results
    # are the same bit for bit, and runs it cannot take go to the Python loop
    engine: str = "compiled"
    # a worker builds a variant once and sets each run's x0 and seed (hsmc_mj.studies.reuse);
    # False builds every run from its scenario (the reference the reuse is tested against)
    reuse: bool = True
    # the study's fingerprint (hsmc_mj.studies.identity: its scenario, compiled models, versions):
    # what a worker's built variants are kept under, so that no other study or edited file
    # reuses them; empty: every run is built
    identity: str = ""


def metric_columns(plant: Plant) -> dict[str, str]:
    """The metric columns of a run of this plant and their types (status is a fixed column)."""
    return {k: metric_of(k).type for k in metric_names(plant) if k != "status"}


def row_columns(axis_columns: dict[str, str], plant: Plant) -> dict[str, str]:
    """Every column of a study's rows, in order: index, seed, axes, verdict, metrics."""
    fixed = dict(FIXED_COLUMNS)
    out = {"index": fixed.pop("index"), "seed": fixed.pop("seed")}
    out.update({k: v for k, v in axis_columns.items() if k not in out})
    out.update(fixed)
    out.update(metric_columns(plant))
    return out


_checks: dict[tuple, list[Check]] = {}


def _success_checks(success: dict[str, Any]) -> list[Check]:
    key = tuple(sorted((k, repr(v)) for k, v in success.items()))
    if key not in _checks:
        _checks[key] = parse_expectations(success)
    return _checks[key]


def execute(task: Task, spec: RunSpec) -> dict[str, Any]:
    """Run one point of a study and return its row (never raises, except KeyboardInterrupt)."""
    start = time.perf_counter()
    row: dict[str, Any] = {"index": spec.index, "seed": spec.seed, **spec.values,
                           "status": None, "error": None, "success": False, "passed": False}
    try:
        # a variant this worker built before, set to this run's x0 and seed (hsmc_mj.studies.reuse)
        if task.reuse and task.identity:
            setup, resolved = setup_for(task.identity, task.base, spec.overrides)
        else:
            setup, resolved = prepare(task.base, spec.overrides)
    except ScenarioError as exc:
        row.update(status="invalid", error=str(exc))
    except Exception as exc:  # a bug in building one point must not stop the others either
        row.update(status="error", error=f"{type(exc).__name__}: {exc}")
    else:
        setup.simulation.engine = task.engine
        try:
            report = run_setup(setup, resolved)
        except Exception as exc:  # a bug in a run must not stop thousands of others
            row.update(status="error", error=f"{type(exc).__name__}: {exc}")
        else:
            metrics = report.metrics
            row["status"] = metrics["status"]
            row["error"] = report.result.reason or None
            row["passed"] = report.passed
            row["success"] = all(e["passed"] for e in evaluate(_success_checks(task.success), metrics))
            row.update({k: v for k, v in metrics.items() if k != "status"})
    row["wall_s"] = time.perf_counter() - start
    return row


def execute_chunk(task: Task, specs: list[RunSpec]) -> list[dict[str, Any]]:
    return [execute(task, s) for s in specs]


def quiet_mujoco() -> None:
    """Silence MuJoCo's printed warnings in a worker process. It prints (and logs to
    MUJOCO_LOG.TXT) one for every run that blows up; in a study those are rows with status
    diverged, and thousands of lines would bury the progress bar. The runs' own checks read
    MuJoCo's warning counters, which a handler leaves as they are."""
    import mujoco

    mujoco.set_mju_user_warning(lambda message: None)


def execute_chunk_quietly(task: Task, specs: list[RunSpec]) -> list[dict[str, Any]]:
    """:func:`execute_chunk` for workers that have no initializer (Ray's)."""
    quiet_mujoco()
    return execute_chunk(task, specs)
