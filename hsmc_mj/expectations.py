"""The ``expect:`` block of a scenario: checks on the run's metrics.

Each entry maps a metric key to either a literal (``diverged: false``, ``status: completed``)
or comparisons: ``{lt: 5}``, ``{le:, gt:, ge:, eq:, ne:}``, several at once (``{gt: 0, lt: 1}``),
or ``{approx: 0.72, tol: 0.05}``. A run that does not complete is a failure unless the block
says otherwise (``status:`` or ``diverged:`` expected).
"""

from __future__ import annotations

import math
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
    from .safe_input import excerpt

    return excerpt(value, 60)


def parse_expectations(block: dict[str, Any]) -> list[Check]:
    """Turn the raw ``expect:`` mapping into checks; raises ValueError(key, message)."""
    checks: list[Check] = []
    for key, spec in block.items():
        key = str(key)
        if isinstance(spec, dict):
            if not spec:
                raise ValueError(key, "an empty comparison; use e.g. {lt: 5}")
            if "approx" in spec:
                if set(spec) - {"approx", "tol"} or not _is_number(spec.get("tol")) or not _is_number(spec["approx"]):
                    raise ValueError(key, "approx needs exactly {approx: value, tol: tolerance}, both numbers")
                if spec["tol"] < 0 or key == "status" or key in FLAGS:
                    raise ValueError(key, "approx needs a numeric metric and a tolerance >= 0")
                checks.append(Check(key, "approx", float(spec["approx"]), float(spec["tol"])))
                continue
            for op, value in spec.items():
                if op not in COMPARISONS:
                    raise ValueError(
                        key, f"unknown comparison {_short(op)}; expected one of {', '.join(COMPARISONS)} or approx"
                    )
                _check_value(key, op, value)
                checks.append(Check(key, op, value))
        elif isinstance(spec, (bool, int, float, str)) or spec is None:
            _check_value(key, "eq", spec)
            checks.append(Check(key, "eq", spec))
        else:
            raise ValueError(key, f"expected a value or a mapping of comparisons, got {_short(spec)}")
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
