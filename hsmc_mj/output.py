"""What a run writes: the summary table (rich), the JSON report and the trajectory CSV."""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

from .plant import state_names
from .runner import Report

__all__ = ["print_summary", "write_json", "write_trajectory_csv", "trajectory_columns", "atomic_write"]


def _fmt(v: Any) -> str:
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        if v == 0 or 1e-3 <= abs(v) < 1e5:
            return f"{v:.4g}"
        return f"{v:.3e}"
    return str(v)


def print_summary(report: Report, console: Console) -> None:
    """The run's outcome, final state, key metrics and each expectation."""
    res, m = report.result, report.metrics
    names = state_names(report.setup.plant.n)
    status_style = {"completed": "green"}.get(res.status, "red")
    console.print(
        f"[bold]{report.name}[/bold]  [{status_style}]{res.status}[/{status_style}] at t = "
        f"{res.end_time:.4g} s" + (f"  ({res.reason})" if res.reason else "")
    )
    table = Table(title="state (paper coordinates)", show_edge=False)
    for col in ("", *names):
        table.add_column(col, justify="right")
    table.add_row("final", *[_fmt(m[f"final.{x}"]) for x in names])
    table.add_row("max |x|", *[_fmt(m[f"max_abs.{x}"]) for x in names])
    table.add_row("settle time [s]", *[_fmt(m[f"settle_time.{x}"]) for x in names])
    table.add_row("tolerance", *[_fmt(t) for t in report.setup.tolerances])
    console.print(table)
    mt = Table(title="metrics", show_edge=False)
    mt.add_column("metric")
    mt.add_column("value", justify="right")
    for key in ("max_abs_u", "ise.angles", "ise.cart", "chattering", "chattering_late"):
        mt.add_row(key, _fmt(m.get(key)))
    console.print(mt)
    et = Table(title="expectations", show_edge=False)
    et.add_column("check")
    et.add_column("actual", justify="right")
    et.add_column("", justify="center")
    for e in report.expectations:
        mark = "[green]pass[/green]" if e["passed"] else "[red]FAIL[/red]"
        et.add_row(e["check"] + (" (implicit)" if e["implicit"] else ""), _fmt(e["actual"]), mark)
    console.print(et)
    verdict = "[green]PASSED[/green]" if report.passed else "[red]FAILED[/red]"
    console.print(f"{report.name}: {verdict}")


def atomic_write(path: Path, write) -> None:
    """Write through a temporary file in the same folder, then rename: never a half file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", newline="") as fh:
            write(fh)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _clean(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def write_json(report: Report, path: Path) -> None:
    atomic_write(path, lambda fh: json.dump(_clean(report.to_json()), fh, indent=2))


def trajectory_columns(tr, names: list[str]) -> tuple[list[str], list[np.ndarray]]:
    """The CSV's header and columns: ``t, x1..x2n, u`` (the applied force), then with an
    actuator chain ``u_cmd`` (the commanded force) and with sensors ``y1..y2n`` (the measured
    state the controller saw)."""
    header, cols = ["t", *names, "u"], [tr.t, tr.x, tr.u]
    if "u_cmd" in tr.extras:
        header.append("u_cmd")
        cols.append(tr.u_cmd)
    if "y" in tr.extras:
        header += [f"y{k + 1}" for k in range(len(names))]
        cols.append(tr.y)
    return header, cols


def write_trajectory_csv(report: Report, path: Path) -> None:
    """One line per row of the run, paper coordinates: every control step (the state before
    its control) and the end row (the state where the run stopped, t = duration for a
    completed run; its u and u_cmd are the forces held, its y NaN). Columns: see
    :func:`trajectory_columns`."""
    tr = report.result.trajectory
    names = state_names(report.setup.plant.n)
    header, cols = trajectory_columns(tr, names)
    table = np.column_stack(cols)

    def write(fh):
        fh.write(",".join(header) + "\n")
        np.savetxt(fh, table, delimiter=",", fmt="%.17g")

    atomic_write(path, write)
