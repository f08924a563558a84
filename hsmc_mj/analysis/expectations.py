"""The ``expect:`` block of a scenario: checks on the run's metrics.

Each entry maps a metric key to either a literal (``diverged: false``, ``status: completed``)
or comparisons: ``{lt: 5}``, ``{le:, gt:, ge:, eq:, ne:}``, several at once (``{gt: 0, lt: 1}``),
or ``{approx: 0.72, tol: 0.05}``. A run that does not complete is a failure unless the block
says otherwise (``status:`` or ``diverged:`` expected).

A claim about a distribution runs the scenario for many seeds (:mod:`hsmc_mj.scenario.claims`)::

    expect:
      over: {seeds: 20}                       # 20 seeds derived from the scenario's seed
      settle_time.x1: {lt: 4}                 # on every seed
      final_abs.x5: {gt: 0.02, rate: {ge: 0.8}}   # on at least 80% of the seeds

``over: {seeds: N, rate: {ge: p}}`` relaxes the checks without a ``rate`` of their own: on a
share of at least p of the seeds they all hold together (default: on every seed).

Any comparison may say where its threshold comes from, ``source:`` (free text, one line)::

    max_abs_u: {gt: 200, source: "paper, section 4 and Fig. 4: exceeds 200 N at the start"}
    settle_time.x1: {lt: 4, source: "measured: seeds 0-39 settle at 1.80-2.49 s"}

``run``'s summary and ``check``'s tables print it, and every JSON record of the check carries it.
"""

from __future__ import annotations

import math
import operator
from dataclasses import dataclass
from typing import Any

__all__ = ["Check", "Rate", "Over", "parse_expectations", "parse_over", "evaluate", "verdict", "decides_one_run", "COMPARISONS", "MAX_SEEDS"]

COMPARISONS = {
    "lt": (operator.lt, "<"),
    "le": (operator.le, "<="),
    "gt": (operator.gt, ">"),
    "ge": (operator.ge, ">="),
    "eq": (operator.eq, "=="),
    "ne": (operator.ne, "!="),
}


#: at most this many seeds in ``over`` (a claim is checked in one process, run after run)
MAX_SEEDS = 10_000


@dataclass(frozen=True)
class Rate:
    """A bound on the share of seeds on which a check holds: ``{ge: 0.95}``, ``{gt: 0.5}``."""

    op: str  # ge, gt, le, lt or eq
    value: float

    def holds(self, rate: float) -> bool:
        return bool(COMPARISONS[self.op][0](rate, self.value))

    def describe(self) -> str:
        return f"rate {COMPARISONS[self.op][1]} {self.value:g}"

    @property
    def every_seed(self) -> bool:
        return self.op in ("ge", "eq") and self.value >= 1.0


#: the rate of a check with none of its own, when ``over`` gives none: every seed
EVERY_SEED = Rate("ge", 1.0)


@dataclass(frozen=True)
class Over:
    """``expect.over``: the number of derived seeds, and the rate the checks without their own
    ``rate`` must reach together."""

    seeds: int
    rate: Rate = EVERY_SEED


@dataclass(frozen=True)
class Check:
    key: str
    op: str  # one of COMPARISONS or "approx"
    expected: Any
    tol: float | None = None
    implicit: bool = False
    rate: Rate | None = None  # its own rate over seeds (expect.over); None: part of the set
    source: str | None = None  # where the threshold comes from ("paper, Fig. 4", "measured: ...")

    def describe(self) -> str:
        if self.op == "approx":
            return f"{self.key} ≈ {self.expected} ± {self.tol}"
        return f"{self.key} {COMPARISONS[self.op][1]} {self.expected}"

    def holds(self, actual: Any) -> bool:
        if self.op == "approx":
            return isinstance(actual, (int, float)) and abs(actual - self.expected) <= self.tol
        if self.op in ("eq", "ne"):
            return COMPARISONS[self.op][0](actual, self.expected)
        # order comparisons on a missing value (never settled, undefined) do not hold
        if actual is None or isinstance(actual, (bool, str)):
            return False
        return bool(COMPARISONS[self.op][0](actual, self.expected))


#: the values the ``status`` metric takes
STATUSES = ("completed", "diverged", "failed", "interrupted")
#: metrics whose value is true or false
FLAGS = ("diverged", "failed", "interrupted")


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and not math.isnan(value)


def _check_value(key: str, op: str, value: Any) -> None:
    """Refuse an expected value the metric can never take (a typo would otherwise be a check
    that always fails): a status not in STATUSES, a flag that is not true/false, text for a
    number. Raises ValueError(key, message)."""
    if key == "status":
        if op not in ("eq", "ne") or value not in STATUSES:
            raise ValueError(key, f"expected one of {', '.join(STATUSES)} (with eq or ne), got {_short(value)}")
    elif key in FLAGS:
        if op not in ("eq", "ne") or not isinstance(value, bool):
            raise ValueError(key, f"expected true or false, got {_short(value)}")
    elif op in ("eq", "ne"):
        if value is not None and not _is_number(value):
            raise ValueError(key, f"expected a number (or null: never settled, undefined), got {_short(value)}")
    elif not _is_number(value):
        raise ValueError(key, f"{op} needs a number, got {_short(value)}")


def _short(value: Any) -> str:
    from ..base.safe_input import excerpt

    return excerpt(value, 60)


def parse_expectations(block: dict[str, Any]) -> list[Check]:
    """Turn the raw ``expect:`` mapping into checks; raises ValueError(key, message)."""
    checks: list[Check] = []
    for key, spec in block.items():
        key = str(key)
        if key == "over":
            continue  # parse_over's
        if isinstance(spec, dict):
            spec = dict(spec)
            rate = None
            source = _parse_source(f"{key}.source", spec.pop("source")) if "source" in spec else None
            if "rate" in spec:
                if "over" not in block:
                    raise ValueError(f"{key}.rate", "a rate is a claim over seeds; add e.g. over: {seeds: 20} to expect")
                rate = _parse_rate(f"{key}.rate", spec.pop("rate"))
            if not spec:
                raise ValueError(key, "an empty comparison; use e.g. {lt: 5}")
            if "approx" in spec:
                if set(spec) - {"approx", "tol"} or not _is_number(spec.get("tol")) or not _is_number(spec["approx"]):
                    raise ValueError(key, "approx needs exactly {approx: value, tol: tolerance}, both numbers")
                if spec["tol"] < 0 or key == "status" or key in FLAGS:
                    raise ValueError(key, "approx needs a numeric metric and a tolerance >= 0")
                checks.append(Check(key, "approx", float(spec["approx"]), float(spec["tol"]), rate=rate, source=source))
                continue
            for op, value in spec.items():
                if op not in COMPARISONS:
                    raise ValueError(
                        key, f"unknown comparison {_short(op)}; expected one of {', '.join(COMPARISONS)}, approx, rate "
                        "or source"
                    )
                _check_value(key, op, value)
                checks.append(Check(key, op, value, rate=rate, source=source))
        elif isinstance(spec, (bool, int, float, str)) or spec is None:
            _check_value(key, "eq", spec)
            checks.append(Check(key, "eq", spec))
        else:
            raise ValueError(key, f"expected a value or a mapping of comparisons, got {_short(spec)}")
    if not any(c.key in ("status", "diverged", "failed") for c in checks):
        checks.insert(0, Check("status", "eq", "completed", implicit=True))
    return checks


#: characters of a check's ``source``
MAX_SOURCE = 200


def _parse_source(key: str, text: Any) -> str:
    if not isinstance(text, str) or not text.strip() or len(text) > MAX_SOURCE or not text.isprintable():
        raise ValueError(key, f"expected where the threshold comes from as one line of text (at most {MAX_SOURCE} "
                         f"characters), e.g. \"paper, Fig. 4\" or \"measured: seeds 0-39\", got {_short(text)}")
    return text.strip()


def _parse_rate(key: str, spec: Any) -> Rate:
    if not isinstance(spec, dict) or len(spec) != 1:
        raise ValueError(key, f"expected one bound on the share of seeds, e.g. {{ge: 0.95}}, got {_short(spec)}")
    (op, value), = spec.items()
    if op not in ("ge", "gt", "le", "lt", "eq"):
        raise ValueError(key, f"unknown comparison {_short(op)}; expected ge, gt, le, lt or eq")
    if not _is_number(value) or not 0.0 <= value <= 1.0:
        raise ValueError(key, f"expected a share of seeds between 0 and 1, got {_short(value)}")
    return Rate(op, float(value))


def parse_over(block: dict[str, Any]) -> Over | None:
    """``expect.over`` (None without it); raises ValueError(key, message)."""
    if "over" not in block:
        return None
    spec = block["over"]
    if not isinstance(spec, dict) or set(spec) - {"seeds", "rate"} or "seeds" not in spec:
        raise ValueError("over", f"expected {{seeds: N}} or {{seeds: N, rate: {{ge: p}}}}, got {_short(spec)}")
    seeds = spec["seeds"]
    if isinstance(seeds, bool) or not isinstance(seeds, int) or not 1 <= seeds <= MAX_SEEDS:
        raise ValueError("over.seeds", f"expected a whole number of seeds from 1 to {MAX_SEEDS}, got {_short(seeds)}")
    rate = _parse_rate("over.rate", spec["rate"]) if "rate" in spec else EVERY_SEED
    return Over(seeds, rate)


def decides_one_run(check: Check, over: Over | None) -> bool:
    """Whether one run can refute the check: it must hold on every seed (no rate of its own,
    and the set's rate is every seed). A rate below 1 is decided over seeds only."""
    rate = check.rate or (over.rate if over else EVERY_SEED)
    return rate.every_seed


def evaluate(checks: list[Check], metrics: dict[str, Any], over: Over | None = None) -> list[dict[str, Any]]:
    """One record per check: key, the check as text, expected, actual, passed, whether this
    one run decides it (``decides``: false for a claim that holds only as a rate), and whether
    it is a settling time the run ended too early to show (``past_the_end``: not settled, and
    its bound beyond the run's end, as in a run shortened with --set timing.duration)."""
    out = []
    end = metrics.get("end_time")
    for c in checks:
        actual = metrics.get(c.key)
        # a settling time whose bound lies past the run's end: a run this short cannot show it
        unseen = (c.key.startswith("settle_time.") and actual is None and c.op in ("lt", "le")
                  and isinstance(end, (int, float)) and isinstance(c.expected, (int, float)) and c.expected > end)
        out.append(
            {
                "key": c.key,
                "check": c.describe(),
                "expected": c.expected,
                "actual": actual,
                "passed": c.holds(actual),
                "implicit": c.implicit,
                "decides": decides_one_run(c, over),
                "source": c.source,
                "past_the_end": unseen,
            }
        )
    return out


def verdict(records: list[dict[str, Any]]) -> bool:
    """A single run passes when every check it decides holds."""
    return all(e["passed"] for e in records if e.get("decides", True))
