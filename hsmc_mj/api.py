"""The Python API: ``hsmc-mj run`` as a function, and results as pandas DataFrames.

    import hsmc_mj

    report = hsmc_mj.run("scenarios/paper_fig3.yaml", ["timing.duration=3"])
    report.status, report.passed, report.metrics["settle_time.x1"]
    report.trajectory                     # DataFrame: t, x1..x2n, u[, u_cmd][, y1..y2n], then the signals
    hsmc_mj.load("recordings/paper_fig3-....rrd").to_pandas()   # a recording, the same columns
    hsmc_mj.load_study("study-results/roa_paper")              # a study's rows, one per run

:func:`run` is the command's run: the same scenario defaults, engine choice, metrics and
expectations; what the command refuses with exit 2 it raises as
:class:`hsmc_mj.ScenarioError` (the same one-paragraph message), and an argument of the wrong
type as a TypeError naming it. Recording is off unless ``record=`` asks for it (the command's
default is ``rrd,mcap``).
"""

from __future__ import annotations

import numbers
import os
import tempfile
from collections.abc import Iterable, Mapping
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


def run(scenario: str | os.PathLike | Mapping[str, Any], overrides: str | list[str] | None = None, *,
        record: str | list[str] | tuple[str, ...] | None = "none", out: str | os.PathLike | None = None,
        log_every: int | None = None) -> Report:
    """Run a scenario as ``hsmc-mj run`` does and return its :class:`Report`.

    ``scenario``: a scenario file (a str or ``os.PathLike``), or a mapping of scenario keys,
    named ``<scenario mapping>`` (:data:`MAPPING_SOURCE`) in messages, in the report's
    ``source`` and in its recordings; its relative paths (``extends:``, ``plant.model``, a
    plug-in's ``controller.target`` file) resolve from the current working folder, and numpy
    scalars and arrays in it are taken as the plain numbers and lists they hold.
    ``overrides``: ``--set`` assignments, a list of ``key.path=value`` strings
    (``["timing.duration=3", "seed=7"]``); one string is one assignment
    (``"timing.duration=3"``); None: none.
    ``record``: ``"none"`` (the default here) or None, ``"rrd"``, ``"mcap"`` or ``"rrd,mcap"``,
    or a list of formats (``["rrd", "mcap"]``; an empty one records nothing), written to
    ``out`` (default ``recordings/``) every ``log_every`` control steps (a whole number >= 1;
    None, the default: the scenario's ``recording.log_every``).

    Raises :class:`hsmc_mj.ScenarioError` for everything the command exits 2 for (an invalid
    scenario, override or option value, a failed write), with the command's message, and a
    TypeError naming the argument for an argument of the wrong type (``overrides=[5]``,
    ``log_every=2.5``)."""
    from .recorders import make_recorder
    from .scenario.runner import run_setup

    where = "hsmc_mj.run"
    overrides = overrides_arg(overrides, where)
    kinds = record_arg(record, where)
    log_every = log_every_arg(log_every, where)
    out = Path("recordings") if out is None else path_arg(out, "out", where)
    setup, resolved = prepare_any(scenario, overrides, where=where)
    if log_every is None:
        log_every = setup.scenario.recording.log_every
    recorder = make_recorder(setup, resolved, out, kinds, log_every)
    try:
        raw = run_setup(setup, resolved)
    except BaseException:
        if recorder is not None:
            recorder.discard()
        raise
    return Report(raw, recorder.paths if recorder is not None else [])


# -- the arguments of run and make_env, checked where they come in -----------------------------

def shown_value(value: Any) -> str:
    """A value as an argument error shows it: its type and a short repr (``int 3``, ``str 'a'``)."""
    import reprlib

    return f"{type(value).__name__} {reprlib.repr(value)}"


def overrides_arg(overrides: Any, where: str) -> list[str]:
    """``overrides`` as the list of ``key.path=value`` strings it is: None is none, one str is
    one assignment, any other iterable of strings a list of them (a TypeError naming the
    argument, or the item, otherwise)."""
    if overrides is None:
        return []
    if isinstance(overrides, str):
        return [overrides]
    if isinstance(overrides, (bytes, bytearray, Mapping)) or not isinstance(overrides, Iterable):
        hint = (" (a mapping of keys is a scenario: run({'extends': 'a.yaml', 'timing': {'duration': 3}}))"
                if isinstance(overrides, Mapping) else "")
        raise TypeError(f"{where}: overrides: expected a list of 'key.path=value' strings (or one such "
                        f"string), got {shown_value(overrides)}{hint}")
    items = list(overrides)
    for i, item in enumerate(items):
        if not isinstance(item, str):
            raise TypeError(f"{where}: overrides[{i}]: expected a 'key.path=value' string, got {shown_value(item)}")
    return items


def record_arg(record: Any, where: str) -> tuple[str, ...]:
    """The formats ``record`` asks for: none for None or ``"none"``; ``"rrd"``, ``"mcap"``,
    ``"rrd,mcap"``; or a list or tuple of formats (empty: none). An unknown format is a
    ScenarioError naming ``record``, another type a TypeError."""
    from .recorders import parse_kinds

    if record is None:
        return ()
    if isinstance(record, (list, tuple)):
        for i, kind in enumerate(record):
            if not isinstance(kind, str):
                raise TypeError(f"{where}: record[{i}]: expected a recording format ('rrd' or 'mcap'), "
                                f"got {shown_value(kind)}")
        if not record:
            return ()
        spec = ",".join(record)
    elif isinstance(record, str):
        spec = record
    else:
        raise TypeError(f"{where}: record: expected 'rrd', 'mcap', 'rrd,mcap' or 'none', a list of "
                        f"formats, or None (no recording); got {shown_value(record)}")
    try:
        return parse_kinds(spec)
    except ScenarioError:
        raise ScenarioError(where, "record", f"expected rrd,mcap, rrd, mcap or none (or a list of rrd and "
                            f"mcap, or None); got {record!r}") from None


def log_every_arg(log_every: Any, where: str) -> int | None:
    """``log_every`` as an int >= 1, or None (the scenario's ``recording.log_every``): a
    non-integer (a float, a str, a bool) is a TypeError, a number < 1 a ScenarioError."""
    if log_every is None:
        return None
    if isinstance(log_every, bool) or not isinstance(log_every, numbers.Integral):
        raise TypeError(f"{where}: log_every: expected a whole number >= 1 (an int), or None for the "
                        f"scenario's recording.log_every; got {shown_value(log_every)}")
    if log_every < 1:
        raise ScenarioError(where, "log_every", f"expected a whole number >= 1, got {int(log_every)}")
    return int(log_every)


def path_arg(value: Any, name: str, where: str) -> Path:
    """``value`` (a str or ``os.PathLike``) as a Path; a TypeError naming ``name`` otherwise."""
    if not isinstance(value, (str, os.PathLike)):
        raise TypeError(f"{where}: {name}: expected a path (a str or os.PathLike), got {shown_value(value)}")
    return Path(value)


def prepare_any(scenario: Any, overrides: list[str], base: Path | None = None, where: str = "hsmc_mj.run"):
    """``(setup, resolved)`` of a scenario file, as ``hsmc-mj run`` prepares it
    (:func:`hsmc_mj.scenario.runner.prepare`), or of a scenario mapping, its relative paths
    from ``base`` (default: the working folder); a TypeError naming ``scenario`` for anything
    else."""
    from .scenario.runner import prepare

    if isinstance(scenario, Mapping):
        return _prepare_mapping(scenario, overrides, Path.cwd() if base is None else Path(base))
    if isinstance(scenario, (str, os.PathLike)):
        return prepare(scenario, overrides)
    raise TypeError(f"{where}: scenario: expected a scenario file's path (a str or os.PathLike) or a mapping "
                    f"of scenario keys, got {shown_value(scenario)}")


def _prepare_mapping(mapping: Mapping[str, Any], overrides: list[str], base: Path):
    """A scenario mapping prepared as a file would be, but named :data:`MAPPING_SOURCE` (its
    errors, its report's ``source``, its recordings' meta) and built with ``base`` as its
    scenario folder: ``plant.model`` and a plug-in's ``.py`` resolve from there."""
    from .scenario.build import build
    from .scenario.compose import attribute_to_override
    from .scenario.schema import load_scenario

    with _mapping_file(mapping, base) as path:
        try:
            scenario, _, _ = load_scenario(path, overrides)
        except ScenarioError as exc:  # name the mapping, not the temporary file it was written to
            raise _renamed(exc, path) from None
    try:
        setup = build(scenario, MAPPING_SOURCE, base)
    except ScenarioError as exc:  # a --set that builds no run names --set, not the mapping
        raise attribute_to_override(exc, overrides) from None
    return setup, scenario.model_dump(mode="json", exclude={"extends"})


def _renamed(exc: ScenarioError, path: Path) -> ScenarioError:
    """``exc`` with the temporary file ``path`` (and its folder) named as the mapping."""
    def fix(text):
        return text.replace(str(path), MAPPING_SOURCE).replace(str(path.parent), MAPPING_SOURCE) if text else text

    return type(exc)(fix(exc.source), fix(exc.key), fix(exc.detail))


def _plain(value: Any, key: str) -> Any:
    """A mapping's value as plain YAML data: numpy scalars and arrays as the numbers and lists
    they hold, tuples as lists, paths as str; a ScenarioError naming ``key`` for a value YAML
    cannot hold."""
    import numpy as np

    if isinstance(value, Mapping):
        return {k: _plain(v, f"{key}.{k}" if key else str(k)) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        value = value.tolist()
    elif isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, (list, tuple)):
        return [_plain(v, f"{key}[{i}]") for i, v in enumerate(value)]
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    raise ScenarioError(MAPPING_SOURCE, key or None, f"expected plain data (a number, text, a list or a mapping), "
                        f"got {shown_value(value)}")


class _mapping_file:
    """A scenario mapping written as a YAML file in a temporary folder (removed on exit), as
    plain data (:func:`_plain`), with its relative paths made absolute from ``base``:
    ``extends``, a plug-in's ``.py`` target, and a ``plant.model`` found there (a bundled
    model's bare name is left to the models/ lookup)."""

    def __init__(self, scenario: Mapping[str, Any], base: Path):
        self.raw = _plain(scenario, "")
        self.raw.setdefault("name", "scenario")
        self.base = Path(base)

    def __enter__(self) -> Path:
        import yaml

        raw, base = self.raw, self.base
        if isinstance(raw.get("extends"), str) and "\x00" not in raw["extends"]:
            raw["extends"] = str((base / raw["extends"]).resolve())
        ctrl = raw.get("controller")
        if isinstance(ctrl, dict) and isinstance(ctrl.get("target"), str) and "\x00" not in ctrl["target"]:
            file, sep, name = ctrl["target"].rpartition(":")
            if sep and file.endswith(".py") and not Path(file).is_absolute():
                ctrl["target"] = f"{(base / file).resolve()}:{name}"
        plant = raw.get("plant")
        if isinstance(plant, dict) and isinstance(plant.get("model"), str) and "\x00" not in plant["model"]:
            model = Path(plant["model"])
            if not model.is_absolute() and (base / model).is_file():
                plant["model"] = str((base / model).resolve())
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
    per run on disk in run order: its axis values, seed, status, error, success and every
    metric, with the column types the study fixed (``study.json``).

    ``df.attrs["planned"]`` is the number of runs the study plans (a sweep's ``study.json``; a
    search's ``tune.json`` once it has finished, else None) and ``df.attrs["complete"]``
    whether every one of them is on disk. A study that is not complete (interrupted, still
    running, or a search that has not finished) warns (``UserWarning``) how many of its
    runs are there: ``--resume`` runs the rest.

    Raises :class:`hsmc_mj.ScenarioError` for a path that is no folder, a folder that holds
    no study, or a study whose results folder (``runs/``, ``evaluations/``) is missing or
    holds a damaged part."""
    import warnings

    import pandas as pd

    from .studies.results import read_meta, read_rows

    where = "hsmc_mj.load_study"
    folder = path_arg(folder, "folder", where)
    what = "the folder `hsmc-mj sweep` or `tune` wrote, its --out"
    if not folder.is_dir():
        if folder.exists():
            hint = (f"; pass the folder that holds it, {str(folder.parent)!r}"
                    if folder.name in ("study.json", "tune_study.json") else "")
            raise ScenarioError(str(folder), None, f"is a file, not a study's folder ({what}){hint}")
        raise ScenarioError(str(folder), None, f"does not exist (expected a study's folder: {what})")
    for meta_name, rows_name in (("study.json", "runs"), ("tune_study.json", "evaluations")):
        meta = read_meta(folder / meta_name)
        if meta is not None:
            break
    else:
        raise ScenarioError(str(folder), None, f"holds no study's results (no study.json or tune_study.json: {what})")
    if not isinstance(meta, dict) or not isinstance(meta.get("columns"), dict):
        raise ScenarioError(str(folder / meta_name), None, "is not a study's metadata (no columns): the folder is "
                            "damaged; run the study again with --overwrite")
    columns: dict[str, str] = meta["columns"]
    planned, finished = _planned_runs(folder, meta_name, meta)
    rows_dir = folder / rows_name
    if not rows_dir.is_dir():
        plan = f" ({meta_name} plans {planned} runs)" if planned else ""
        raise ScenarioError(str(rows_dir), None, f"the study's results folder is missing{plan}: the study's files "
                            "are incomplete or damaged; continue the study with --resume, or run it again with "
                            "--overwrite")
    rows = read_rows(rows_dir, columns)
    frame = pd.DataFrame(rows, columns=list(columns))
    # the study's column kinds (hsmc_mj.studies.results) as pandas' nullable types: an invalid
    # run's row has no metrics, which must stay missing, not become 0 or NaN-as-float
    frame = frame.astype({name: _PANDAS_TYPES[kind] for name, kind in columns.items()})
    complete = finished and planned is not None and len(frame) >= planned
    frame.attrs["planned"], frame.attrs["complete"] = planned, complete
    if not complete:
        said = (f"{len(frame)} of its {planned} planned runs are on disk" if planned is not None
                else f"the search has not finished (no tune.json): {len(frame)} runs are on disk")
        warnings.warn(f"{folder}: the study is not complete: {said} (interrupted or still running; "
                      "--resume runs the rest)", UserWarning, stacklevel=2)
    return frame


def _planned_runs(folder: Path, meta_name: str, meta: dict) -> tuple[int | None, bool]:
    """(the runs the study plans, or None if not known yet; whether it has finished planning):
    a sweep's ``study.json`` counts them; a search's ``tune.json`` (written when it ends) does."""
    import json

    if meta_name == "study.json":
        runs = meta.get("runs")
        return (runs, True) if isinstance(runs, int) and not isinstance(runs, bool) else (None, False)
    try:
        runs = json.loads((folder / "tune.json").read_text()).get("runs")
    except (OSError, ValueError, AttributeError):
        return None, False
    return (runs, True) if isinstance(runs, int) and not isinstance(runs, bool) else (None, False)


_PANDAS_TYPES = {"int": "Int64", "float": "float64", "bool": "boolean", "str": "string"}
