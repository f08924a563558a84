"""Gain search (``hsmc-mj tune``): scipy.optimize over scenario keys (c, lambdas, k, eta, ...).

cost(candidate) = mean over the cases of sum(weight * metric), e.g. ISE of the angles and the
cart plus a force penalty. A run that does not complete, or whose max |u| exceeds the force
bound, costs ``penalty * (1 + how far it missed)`` instead, so infeasible candidates still rank.
Each case keeps one seed for the whole search (common random numbers: the cost is a fixed
function of the gains, not a noisy one). Candidates are evaluated as batches of runs through
the study executors: a whole differential-evolution generation at once (``vectorized``), or one
Nelder-Mead point (its cases) at a time.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console

from ..loop import stops
from ..errors import ScenarioError
from ..analysis.metrics import metric_names
from ..scenario.runner import prepare
from .executors import Executor
from .keys import key_problem
from .plan import RunSpec, lookup, encode_override, run_seed
from .identity import check_resumable, controller_files, fingerprint_of, study_identity
from .lock import hold_out
from .results import ResultsWriteError, ResultWriter, clear, clear_temporary, read_meta, scan_parts, set_aside, write_meta, write_text
from .schema import Study
from .worker import Task, row_columns

__all__ = ["TunePlan", "TuneResult", "run_tune", "row_cost", "row_miss", "row_feasible"]


class TunePlan:
    """The candidates' runs: parameters -> one spec per case, with the checks done up front."""

    def __init__(self, study: Study, source: str = "study"):
        self.study = study
        self.cfg = study.tune
        self.source = source
        self.keys = list(self.cfg.parameters)
        self.bounds = [tuple(self.cfg.parameters[k]) for k in self.keys]
        self.cases = list(self.cfg.cases.items())
        self.duration = 1.0
        self.start: list[float] = []
        self.columns: dict[str, str] = {}

    def case_overrides(self, c: int) -> list[str]:
        name, overrides = self.cases[c]
        out = [encode_override("seed", run_seed(self.study.seed, c))]
        out += [encode_override(k, v) for k, v in self.study.set.items()]
        return out + [encode_override(k, v) for k, v in overrides.items()]

    def specs(self, first_index: int, candidate: int, x: np.ndarray) -> list[RunSpec]:
        params = {k: float(v) for k, v in zip(self.keys, x)}
        out = []
        for c, (name, _) in enumerate(self.cases):
            overrides = self.case_overrides(c) + [encode_override(k, v) for k, v in params.items()]
            seed = run_seed(self.study.seed, c)
            for o in overrides:  # a case may give its own seed
                if o.startswith("seed="):
                    seed = int(json.loads(o[5:]))
            out.append(RunSpec(first_index + c, seed, {"candidate": candidate, "case": name, **params}, overrides))
        return out

    def validate(self) -> None:
        """Exit 2 before anything runs: unknown keys, an invalid case, unknown cost metrics."""
        keys = self.keys + list(self.study.set) + [k for _, o in self.cases for k in o]
        for key in keys:
            problem = key_problem(key)
            if problem:
                raise ScenarioError(self.source, "tune", problem)
        code_files: list[str] = []
        for c, (name, _) in enumerate(self.cases):
            try:
                setup, resolved = prepare(self.study.base, self.case_overrides(c))
            except ScenarioError as exc:
                raise ScenarioError(self.source, f"tune.cases.{name}", f"invalid: {exc}") from None
            if c == 0:
                base_setup, base_resolved = setup, resolved
            code_files += controller_files(setup)  # a case may run another plug-in
        start = self.cfg.start or {}
        self.start = []
        for key, (low, high) in zip(self.keys, self.bounds):
            value = start.get(key)
            if value is None:
                try:
                    value = lookup(base_resolved, key)
                except (KeyError, IndexError, ValueError, TypeError):
                    value = None
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                value = 0.5 * (low + high)
            self.start.append(min(max(float(value), low), high))
        names = metric_names(base_setup.nominal_plant)
        for term in self.cfg.cost.terms:
            if term not in names:
                raise ScenarioError(self.source, "tune.cost.terms", f"{term!r} is not a metric; metrics: {', '.join(names)}")
        for c in range(len(self.cases)):
            try:
                prepare(self.study.base, self.case_overrides(c) + [encode_override(k, v) for k, v in zip(self.keys, self.start)])
            except ScenarioError as exc:
                raise ScenarioError(self.source, "tune.parameters", f"the start point is invalid: {exc}") from None
        self.duration = base_setup.scenario.timing.duration
        resolved = base_setup.scenario.model_dump(mode="json")
        resolved.pop("seed", None)
        # what the runs depend on; not the iteration budget, which a resumed search may raise
        definition = self.study.model_dump(mode="json")
        definition.get("tune", {}).get("optimizer", {}).pop("maxiter", None)
        # and the models the runs step, as compiled (an edited model file changes the search)
        self.identity = study_identity(self.study, base_setup, resolved, definition, code_files)
        self.fingerprint = fingerprint_of(self.identity)
        axis = {"candidate": "int", "case": "str", **{k: "float" for k in self.keys}}
        self.columns = {**row_columns(axis, base_setup.nominal_plant), "cost": "float"}


def row_miss(row: dict[str, Any], force_bound: float | None, duration: float) -> float:
    """How far one run missed the constraints (0: feasible): 1 + the share of the horizon it
    did not reach when it did not complete, plus 1 + the relative excess of max |u| over the
    force bound."""
    miss = 0.0
    if row.get("status") != "completed":
        end = row.get("end_time") or 0.0
        miss += 1.0 + max(0.0, 1.0 - end / duration)
    u = row.get("max_abs_u")
    if force_bound is not None and u is not None and u > force_bound:
        miss += 1.0 + (u - force_bound) / force_bound
    return miss


def row_cost(row: dict[str, Any], terms: dict[str, float], force_bound: float | None, penalty: float, duration: float) -> float:
    """The cost of one run (see the module docstring): ``penalty * (1 + miss)`` for an
    infeasible run (:func:`row_miss`) or one whose cost terms are not finite (miss 1)."""
    miss = row_miss(row, force_bound, duration)
    if miss:
        return penalty * (1.0 + miss)
    total = 0.0
    for key, weight in terms.items():
        v = row.get(key)
        if v is None or not math.isfinite(v):
            return penalty * 2.0
        total += weight * v
    return total


def row_feasible(row: dict[str, Any], terms: dict[str, float], force_bound: float | None, duration: float) -> bool:
    """Whether one run met the constraints and has a finite cost. A candidate is feasible when
    every case's run is: its mean cost alone cannot say so (one infeasible case among several
    feasible ones can average below the penalty)."""
    if row_miss(row, force_bound, duration):
        return False
    return all(row.get(k) is not None and math.isfinite(row[k]) for k in terms)


@dataclass
class TuneResult:
    best: dict[str, float]
    cost: float
    feasible: bool
    evaluations: int
    interrupted: bool = False
    history: list[float] = field(default_factory=list)
    message: str = ""
    reused: int = 0  # runs taken from a resumed search's evaluations


def _resumable(plan: TunePlan, out: Path, resume: bool, overwrite: bool) -> dict[tuple[int, str], dict]:
    """The runs already in ``out/evaluations`` by (candidate, case), for ``resume``; checks that
    they belong to this search. Without ``resume``, a folder with results is refused unless
    ``overwrite`` (which clears it)."""
    evaluations, meta_path = out / "evaluations", out / "tune_study.json"
    existing = bool(list(evaluations.glob("part-*"))) if evaluations.is_dir() else False
    if existing and not (resume or overwrite):
        raise ScenarioError("--out", None, f"{out} already holds a search's evaluations; pass --resume to continue it or --overwrite to start again")
    meta = read_meta(meta_path)
    if resume and existing:
        check_resumable(out, "search", meta, plan.identity, plan.fingerprint)
    if not resume:
        clear(evaluations)
        clear(out / "damaged")
    clear_temporary(evaluations)
    rows: list[dict] = []
    if resume:
        rows, damaged = scan_parts(evaluations, plan.columns)
        if damaged:
            moved = set_aside(damaged, out / "damaged")
            warn = Console(stderr=True)
            for bad, target in zip(damaged, moved):
                warn.print(f"warning: the evaluations part {bad.path} {bad.reason}: its runs are not on disk and will "
                           f"run again (the file is moved to {target})", highlight=False, soft_wrap=True, markup=False)
    write_meta(meta_path, {"study": plan.study.model_dump(mode="json"), "fingerprint": plan.fingerprint,
                           "columns": plan.columns, "identity": plan.identity})
    return {(r["candidate"], r["case"]): r for r in rows}


def run_tune(plan: TunePlan, executor: Executor, out: Path, *, fmt: str = "auto", maxiter: int | None = None,
             console: Console | None = None, resume: bool = False, overwrite: bool = False) -> TuneResult:
    """Run the optimizer; every run is a row in ``out/evaluations``; the answer in ``out/tune.json``.

    ``resume`` continues a search in ``out``: the optimizer is deterministic (seeded), so it
    proposes the same candidates again, and the runs already on disk are taken from there
    instead of being run again (their parameters are checked against the proposal). The folder
    is locked while the search runs; a failed write (a full disk) is exit 2 and keeps the runs
    written before it."""
    with hold_out(out, "search"):
        try:
            return _run_tune(plan, executor, out, fmt, maxiter, console, resume, overwrite)
        except ResultsWriteError as exc:
            raise ScenarioError("--out", None, f"cannot write the evaluations to {out} ({exc.reason}; is the disk full?): "
                                f"the search stopped. The {exc.written} runs written are kept (every part is written "
                                "whole); free space and continue with --resume") from None


def _run_tune(plan: TunePlan, executor: Executor, out: Path, fmt: str, maxiter: int | None, console: Console | None,
              resume: bool, overwrite: bool) -> TuneResult:
    from scipy.optimize import differential_evolution, minimize

    cfg = plan.cfg
    console = console or Console(stderr=True)
    task = Task(plan.study.base, plan.study.success, identity=plan.fingerprint)  # a worker builds each case once
    state = {"index": 0, "candidate": 0, "best": math.inf, "best_x": np.array(plan.start), "best_met": False,
             "history": [], "reused": 0}
    done = _resumable(plan, out, resume, overwrite)
    writer = ResultWriter(out / "evaluations", plan.columns, fmt)

    def cost(row: dict) -> float:
        return row_cost(row, cfg.cost.terms, cfg.cost.force_bound, cfg.cost.penalty, plan.duration)

    def feasible(row: dict) -> bool:
        return row_feasible(row, cfg.cost.terms, cfg.cost.force_bound, plan.duration)

    def evaluate(xs: np.ndarray) -> np.ndarray:
        """Costs of candidates xs (S, N): all their runs submitted at once (those not on disk)."""
        specs: list[RunSpec] = []
        first = state["candidate"]
        totals = np.zeros(len(xs))
        met = np.ones(len(xs), dtype=bool)  # every case's run of the candidate feasible so far
        for x in xs:
            for spec in plan.specs(state["index"], state["candidate"], x):
                row = done.pop((spec.values["candidate"], spec.values["case"]), None)
                if row is None:
                    specs.append(spec)
                    continue
                if any(row[k] != spec.values[k] for k in plan.keys):
                    raise ScenarioError("--resume", None, f"the evaluations in {out} do not follow this search "
                                        f"(candidate {row['candidate']} differs); use a new --out or --overwrite")
                totals[row["candidate"] - first] += cost(row) / len(plan.cases)
                met[row["candidate"] - first] &= feasible(row)
                state["reused"] += 1
            state["index"] += len(plan.cases)
            state["candidate"] += 1
        for row in executor.imap(task, specs):
            row["cost"] = cost(row)
            totals[row["candidate"] - first] += row["cost"] / len(plan.cases)
            met[row["candidate"] - first] &= feasible(row)
            writer.write(row)
            stops.raise_if_stopped()  # a stop whose KeyboardInterrupt a finalizer swallowed
        j = int(np.argmin(totals))
        if totals[j] < state["best"]:
            state["best"], state["best_x"], state["best_met"] = float(totals[j]), np.array(xs[j]), bool(met[j])
        return totals

    iters = maxiter or cfg.optimizer.maxiter
    interrupted = False
    message = ""
    try:
        if cfg.optimizer.method == "differential_evolution":
            def progress(intermediate_result) -> None:  # scipy passes an OptimizeResult by this name
                state["history"].append(float(intermediate_result.fun))
                console.print(f"generation {len(state['history'])}: best cost {intermediate_result.fun:.6g}", highlight=False)

            res = differential_evolution(
                lambda x: evaluate(np.atleast_2d(x.T)), plan.bounds, maxiter=iters, popsize=cfg.optimizer.popsize,
                tol=cfg.optimizer.tol, rng=np.random.default_rng(plan.study.seed), polish=False,
                vectorized=True, updating="deferred", callback=progress, x0=np.array(plan.start),
            )
        else:
            res = minimize(lambda x: float(evaluate(np.atleast_2d(x))[0]), np.array(plan.start), method="Nelder-Mead",
                           bounds=plan.bounds, options={"maxiter": iters, "xatol": cfg.optimizer.tol, "fatol": cfg.optimizer.tol})
        message = str(res.message)
    except KeyboardInterrupt:
        interrupted = True
        message = "interrupted"
    finally:
        writer.close()
    best = {k: float(v) for k, v in zip(plan.keys, state["best_x"])}
    feasible = state["best_met"]  # the best candidate's runs, case by case
    result = TuneResult(best, state["best"], feasible, state["candidate"], interrupted, state["history"], message,
                        reused=state["reused"])
    write_text(out / "tune.json", json.dumps({
        "study": plan.study.name, "best": best, "cost": result.cost, "feasible": feasible,
        "candidates": result.evaluations, "runs": state["index"], "history": result.history,
        "message": message, "set": [encode_override(k, v) for k, v in best.items()],
    }, indent=2) + "\n")
    return result
