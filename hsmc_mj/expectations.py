"""The ``expect:`` block of a scenario: checks on the run's metrics.

Each entry maps a metric key to either a literal (``diverged: false``, ``status: completed``)
or comparisons: ``{lt: 5}``, ``{le:, gt:, ge:, eq:, ne:}``, several at once (``{gt: 0, lt: 1}``),
or ``{approx: 0.72, tol: 0.05}``. A run that does not complete is a failure unless the block
says otherwise (``status:`` or ``diverged:`` expected).
"""

from __future__ import annotations

import operator
from dataclasses import dataclass
from typing import Any

__all__ = ["Check", "parse_expectations", "evaluate", "COMPARISONS"]

COMPARISONS = {
    "lt": (operator.lt, "<"),
    "le": (operator.le, "<="),
    "gt": (operator.gt, ">"),
    "ge": (operator.ge, ">="),
    "eq": (operator.eq, "=="),
    "ne": (operator.ne, "!="),
}


@dataclass(frozen=True)
class Check:
    key: str
    op: str  # one of COMPARISONS or "approx"
    expected: Any
    tol: float | None = None
    implicit: bool = False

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


def parse_expectations(block: dict[str, Any]) -> list[Check]:
    """Turn the raw ``expect:`` mapping into checks; raises ValueError(key, message)."""
    checks: list[Check] = []
    for key, spec in block.items():
        if isinstance(spec, dict):
            if not spec:
                raise ValueError(key, "an empty comparison; use e.g. {lt: 5}")
            if "approx" in spec:
                if set(spec) - {"approx", "tol"} or not isinstance(spec.get("tol"), (int, float)):
                    raise ValueError(key, "approx needs exactly {approx: value, tol: tolerance}")
                checks.append(Check(key, "approx", float(spec["approx"]), float(spec["tol"])))
                continue
            for op, value in spec.items():
                if op not in COMPARISONS:
                    raise ValueError(
                        key, f"unknown comparison {op!r}; expected one of {', '.join(COMPARISONS)} or approx"
                    )
                if op not in ("eq", "ne") and (isinstance(value, bool) or not isinstance(value, (int, float))):
                    raise ValueError(key, f"{op} needs a number, got {value!r}")
                checks.append(Check(key, op, value))
        elif isinstance(spec, (bool, int, float, str)) or spec is None:
            checks.append(Check(key, "eq", spec))
        else:
            raise ValueError(key, f"expected a value or a mapping of comparisons, got {spec!r}")
    if not any(c.key in ("status", "diverged", "failed") for c in checks):
        checks.insert(0, Check("status", "eq", "completed", implicit=True))
    return checks


def evaluate(checks: list[Check], metrics: dict[str, Any]) -> list[dict[str, Any]]:
    """One record per check: key, the check as text, expected, actual, passed."""
    out = []
    for c in checks:
        actual = metrics.get(c.key)
        out.append(
            {
                "key": c.key,
                "check": c.describe(),
                "expected": c.expected,
                "actual": actual,
                "passed": c.holds(actual),
                "implicit": c.implicit,
            }
        )
    return out
