"""What a run writes: the summary table (rich), the JSON report and the trajectory CSV."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from ..base.console import fits, print_table
from ..base.jsonable import clean as _clean
from ..errors import ScenarioError
from ..kinds.plugin_errors import COMPILE_HINT, where  # noqa: F401  (COMPILE_HINT: its old home)
from ..base.fileio import write_atomic
from ..analysis.metrics import ise_keys, metric_unit
from ..plant.model import dry_friction, input_quantity, state_names
from ..scenario.runner import Report

__all__ = ["print_summary", "print_sourced", "write_json", "write_trajectory_csv", "trajectory_columns", "atomic_write"]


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


def _binding(model) -> str:
    """Which of the model's limits set the clamp of u (:func:`hsmc_mj.plant.actuator_limits.binding_limits`):
    "its forcerange", or "its ctrlrange below, its forcerange above"."""
    from ..plant.actuator_limits import binding_limits

    low, high = (" and ".join(names) for names in binding_limits(model))
    return f"its {low}" if low == high else f"its {low} below, its {high} above"


def _state_table(names: list[str], rows: list[tuple[str, list[str]]], console: Console) -> Table:
    """The per-state table: one column per state, or, when that is wider than the console (an
    80-column log, n >= 3), one row per state."""
    wide = Table(title="state (paper coordinates)", show_edge=False)
    for col in ("", *names):
        wide.add_column(col, justify="right", no_wrap=True)
    for label, values in rows:
        wide.add_row(label, *values)
    if fits(console, wide):
        return wide
    tall = Table(title="state (paper coordinates)", show_edge=False)
    tall.add_column("", no_wrap=True)
    for label, _ in rows:
        tall.add_column(label, justify="right", no_wrap=True)
    for j, name in enumerate(names):
        tall.add_row(name, *[values[j] for _, values in rows])
    return tall


def print_sourced(console: Console, make_table, sources: list[tuple[str, str | None]]) -> None:
    """A table of checks with its ``source`` column (``make_table(True)``) when that fits the
    console; else the table without it (``make_table(False)``) and each check's source on a
    line of its own below, wrapped: a source never squeezes a number out of a narrow log."""
    said = [(check, src) for check, src in sources if src]
    if said:
        table = make_table(True)
        if fits(console, table):
            console.print(table)
            return
    print_table(console, make_table(False))
    if said:  # each source wrapped in its own column, beside its check (before: run under the check)
        grid = Table.grid(padding=(0, 2), pad_edge=True)
        grid.add_column(overflow="fold", max_width=max(12, console.width // 3))
        grid.add_column(ratio=1)
        for check, src in said:
            grid.add_row(escape(check), escape(src))
        console.print("sources of the thresholds:", highlight=False)
        console.print(grid, highlight=False)


def print_summary(report: Report, console: Console) -> None:
    """The run's outcome, final state, key metrics and each expectation. Numbers are never cut:
    the state table turns to one row per state on a narrow console, and any table still too
    wide is printed at its natural width."""
    res, m = report.result, report.metrics
    names = state_names(report.setup.nominal_plant.n)
    status_style = {"completed": "green"}.get(res.status, "red")
    console.print(
        f"[bold]{escape(report.name)}[/bold]  [{status_style}]{res.status}[/{status_style}] at t = "
        f"{res.end_time:.4g} s" + (f"  ({escape(res.reason)})" if res.reason else "")
    )
    kinds, u_unit = report.setup.nominal_plant.kinds, input_quantity(report.setup.simulation.model)["unit"]
    rows = [
        ("unit", [metric_unit(f"final.{x}", kinds) for x in names]),  # of final, max |x|, tolerance, limit
        ("final", [_fmt(m[f"final.{x}"]) for x in names]),
        ("max |x|", [_fmt(m[f"max_abs.{x}"]) for x in names]),
        ("settle time \\[s]", [_fmt(m[f"settle_time.{x}"]) for x in names]),
        ("tolerance", [_fmt(t) for t in report.setup.tolerances]),
        ("limit", [_fmt(v) if v is not None else "none" for v in report.limits]),
    ]
    for frame in res.traceback or ():  # a plug-in's failure: where in the user's code, outermost first
        console.print(f"  at {escape(where(frame))}", highlight=False, soft_wrap=True)
    console.print(escape(engine_line(report)), highlight=False)  # wrapped at the console's width
    print_table(console, _state_table(names, rows, console))
    mt = Table(title="metrics", show_edge=False)
    mt.add_column("metric", no_wrap=True)
    mt.add_column("value", justify="right", no_wrap=True)
    mt.add_column("unit", no_wrap=True)
    for key in ("max_abs_u", *ise_keys(report.setup.nominal_plant.names, kinds), "chattering", "chattering_late"):
        mt.add_row(key, _fmt(m.get(key)), metric_unit(key, kinds, u_unit))
    print_table(console, mt)
    bounds = report.actuator_range
    if bounds is not None:
        console.print(f"u is what the actuator applied (its ctrl): the model clamps it to [{bounds[0]:g}, {bounds[1]:g}] "
                      f"({_binding(report.setup.stepped_plant.model)}); u_cmd is the commanded one",
                      highlight=False, soft_wrap=True)
    friction = dry_friction(report.setup.stepped_plant.model)
    if friction:
        at = ", ".join(f"{what} ({loss:g} {unit})" for what, loss, unit in friction)
        console.print(f"MuJoCo applies dry friction (frictionloss) at {at}: a constraint force that f and b of "
                      "eq. (1) do not include", highlight=False, soft_wrap=True)
    for stop in report.end_stops:
        lo, hi = stop["range"]
        what = "tendon" if "tendon" in stop else "joint"
        unit = stop["unit"]
        console.print(f"{what} {stop[what]!r} reached its range [{lo:g}, {hi:g}] {unit} at t = {stop['t']:.4g} s (to "
                      f"{stop['extreme']:.4g} {unit}): MuJoCo's end stop acted there, a constraint force that f and b "
                      "of eq. (1) do not include", highlight=False)
    def expectations(with_source: bool) -> Table:
        et = Table(title="expectations", show_edge=False)
        et.add_column("check", overflow="fold")
        et.add_column("actual", justify="right", no_wrap=True)
        et.add_column("", justify="center", no_wrap=True)
        if with_source:
            et.add_column("source", no_wrap=True)
        for e in report.expectations:
            mark = "[green]pass[/green]" if e["passed"] else "[red]FAIL[/red]"
            if not e.get("decides", True):  # a rate over seeds: one run is a sample, not a verdict
                mark = "holds" if e["passed"] else "misses"
            if e.get("past_the_end"):
                mark += "*"
            cells = [escape(e["check"]) + (" (implicit)" if e["implicit"] else ""), _fmt(e["actual"]), mark]
            et.add_row(*cells, *([escape(e.get("source") or "—")] if with_source else []))
        return et

    print_sourced(console, expectations, [(e["check"], e.get("source")) for e in report.expectations])
    if any(e.get("past_the_end") for e in report.expectations):
        console.print(f"* not settled by the run's end, t = {report.result.end_time:.4g} s, before the check's bound: "
                      "a run this short cannot show that settling time (the scenario's own duration can)", highlight=False)
    over = report.setup.over
    if over is not None:
        console.print(f"the expectations are claims over {over.seeds} seeds derived from seed "
                      f"{report.setup.scenario.seed}; this run is seed {report.setup.scenario.seed} itself, a "
                      f"sample. `hsmc-mj check {escape(report.setup.source)}` (with this run's --set options, if "
                      f"any) runs the {over.seeds} and judges each check by its rate.", highlight=False)  # wrapped
    verdict = "[green]PASSED[/green]" if report.passed else "[red]FAILED[/red]"
    console.print(f"{escape(report.name)}: {verdict}")


def engine_line(report: Report) -> str:
    """Which engine ran the run and, on the Python engine, why; for a plug-in without a compiled
    law, the one-line way to compile it."""
    res = report.result
    if res.engine == "compiled":
        return "engine: compiled (numba)"
    line = f"engine: python ({res.engine_reason})" if res.engine_reason else "engine: python"
    from ..kinds.plugins import PluginController

    ctrl = report.setup.simulation.controller
    if isinstance(ctrl, PluginController) and not ctrl.offers_compiled:
        line += "; " + COMPILE_HINT
    return line


def atomic_write(path: Path, write, option: str = "output") -> None:
    """Write through a temporary file in the same folder, synced, then renamed: never a half
    file (:func:`hsmc_mj.base.fileio.write_atomic`). A failed write (a full disk) is a ScenarioError
    naming ``option`` and the file, and leaves the old file, if any, as it was."""
    try:
        write_atomic(path, write)
    except OSError as exc:
        raise ScenarioError(option, None, f"writing {path} failed: {exc.strerror or exc}") from None


def write_json(report: Report, path: Path) -> None:
    atomic_write(path, lambda fh: json.dump(_clean(report.to_json()), fh, indent=2), "--json")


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
    names = state_names(report.setup.nominal_plant.n)
    header, cols = trajectory_columns(tr, names)
    table = np.column_stack(cols)

    def write(fh):
        fh.write(",".join(header) + "\n")
        np.savetxt(fh, table, delimiter=",", fmt="%.17g")

    atomic_write(path, write, "--trajectory")
