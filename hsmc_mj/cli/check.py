"""``check``: every scenario of files or folders run (in parallel with ``--jobs``), its
expectations and claims over seeds checked; one line per scenario and a verdict."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Annotated, Optional

import typer
from rich.markup import escape
from rich.table import Table

from ..loop import stops
from ..errors import HsmcError
from .guard import _guard, console, err_console, say_interrupted
from .options import SetOption, path_option


def _find_scenarios(paths: list[Path]) -> list[Path]:
    found: list[Path] = []
    for p in paths:
        if p.is_dir():
            found += sorted(q for q in p.rglob("*.y*ml") if not q.name.startswith("_") and q.suffix in (".yaml", ".yml"))
        else:
            found.append(p)
    return found


def _one_line(text: str, limit: int = 1000) -> str:
    """A reason as one line of at most ``limit`` characters (a table cell)."""
    text = " ".join(str(text).split())
    return text if len(text) <= limit else text[: limit - 1] + "…"


def _check_one(path: Path, overrides: list[str] | None) -> tuple:
    """(name, status, end time, failed checks, number of checks, wall s, JSON record) or
    (path, error text). A scenario with ``expect.over`` runs once per derived seed, and its
    failed checks are the claims whose rate does not hold (:mod:`hsmc_mj.scenario.claims`).

    Never raises: an invalid file, and anything else that goes wrong with one file (a bug,
    memory), is that file's row; the other files still run."""
    from ..scenario.claims import check_over_seeds
    from ..loop import stops
    from ..plant.model import input_facts
    from ..scenario.runner import prepare, run_setup

    start = time.perf_counter()
    try:
        setup, resolved = prepare(path, overrides)
        if setup.over is not None:
            claim = check_over_seeds(path, overrides, setup)
        else:
            report = run_setup(setup, resolved)
    except HsmcError as exc:
        return (str(path), _one_line(exc))
    except Exception as exc:  # noqa: BLE001 - the row says what happened; the table goes on
        return (str(path), _one_line(f"internal error: {type(exc).__name__}: {exc}"))
    wall = time.perf_counter() - start
    if setup.over is not None and claim.interrupted:
        rec = claim.to_json()
        end = max((r["end_time"] for r in claim.runs), default=0.0)
        return (claim.name, f"stopped after {len(claim.runs)}/{setup.over.seeds} seeds", end, [], 0, wall, rec)
    if setup.over is None and stops.stopped():
        return (report.name, "stopped", report.result.end_time, [], 0, wall,
                {"scenario": report.name, "source": report.setup.source, "interrupted": "stopped during its run"})
    if setup.over is not None:
        statuses: dict[str, int] = {}
        for r in claim.runs:
            statuses[r["status"]] = statuses.get(r["status"], 0) + 1
        status = ", ".join(f"{k} {v}/{len(claim.runs)}" for k, v in statuses.items())
        end = max(r["end_time"] for r in claim.runs)
        total = len(claim.checks) + (claim.joint is not None)
        return (claim.name, status, end, claim.failures(), total, wall,
                {**claim.to_json(), **input_facts(setup.stepped_plant.model)})
    bad = [e["check"] + (f" (source: {e['source']})" if e.get("source") else "")
           for e in report.expectations if not e["passed"] and e["decides"]]
    record = {"scenario": report.name, "source": report.setup.source,
              "seed": report.setup.scenario.seed, "status": report.result.status,
              "reason": report.result.reason, "traceback": report.result.traceback,
              "end_time": report.result.end_time, "passed": report.passed, "expectations": report.expectations,
              # what u is and its range: the unit of the u metrics the expectations judge
              **input_facts(report.setup.stepped_plant.model)}
    return (report.name, report.result.status, report.result.end_time, bad, len(report.expectations), wall, record)


def _init_check_worker(parent: int) -> None:
    from ..studies.executors import follow_parent

    follow_parent(parent)


def _check_parallel(files: list[Path], overrides: list[str] | None, jobs: int) -> list[tuple | None]:
    """_check_one for each file in worker processes, in the files' order; a worker that dies
    (killed, out of memory) makes its file's row invalid, the others still run. A stop signal
    (KeyboardInterrupt here) ends the workers at once: the unfinished files' rows are None."""
    from concurrent.futures import ProcessPoolExecutor
    from concurrent.futures.process import BrokenProcessPool

    from ..studies.executors import HeldPool, worker_died

    rows: list[tuple | None] = [None] * len(files)
    todo = list(range(len(files)))
    while todo:
        calls = HeldPool(ProcessPoolExecutor(min(jobs, len(todo)), initializer=_init_check_worker, initargs=(os.getpid(),)))
        try:
            index = {calls.submit(_check_one, files[i], overrides): i for i in todo}
            broken = []
            for _ in range(len(index)):
                fut = calls.next()
                i = index[fut]
                try:
                    rows[i] = calls.result(fut)
                    stops.raise_if_stopped()  # a stop whose KeyboardInterrupt a finalizer swallowed
                except BrokenProcessPool:
                    broken.append(i)
                except Exception as exc:  # noqa: BLE001
                    rows[i] = (str(files[i]), _one_line(f"internal error: {type(exc).__name__}: {exc}"))
        except KeyboardInterrupt:
            calls.end()
            return rows
        calls.shutdown()
        broken.sort()
        if broken and jobs == 1:  # one worker, in order: the first unfinished file killed it
            rows[broken[0]] = (str(files[broken[0]]), worker_died())  # the studies' wording
            broken = broken[1:]
        # a pool that broke: rerun what it did not finish with one worker, so the file that
        # kills its worker is found and the others still get their rows
        todo, jobs = broken, 1
    return rows


def _check_serial(files: list[Path], overrides: list[str] | None) -> list[tuple | None]:
    """_check_one for each file here, in order, until a stop signal: the rest are None."""
    from ..loop import stops

    rows: list[tuple | None] = [None] * len(files)
    try:
        for i, f in enumerate(files):
            rows[i] = _check_one(f, overrides)
            if stops.stopped():
                break
    except KeyboardInterrupt:  # between two runs (the loops turn one inside a run into its end)
        pass
    return rows


@_guard
def check(
    paths: Annotated[Optional[list[Path]], typer.Argument(help="Scenario files or folders (default: scenarios/).")] = None,
    set_: SetOption = None,
    jobs: Annotated[int, typer.Option("--jobs", "-j", min=0, help="Scenarios run at once in worker processes (0: all cores).")] = 1,
    json_out: Annotated[Optional[Path], path_option("--json", "file", help="Write every scenario's result as JSON here (claims over seeds: every seed's checks).")] = None,
) -> None:
    """Run every scenario found (files starting with '_' are bases, skipped) and print a
    pass/fail table; exit 0 only if all pass (1 if any fails, 2 if any is invalid). An invalid
    file is a row with its reason; the others still run. A scenario whose 'expect' has
    'over: {seeds: N}' runs for N seeds and each claim is judged as a rate, printed with its
    95% Wilson interval."""
    from ..base.fileio import check_distinct_outputs, check_output_file
    from .output import atomic_write

    files = _find_scenarios(paths or [Path("scenarios")])
    if json_out is not None:
        check_distinct_outputs({"--json": json_out}, {f"the scenario file {f}": f for f in files})
        check_output_file(json_out, "--json")
    if not files:
        err_console.print("error: no scenario files found in " + ", ".join(map(str, paths or ["scenarios"])))
        raise typer.Exit(2)
    from ..studies.resources import plan_jobs

    jobs = plan_jobs(jobs or None, len(files), 0, lambda text: err_console.print(text, highlight=False, soft_wrap=True),
                     what="check")
    if jobs > 1 and len(files) > 1:
        rows = _check_parallel(files, set_, jobs)
    else:
        rows = _check_serial(files, set_)
    from ..loop import stops

    stopped = stops.stopped()
    not_started = [str(f) for f, r in zip(files, rows) if r is None]
    rows = [r for r in rows if r is not None]
    invalid, failed = _print_check_table(rows)
    for row in rows:  # why a run that failed did, and where in a plug-in's code
        if len(row) == 7 and "over" not in row[6] and row[3] and row[6].get("reason"):
            _print_reason(f"{row[0]} (seed {row[6]['seed']})", row[6])
    claims = [row[6] for row in rows if len(row) == 7 and "over" in row[6] and "interrupted" not in row[6]]
    for rec in claims:
        _print_claims(rec)
    unfinished = sum(1 for row in rows if len(row) == 7 and "interrupted" in row[6])
    judged = len(rows) - unfinished
    console.print(f"{judged - failed - invalid} passed, {failed} failed, {invalid} invalid"
                  + (f"; stopped: {unfinished} unfinished, {len(not_started)} not started" if stopped else ""))
    if json_out is not None:
        doc = {"scenarios": [row[6] if len(row) == 7 else {"source": row[0], "invalid": row[1]} for row in rows],
               "passed": judged - failed - invalid, "failed": failed, "invalid": invalid}
        if stopped:
            doc["interrupted"] = {"signal": stops.command_exit_code() - 128, "not_started": not_started}
        atomic_write(json_out, lambda fh: json.dump(doc, fh, indent=2, default=float), "--json")
    if stopped:
        say_interrupted(f"{judged} of {len(files)} scenarios finished and judged above; the others were not judged")
        raise typer.Exit(stops.command_exit_code())
    raise typer.Exit(2 if invalid else (1 if failed else 0))


def _print_check_lines(rows: list[tuple]) -> None:
    """The pass/fail table's rows as lines: scenario, status, end, checks and result; each
    failed check on an indented line of its own (wrapped at its spaces, names whole)."""
    console.print("scenario checks", style="bold", highlight=False)
    reason = 0
    for row in rows:
        if len(row) == 2:
            reason += 1
            console.print(f"{escape(row[0])}: [red]INVALID[/red] (reason {reason} below)", highlight=False)
            continue
        name, status, end, bad, total, wall, rec = row
        if "interrupted" in rec:
            console.print(f"{escape(name)}: {escape(status)}, t end {end:.3g} s, wall {wall:.2f} s: not judged, "
                          "[yellow]STOPPED[/yellow]", highlight=False)
            continue
        result = "[green]pass[/green]" if not bad else "[red]FAIL[/red]"
        console.print(f"{escape(name)}: {escape(status)}, t end {end:.3g} s, {total - len(bad)} of {total} checks "
                      f"passed, wall {wall:.2f} s: {result}", highlight=False)
        for failure in bad:
            console.print(f"  failed: {escape(failure)}", highlight=False)


def _print_check_table(rows: list[tuple]) -> tuple[int, int]:
    """The pass/fail table, one row per scenario (an invalid one: its reason below the table,
    whole); returns (invalid, failed)."""
    table = Table(title="scenario checks")
    for col in ("scenario", "status", "t end \\[s]", "checks passed", "result", "wall \\[s]"):
        table.add_column(col)
    invalid = failed = 0
    reasons = []
    for row in rows:
        if len(row) == 2:
            invalid += 1
            reasons.append(row)
            table.add_row(escape(row[0]), "invalid", "—", f"reason {len(reasons)} below", "[red]INVALID[/red]", "—")
            continue
        name, status, end, bad, total, wall, rec = row
        if "interrupted" in rec:  # stopped: what finished is in --json, nothing is judged
            table.add_row(escape(name), escape(status), f"{end:.3g}", "not judged", "[yellow]STOPPED[/yellow]", f"{wall:.2f}")
            continue
        failed += bool(bad)
        table.add_row(
            escape(name), status, f"{end:.3g}",
            f"{total - len(bad)} of {total}" + (f"; failed: {escape('; '.join(bad))}" if bad else ""),
            "[green]pass[/green]" if not bad else "[red]FAIL[/red]", f"{wall:.2f}",
        )
    from ..base.console import fits

    if fits(console, table):
        console.print(table)
    else:  # narrower (an 80-column log cut 'paper_fig6_h…', 'late_max_abs.…'): a scenario a line
        _print_check_lines(rows)
    for i, (path, reason) in enumerate(reasons, 1):  # whole lines, never wrapped inside a cell
        console.print(f"invalid ({i}): {escape(reason)}", highlight=False, soft_wrap=True)
    return invalid, failed


def _print_claims(rec: dict) -> None:
    """One table per claim over seeds: each check's rate, its 95% Wilson interval, what it needs."""
    from .output import print_sourced

    over = rec["over"]
    rows = list(rec["checks"]) + ([rec["joint"]] if rec["joint"] else [])

    def claims(with_source: bool) -> Table:
        table = Table(title=f"{escape(rec['scenario'])}: claims over {over['seeds']} seeds derived from seed "
                            f"{rec['base_seed']} (95% Wilson intervals)")
        for col in ("check", "holds on", "rate", "95% CI", "needs", "") + (("source",) if with_source else ()):
            table.add_column(col)
        for c in rows:
            mark = "—" if not c["claim"] else ("[green]pass[/green]" if c["passed"] else "[red]FAIL[/red]")
            table.add_row(escape(c["check"]), f"{c['holds_on']}/{c['seeds']}", f"{c['rate']:.0%}",
                          f"[{c['ci95'][0]:.0%}, {c['ci95'][1]:.0%}]", escape(c["claim"] or "(the set)"), mark,
                          *([escape(c.get("source") or "—")] if with_source else []))
        return table

    print_sourced(console, claims, [(c["check"], c.get("source")) for c in rows])
    seeds = {s for c in rec["checks"] for s in c["failing_seeds"]}  # where a check did not hold
    failing = [r for r in rec["runs"] if r.get("reason") and r["seed"] in seeds]
    for r in failing[:MAX_REASONS]:
        _print_reason(f"{rec['scenario']} seed {r['seed']}", r)
    if len(failing) > MAX_REASONS:
        console.print(f"… and {len(failing) - MAX_REASONS} more seeds that did not complete (--json has each)",
                      highlight=False)


#: seeds of a claim whose reasons ``check`` prints (--json has them all)
MAX_REASONS = 5


def _print_reason(what: str, run: dict) -> None:
    """A run's status and reason on one line, then the frames of a plug-in's code that failed."""
    from ..kinds.plugin_errors import where

    console.print(f"{escape(what)}: {run['status']}: {escape(_one_line(run['reason']))}", highlight=False,
                  soft_wrap=True)
    for frame in run.get("traceback") or ():
        console.print(f"  at {escape(where(frame))}", highlight=False, soft_wrap=True)
