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
from ..analysis.metrics import ise_keys, metric_names
from ..scenario.runner import prepare
from .executors import Executor
from .keys import controller_kinds, key_problem
from .plan import MAX_RUNS, RunSpec, lookup, encode_override, run_seed
from .identity import check_resumable, controller_files, fingerprint_of, study_identity
from .lock import hold_out
from .results import ResultsWriteError, ResultWriter, clear, clear_temporary, read_meta, scan_parts, set_aside, write_meta, write_text
from .schema import Study
from .worker import Task, metric_columns, row_columns

__all__ = ["TunePlan", "TuneResult", "run_tune", "cost_said", "default_cost_terms", "row_score", "row_cost", "row_miss", "row_feasible", "search_runs", "check_budget"]


def search_runs(method: str, maxiter: int, popsize: int, parameters: int, cases: int) -> int:
    """The most runs a search can make, as scipy counts its evaluations (no polishing), times
    the cases each candidate runs. Differential evolution evaluates its population of
    max(5, popsize * N) candidates once to start and once per generation:
    (maxiter + 1) * population. Nelder-Mead evaluates its N + 1 vertices, then at most N + 2
    points an iteration (a reflection, an expansion or a contraction, a shrink of N), for
    maxiter - 1 iterations: at most (maxiter + 1) * (N + 2)."""
    if method == "differential_evolution":
        return (maxiter + 1) * max(5, popsize * parameters) * cases
    return (maxiter + 1) * (parameters + 2) * cases


def check_budget(study: Study, source: str, maxiter: int | None = None) -> None:
    """Refuse, before anything runs, a search that can make more than MAX_RUNS runs (the cap
    of a sweep): a popsize of 10**9 built a population of 10**9 candidates, 7.6 GB in 20 s before
    the first run. ``maxiter`` is the command line's --maxiter, if given."""
    cfg = study.tune
    opt = cfg.optimizer
    n, cases = len(cfg.parameters), len(cfg.cases)
    iters = maxiter or opt.maxiter
    runs = search_runs(opt.method, iters, opt.popsize, n, cases)
    if runs <= MAX_RUNS:
        return
    where, key = ("--maxiter", None) if maxiter else (source, "tune.optimizer.maxiter")
    of = f"{cases} case{'s' if cases != 1 else ''}"
    params = f"{n} parameter{'s' if n != 1 else ''}"
    if opt.method == "differential_evolution":
        population = max(5, opt.popsize * n)
        what = (f"{iters} generations of a population of {population} (popsize {opt.popsize} x {params}, "
                f"at least 5), each candidate running {of}, make up to {runs} runs ((maxiter + 1) x population x cases)")
        most = MAX_RUNS // (population * cases) - 1
        if most < 1:  # the population alone is too large (even for maxiter 1): the popsize is at fault
            where, key = source, "tune.optimizer.popsize"
            fix = f"lower popsize (at most {max(1, MAX_RUNS // (2 * n * cases))} for {params} and {of})"
        else:
            fix = f"lower maxiter (at most {most} for this population) or popsize"
    else:
        what = (f"{iters} Nelder-Mead iterations over {params}, each point running {of}, make up to {runs} runs "
                "((maxiter + 1) x (parameters + 2) x cases)")
        fix = f"lower maxiter (at most {max(1, MAX_RUNS // ((n + 2) * cases) - 1)} here)"
    raise ScenarioError(where, key, f"{what}; a search makes at most {MAX_RUNS} runs (as a sweep): {fix}")


def default_cost_terms(plant) -> dict[str, float]:
    """The cost terms unless a study gives them: 1 x the ISE of each kind the plant holds at 0
    (analysis.metrics.ise_keys; not a free rotor's, which is not held at 0) and 0.001 max |u|.
    The paper's plant keeps ise.angles + ise.cart + 0.001 max_abs_u; a fixed list gave a plant
    without a cart an ise.cart term that is identically 0 (and a ball its position unweighed)."""
    keys = [k for k in ise_keys(plant.names, plant.kinds) if k != "ise.rotors"]
    return {**dict.fromkeys(keys, 1.0), "max_abs_u": 1e-3}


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
        #: the cost's terms: the study's, or the plant's default (:meth:`validate` sets those)
        self.terms: dict[str, float] = dict(self.cfg.cost.terms or {})
        check_budget(study, source)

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
        places = ([(f"tune.parameters.{k}", k) for k in self.keys] + [(f"set.{k}", k) for k in self.study.set]
                  + [(f"tune.cases.{name}.{k}", k) for name, o in self.cases for k in o])
        for where, key in places:
            if key_problem(key) is not None:  # said with the keys of this study's controllers
                assigned = list(self.study.set.items()) + [item for _, o in self.cases for item in o.items()]
                raise ScenarioError(self.source, where, key_problem(key, controller_kinds(self.study.base, assigned)))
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
        if self.cfg.cost.terms is None:  # by the plant; the study stays as it was loaded
            self.terms = default_cost_terms(base_setup.nominal_plant)
        names = metric_names(base_setup.nominal_plant)
        numeric = [k for k, kind in metric_columns(base_setup.nominal_plant).items() if kind == "float"]
        for term in self.terms:
            if term not in names:
                raise ScenarioError(self.source, f"tune.cost.terms.{term}", f"{term!r} is not a metric; metrics: {', '.join(numeric)}")
            if term not in numeric:  # status is text; diverged, failed, interrupted are yes/no
                raise ScenarioError(self.source, f"tune.cost.terms.{term}", f"{term!r} is not a numeric metric (a cost "
                                    "term is weight x a number; a run that does not complete already costs the "
                                    f"penalty); numeric metrics: {', '.join(numeric)}")
        for c in range(len(self.cases)):
            try:
                prepare(self.study.base, self.case_overrides(c) + [encode_override(k, v) for k, v in zip(self.keys, self.start)])
            except ScenarioError as exc:
                raise ScenarioError(self.source, "tune.parameters", f"the start point is invalid: {exc}") from None
        self.duration = base_setup.scenario.timing.duration
        resolved = base_setup.scenario.model_dump(mode="json")
        resolved.pop("seed", None)
        # what the runs depend on; not the iteration budget, which a resumed search may raise
        # (with the cost's terms as they are: the same identity as a study that names them)
        definition = self.definition()
        definition["tune"]["optimizer"].pop("maxiter", None)
        # and the models the runs step, as compiled (an edited model file changes the search)
        self.identity = study_identity(self.study, base_setup, resolved, definition, code_files)
        self.fingerprint = fingerprint_of(self.identity)
        axis = {"candidate": "int", "case": "str", **{k: "float" for k in self.keys}}
        self.columns = {**row_columns(axis, base_setup.nominal_plant), "cost": "float"}

    def definition(self) -> dict[str, Any]:
        """The study as JSON, its cost's terms as the search uses them (the plant's default
        where it gives none)."""
        definition = self.study.model_dump(mode="json")
        definition["tune"]["cost"]["terms"] = dict(self.terms)
        return definition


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


def row_score(row: dict[str, Any], terms: dict[str, float], force_bound: float | None, penalty: float,
              duration: float) -> tuple[float, bool]:
    """The cost of one run (see the module docstring) and whether it is feasible: ``penalty *
    (1 + miss)`` for a run that missed the constraints (:func:`row_miss`), ``2 * penalty`` for
    one whose cost terms are not finite (both infeasible), else the weighted sum of its terms."""
    miss = row_miss(row, force_bound, duration)
    if miss:
        return penalty * (1.0 + miss), False
    total = _terms_total(row, terms)
    return (penalty * 2.0, False) if total is None else (total, True)


def row_cost(row: dict[str, Any], terms: dict[str, float], force_bound: float | None, penalty: float, duration: float) -> float:
    """The cost of one run (:func:`row_score`)."""
    return row_score(row, terms, force_bound, penalty, duration)[0]


def _terms_total(row: dict[str, Any], terms: dict[str, float]) -> float | None:
    """sum(weight * metric) of one run; None if a term is missing or not finite, or the sum
    is not (weights are at most 1e150 in size, a metric may still be large enough)."""
    total = 0.0
    for key, weight in terms.items():
        v = row.get(key)
        if v is None or not math.isfinite(v):
            return None
        total += weight * v
    return total if math.isfinite(total) else None


def row_feasible(row: dict[str, Any], terms: dict[str, float], force_bound: float | None, duration: float) -> bool:
    """Whether one run met the constraints and has a finite cost. A candidate is feasible when
    every case's run is: its mean cost alone cannot say so (one infeasible case among several
    feasible ones can average below the penalty)."""
    return row_score(row, terms, force_bound, 1.0, duration)[1]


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
    write_meta(meta_path, {"study": plan.definition(), "fingerprint": plan.fingerprint,
                           "columns": plan.columns, "identity": plan.identity})
    return {(r["candidate"], r["case"]): r for r in rows}


def run_tune(plan: TunePlan, executor: Executor, out: Path, *, fmt: str = "auto", maxiter: int | None = None,
             console: Console | None = None, resume: bool = False, overwrite: bool = False) -> TuneResult:
    """Run the optimizer; every run is a row in ``out/evaluations``; the answer in ``out/tune.json``.

    ``resume`` continues a search in ``out``: the optimizer is deterministic (seeded), so it
    proposes the same candidates again, and the runs already on disk are taken from there
    instead of being run again (their parameters are checked against the proposal). The folder
    is locked while the search runs; a failed write (a full disk) is exit 2 and keeps the runs
    written before it. A ``maxiter`` that would make more than MAX_RUNS runs is exit 2 first."""
    if maxiter is not None:
        check_budget(plan.study, plan.source, maxiter)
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

    def score(row: dict) -> tuple[float, bool]:
        return row_score(row, plan.terms, cfg.cost.force_bound, cfg.cost.penalty, plan.duration)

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
                cost, feasible = score(row)
                totals[row["candidate"] - first] += cost / len(plan.cases)
                met[row["candidate"] - first] &= feasible
                state["reused"] += 1
            state["index"] += len(plan.cases)
            state["candidate"] += 1
        for row in executor.imap(task, specs):
            row["cost"], feasible = score(row)
            totals[row["candidate"] - first] += row["cost"] / len(plan.cases)
            met[row["candidate"] - first] &= feasible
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
        _unstopped(writer.close)
    best = {k: float(v) for k, v in zip(plan.keys, state["best_x"])}
    best_met = state["best_met"]  # the best candidate's runs, case by case
    result = TuneResult(best, state["best"], best_met, state["candidate"], interrupted, state["history"], message,
                        reused=state["reused"])
    _unstopped(lambda: write_text(out / "tune.json", json.dumps({
        "study": plan.study.name, "best": best, "cost": result.cost, "feasible": best_met,
        "candidates": result.evaluations, "runs": state["index"], "history": result.history,
        "message": message, "set": [encode_override(k, v) for k, v in best.items()],
        "cost_terms": dict(plan.terms), "force_bound": plan.cfg.cost.force_bound, "penalty": plan.cfg.cost.penalty,
    }, indent=2) + "\n"))
    return result


def _unstopped(finish) -> None:
    """Run ``finish`` (the search's last part and its answer, tune.json) whole: a stop signal
    that comes meanwhile waits for its end (:func:`hsmc_mj.loop.stops.held`), and is then
    only noted, for the command to say (:func:`hsmc_mj.loop.stops.stopped`): what the search
    found is on disk either way. A stop in ``os.fsync`` had cut tune.json's write."""
    try:
        with stops.held():
            finish()
    except KeyboardInterrupt:
        pass


def cost_said(plan: TunePlan) -> str:
    """What the search minimized, in words: its terms and weights, over how many cases (a tune
    said only "best cost 0.00148"; found by an audit)."""
    cost = plan.cfg.cost
    terms = " + ".join(f"{w:g} {k}" for k, w in plan.terms.items())
    bound = f"; max |u| at most {cost.force_bound:g}" if cost.force_bound is not None else ""
    return (f"minimized: {terms}, averaged over the cases{bound}; a candidate that diverges"
            f"{' or breaks the bound' if bound else ''} costs {cost.penalty:g} x (1 + how far it missed)")
