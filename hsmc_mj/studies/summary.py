"""A study's summary: success rate with a Wilson interval, percentiles and CVaR of metrics.

Grouped by the alternatives the study compares (:func:`group_axes`): its variants axes (one
group per controller, say) and its ``values`` axes (a gain, a compensator setting: each value
another design), one group per combination; one group "all" only where the study enumerates no
alternative (a Monte Carlo over sampled masses, a grid, seeds).
Percentiles and CVaR are over the runs that completed (a diverged run's ISE covers only part of
the horizon, so it would flatter the controller) and where the metric is defined (a settling
time exists only for runs that settled); ``n`` says how many those are. A metric of a run that
ended before its horizon (:data:`EARLY_END`: ``diverged_time``) is over those runs instead: the
completed runs never have it. CVaR_10% is the mean of the worst
10% (the largest values: every summarized metric is a cost), at least one run.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table
from rich.text import Text

from ..analysis.stats import wilson_interval
from ..base.console import fits

__all__ = ["wilson_interval", "cvar", "group_axes", "summarize", "counted", "units_line", "pooled_axes", "grouping_line", "summary_table", "summary_markdown", "early_line", "success_rows", "metric_rows", "STATUSES"]

#: a run's status; "inferred": a start of a refined ROA map taken from its cell, not simulated
STATUSES = ("completed", "diverged", "failed", "invalid", "error", "inferred")
PERCENTILES = (5, 50, 95)
#: metrics only a run that ended before its horizon has (diverged or failed): summarized over
#: those runs (over the completed runs, as every other metric, they were always n = 0)
EARLY_END = ("diverged_time",)


def cvar(values: np.ndarray, fraction: float = 0.1) -> float:
    """Mean of the worst (largest) ``fraction`` of the values, at least one of them."""
    v = np.sort(np.asarray(values, dtype=float))[::-1]
    k = max(1, math.ceil(fraction * v.size))
    return float(np.mean(v[:k]))


def _metric_summary(values: list[Any]) -> dict[str, Any]:
    v = np.array([x for x in values if x is not None and not (isinstance(x, float) and math.isnan(x))], dtype=float)
    out: dict[str, Any] = {"n": int(v.size)}
    if v.size == 0:
        return out | {"min": None} | {f"p{q}": None for q in PERCENTILES} | {"max": None, "cvar10": None}
    out["min"] = float(v.min())
    for q in PERCENTILES:
        out[f"p{q}"] = float(np.percentile(v, q))
    out["max"] = float(v.max())
    out["cvar10"] = cvar(v)
    return out


def _group_summary(rows: list[dict[str, Any]], metrics: list[str]) -> dict[str, Any]:
    n = len(rows)
    k = sum(bool(r.get("success")) for r in rows)
    low, high = wilson_interval(k, n)
    counts = {s: sum(r.get("status") == s for r in rows) for s in STATUSES}
    if not counts["inferred"]:  # only a refined ROA map has starts it did not simulate
        del counts["inferred"]
    return {
        "runs": n,
        "status": counts,
        "success": {"count": k, "rate": k / n if n else None, "ci95": [low, high]},
        "metrics": {m: _metric_summary([r.get(m) for r in rows if _summarized(r, m)]) for m in metrics},
    }


def _summarized(row: dict[str, Any], metric: str) -> bool:
    """Whether ``row`` counts in ``metric``'s percentiles: a completed run, or for a metric of
    :data:`EARLY_END` a run that ended early (one simulated: not invalid, nor a start inferred)."""
    status = row.get("status")
    if metric in EARLY_END:
        return status in ("diverged", "failed")
    return status == "completed"


def early_line(summary: dict[str, Any]) -> str:
    """What the percentiles of a :data:`EARLY_END` metric are over, if the summary has one:
    "diverged_time: over the runs that ended early (diverged or failed), the other metrics over
    the completed runs" ("" if none)."""
    keys = dict.fromkeys(k for g in summary["groups"].values() for k in g["metrics"] if k in EARLY_END)
    if not keys:
        return ""
    return f"{', '.join(keys)}: over the runs that ended early (diverged or failed), the other metrics over the completed runs"


def group_axes(study) -> list[str]:
    """The results columns a study's summary groups by: its variants axes and its ``values``
    axes, in the study's order: the alternatives it compares. Not the conditions it pools each
    alternative over: the seeds, sampled (random, sobol), grid and range axes, and an ROA map's
    x and y."""
    pooled = {study.roa.x, study.roa.y} if getattr(study, "roa", None) is not None else set()
    return [a.name for a in study.axes
            if a.kind == "variants" or (a.kind == "values" and a.key != "seed" and a.name not in pooled)]


def pooled_axes(study) -> list[str]:
    """The axes each group of the summary pools its runs over (all but :func:`group_axes`)."""
    grouped = set(group_axes(study))
    return [a.name for a in study.axes if a.name not in grouped]


def grouping_line(summary: dict[str, Any]) -> str:
    """What the groups are and what each pools, for a reader of the tables: "groups:
    controller.compensator; each pooled over: controller.k (grid), seed" ("" for none)."""
    by, pooled = summary.get("group_by") or [], summary.get("pooled_over") or []
    if not pooled:
        return ""
    return f"groups: {', '.join(by) if by else 'all runs'}; each pooled over: {', '.join(pooled)}"


def summarize(rows: list[dict[str, Any]], group_by: list[str], metrics: list[str], planned: int | None = None) -> dict[str, Any]:
    """The summary of a study's rows, by group (the values of the ``group_by`` columns)."""
    groups: dict[str, list[dict[str, Any]]] = {}
    for r in rows:
        label = " / ".join(str(r.get(g)) for g in group_by) if group_by else "all"
        groups.setdefault(label, []).append(r)
    return {
        "runs": len(rows),
        "planned": planned,
        "group_by": group_by,
        "groups": {label: _group_summary(g, metrics) for label, g in groups.items()},
    }


def counted(summary: dict[str, Any], planned: int | None = None) -> str:
    """The rows a summary holds against the plan: ``"240 of 243 runs"``; for a refined ROA map,
    whose starts taken from their cells are rows but not runs, ``"155 runs and 88 starts
    inferred from their cells, 243 of 243 starts"``."""
    planned = summary.get("planned") if planned is None else planned
    inferred = sum(g["status"].get("inferred", 0) for g in summary["groups"].values())
    if not inferred:
        return f"{summary['runs']} of {planned} runs"
    return f"{summary['runs'] - inferred} runs and {inferred} starts inferred from their cells, {summary['runs']} of {planned} starts"


def units_line(summary: dict[str, Any]) -> str:
    """The units of the summarized metrics, each unit once with its metrics: "s
    (settle_time.x1, settle_time.x3); rad² s (ise.angles)": the plant's where the summary has
    one (``plant``: every run stepped it), else generic (the input in N or N m, a coordinate in
    rad or m); "" if no metric has one."""
    from ..analysis.metrics import metric_unit

    plant = summary.get("plant") or {}
    kinds, u_unit = plant.get("kinds"), plant.get("u_unit")
    keys = dict.fromkeys(k for g in summary["groups"].values() for k in g["metrics"])
    by_unit: dict[str, list[str]] = {}
    for key in keys:
        unit = metric_unit(key, tuple(kinds) if kinds else None, u_unit)
        if unit:
            by_unit.setdefault(unit, []).append(key)
    return "; ".join(f"{u} ({', '.join(ks)})" for u, ks in by_unit.items())


def _fmt(v: Any) -> str:
    if v is None:
        return "—"
    return f"{v:.3g}" if isinstance(v, float) else str(v)


def success_rows(summary: dict[str, Any]) -> tuple[list[str], list[list[str]]]:
    header = ["group", "runs", "success", "95% CI", "completed", "diverged", "failed", "invalid"]
    inferred = any(g["status"].get("inferred") for g in summary["groups"].values())
    if inferred:  # a refined ROA map: the starts taken from their cells
        header.append("inferred")
    out = []
    for label, g in summary["groups"].items():
        s, st = g["success"], g["status"]
        rate = "—" if s["rate"] is None else f"{s['rate']:.1%}"
        out.append([label, str(g["runs"]), rate, f"[{s['ci95'][0]:.1%}, {s['ci95'][1]:.1%}]",
                    str(st["completed"]), str(st["diverged"]), str(st["failed"]), str(st["invalid"] + st["error"])]
                   + ([str(st.get("inferred", 0))] if inferred else []))
    return header, out


def metric_rows(summary: dict[str, Any]) -> tuple[list[str], list[list[str]]]:
    header = ["group", "metric", "n", "min", "p5", "p50", "p95", "max", "CVaR10"]
    out = []
    for label, g in summary["groups"].items():
        for i, row in enumerate(_metric_cells(g)):
            out.append([label if i == 0 else "", *row])
    return header, out


def _metric_cells(group: dict[str, Any]) -> list[list[str]]:
    """A group's metrics: name, n, min, p5, p50, p95, max, CVaR10 (as text)."""
    return [[m, str(ms["n"]), *(_fmt(ms[k]) for k in ("min", "p5", "p50", "p95", "max", "cvar10"))]
            for m, ms in group["metrics"].items()]


def summary_table(summary: dict[str, Any], title: str, width: int | None = None) -> list[Any]:
    """Two tables: success by group, then the metrics' percentiles and CVaR.

    Where they are wider than ``width`` (a terminal's columns; 80 when the output is a file),
    each group is stacked instead: its success line, then its metrics as rows, so that no name,
    number or header is folded into pieces (nine columns do not fit 80)."""
    tables = []
    for caption, (header, rows) in ((title, success_rows(summary)), ("metrics of the completed runs", metric_rows(summary))):
        table = Table(title=caption)
        for h in header:
            # what does not fit is folded onto more lines, never cut ("settle_time.…", "hsmc_…")
            table.add_column(h, justify="left" if h in ("group", "metric") else "right", overflow="fold")
        for r in rows:
            table.add_row(*r)
        tables.append(table)
    said, grouped, early = units_line(summary), grouping_line(summary), early_line(summary)
    units = ([Text(grouped)] if grouped else []) + ([Text(early)] if early else []) + ([Text(f"units: {said}")] if said else [])
    if width is None or fits(Console(width=width), *tables):
        return tables + units
    return _stacked(summary, title) + units


def _stacked(summary: dict[str, Any], title: str) -> list[Any]:
    """The narrow layout: per group, its success and statuses on one wrapped line, and a table
    of its metrics (the group's name its title, so the table has no group column)."""
    from rich import box
    from rich.console import Group

    statuses, success = success_rows(summary)
    header = metric_rows(summary)[0]
    out: list[Any] = [Text(f"{title} (success with a 95% Wilson interval; metrics of the completed runs)", style="bold")]
    for (label, g), row in zip(summary["groups"].items(), success):
        counts = ", ".join(f"{name} {n}" for name, n in zip(statuses[4:], row[4:]))
        runs = f"{row[1]} run" if g["runs"] == 1 else f"{row[1]} runs"  # a single run's group said "1 runs"
        line = Text.assemble((label, "bold"), f": {runs}, success {row[2]} {row[3]}\n  {counts}")
        table = Table(box=box.SIMPLE_HEAD, pad_edge=False, show_edge=False, collapse_padding=True)
        for h in header[1:]:
            table.add_column(h, justify="left" if h == "metric" else "right", overflow="fold")
        for r in _metric_cells(g):
            table.add_row(*r)
        out.append(Group(line, table) if g["metrics"] else line)
    return out


def summary_markdown(summary: dict[str, Any], title: str) -> str:
    """The same two tables in Markdown (for a README), headed by what the rows count
    (:func:`counted`: a refined map's starts taken from their cells are not runs)."""
    lines = [f"**{title}** ({counted(summary)}; success with a 95% Wilson interval)", ""]
    for header, rows in (success_rows(summary), metric_rows(summary)):
        lines += ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        lines += ["| " + " | ".join(r) + " |" for r in rows]
        lines.append("")
    said, grouped, early = units_line(summary), grouping_line(summary), early_line(summary)
    if grouped:
        lines += [grouped[0].upper() + grouped[1:] + ".", ""]
    if early:
        lines += [f"`{early.replace(': ', '`: ', 1)}.", ""]
    if said:
        lines += [f"Units: {said}", ""]
    return "\n".join(lines)
