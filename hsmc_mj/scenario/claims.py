"""A scenario's expectations as claims over seeds (``expect.over``).

A check that passes on one seed is an observation; a claim is a statement about the
distribution of runs. With ``over: {seeds: N}`` the scenario runs for N seeds derived from its
own (``SeedSequence(seed, spawn_key=(SCENARIO_SEEDS, i))``, so ``--set seed=S`` draws another N),
and each check is judged by the share of seeds on which it holds, printed with its 95% Wilson
interval. The rate is the observed share; the interval says how sure N seeds make it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..analysis.expectations import Check, Over
from ..analysis.stats import stream_seed, wilson_interval

__all__ = ["derived_seeds", "ClaimReport", "check_over_seeds", "SCENARIO_SEEDS"]

#: SeedSequence spawn-key stream of a scenario's derived seeds (studies use 0 and 1)
SCENARIO_SEEDS = 2


def derived_seeds(seed: int, n: int) -> list[int]:
    """The N seeds (uint32) a claim over seeds runs, from the scenario's seed alone."""
    return [stream_seed(seed, SCENARIO_SEEDS, i) for i in range(n)]


def _rate_record(what: str, claim: str, holds: list[bool], rate_ok: bool) -> dict[str, Any]:
    k, n = sum(holds), len(holds)
    low, high = wilson_interval(k, n)
    return {"check": what, "claim": claim, "holds_on": k, "seeds": n, "rate": k / n if n else None,
            "ci95": [low, high], "passed": rate_ok}


def _summary_of(values: list[Any]) -> dict[str, Any] | None:
    v = [float(x) for x in values if isinstance(x, (int, float)) and not isinstance(x, bool)]
    if not v:
        return None
    return {"min": min(v), "median": float(np.median(v)), "max": max(v)}


@dataclass
class ClaimReport:
    """The runs of a claim over seeds and the verdict on each check and on the set."""

    name: str
    source: str
    over: Over
    base_seed: int
    runs: list[dict[str, Any]] = field(default_factory=list)  # one per seed
    checks: list[dict[str, Any]] = field(default_factory=list)
    joint: dict[str, Any] | None = None  # the checks without a rate of their own, together
    wall: float = 0.0
    #: stopped by a signal before every seed ran: the finished seeds are kept, nothing is judged
    interrupted: bool = False

    @property
    def passed(self) -> bool:
        return all(c["passed"] for c in self.checks if c["claim"]) and (self.joint is None or self.joint["passed"])

    def failures(self) -> list[str]:
        """One line per claim that does not hold: the check, its rate and interval."""
        out = [f"{c['check']}: {c['holds_on']}/{c['seeds']} seeds [{c['ci95'][0]:.0%}, {c['ci95'][1]:.0%}], "
               f"needs {c['claim']}" for c in self.checks if c["claim"] and not c["passed"]]
        if self.joint is not None and not self.joint["passed"]:
            j = self.joint
            out.append(f"{j['check']}: {j['holds_on']}/{j['seeds']} seeds, needs {j['claim']}")
        return out

    def to_json(self) -> dict[str, Any]:
        return {"scenario": self.name, "source": self.source, "base_seed": self.base_seed,
                "over": {"seeds": self.over.seeds, "rate": self.over.rate.describe()},
                "passed": None if self.interrupted else self.passed, "checks": self.checks, "joint": self.joint,
                "runs": self.runs,
                **({"interrupted": f"stopped after {len(self.runs)} of {self.over.seeds} seeds: not judged"}
                   if self.interrupted else {})}


def _judge(checks: list[Check], over: Over, runs: list[dict[str, Any]]) -> tuple[list[dict], dict | None]:
    records, joint_keys = [], []
    for j, c in enumerate(checks):
        holds = [r["checks"][j]["passed"] for r in runs]
        rec = {"key": c.key, "implicit": c.implicit, "source": c.source,
               "actual": _summary_of([r["checks"][j]["actual"] for r in runs]),
               "failing_seeds": [r["seed"] for r, h in zip(runs, holds) if not h]}
        if c.rate is not None:
            rec |= _rate_record(c.describe(), c.rate.describe(), holds, c.rate.holds(sum(holds) / len(holds)))
        else:
            joint_keys.append(j)
            every = over.rate.every_seed
            rec |= _rate_record(c.describe(), "every seed" if every else "", holds, all(holds) or not every)
        records.append(rec)
    joint = None
    if joint_keys and not over.rate.every_seed:  # with every seed, each check says it already
        together = [all(r["checks"][j]["passed"] for j in joint_keys) for r in runs]
        joint = _rate_record("every check without its own rate", over.rate.describe(),
                             together, over.rate.holds(sum(together) / len(together)))
    return records, joint


def check_over_seeds(path: str | Path, overrides: list[str] | None, setup) -> ClaimReport:
    """Run the scenario (already built once as ``setup``, whose ``over`` is set) for each
    derived seed and judge its checks as rates. Raises ScenarioError like :func:`runner.prepare`."""
    from .runner import prepare, run_setup

    start = time.perf_counter()
    over: Over = setup.over
    base_seed = setup.scenario.seed
    from ..loop import stops

    report = ClaimReport(setup.scenario.name, setup.source, over, base_seed)
    for seed in derived_seeds(base_seed, over.seeds):
        try:
            one_setup, resolved = prepare(path, [*(overrides or []), f"seed={seed}"])
            one = run_setup(one_setup, resolved)
        except KeyboardInterrupt:  # a stop signal between two runs
            report.interrupted = True
            break
        if stops.stopped():  # a stop signal: this seed did not finish; the claim is not judged
            report.interrupted = True
            break
        report.runs.append({
            "seed": seed, "status": one.result.status, "end_time": one.result.end_time,
            "reason": one.result.reason, "traceback": one.result.traceback,  # a plug-in's: frames in the user's files
            "checks": [{"key": e["key"], "actual": e["actual"], "passed": e["passed"]} for e in one.expectations],
        })
    if not report.interrupted:
        report.checks, report.joint = _judge(setup.checks, over, report.runs)
    report.wall = time.perf_counter() - start
    return report

