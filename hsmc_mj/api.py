"""The Python API: ``hsmc-mj run`` as a function, and results as pandas DataFrames.

    import hsmc_mj

    report = hsmc_mj.run("scenarios/paper_fig3.yaml", ["timing.duration=3"])
    report.status, report.passed, report.metrics["settle_time.x1"]
    report.trajectory                     # DataFrame: t, x1..x2n, u[, u_cmd][, y1..y2n], then the signals
    hsmc_mj.load("recordings/paper_fig3-....rrd").to_pandas()   # a recording, the same columns
    hsmc_mj.load_study("study-results/roa_paper")              # a study's rows, one per run

:func:`run` is the command's run: the same scenario defaults, engine choice, metrics and
expectations; what the command refuses with exit 2 it raises as
:class:`hsmc_mj.ScenarioError` (the same one-paragraph message). Recording is off unless
``record=`` asks for it (the command's default is ``rrd,mcap``).
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .errors import ScenarioError

if TYPE_CHECKING:
    import pandas as pd

    from .recorders.readback import Recording
    from .scenario.runner import Report as RunnerReport

from .analysis.frames import recording_frame, signal_columns, trajectory_frame  # noqa: F401  (public here)

__all__ = ["Report", "run", "load", "load_study", "trajectory_frame", "signal_columns"]

#: the source a scenario given as a mapping is named by in messages
MAPPING_SOURCE = "<scenario mapping>"


class Report:
    """What :func:`run` returns: the run's outcome, metrics, expectations and trajectory.

    ``status`` (completed | diverged | failed | interrupted), ``reason`` (why it ended early,
    else None), ``passed`` (every expectation this run decides holds: the command's exit 0),
    ``metrics`` (the keys ``expect:`` uses), ``expectations`` (one dict per check: ``check``,
    ``actual``, ``passed``, ...), ``trajectory`` (a DataFrame, see :func:`signal_columns`),
    ``engine`` (python | compiled), ``recordings`` (the files written, with ``record=``), ``to_json()`` (what ``--json``
    writes) and ``raw`` (the runner's report: the built run, ``raw.setup``, and its result)."""

    def __init__(self, raw: "RunnerReport", recordings: list[Path]):
        self.raw = raw
        self.recordings = list(recordings)
        self._trajectory = None

    @property
    def name(self) -> str:
        return self.raw.name

    @property
    def status(self) -> str:
        return self.raw.result.status

    @property
    def reason(self) -> str | None:
        return self.raw.result.reason

    @property
    def passed(self) -> bool:
        return self.raw.passed

    @property
    def metrics(self) -> dict[str, Any]:
        return self.raw.metrics

    @property
    def expectations(self) -> list[dict[str, Any]]:
        return self.raw.expectations

    @property
    def final_state(self):
        return self.raw.result.final_state

    @property
    def engine(self) -> str:
        """The engine that ran: ``python`` or ``compiled`` (``raw.result.engine_reason``: why
        not the compiled one)."""
        return self.raw.result.engine

    @property
    def trajectory(self) -> "pd.DataFrame":
        if self._trajectory is None:
            self._trajectory = trajectory_frame(self.raw.result.last_rows(),
                                                self.raw.setup.simulation.controller.layer_names)
        return self._trajectory

    def to_json(self) -> dict[str, Any]:
        """The report ``hsmc-mj run --json`` writes (non-finite numbers as None)."""
        from .base.jsonable import clean

        return clean(self.raw.to_json())

    def __repr__(self) -> str:
        return f"<Report {self.name}: {self.status}, {'PASSED' if self.passed else 'FAILED'}>"


def run(scenario: str | os.PathLike | Mapping[str, Any], overrides: list[str] | None = None, *,
        record: str = "none", out: str | os.PathLike | None = None, log_every: int | None = None) -> Report:
    """Run a scenario as ``hsmc-mj run`` does and return its :class:`Report`.

    ``scenario``: a scenario file, or a mapping of scenario keys (``extends:``, ``plant.model``
    and a plug-in's ``controller.target`` then resolve from the working folder).
    ``overrides``: ``--set`` assignments (``["timing.duration=3", "seed=7"]``).
    ``record``: ``none`` (the default here), ``rrd``, ``mcap`` or ``rrd,mcap``, written to
    ``out`` (default ``recordings/``) every ``log_every`` control steps (default: the
    scenario's ``recording.log_every``).

    Raises :class:`hsmc_mj.ScenarioError` for everything the command exits 2 for (an invalid
    scenario, override or option, a failed write), with the command's message."""
    from .recorders import make_recorder, parse_kinds
    from .scenario.runner import prepare, run_setup

    if isinstance(scenario, Mapping):
        with _mapping_file(scenario) as path:
            setup, resolved = _prepare_mapping(path, overrides)
    else:
        setup, resolved = prepare(scenario, overrides)
    kinds = parse_kinds(record)
    if log_every is None:
        log_every = setup.scenario.recording.log_every
    recorder = make_recorder(setup, resolved, Path("recordings" if out is None else out), kinds, log_every)
    try:
        raw = run_setup(setup, resolved)
    except BaseException:
        if recorder is not None:
            recorder.discard()
        raise
    return Report(raw, recorder.paths if recorder is not None else [])


def _prepare_mapping(path: Path, overrides):
    from .scenario.runner import prepare

    try:
        return prepare(path, overrides)
    except ScenarioError as exc:  # name the mapping, not the temporary file it was written to
        if str(path) not in exc.source:
            raise
        raise ScenarioError(exc.source.replace(str(path), MAPPING_SOURCE), exc.key, exc.detail) from None


class _mapping_file:
    """A scenario mapping written as a YAML file in a temporary folder, its relative paths
    (``extends``, a plug-in's ``.py`` target) made absolute from the working folder."""

    def __init__(self, scenario: Mapping[str, Any]):
        import copy

        self.raw = copy.deepcopy(dict(scenario))
        self.raw.setdefault("name", "scenario")

    def __enter__(self) -> Path:
        import yaml

        raw = self.raw
        if isinstance(raw.get("extends"), str):
            raw["extends"] = str(Path(raw["extends"]).resolve())
        ctrl = raw.get("controller")
        if isinstance(ctrl, dict) and isinstance(ctrl.get("target"), str):
            file, sep, name = ctrl["target"].rpartition(":")
            if sep and file.endswith(".py") and not Path(file).is_absolute():
                ctrl["target"] = f"{Path(file).resolve()}:{name}"
        self._dir = tempfile.TemporaryDirectory(prefix="hsmc-mj-")
        path = Path(self._dir.name) / "scenario.yaml"
        try:
            path.write_text(yaml.safe_dump(raw, sort_keys=False))
        except yaml.YAMLError as exc:
            self._dir.cleanup()
            raise ScenarioError(MAPPING_SOURCE, None, f"cannot be written as YAML: {exc}") from None
        return path

    def __exit__(self, *exc) -> None:
        self._dir.cleanup()


def load(path: str | os.PathLike) -> "Recording":
    """A recording (.rrd or .mcap), verified, as numpy arrays (``.t``, ``.x``, ``.u``, ...,
    ``.meta``) with ``.to_pandas()`` (:func:`recording_frame`); a damaged, foreign or missing
    file raises :class:`hsmc_mj.RecordingError` naming it."""
    from .recorders.readback import load as _load

    return _load(path)


def load_study(folder: str | os.PathLike) -> "pd.DataFrame":
    """A study's results (``hsmc-mj sweep``'s ``OUT``, or ``tune``'s) as a DataFrame, one row
    per run in run order: its axis values, seed, status, error, success and every metric, with
    the column types the study fixed (``study.json``). Raises :class:`hsmc_mj.ScenarioError`
    for a folder that holds no study or a damaged results part."""
    import pandas as pd

    from .studies.results import read_meta, read_rows

    folder = Path(folder)
    for meta_name, rows_name in (("study.json", "runs"), ("tune_study.json", "evaluations")):
        meta = read_meta(folder / meta_name)
        if meta is not None:
            break
    else:
        raise ScenarioError(str(folder), None, "holds no study's results (no study.json or tune_study.json: "
                            "the folder `hsmc-mj sweep` or `tune` wrote, --out)")
    columns: dict[str, str] = meta["columns"]
    rows = read_rows(folder / rows_name, columns) if (folder / rows_name).is_dir() else []
    frame = pd.DataFrame(rows, columns=list(columns))
    # the study's column kinds (hsmc_mj.studies.results) as pandas' nullable types: an invalid
    # run's row has no metrics, which must stay missing, not become 0 or NaN-as-float
    return frame.astype({name: _PANDAS_TYPES[kind] for name, kind in columns.items()})


_PANDAS_TYPES = {"int": "Int64", "float": "float64", "bool": "boolean", "str": "string"}
