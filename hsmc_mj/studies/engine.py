"""Running a sweep or ROA study: validate, stream rows to disk, summarize, draw.

The output folder holds ``study.json`` (the study, its fingerprint and columns), ``runs/``
(the rows, see :mod:`.results`), ``summary.json`` / ``summary.md``, the page ``study.html`` and, for an ROA
study, ``roa.png``. ``resume`` skips the indices already on disk; it refuses a folder written by a
different study (another fingerprint: another definition, scenario or compiled model), since
mixing them would make the summary meaningless. ``study.lock`` keeps a second study out of
the folder while one runs.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rich.console import Console

from ..errors import ScenarioError
from ..loop import stops
from ..analysis.expectations import parse_expectations
from ..analysis.metrics import ise_keys, metric_names
from ..plant.paper import is_paper
from .axes import enumerated_values
from .executors import Executor
from .plan import Plan
from .progress import StudyProgress
from .identity import check_resumable, fingerprint_of, study_identity
from .lock import hold_out
from .results import ResultsWriteError, ResultWriter, clear, clear_temporary, read_meta, read_rows, scan_parts, set_aside, write_meta, write_text
from .outputs import META, ROA_PNG, ROA_RRD, SUMMARY_JSON, SUMMARY_MD
from .page import write_study_page
from .refine import refined_rows
from .roa import draw_roa, roa_grids, save_roa
from .schema import Study
from .summary import group_axes, pooled_axes, summarize, summary_markdown
from .worker import Task, row_columns

__all__ = ["StudyOutcome", "PreparedStudy", "prepare", "prepare_study", "run_study", "finish_study", "check_metric_keys"]


@dataclass
class StudyOutcome:
    out: Path
    planned: int
    rows: list[dict[str, Any]]
    summary: dict[str, Any]
    ran: int = 0
    interrupted: bool = False
    figure: Path | None = None
    rrd: Path | None = None  # the map as a Rerun recording (roa/<panel>/success, settle_time)
    panels: list[str] = field(default_factory=list)
    page: Path | None = None  # study.html
    executor: str = ""


def check_metric_keys(study: Study, names: list[str], source: str, summary_metrics: list[str],
                      roa_settle: list[str] | None) -> None:
    """The study's success checks, the metrics its summary gives (``summary_metrics``) and
    those its ROA map's colour is the slowest of (``roa_settle``, None without a map), as
    :func:`prepare` resolved them, must be metrics (``names``)."""
    try:
        if "over" in study.success:
            raise ValueError("over", "a study's success is judged run by run; its seeds are the study's own "
                             "(a seed axis or samples), and its summary gives the rate with a Wilson interval")
        checks = parse_expectations(study.success)
    except ValueError as exc:
        key, message = exc.args
        raise ScenarioError(source, f"success.{key}", message) from None
    known = set(names)
    wanted = [("success", c.key) for c in checks] + [("summary_metrics", m) for m in summary_metrics]
    wanted += [("roa.settle", m) for m in roa_settle or []]
    for where, key in wanted:
        if key not in known:
            raise ScenarioError(source, where, f"{key!r} is not a metric; metrics: {', '.join(names)}")


@dataclass
class PreparedStudy:
    """A validated study: its plan, row columns, identity (what its results depend on, see
    :mod:`.identity`) and the fingerprint of that identity."""

    plan: Plan
    columns: dict[str, str]
    identity: dict[str, Any]
    fingerprint: str
    #: the memory of one run's trajectory block (the first run's: what a worker holds per run)
    run_bytes: int = 0
    #: the plant every run steps, where no axis changes it (its units on the summary and the map)
    plant: PlantFacts | None = None
    #: the metrics its summary gives: the study's, or the plant's defaults where it names none
    summary_metrics: list[str] = field(default_factory=list)
    #: the study as study.json records it and its identity digests it: as loaded, with the
    #: summary metrics and an ROA map's settle metrics resolved (another default is another study)
    definition: dict[str, Any] = field(default_factory=dict)
    #: an ROA map's settle metrics: the study's, or the plant's defaults where it names none
    roa_settle: list[str] | None = None


@dataclass(frozen=True)
class PlantFacts:
    """What a study's summary and map say of its plant: coordinate names and kinds, the input's
    unit, and whether it is the paper's plant (whose start the ROA map marks by that name)."""

    names: tuple[str, ...]
    kinds: tuple[str, ...]
    u_unit: str
    paper: bool


#: keys that change the plant itself: a study with an axis over one has no single plant's units
_PLANT_KEYS = ("plant.model", "plant.kinds", "plant.coordinates", "plant.coordinate_map")


def plant_facts(study: Study, setup) -> PlantFacts | None:
    """The plant's facts where every run steps the same one (no axis over a _PLANT_KEYS key)."""
    from ..plant.model import input_quantity

    keys = [a.key or "" for a in study.axes] + [k for a in study.axes for v in (a.variants or {}).values() for k in v]
    if any(k.startswith(_PLANT_KEYS) or k == "plant" for k in keys):
        return None
    p = setup.nominal_plant
    return PlantFacts(tuple(p.names), tuple(p.kinds), input_quantity(setup.simulation.model)["unit"],
                      is_paper(p.names))


def default_summary_metrics(plant) -> list[str]:
    """What a study summarizes unless it says: each coordinate's settling time but a free
    rotor's, max |u| and the ISE of each kind the plant has (the paper's plant: settle_time.x1,
    .x3, .x5, max_abs_u, ise.angles, ise.cart). A fixed list of the paper's keys refused every
    plant of two coordinates ('settle_time.x5' is not a metric; found by an audit)."""
    kinds = list(plant.kinds)
    settle = [f"settle_time.x{2 * i + 1}" for i, k in enumerate(kinds) if k != "rotor"]
    return [*settle, "max_abs_u", *ise_keys(plant.names, kinds)]


def default_roa_settle(kinds) -> list[str]:
    """The metrics an ROA map's colour is the slowest of unless it says (``roa.settle``): the
    settling times of x1 and x3 (the coordinates its default axes start) but a free rotor's,
    as :func:`default_summary_metrics` leaves it out (a rotor is not held at 0: TORA's x3 made
    every start of its map 'not settled'; found by an audit). ``kinds``: the plant's
    coordinate kinds."""
    kinds = list(kinds)
    return [f"settle_time.x{2 * i + 1}" for i in (0, 1) if i < len(kinds) and kinds[i] != "rotor"]


def prepare(study: Study, source: str) -> PreparedStudy:
    """Validate everything (exit 2 before anything runs) and fix the study's identity."""
    plan = Plan(study, source)
    setup = plan.validate()
    # by the plant where the study names none; resolved here, so the Study stays as it was loaded
    metrics = list(study.summary_metrics) if study.summary_metrics is not None else default_summary_metrics(setup.nominal_plant)
    settle = None if study.roa is None else (
        list(study.roa.settle) if study.roa.settle is not None else default_roa_settle(setup.nominal_plant.kinds))
    check_metric_keys(study, metric_names(setup.nominal_plant), source, metrics, settle)
    columns = row_columns(plan.columns(), setup.nominal_plant)
    resolved = setup.scenario.model_dump(mode="json")
    resolved.pop("seed", None)  # the first run's seed is derived, not part of the study's identity
    definition = {**study.model_dump(mode="json"), "summary_metrics": metrics}
    if settle is not None:
        definition["roa"] = {**definition["roa"], "settle": settle}
    identity = study_identity(study, setup, resolved, definition=definition, code_files=plan.code_files)
    return PreparedStudy(plan, columns, identity, fingerprint_of(identity), setup.simulation.trajectory.block.nbytes,
                         plant_facts(study, setup), metrics, definition, settle)


def prepare_study(study: Study, source: str) -> tuple[Plan, dict[str, str], str]:
    """Validate everything (exit 2 before anything runs); the plan, the columns, the fingerprint."""
    p = prepare(study, source)
    return p.plan, p.columns, p.fingerprint


def run_study(study: Study, source: str, out: Path, executor: Executor, *, resume: bool = False,
              overwrite: bool = False, fmt: str = "auto", console: Console | None = None,
              progress: bool = True, part_rows: int = 256) -> StudyOutcome:
    """Run every pending run of the study, then summarize (and draw); Ctrl-C keeps what finished.

    The folder is locked for the whole study (:mod:`.lock`: a second study into it is exit 2).
    ``resume`` refuses results of another study or of another version of this one (an edited
    model included), and runs again the runs of a damaged part (said on stderr). A failed write
    (a full disk) stops the study with exit 2; the parts written before stay, and ``resume``
    completes it."""
    prepared = prepare(study, source)
    console = console or Console(stderr=True)
    with hold_out(out):
        done = _open_folder(study, source, out, prepared, resume, overwrite, console)
        bar = StudyProgress(len(prepared.plan), len(done), study.name or "study", console) if progress else None
        ran, interrupted = _run_pending(study, out, prepared, executor, done, fmt, part_rows, bar)
        outcome = finish_study(study, out, prepared, source)
    outcome.ran, outcome.interrupted, outcome.executor = ran, interrupted, executor.name
    return outcome


def _open_folder(study: Study, source: str, out: Path, prepared: PreparedStudy, resume: bool, overwrite: bool,
                 console: Console) -> set[int]:
    """Check that the study may write into ``out`` (a folder with results needs --resume of
    the same study, or --overwrite), record the study in ``study.json``; the indices done."""
    runs_dir = out / "runs"
    meta = read_meta(out / META)
    existing = bool(list(runs_dir.glob("part-*"))) if runs_dir.is_dir() else False
    if existing and not (resume or overwrite):
        raise ScenarioError("--out", None, f"{out} already holds a study's results; pass --resume to continue it or --overwrite to start again")
    if resume and existing:
        check_resumable(out, "study", meta, prepared.identity, prepared.fingerprint)
    if overwrite:
        clear(runs_dir)
        clear(out / "damaged")
    clear_temporary(runs_dir)  # what a killed writer left: never a finished part
    done = _done_on_resume(runs_dir, prepared.columns, out, console, len(prepared.plan)) if resume else set()
    write_meta(out / META, {"study": prepared.definition, "source": source,
                                    "fingerprint": prepared.fingerprint, "runs": len(prepared.plan),
                                    "columns": prepared.columns, "identity": prepared.identity})
    return done


def _run_pending(study: Study, out: Path, prepared: PreparedStudy, executor: Executor, done: set[int], fmt: str,
                 part_rows: int, bar: StudyProgress | None) -> tuple[int, bool]:
    """Run the runs not in ``done``, streaming their rows to ``out/runs``; (runs done, whether
    Ctrl-C stopped it). A failed write is exit 2 naming ``out``, with what is kept."""
    plan = prepared.plan
    task = Task(study.base, study.success, identity=prepared.fingerprint)  # variants kept under it
    if study.type == "roa" and study.roa.refine is not None:  # simulate where the outcome changes
        on_disk = read_rows(out / "runs", prepared.columns) if done else []
        rows = refined_rows(plan, task, executor, study.roa.refine, on_disk)
    else:
        rows = executor.imap(task, (plan.spec(i) for i in range(len(plan)) if i not in done))
    writer = ResultWriter(out / "runs", prepared.columns, fmt, flush_rows=part_rows)
    ran, interrupted = 0, False
    try:
        with writer:
            if bar is not None:
                bar.__enter__()
            try:
                for row in rows:
                    with stops.held():  # a stop waits for the row to be both kept and counted
                        writer.write(row)
                        ran += row["status"] != "inferred"  # a refined map's start taken from its cell: not run
                    if bar is not None:
                        bar.advance(not row["success"])
                    stops.raise_if_stopped()  # a stop whose KeyboardInterrupt a finalizer swallowed
            except KeyboardInterrupt:
                interrupted = True
            finally:
                if bar is not None:
                    bar.__exit__(None, None, None)
    except ResultsWriteError as exc:
        kept = len(done) + exc.written
        raise ScenarioError("--out", None, f"cannot write the results to {out} ({exc.reason}; is the disk full?): "
                            f"the study stopped. The {kept} finished runs on disk are kept (every part is written "
                            f"whole); free space and continue with --resume, which runs the other {len(plan) - kept}") from None
    finally:
        rows.close()  # ends the executor's runs in flight, if any
    return ran, interrupted


def _done_on_resume(runs_dir: Path, columns: dict[str, str], out: Path, console: Console, planned: int) -> set[int]:
    """The indices already on disk. A damaged part (empty, truncated, or holding runs the study
    of ``planned`` runs does not have) counts as missing: it is moved to ``out/damaged/`` and
    its runs run again, which stderr says."""
    rows, damaged = scan_parts(runs_dir, columns, planned)
    if damaged:
        try:
            moved = set_aside(damaged, out / "damaged")
        except OSError as exc:
            raise ScenarioError(str(damaged[0].path), None, f"this results part {damaged[0].reason}, and it cannot be moved "
                                f"aside ({exc.strerror or exc}); delete it to run its runs again") from None
        for bad, target in zip(damaged, moved):
            console.print(f"warning: the results part {bad.path} {bad.reason}: its runs are not on disk and will run "
                          f"again (the file is moved to {target})", highlight=False, soft_wrap=True, markup=False)
    return {r["index"] for r in rows}


def finish_study(study: Study, out: Path, prepared: PreparedStudy, source: str) -> StudyOutcome:
    """Summarize the rows on disk (and draw the ROA map), then the study's page
    (``study.html``, :mod:`.page`): also what a resumed study ends with. What it summarizes,
    the plant's units and the map's settle metrics are the ``prepared`` study's (its defaults
    resolved once, in :func:`prepare`)."""
    columns, planned, plant = prepared.columns, len(prepared.plan), prepared.plant
    rows = read_rows(out / "runs", columns)
    summary = summarize(rows, group_axes(study), prepared.summary_metrics, planned)
    summary["pooled_over"] = pooled_axes(study)
    if plant is not None:
        summary["plant"] = {"coordinates": list(plant.names), "kinds": list(plant.kinds), "u_unit": plant.u_unit}
    write_text(out / SUMMARY_JSON, json.dumps(summary, indent=2) + "\n")
    write_text(out / SUMMARY_MD, summary_markdown(summary, study.name or "study"))
    outcome = StudyOutcome(out, planned, rows, summary)
    if study.type == "roa":
        roa = study.roa
        settle = prepared.roa_settle
        axes = {a.name: a for a in study.axes}
        xs, ys = (enumerated_values(axes[n]) for n in (roa.x, roa.y))
        grids = roa_grids(rows, roa.x, roa.y, xs, ys, roa.panels, settle)
        if roa.panels:  # panels in the study's order, and every panel even before its first row
            order = enumerated_values(axes[roa.panels])
            grids = {str(p): grids.get(str(p), _empty(len(ys), len(xs))) for p in order}
        title = study.description or study.name or "region of attraction"
        coords = None if plant is None else list(zip(plant.names, plant.kinds))
        fig = draw_roa(grids, roa.x, roa.y, xs, ys, title, roa.mark, coords=coords,
                       mark_label="paper's start" if plant is None or plant.paper else "marked start", settle=settle,
                       verb="settle" if any(k.startswith("settle_time") for k in study.success) else "succeed")
        outcome.figure = out / ROA_PNG
        from .roa_rerun import log_roa_rrd

        try:
            outcome.panels = save_roa(fig, outcome.figure)
            outcome.rrd = log_roa_rrd(grids, roa.x, roa.y, xs, ys, out / ROA_RRD, title)
        except OSError as exc:
            raise ScenarioError("--out", None, f"cannot write the region-of-attraction map to {out} "
                                f"({exc.strerror or exc}; is the disk full?); the runs are kept: --resume draws it") from None
    outcome.page = write_study_page(study, source, out, summary, outcome.figure, outcome.rrd)
    return outcome


def _empty(ny: int, nx: int) -> dict:
    import numpy as np

    return {"success": np.full((ny, nx), np.nan), "settle": np.full((ny, nx), np.nan)}
