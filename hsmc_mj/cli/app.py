"""The ``hsmc-mj`` command line: run, check, linearize, validate.

Exit codes: 0 success; 1 a run whose expectations failed (or that diverged unexpectedly);
2 invalid input (the message names the file, the key and what was expected) or a failed write;
130, 143, 129: a run stopped by SIGINT, SIGTERM, SIGHUP (its files finished: hsmc_mj.loop.stops).
"""

from __future__ import annotations

import json
import os
import sys
import time
from contextlib import nullcontext
from pathlib import Path
from typing import Annotated, Optional

import numpy as np
import typer
from rich.markup import escape
from rich.table import Table

from ..errors import HsmcError, ScenarioError
from .guard import _guard, console, err_console
from . import live as live_cli
from .studies import register as _register_studies

app = typer.Typer(
    add_completion=False,
    pretty_exceptions_enable=False,
    no_args_is_help=True,
    help="MuJoCo physics-in-the-loop testbed for hierarchical sliding-mode control (Qian, Liu & Yi 2009).",
)

SetOption = Annotated[
    Optional[list[str]],
    typer.Option("--set", "-s", help="Override a scenario key: key.path=value (value read as YAML). Repeatable."),
]


@app.command()
@_guard
def run(
    scenario: Annotated[Path, typer.Argument(help="Scenario YAML file.")],
    set_: SetOption = None,
    json_out: Annotated[Optional[Path], typer.Option("--json", help="Write the report as JSON here.")] = None,
    trajectory: Annotated[Optional[Path], typer.Option("--trajectory", help="Write t,x1..x2n,u[,u_cmd][,y1..y2n] as CSV here (every control step and the end row).")] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="Print only the verdict line.")] = False,
    record: Annotated[str, typer.Option("--record", help="Recordings to write: rrd,mcap | rrd | mcap | none.")] = "rrd,mcap",
    out_dir: Annotated[Path, typer.Option("--out", help="Folder for the recordings (one file per run and format).")] = Path("recordings"),
    log_every: Annotated[Optional[int], typer.Option("--log-every", min=1, help="Record every N-th control step (default: the scenario's recording.log_every, 1).")] = None,
    spawn: Annotated[bool, typer.Option("--spawn", help="Start Rerun's native viewer and stream the run into it as it happens.")] = False,
    connect: Annotated[Optional[str], typer.Option("--connect", help="Stream the run to a running Rerun viewer or server at this URL, e.g. rerun+http://127.0.0.1:9876/proxy.")] = None,
    serve_web: Annotated[bool, typer.Option("--serve-web", help="Serve Rerun's web viewer on 127.0.0.1, stream the run into it and print the URL that opens it; serves on after the run until Ctrl-C.")] = False,
    web_port: Annotated[Optional[int], typer.Option("--web-port", min=0, max=65535, help="With --serve-web: the web viewer's HTTP port (default: any free port).")] = None,
    grpc_port: Annotated[Optional[int], typer.Option("--grpc-port", min=0, max=65535, help="With --serve-web: the gRPC port the stream goes through (default: any free port); with --spawn: the viewer's port (default 9876).")] = None,
    realtime: Annotated[bool, typer.Option("--realtime", help="Pace the run to wall-clock time; `--realtime F` (or --realtime-factor F) paces it to F x wall-clock time (0.1: ten times slower).")] = False,
    realtime_factor: Annotated[Optional[float], typer.Option("--realtime-factor", help="Pace the run to FACTOR x wall-clock time (0.1: ten times slower); implies --realtime.")] = None,
    debug: Annotated[bool, typer.Option("--debug", help="When a plug-in controller fails, print its whole traceback (stderr); an internal error prints its traceback too.")] = False,
) -> None:
    """Run one scenario, print its summary and record it; exit 0 if every expectation holds, else 1
    (2: invalid input or a failed write; 130, 143, 129: stopped by SIGINT, SIGTERM, SIGHUP).
    With --spawn, --connect or --serve-web the .rrd recording is streamed live as well (with
    --record none, only streamed); a viewer that goes away costs only the stream."""
    from ..recorders import parse_kinds

    if debug:  # hsmc-mj's own errors too: cli.guard reads it
        os.environ["HSMC_MJ_DEBUG"] = "1"
    kinds = parse_kinds(record)
    _prestart_writers(kinds, streamed=spawn or connect is not None or serve_web)
    from ..loop import stops
    from ..recorders.fileio import check_distinct_outputs, check_output_file
    from ..scenario.runner import prepare

    setup, resolved = prepare(scenario, set_)
    _names_are_text(kinds, {"the scenario file": scenario, "--out": out_dir})
    keep = setup.scenario.timing.keep_rows
    if trajectory is not None and keep is not None and keep < setup.simulation.total_rows:
        raise ScenarioError(str(scenario), "timing.keep_rows", f"--trajectory writes every row of the run, but the "
                            f"run keeps only the last {keep} of its {setup.simulation.total_rows} rows; unset timing.keep_rows "
                            f"(the recordings hold every row)")
    check_distinct_outputs({"--json": json_out, "--trajectory": trajectory}, {"the scenario file": scenario})
    for option, out in (("--json", json_out), ("--trajectory", trajectory)):
        if out is not None:
            check_output_file(out, option)
    if log_every is None:
        log_every = setup.scenario.recording.log_every
    factor = live_cli.realtime_factor(realtime, realtime_factor)
    target, server = live_cli.start_live(spawn, connect, serve_web, web_port, grpc_port, console)
    try:
        report = _run_recorded(setup, resolved, out_dir, kinds, log_every, target, factor, json_out, trajectory, quiet)
        if debug and report.result.debug_traceback:
            err_console.print(report.result.debug_traceback, markup=False, highlight=False, soft_wrap=True)
        if server is not None and report.result.status != "interrupted":
            console.print(f"the run is over; still serving it at {server.url} (Ctrl-C stops)", highlight=False, soft_wrap=True)
            console.file.flush()
            try:
                server.wait()
            except KeyboardInterrupt:
                pass
    finally:
        if server is not None:
            server.stop()
    if report.result.status == "interrupted":
        raise typer.Exit(stops.exit_code())
    raise typer.Exit(0 if report.passed else 1)


def _names_are_text(kinds: tuple[str, ...], paths: dict[str, Path]) -> None:
    """Refuse, before the run, a path that recordings must store as text but whose name is not
    UTF-8 (a file named with byte 0xff): the run would be computed and then lost at the write."""
    if not kinds:
        return
    for what, path in paths.items():
        try:
            str(path).encode("utf-8")
        except UnicodeEncodeError as exc:
            byte = os.fsencode(str(path))[len(str(path)[: exc.start].encode("utf-8", "surrogateescape"))]
            raise ScenarioError(str(path).encode("utf-8", "replace").decode(), None,
                                f"{what}'s path is not UTF-8 text (byte 0x{byte:02x}); the recordings store it as "
                                "text: rename it, or run with --record none") from None


def _prestart_writers(kinds: tuple[str, ...], streamed: bool = False) -> None:
    """Fork the recordings' writers first thing: each imports Rerun, mcap and protobuf while
    this process builds and runs the simulation (a live stream is written by the .rrd's)."""
    from ..recorders import writer

    wanted = kinds + (("rrd",) if streamed and "rrd" not in kinds else ())
    if wanted:
        writer.prestart(wanted, streamed=streamed)


def _run_recorded(setup, resolved, out_dir, kinds, log_every, target, factor, json_out, trajectory, quiet,
                  session=None):
    """Run ``setup`` recorded (and streamed to ``target``, paced by ``factor``), write --json and
    --trajectory, print the summary; the report. ``session``: MuJoCo's viewer (``view``)."""
    from ..loop import stops
    from ..recorders import make_recorder
    from ..scenario.runner import run_setup
    from .slow import slow_run_notice

    # from here on a stop signal ends the run at its next step and nothing is lost: the
    # recordings, the summary and --json are all finished (hsmc_mj.loop.stops)
    with stops.guard():
        recorder = None
        if factor is not None:  # first: the recorder then knows the run is on the Python engine
            on_step = on_finish = None
            if session is not None:
                on_step = session.on_step

                def on_finish(sim, result):  # before the recorder's finish (the pacer goes first)
                    session.finish()
                    if recorder is not None:
                        recorder.extra_events.extend(session.events())
                        recorder.info.push_series = session.series()

            live_cli.attach_pacer(setup.simulation, factor, on_step, on_finish)
        # opens the recordings' temporary files now: an unwritable --out fails before the run
        recorder = make_recorder(setup, resolved, out_dir, kinds, log_every, target)
        try:
            if session is not None:
                session.launch()
                console.print("MuJoCo's viewer is open: Ctrl+double-click selects a body, Ctrl+right-drag pushes it; "
                              "closing the window ends the run", highlight=False, soft_wrap=True)
                console.file.flush()
            with slow_run_notice(setup.simulation) if factor is None else nullcontext():
                report = run_setup(setup, resolved)
        except BaseException:
            if recorder is not None:
                recorder.discard()
            if session is not None:
                session.close()
            raise
        try:
            _report_run(report, recorder, json_out, trajectory, quiet)
            if session is not None:  # the last frame stays, with how the run ended, until the window closes
                if not session.closed and not session.close_at_end:
                    console.print("the run is over; its last frame stays in MuJoCo's viewer until the window is closed",
                                  highlight=False, soft_wrap=True)
                    console.file.flush()
                session.hold(report.result.status, report.result.reason, "PASSED" if report.passed else "FAILED")
        finally:
            if session is not None:
                session.close()
    return report


def _report_run(report, recorder, json_out, trajectory, quiet) -> None:
    """--json, --trajectory, then the summary and the recordings' paths."""
    from .output import print_summary, write_json, write_trajectory_csv

    # the files first: a failed write is an error (exit 2), never printed over a PASSED
    if json_out is not None:
        write_json(report, json_out)
    if trajectory is not None:
        write_trajectory_csv(report, trajectory)
    if quiet:
        console.print(f"{report.name}: {'PASSED' if report.passed else 'FAILED'} ({report.result.status})")
    else:
        print_summary(report, console)
        for path in recorder.paths if recorder is not None else []:
            console.print(f"recorded {path}", highlight=False, soft_wrap=True)


@app.command()
@_guard
def view(
    scenario: Annotated[Path, typer.Argument(help="Scenario YAML file.")],
    set_: SetOption = None,
    json_out: Annotated[Optional[Path], typer.Option("--json", help="Write the report as JSON here.")] = None,
    record: Annotated[str, typer.Option("--record", help="Recordings to write: rrd,mcap | rrd | mcap | none.")] = "rrd,mcap",
    out_dir: Annotated[Path, typer.Option("--out", help="Folder for the recordings (one file per run and format).")] = Path("recordings"),
    realtime_factor: Annotated[float, typer.Option("--realtime-factor", help="Pace the run to FACTOR x wall-clock time (0.5: half speed).")] = 1.0,
    close_at_end: Annotated[bool, typer.Option("--close-at-end", help="Close the window as soon as the run ends (scripts); by default its last frame stays, with how the run ended, until the window is closed.")] = False,
) -> None:
    """Run one scenario inside MuJoCo's interactive viewer at real time, with an overlay of t,
    the paper's state x1, x3, ..., the force u (applied and commanded) and the run's status.
    Ctrl+double-click selects a body, Ctrl+right-drag pushes it: the push acts on the plant and
    is recorded (its times and forces: /events and signals/disturbances/push). Closing the
    window ends the run (status interrupted); at the scenario's duration or a divergence the
    last frame stays with the reason until the window is closed (--close-at-end: at once).
    Exit codes as for ``run``."""
    from ..recorders import parse_kinds

    kinds = parse_kinds(record)
    _prestart_writers(kinds)
    from ..loop import stops
    from ..loop.interactive import ViewerSession
    from ..viewing.commands import display_available
    from ..recorders.fileio import check_distinct_outputs, check_output_file
    from ..scenario.runner import prepare

    setup, resolved = prepare(scenario, set_)
    _names_are_text(kinds, {"the scenario file": scenario, "--out": out_dir})
    if json_out is not None:
        check_distinct_outputs({"--json": json_out}, {"the scenario file": scenario})
        check_output_file(json_out, "--json")
    factor = live_cli.realtime_factor(True, realtime_factor)
    if not display_available():
        raise ScenarioError("view", None, "MuJoCo's viewer needs a display (DISPLAY or WAYLAND_DISPLAY is not set); "
                            "run it under a desktop session, or headless with `xvfb-run -a -s '-screen 0 1280x1024x24' hsmc-mj view ...`")
    def said(push):  # each push as it ends, while the run goes on
        console.print(push.summary(), highlight=False, soft_wrap=True)
        console.file.flush()

    session = ViewerSession(setup.simulation, on_push=said, close_at_end=close_at_end)
    report = _run_recorded(setup, resolved, out_dir, kinds, setup.scenario.recording.log_every, None, factor,
                           json_out, None, False, session)
    if report.result.status == "interrupted" and not stops.requested_by_program():
        raise typer.Exit(stops.exit_code())
    raise typer.Exit(0 if report.passed else 1)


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
        return (claim.name, status, end, claim.failures(), total, wall, claim.to_json())
    bad = [e["check"] + (f" (source: {e['source']})" if e.get("source") else "")
           for e in report.expectations if not e["passed"] and e["decides"]]
    record = {"scenario": report.name, "source": report.setup.source,
              "seed": report.setup.scenario.seed, "status": report.result.status,
              "reason": report.result.reason, "traceback": report.result.traceback,
              "end_time": report.result.end_time, "passed": report.passed, "expectations": report.expectations}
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

    from ..studies.executors import end_pool

    rows: list[tuple | None] = [None] * len(files)
    todo = list(range(len(files)))
    while todo:
        pool = ProcessPoolExecutor(min(jobs, len(todo)), initializer=_init_check_worker, initargs=(os.getpid(),))
        try:
            futures = {i: pool.submit(_check_one, files[i], overrides) for i in todo}
            broken = []
            for i, fut in futures.items():
                try:
                    rows[i] = fut.result()
                except BrokenProcessPool:
                    broken.append(i)
                except Exception as exc:  # noqa: BLE001
                    rows[i] = (str(files[i]), _one_line(f"internal error: {type(exc).__name__}: {exc}"))
        except KeyboardInterrupt:
            end_pool(pool)
            return rows
        pool.shutdown(wait=True)
        if broken and jobs == 1:  # one worker, in order: the first unfinished file killed it
            rows[broken[0]] = (str(files[broken[0]]), "its worker process died (killed, or out of memory)")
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


@app.command()
@_guard
def check(
    paths: Annotated[Optional[list[Path]], typer.Argument(help="Scenario files or folders (default: scenarios/).")] = None,
    set_: SetOption = None,
    jobs: Annotated[int, typer.Option("--jobs", "-j", min=0, help="Scenarios run at once in worker processes (0: all cores).")] = 1,
    json_out: Annotated[Optional[Path], typer.Option("--json", help="Write every scenario's result as JSON here (claims over seeds: every seed's checks).")] = None,
) -> None:
    """Run every scenario found (files starting with '_' are bases, skipped) and print a
    pass/fail table; exit 0 only if all pass (1 if any fails, 2 if any is invalid). An invalid
    file is a row with its reason; the others still run. A scenario whose ``expect`` has
    ``over: {seeds: N}`` runs for N seeds and each claim is judged as a rate, printed with its
    95% Wilson interval."""
    from ..recorders.fileio import check_distinct_outputs, check_output_file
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
    console.print(table)
    for i, (path, reason) in enumerate(reasons, 1):  # whole lines, never wrapped inside a cell
        console.print(f"invalid ({i}): {escape(reason)}", highlight=False, soft_wrap=True)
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
        import signal as _signal

        err_console.print(f"interrupted ({_signal.Signals(stops.command_exit_code() - 128).name}): {judged} of "
                          f"{len(files)} scenarios finished and judged above; the others were not judged", highlight=False)
        raise typer.Exit(stops.command_exit_code())
    raise typer.Exit(2 if invalid else (1 if failed else 0))


def _print_claims(rec: dict) -> None:
    """One table per claim over seeds: each check's rate, its 95% Wilson interval, what it needs."""
    from .output import print_sourced

    over = rec["over"]
    rows = list(rec["checks"]) + ([rec["joint"]] if rec["joint"] else [])

    def claims(with_source: bool) -> Table:
        table = Table(title=f"{escape(rec['scenario'])}: claims over {over['seeds']} seeds derived from seed "
                            f"{rec['base_seed']}")
        for col in ("check", "holds on", "rate", "95% CI (Wilson)", "needs", "") + (("source",) if with_source else ()):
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


#: |x_i| beyond which ``linearize --at`` refuses a state (MuJoCo's mjMAXVAL, 1e10)
LINEARIZE_BOUND = 1e10


@app.command()
@_guard
def linearize(
    scenario: Annotated[Path, typer.Argument(help="Scenario YAML file (its plant is linearized).")],
    at: Annotated[Optional[str], typer.Option("--at", help="State to linearize at, paper coordinates, comma separated (pi/6 allowed). Default: the origin.")] = None,
    set_: SetOption = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON instead of tables.")] = False,
) -> None:
    """A and B of x' = A x + B u in the paper's coordinates, from MuJoCo's f and b; with a
    single-layer surface, its sliding-mode poles."""
    from ..controllers.single_layer import SingleLayerSMC, sliding_poles
    from ..plant.dynamics import Dynamics
    from ..plant.dynamics import linearize as lin
    from ..base.expr import ExpressionError, parse_number
    from ..plant.model import state_names
    from ..scenario.runner import prepare

    setup, _ = prepare(scenario, set_)
    n = setup.nominal_plant.n
    x0 = None
    if at is not None:
        try:
            x0 = np.array([parse_number(v) for v in at.split(",")])
        except ExpressionError as exc:
            raise ScenarioError("--at", None, f"cannot read {at!r}: {exc}") from None
        if x0.size != 2 * n:
            raise ScenarioError("--at", None, f"expected {2 * n} comma-separated values, got {x0.size}")
        huge = [f"x{i + 1}" for i, v in enumerate(x0) if abs(v) > LINEARIZE_BOUND]
        if huge:
            raise ScenarioError("--at", None, f"{', '.join(huge)} beyond {LINEARIZE_BOUND:g} in magnitude: MuJoCo "
                                "treats such a state as blown up (its mjMAXVAL), so A and B would mean nothing")
    A, B = lin(Dynamics(setup.nominal_plant), x0)
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B))):
        raise ScenarioError("--at" if x0 is not None else str(scenario), None,
                            "the linearization is not finite at this state (the dynamics overflow there)")
    out = {"state_names": state_names(n), "at": (x0 if x0 is not None else np.zeros(2 * n)).tolist(), "A": A.tolist(), "B": B.tolist()}
    ctrl = setup.simulation.controller
    if isinstance(ctrl, SingleLayerSMC):
        poles = sliding_poles(A, B, ctrl.C)
        out["surface"] = ctrl.C.tolist()
        out["sliding_poles"] = [[float(p.real), float(p.imag)] for p in poles]
    if as_json:
        print(json.dumps(out, indent=2))
        return
    names = state_names(n)
    table = Table(title=f"A (x' = A x + B u) at {out['at']}")
    for col in ("", *names, "B"):
        table.add_column(col, justify="right")
    for i, name in enumerate(names):
        table.add_row(f"{name}'", *[f"{v:.6g}" for v in A[i]], f"{B[i]:.6g}")
    console.print(table)
    if "surface" in out:
        console.print("surface C: " + ", ".join(f"{v:.4f}" for v in ctrl.C))
        console.print("sliding-mode poles: " + ", ".join(f"{complex(p):.4g}" for p in poles))


@app.command()
@_guard
def validate(
    scenario: Annotated[Path, typer.Argument(help="Scenario YAML file.")],
    set_: SetOption = None,
) -> None:
    """Check a scenario's schema and its model without running it."""
    from ..scenario.runner import prepare

    setup, _ = prepare(scenario, set_)
    p = setup.nominal_plant
    sim = setup.simulation
    console.print(
        f"{scenario}: ok — {setup.scenario.name}: model {p.path.name} (n = {p.n}: {', '.join(p.names)}), "
        f"controller {setup.scenario.controller.type}, {sim.steps} steps of {sim.timestep:g} s "
        f"({sim.integrator}), {len(setup.checks)} expectations"
    )


@app.command()
@_guard
def replay(
    recording: Annotated[Path, typer.Argument(help="A .rrd or .mcap recording.")],
    web: Annotated[bool, typer.Option("--web", help="Serve Rerun's web viewer instead of opening a window.")] = False,
    web_port: Annotated[int, typer.Option("--web-port", min=0, max=65535, help="The web viewer's HTTP port (with --web; 0: any free port).")] = 9090,
    grpc_port: Annotated[int, typer.Option("--grpc-port", min=0, max=65535, help="The port of Rerun's gRPC server that holds the recording (with --web; default 0: any free port).")] = 0,
    bind: Annotated[str, typer.Option("--bind", help="The IP address both servers listen on (with --web; 0.0.0.0 or :: for every interface).")] = "127.0.0.1",
) -> None:
    """Open a recording in the Rerun viewer shipped with rerun-sdk (an MCAP through a temporary
    .rrd: the same view). With --web, serve Rerun's web viewer until Ctrl-C and print the URL that
    opens the recording. Without a display, says so and prints the command to use elsewhere."""
    from ..viewing.commands import replay as do_replay

    raise typer.Exit(do_replay(recording, web, console, err_console, web_port=web_port, grpc_port=grpc_port, bind=bind))


@app.command()
@_guard
def runs(
    folder: Annotated[Path, typer.Argument(help="Folder of recordings.")] = Path("recordings"),
) -> None:
    """List the recordings in a folder: scenario, date, duration, status and pass/fail."""
    from ..viewing.commands import list_runs

    raise typer.Exit(list_runs(folder, console))


@app.command()
@_guard
def plot(
    recording: Annotated[Path, typer.Argument(help="A .rrd or .mcap recording.")],
    out: Annotated[Optional[Path], typer.Option("--out", help="Folder for the PNG (default: the recording's).")] = None,
    html: Annotated[bool, typer.Option("--html", help="Also write RECORDING.html beside the PNG: one self-contained page with the run's summary, checks, figure, events and its recordings' replay commands.")] = False,
) -> None:
    """Draw a recording's angles, cart position, force, pushes, surfaces and disturbances as a PNG
    (with --html, also a self-contained HTML page of the run)."""
    from ..viewing.commands import plot as do_plot

    raise typer.Exit(do_plot(recording, out, console, page=html))


@app.command()
@_guard
def report(
    out: Annotated[Path, typer.Option("--out", help="Folder for the figures.")] = Path("docs/figures"),
    recordings: Annotated[Path, typer.Option("--recordings", help="Folder for the runs' recordings.")] = Path("recordings"),
    scenarios: Annotated[Path, typer.Option("--scenarios", help="Folder holding the paper's scenarios.")] = Path("scenarios"),
    record: Annotated[str, typer.Option("--record", help="Format the figures are drawn from: rrd or mcap.")] = "rrd",
) -> None:
    """Run the paper's scenarios with recording, draw Figs 3-6 from the recordings and write
    OUT/report.html: one self-contained page with each run's summary, checks, events, the
    figures and the commands that replay the recordings."""
    from ..recorders import parse_kinds
    from ..viewing.commands import report as do_report

    kinds = parse_kinds(record)
    if len(kinds) != 1:
        raise ScenarioError("--record", None, f"expected rrd or mcap, got {record!r}")
    raise typer.Exit(do_report(scenarios, recordings, out, kinds[0], console))


@app.command(context_settings={"allow_extra_args": True, "ignore_unknown_options": True})
def bench(ctx: typer.Context) -> None:
    """Closed-loop cost per step against bare MuJoCo stepping, per integrator and engine
    (options: --repeats N, --seconds S, --no-scaling)."""
    from .bench import main as bench_main

    raise typer.Exit(bench_main(list(ctx.args)))


_register_studies(app)  # sweep and tune (hsmc_mj/cli/studies.py)


class _PipeSafe:
    """A text stream whose reader may go away or whose file may fail: on the first
    BrokenPipeError (``hsmc-mj run ... | head -1``) or other write error (stdout on a full
    disk, /dev/full: ENOSPC) the file descriptor is pointed at /dev/null and output is dropped
    from then on, so the command still finishes its work (recordings, --json) instead of dying
    with a traceback. A write error other than a closed pipe is kept in :attr:`error`: the
    command then ends with exit 2 saying so (:func:`main`), as for any failed write."""

    def __init__(self, stream, name: str):
        self._stream = stream
        self._broken = False
        self.name = name
        self.error: OSError | None = None

    def write(self, text: str) -> int:
        if not self._broken:
            try:
                return self._stream.write(text)
            except OSError as exc:
                self._silence(exc)
        return len(text)

    def flush(self) -> None:
        if not self._broken:
            try:
                self._stream.flush()
            except OSError as exc:
                self._silence(exc)

    def _silence(self, exc: OSError) -> None:
        self._broken = True
        if not isinstance(exc, BrokenPipeError):
            self.error = exc
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, self._stream.fileno())
            os.close(devnull)
        except (OSError, ValueError, AttributeError):
            pass

    def __getattr__(self, name):
        return getattr(self._stream, name)


def _safe_streams() -> None:
    """stdout/stderr that survive any encoding (PYTHONIOENCODING=ascii: unencodable characters
    become '?'), a closed pipe and a failing file."""
    for name in ("stdout", "stderr"):
        stream = getattr(sys, name)
        if stream is None or isinstance(stream, _PipeSafe):
            continue
        try:
            stream.reconfigure(errors="replace")
        except (AttributeError, ValueError, OSError):
            pass
        setattr(sys, name, _PipeSafe(stream, name))


def _working_folder_exists() -> None:
    """Exit 2 at once if the working folder was deleted (every relative path, the default
    recordings/ and study-results/ folders included, would fail later as an internal error)."""
    try:
        os.getcwd()
    except OSError as exc:
        err_console.print(f"error: the working folder cannot be used ({exc.strerror or exc}: it was deleted or "
                          "moved while the shell was in it); cd to an existing folder and run the command again",
                          highlight=False, soft_wrap=True, markup=False)
        sys.exit(2)


def _exit_code(code) -> int:
    """The command's exit code, made 2 if its standard output could not be written (a failed
    write, as for --json): a verdict that nobody could read is not a success. Stops (130...)
    keep their code."""
    code = 0 if code is None else (code if isinstance(code, int) else 1)
    failed = getattr(sys.stdout, "error", None)
    if failed is None:
        return code
    try:
        sys.stdout.flush()
    except OSError:
        pass
    err_console.print(f"error: cannot write the command's output to standard output ({failed.strerror or failed}); "
                      "what it writes to files was still written", highlight=False, soft_wrap=True, markup=False)
    return code if code >= 128 else 2


def _signal_name(number: int) -> str:
    import signal as _sig

    try:
        return _sig.Signals(number).name
    except ValueError:
        return f"signal {number}"


def main() -> None:
    from ..plant.mujoco_log import install

    from ..loop import stops

    _safe_streams()
    stops.raise_on_stop()  # SIGTERM and SIGHUP stop every command as Ctrl-C does (exit 143, 129)
    _working_folder_exists()
    install()
    try:
        app()
    except KeyboardInterrupt:
        err_console.print("interrupted")
        sys.exit(_exit_code(stops.command_exit_code()))
    except SystemExit as exc:
        code = exc.code
        if code == 130 and stops.stopped():  # typer turns a KeyboardInterrupt that left a command into 130
            code = stops.command_exit_code()  # the stop signal's own code (143 for SIGTERM, 129 for SIGHUP)
            err_console.print(f"interrupted ({_signal_name(code - 128)})", highlight=False)
        sys.exit(_exit_code(code))
    sys.exit(_exit_code(0))


if __name__ == "__main__":
    main()
