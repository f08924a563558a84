"""Running a sweep or ROA study: validate, stream rows to disk, summarize, draw.

The output folder holds ``study.json`` (the study, its fingerprint and columns), ``runs/``
(the rows, see :mod:`.results`), ``summary.json`` / ``summary.md`` and, for an ROA study,
``roa.png``. ``resume`` skips the indices already on disk; it refuses a folder written by a
different study (another fingerprint), since mixing them would make the summary meaningless.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rich.console import Console

from ..errors import ScenarioError
from ..expectations import parse_expectations
from ..metrics import metric_names
from .axes import enumerated_values
from .executors import Executor
from .plan import Plan
from .progress import StudyProgress
from .results import ResultWriter, clear, done_indices, read_meta, read_rows, write_meta
from .roa import draw_roa, roa_grids, save_roa
from .schema import Study
from .summary import summarize, summary_markdown
from .worker import Task, row_columns

__all__ = ["StudyOutcome", "prepare_study", "run_study", "finish_study", "check_metric_keys"]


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
    executor: str = ""


def check_metric_keys(study: Study, names: list[str], source: str) -> None:
    """The study's success checks, summary metrics and ROA settle metrics must be metrics."""
    try:
        checks = parse_expectations(study.success)
    except ValueError as exc:
        key, message = exc.args
        raise ScenarioError(source, f"success.{key}", message) from None
    known = set(names)
    wanted = [("success", c.key) for c in checks] + [("summary_metrics", m) for m in study.summary_metrics]
    if study.roa is not None:
        wanted += [("roa.settle", m) for m in study.roa.settle]
    for where, key in wanted:
        if key not in known:
            raise ScenarioError(source, where, f"{key!r} is not a metric; metrics: {', '.join(names)}")


def _fingerprint(study: Study, first_resolved: dict) -> str:
    text = json.dumps([study.model_dump(mode="json"), first_resolved], sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def prepare_study(study: Study, source: str) -> tuple[Plan, dict[str, str], str]:
    """Validate everything (exit 2 before anything runs); the plan, the columns, the fingerprint."""
    plan = Plan(study, source)
    setup = plan.validate()
    check_metric_keys(study, metric_names(setup.plant), source)
    columns = row_columns(plan.columns(), setup.plant)
    resolved = setup.scenario.model_dump(mode="json")
    resolved.pop("seed", None)  # the first run's seed is derived, not part of the study's identity
    return plan, columns, _fingerprint(study, resolved)


def run_study(study: Study, source: str, out: Path, executor: Executor, *, resume: bool = False,
              overwrite: bool = False, fmt: str = "auto", console: Console | None = None,
              progress: bool = True) -> StudyOutcome:
    """Run every pending run of the study, then summarize (and draw); Ctrl-C keeps what finished."""
    plan, columns, fingerprint = prepare_study(study, source)
    runs_dir = out / "runs"
    meta_path = out / "study.json"
    meta = read_meta(meta_path)
    existing = bool(list(runs_dir.glob("part-*"))) if runs_dir.is_dir() else False
    if existing and not (resume or overwrite):
        raise ScenarioError("--out", None, f"{out} already holds a study's results; pass --resume to continue it or --overwrite to start again")
    if resume and existing and (meta is None or meta.get("fingerprint") != fingerprint):
        raise ScenarioError("--resume", None, f"the results in {out} belong to another study (or another version of it); use a new --out or --overwrite")
    if overwrite:
        clear(runs_dir)
    write_meta(meta_path, {"study": study.model_dump(mode="json"), "source": source, "fingerprint": fingerprint,
                           "runs": len(plan), "columns": columns})
    done = done_indices(runs_dir, columns) if resume else set()
    pending = (plan.spec(i) for i in range(len(plan)) if i not in done)
    task = Task(study.base, study.success)
    interrupted = False
    ran = 0
    with ResultWriter(runs_dir, columns, fmt) as writer:
        bar = StudyProgress(len(plan), len(done), study.name or "study", console) if progress else None
        try:
            if bar is not None:
                bar.__enter__()
            for row in executor.imap(task, pending):
                writer.write(row)
                ran += 1
                if bar is not None:
                    bar.advance(not row["success"])
        except KeyboardInterrupt:
            interrupted = True
        finally:
            if bar is not None:
                bar.__exit__(None, None, None)
    outcome = finish_study(study, out, columns, len(plan))
    outcome.ran, outcome.interrupted, outcome.executor = ran, interrupted, executor.name
    return outcome


def finish_study(study: Study, out: Path, columns: dict[str, str], planned: int) -> StudyOutcome:
    """Summarize the rows on disk (and draw the ROA map): also what a resumed study ends with."""
    rows = read_rows(out / "runs", columns)
    group_by = [a.name for a in study.axes if a.kind == "variants"]
    summary = summarize(rows, group_by, study.summary_metrics, planned)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    (out / "summary.md").write_text(summary_markdown(summary, study.name or "study"))
    outcome = StudyOutcome(out, planned, rows, summary)
    if study.type == "roa":
        roa = study.roa
        axes = {a.name: a for a in study.axes}
        xs, ys = (enumerated_values(axes[n]) for n in (roa.x, roa.y))
        grids = roa_grids(rows, roa.x, roa.y, xs, ys, roa.panels, roa.settle)
        if roa.panels:  # panels in the study's order, and every panel even before its first row
            order = enumerated_values(axes[roa.panels])
            grids = {str(p): grids.get(str(p), _empty(len(ys), len(xs))) for p in order}
        title = study.description or study.name or "region of attraction"
        fig = draw_roa(grids, roa.x, roa.y, xs, ys, title, roa.mark)
        outcome.figure = out / "roa.png"
        outcome.panels = save_roa(fig, outcome.figure)
        from .roa_rerun import log_roa_rrd

        outcome.rrd = log_roa_rrd(grids, roa.x, roa.y, xs, ys, out / "roa.rrd", title)
    return outcome


def _empty(ny: int, nx: int) -> dict:
    import numpy as np

    return {"success": np.full((ny, nx), np.nan), "settle": np.full((ny, nx), np.nan)}
