"""What a study's plug-in controllers cost per run, and on which engine they ran.

A plug-in without a compiled law runs on the Python engine, several times a built-in law's
time per run; a study of thousands of runs should say so, with the way out. For the base
scenario's controller, or for each variant of the study's variants axis (an ROA map's panels),
the controller of that run is built as the study builds it; for each plug-in, the engine the
worker picks (:meth:`hsmc_mj.loop.simulation.Simulation.engine_choice` under the workers'
``compiled`` setting) and the median wall time of its rows (``wall_s``) are reported.
"""

from __future__ import annotations

import math
import statistics
from typing import Any

from ..errors import ScenarioError

__all__ = ["plugin_cost_lines"]


def _groups(study, first_overrides: list[str], rows: list[dict[str, Any]]):
    """(label, overrides, rows) per variant of the first variants axis, or the whole study."""
    from .plan import encode_override

    axes = [a for a in study.axes if a.kind == "variants"]
    if not axes:
        yield None, list(first_overrides), rows
        return
    a = axes[0]
    for name, overrides in a.variants.items():
        extra = [encode_override(k, v) for k, v in overrides.items()]
        yield f"{a.name} = {name}", list(first_overrides) + extra, [r for r in rows if r.get(a.name) == name]


def _median_ms(rows: list[dict[str, Any]]) -> tuple[float | None, int]:
    """The median wall time per run in ms of the rows that ran (not invalid, not a refined
    map's start taken from its cell: no run, no wall time), and how many those are."""
    walls = [r["wall_s"] for r in rows if isinstance(r.get("wall_s"), float) and math.isfinite(r["wall_s"])
             and r.get("status") not in ("invalid", "error", "inferred")]
    return (1000.0 * statistics.median(walls) if walls else None), len(walls)


def plugin_cost_lines(study, source: str, rows: list[dict[str, Any]]) -> list[str]:
    """One line per plug-in controller of the study: its engine and median wall time per run
    (beside the other variants' when there are), and for one on the Python engine how to
    compile it. [] when the study runs no plug-in."""
    from ..kinds.plugin_errors import COMPILE_HINT
    from ..kinds.plugins import PluginController
    from ..scenario.runner import prepare
    from .plan import Plan

    try:  # validated: a relative axis scales the base values that validate() reads
        plan = Plan(study, source)
        plan.validate()
        first = plan.spec(0)
    except (ScenarioError, IndexError):
        return []
    lines, others = [], []
    for label, overrides, group in _groups(study, first.overrides, rows):
        try:
            setup, _ = prepare(study.base, overrides)
        except ScenarioError:
            continue
        ctrl = setup.simulation.controller
        cost, timed = _median_ms(group)
        if not isinstance(ctrl, PluginController):
            if label is not None and cost is not None:
                others.append(f"{label}: {cost:.0f} ms")
            continue
        setup.simulation.engine = "compiled"  # what a study's workers ask for (studies.worker.Task)
        engine, why = setup.simulation.engine_choice()
        where = f" ({label})" if label else ""
        per_run = f"{cost:.0f} ms per run (median wall time of {timed} runs)" if cost is not None else "no runs"
        line = f"{ctrl.label}{where} ran on the {engine} engine" + (f" ({why})" if why else "") + f": {per_run}"
        if engine == "python" and not ctrl.offers_compiled:
            line += "; " + COMPILE_HINT
        lines.append(line)
    if lines and others:
        lines.append("the study's other controllers: " + ", ".join(others) + " per run (median)")
    return lines
