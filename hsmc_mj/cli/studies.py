"""The study commands of ``hsmc-mj``: sweep (sweeps, Monte Carlo, ROA maps) and tune.

Exit codes as for the other commands: 0 done; 2 invalid input (the study, a key, an option),
before anything runs, or a results folder that another study is using (``OUT/study.lock``),
that another study (or an edited model) wrote, or that cannot be written (a full disk: the
finished runs are kept); 130, 143, 129 stopped by SIGINT (Ctrl-C), SIGTERM, SIGHUP (the finished runs are kept;
``--resume`` goes on; no worker process outlives the command, even one killed by SIGKILL).
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Annotated, Optional

import typer
from rich.markup import escape

from .guard import _guard, console, err_console, say_interrupted
from .options import path_option
from ..loop import stops
from ..errors import ScenarioError

__all__ = ["register"]

JobsOption = Annotated[Optional[int], typer.Option("--jobs", "-j", min=1, help="Worker processes (default: all cores; 1 is one worker, so a crashing run is a row, not the end of the study). With --executor ray and no --address: the local Ray instance's CPUs.")]
ExecutorOption = Annotated[str, typer.Option("--executor", help="local (processes on this machine) or ray (hsmc-mj's ray extra).")]
OutOption = Annotated[Optional[Path], path_option("--out", help="Results folder (default: study-results/NAME).")]
AddressOption = Annotated[Optional[str], typer.Option("--address", help="Ray cluster: auto | HOST:PORT | ray://HOST:PORT (default: start a local Ray instance).")]


ResumeOption = Annotated[bool, typer.Option("--resume", help="Continue the study in --out: skip the runs already there.")]
OverwriteOption = Annotated[bool, typer.Option("--overwrite", help="Discard the results already in --out.")]


StudySetOption = Annotated[
    Optional[list[str]],
    typer.Option("--set", "-s", help="Add to the study's set: (every run's scenario): key.path=value, value read as "
                 "YAML; the command line's value wins. Repeatable. Part of the study's identity (--resume needs the same)."),
]


def with_sets(study, overrides: list[str] | None):
    """``study`` with each ``--set key=value`` added to its ``set:`` (the command line's
    value over the file's), as if the file said it: every run's scenario gets it, and the
    study's identity (what --resume compares) includes it."""
    if not overrides:
        return study
    from ..scenario.compose import parse_override

    sets = dict(study.set)
    for assignment in overrides:
        key, value = parse_override(assignment)
        sets.pop(key, None)  # in the order given, after the file's
        sets[key] = value
    return study.model_copy(update={"set": sets})



def on_executor(executor: str, jobs, address, work):
    """``work(ex)`` on a new executor, closed after: (the executor, what ``work`` returned).
    A stop that comes once ``work`` has returned (its results on disk), as the pool closes,
    is only noted (:func:`hsmc_mj.loop.stops.stopped`: the command says so) and the pool is
    closed all the same: such a stop can come just before the close's held block, and a pool
    left open raced its manager thread at exit (EBADF). A stop before is raised."""
    from ..studies.executors import make_executor

    done = []
    try:
        with make_executor(executor, jobs, address) as ex:
            done.append(work(ex))
    except KeyboardInterrupt:
        if not done:
            raise
        ex.close()
    return ex, done[0]


def _default_out(name: str) -> Path:
    return Path("study-results") / name


def _print_outcome(study, source: str, outcome, wall: float, workers: int, out: Path, figure: Path | None) -> None:
    """A finished (or stopped) sweep's summary tables, its pace, a plug-in's cost, its page and
    map (copied to ``figure`` if given)."""
    from ..studies.costs import plugin_cost_lines
    from ..studies.summary import counted, summary_table

    for table in summary_table(outcome.summary, f"{study.name}: {counted(outcome.summary, outcome.planned)}", console.width):
        console.print(table)
    inferred = sum(r.get("status") == "inferred" for r in outcome.rows)  # roa.refine: starts not simulated
    also = f" (and {inferred} starts of the map taken from their cells, roa.refine)" if inferred else ""
    # a resumed study that had every run on disk ran none: no pace to give
    pace = f" ({wall * workers / outcome.ran * 1000:.0f} ms per run per worker)" if outcome.ran else ""
    runs = "run" if outcome.ran == 1 else "runs"
    console.print(f"ran {outcome.ran} {runs}{also} in {wall:.1f} s{pace}; results in {out}", highlight=False)
    _print_dead_workers(outcome.rows)
    # a plug-in's engine and cost per run, from a build of its controller here: not after a
    # stop, which ends the command now (a plug-in's own build may take its time, or hang)
    for line in [] if outcome.interrupted else plugin_cost_lines(study, source, outcome.rows):
        console.print(escape(line), highlight=False, soft_wrap=True)
    if outcome.page is not None:
        holds = "summary, success rule, map, files" if outcome.figure is not None else "summary, success rule, files"
        console.print(f"page: {outcome.page} (a browser opens it: {holds})", highlight=False)
    if outcome.figure is not None:
        console.print(f"region-of-attraction map: {outcome.figure} (panels: {', '.join(outcome.panels)}); "
                      f"in Rerun: {outcome.rrd} (hsmc-mj replay)", highlight=False)
        if figure is not None:
            _copy_figure(outcome.figure, figure, out)


def _check_figure(figure: Path, study_file: Path, out: Path, kind: str) -> None:
    """Refuse, before anything runs, a --figure that cannot take the map: a folder, a path
    under a file, a folder that cannot be written, the study file itself or one of the files
    the study writes in --out (exit 2 naming --figure and what is wrong)."""
    from ..base.fileio import check_distinct_outputs, check_output_file
    from ..studies.outputs import own_files

    if figure == Path("."):  # (--figure '' is refused as the command line is parsed: options.path_parser)
        raise ScenarioError("--figure", None, "'.' is the current folder; expected the name of the file to "
                            "copy the map to, e.g. docs/figures/roa.png")
    for above in figure.parents:  # the nearest folder above it that exists must be a folder
        if above.exists() or above.is_symlink():
            if not above.is_dir():
                raise ScenarioError("--figure", None, f"cannot write {figure}: {above} is a file, not a folder; "
                                    "expected the name of a file in a folder")
            break
    # copying the map onto one of the study's own files would replace it (or copy it onto itself)
    inputs = {"the study file": study_file, **{f"the study's own {name} (in --out)": out / name for name in own_files(kind)}}
    check_distinct_outputs({"--figure": figure}, inputs)
    check_output_file(figure, "--figure")


def _copy_figure(source: Path, figure: Path, out: Path) -> None:
    """Copy the study's map to --figure whole or not at all (a temporary file renamed over it:
    never a partial PNG under its name); a failed write is exit 2 that keeps the results."""
    from ..base.fileio import write_atomic

    def copy(fh) -> None:
        with open(source, "rb") as src:
            shutil.copyfileobj(src, fh)

    try:
        write_atomic(figure, copy, binary=True)
    except OSError as exc:
        raise ScenarioError("--figure", None, f"cannot write {figure} ({exc.strerror or exc}): the map was not copied; "
                            f"the study's results and its map {source} are kept in {out}") from None
    console.print(f"copied to {figure}", highlight=False)


def _print_dead_workers(rows) -> None:
    """Say on stderr which runs lost their worker process (a plug-in's crash, os._exit, the
    out-of-memory killer): rows with status error that the summary counts under invalid."""
    from ..studies.executors import death_cause

    dead: dict[str, list[int]] = {}
    for r in rows:
        cause = death_cause(r.get("error")) if r.get("status") == "error" else None
        if cause is not None:
            dead.setdefault(cause, []).append(int(r["index"]))
    if not dead:
        return
    count = sum(map(len, dead.values()))
    how = "; ".join(f"run{'s' * (len(ix) > 1)} {_indices(sorted(ix))}: {why}" for why, ix in dead.items())
    err_console.print(f"warning: {count} run{'s' * (count > 1)} of the study lost {'their' if count > 1 else 'its'} worker "
                      f"process ({how}); each is a row with status error (counted under invalid), and the other runs "
                      "went on in fresh workers", highlight=False, soft_wrap=True, markup=False)


def _indices(ix: list[int], shown: int = 8) -> str:
    return ", ".join(map(str, ix[:shown])) + (f" and {len(ix) - shown} more" if len(ix) > shown else "")


def sweep(
    study_file: Annotated[Path, typer.Argument(help="Study YAML file (see studies/).")],
    jobs: JobsOption = None,
    executor: ExecutorOption = "local",
    address: AddressOption = None,
    out: OutOption = None,
    resume: ResumeOption = False,
    overwrite: OverwriteOption = False,
    fmt: Annotated[str, typer.Option("--format", help="auto (Parquet if pyarrow is installed, else CSV) | parquet | csv.")] = "auto",
    figure: Annotated[Optional[Path], path_option("--figure", "file", help="ROA studies: also copy the map here (e.g. docs/figures/roa_paper.png).")] = None,
    no_progress: Annotated[bool, typer.Option("--no-progress", help="No live progress bar.")] = False,
    part_rows: Annotated[int, typer.Option("--part-rows", min=1, help="Rows per results part file (also written every 10 s): a killed study loses at most the runs of one part.")] = 256,
    overrides: StudySetOption = None,
) -> None:
    """Run a study: every point of its axes, one row per run in --out/runs, then a summary
    (success rate with a 95% Wilson interval, percentiles, CVaR of the worst 10%), for
    type: roa the region-of-attraction map --out/roa.png (and --out/roa.rrd for Rerun), and
    --out/study.html, one self-contained page of it all for a browser."""
    import time

    from ..studies.class_benchmark import is_class_study
    from ..studies.engine import run_study
    from ..studies.schema import load_study

    if is_class_study(study_file):
        return _class_sweep(study_file, jobs, executor, address, out, figure, no_progress, overrides)
    study, path = load_study(study_file)
    study = with_sets(study, overrides)
    if study.type == "tune":
        raise ScenarioError(str(path), "type", "a tune study runs with `hsmc-mj tune`")
    if resume and overwrite:
        raise ScenarioError("--resume", None, "--resume and --overwrite exclude each other")
    out = out or _default_out(study.name)
    if figure is not None:
        if study.type != "roa":
            raise ScenarioError("--figure", None, "only a region-of-attraction study (type: roa) or the class table "
                                f"(type: class) draws a map to copy; {path} is a study of type: {study.type}")
        _check_figure(figure, path, out, "roa")
    # validate the whole study before starting workers or a Ray instance
    from ..studies.engine import prepare

    prepared = prepare(study, str(path))
    plan = prepared.plan
    jobs = _planned_jobs(executor, jobs, address, len(plan), prepared.run_bytes)
    start = time.perf_counter()

    def work(ex):
        refined = study.roa is not None and study.roa.refine not in (None, 1)  # simulates only the starts it needs
        planned = f"{len(plan)} starts, simulated where roa.refine needs them," if refined else f"{len(plan)} runs"
        console.print(f"{study.name}: {planned} on {ex.workers} worker(s) ({ex.name}) -> {out}", highlight=False)
        return run_study(study, str(path), out, ex, resume=resume, overwrite=overwrite, fmt=fmt,
                         console=err_console, progress=not no_progress, part_rows=part_rows)

    ex, outcome = on_executor(executor, jobs, address, work)
    wall = time.perf_counter() - start
    _print_outcome(study, str(path), outcome, wall, ex.workers, out, figure)
    if outcome.interrupted:
        say_interrupted(f"{outcome.summary['runs']} of {outcome.planned} runs kept; continue with --resume")
        raise typer.Exit(stops.command_exit_code())
    if stops.stopped():  # the study had ended: its results are complete and the exit code its own
        say_interrupted(AFTER_THE_STUDY)


def class_table(header: list[str], cells: list[list[str]], width: int) -> list:
    """The class table for the terminal: a table where it fits ``width``, else each row stacked
    (its member and controller, then each column's header and value on wrapped lines), so that
    no name or number is cut ('ball_be…', 'stabili…' at 80 columns)."""
    from rich.table import Table
    from rich.text import Text

    from ..base.console import fits

    table = Table(show_edge=False, header_style="bold")
    for h in header:
        table.add_column(escape(h), no_wrap=True)  # "[s]" is text, not markup
    for row in cells:
        table.add_row(*(escape(c) for c in row))
    if fits(console, table, width=width):
        return [table]
    out = []
    for member, controller, *values in cells:
        grid = Table.grid(padding=(0, 2), pad_edge=True)
        grid.add_column(no_wrap=True)
        grid.add_column(overflow="fold")
        for h, v in zip(header[2:], values):
            if v != "—":
                grid.add_row(escape(h), escape(v.replace("**", "")))
        out += [Text(f"{member} / {controller}", style="bold"), grid]
    return out


def _class_sweep(study_file: Path, jobs, executor: str, address, out, figure, no_progress: bool,
                 overrides: list[str] | None = None) -> None:
    """``type: class``: the class table (:mod:`hsmc_mj.studies.class_benchmark`)."""
    import shlex
    import time

    from rich.progress import Progress

    from ..studies.class_benchmark import STABILIZED, load_class_study, run_class_study, runs_in, table_cells, write_outputs
    from ..studies.executors import make_executor

    study = with_sets(load_class_study(study_file), overrides)
    # the command that writes the same files: its --set, and --out where it was given (the default folder otherwise)
    command = "hsmc-mj sweep " + shlex.quote(str(study_file)) + "".join(
        f" --set {shlex.quote(a)}" for a in overrides or []) + "".join(
        f" {flag} {shlex.quote(str(value))}" for flag, value in (("--out", out), ("--figure", figure)) if value)
    out = out or _default_out(study.name)
    if figure is not None:
        _check_figure(figure, study_file, out, "class")
    start = time.perf_counter()
    with make_executor(executor, jobs, address) as ex, Progress(console=err_console, disable=no_progress, transient=True) as bar:
        console.print(f"{study.name}: up to {runs_in(study)} runs on {ex.workers} worker(s) ({ex.name}) -> {out}", highlight=False)
        job = bar.add_task("runs", total=runs_in(study))
        rows = run_class_study(study, ex, progress=lambda: bar.advance(job), source=str(study_file))
    paths = write_outputs(rows, study, out, command)
    for part in class_table(*table_cells(rows, study), console.width):
        console.print(part)
    console.print(f"Regenerate: {command}. {STABILIZED}", highlight=False, markup=False)
    console.print(f"{time.perf_counter() - start:.1f} s; table {paths['table']}, every run {paths['rows']}, "
                  f"figure {paths['figure']}", highlight=False, soft_wrap=True)  # paths whole, to copy
    if figure is not None:
        _copy_figure(paths["figure"], figure, out)


def tune(
    study_file: Annotated[Path, typer.Argument(help="Tune study YAML file (type: tune, see studies/tune_paper.yaml).")],
    jobs: JobsOption = None,
    executor: ExecutorOption = "local",
    address: AddressOption = None,
    out: OutOption = None,
    maxiter: Annotated[Optional[int], typer.Option("--maxiter", min=1, help="Override the optimizer's iterations.")] = None,
    fmt: Annotated[str, typer.Option("--format", help="auto | parquet | csv, for the evaluations.")] = "auto",
    resume: ResumeOption = False,
    overwrite: OverwriteOption = False,
    overrides: StudySetOption = None,
) -> None:
    """Search the controller's gains: minimize ISE plus a force penalty, subject to no
    divergence and a force bound, with scipy.optimize; candidates run on the same executors."""
    from ..studies.schema import load_study
    from ..studies.tune import cost_said, run_tune

    study, path = load_study(study_file)
    study = with_sets(study, overrides)
    if study.type != "tune":
        raise ScenarioError(str(path), "type", "`hsmc-mj tune` needs a study of type: tune")
    if resume and overwrite:
        raise ScenarioError("--resume", None, "--resume and --overwrite exclude each other")
    out = out or _default_out(study.name)
    from ..studies.tune import TunePlan

    plan = TunePlan(study, str(path))
    plan.validate()
    jobs = _planned_jobs(executor, jobs, address, None, 0)
    _, result = on_executor(executor, jobs, address, lambda ex: run_tune(
        plan, ex, out, fmt=fmt, maxiter=maxiter, console=console, resume=resume, overwrite=overwrite))
    console.print(cost_said(plan), highlight=False)
    console.print(f"best cost {result.cost:.6g} after {result.evaluations} candidates ({'feasible' if result.feasible else 'INFEASIBLE'})", highlight=False)
    for key, value in result.best.items():
        console.print(f"  --set {key}={value:.6g}", highlight=False)
    if result.reused:
        console.print(f"{result.reused} runs taken from the evaluations already in {out}", highlight=False)
    console.print(f"results in {out} (tune.json, evaluations/)", highlight=False)
    if result.interrupted:
        say_interrupted("the finished runs are kept; continue with --resume")
        raise typer.Exit(stops.command_exit_code())
    if stops.stopped():  # the search had ended: its answer is complete and the exit code its own
        say_interrupted(AFTER_THE_SEARCH)


#: the closing line's detail of a sweep whose stop signal came once its study had ended
AFTER_THE_STUDY = "it came after the study had ended; its results are complete and the exit code is the study's own"
#: the closing line's detail of a tune whose stop signal came once its search had ended
AFTER_THE_SEARCH = ("it came after the search had ended; its evaluations and tune.json are complete and the exit "
                    "code is the search's own")


def _planned_jobs(executor: str, jobs: int | None, address: str | None, runs: int | None, run_bytes: int) -> int | None:
    """--jobs capped by cores, runs and memory before any worker starts (a note when capped);
    a Ray cluster (--address) plans its own workers."""
    from ..studies.resources import plan_jobs

    if executor == "ray" and address not in (None, "local"):
        return jobs
    return plan_jobs(jobs, runs, run_bytes, lambda text: err_console.print(text, highlight=False, soft_wrap=True))


def register(app: typer.Typer) -> None:
    """Add the study commands to the ``hsmc-mj`` app."""
    app.command()(_guard(sweep))
    app.command()(_guard(tune))
