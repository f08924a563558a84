"""The class table: every member of the paper's class x its controllers, on the same footing.

A ``type: class`` study names, per member, one scenario file per controller (optionally with
overrides), e.g.::

    members:
      acrobot:
        hsmc: ../scenarios/class/acrobot_hsmc.yaml
        lqr: ../scenarios/class/acrobot_lqr.yaml

Each row (member, controller) runs

* its scenario on ``seeds`` disturbance seeds (derived as ``hsmc-mj check`` derives a claim's:
  :func:`hsmc_mj.scenario.claims.derived_seeds`), and reports the *stabilized* rate with its 95%
  Wilson interval, the settling time (the last non-rotor coordinate into its band), the largest
  applied |u| and the late chattering;
* a ``grid.num`` x ``grid.num`` grid of starts over its first two coordinates (x1(0), x3(0)),
  spanning +-``grid.scale`` times the larger of the scenario's own |x1(0)|, |x3(0)| (the other
  states as in the scenario), one derived seed each: the ROA share is the stabilized share.

A run is *stabilized* when it completes and every coordinate that is not a rotor (a free wheel
or rotor angle, :data:`hsmc_mj.plant.model.KINDS`) settles into its band. A row whose scenario
the tool refuses before running (a b_i that vanishes at the origin: outside eq. (1)) is a row
"not in the class" with the refusal's reason. The runs go through the study executors
(:mod:`hsmc_mj.studies.executors`), one :class:`~hsmc_mj.studies.worker.Task` per row.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from ..scenario.claims import derived_seeds
from ..errors import OutsideClass, ScenarioError
from ..scenario.runner import prepare
from ..base.safe_input import InputError, load_yaml, read_text
from .class_figure import short_reason as _short
from .outputs import CLASS_FILES
from .plan import RunSpec, encode_override, stream_seed
from .summary import wilson_interval
from .worker import Task

__all__ = ["ClassStudy", "is_class_study", "load_class_study", "run_class_study", "Row"]

#: the stream of the grid runs' seeds (claims use 2, a sweep's runs 0)
GRID_SEEDS = 3


class _Part(BaseModel):
    model_config = ConfigDict(extra="forbid")


class RowSpec(_Part):
    scenario: str
    set: dict[str, Any] = Field(default_factory=dict)


class GridSpec(_Part):
    num: Annotated[int, Field(ge=1, le=101)] = 7
    scale: Annotated[float, Field(gt=0)] = 2.0


class ClassStudy(_Part):
    name: str | None = None
    description: str = ""
    type: Literal["class"]
    seed: Annotated[int, Field(ge=0)] = 0
    seeds: Annotated[int, Field(ge=1, le=10_000)] = 20
    grid: GridSpec = Field(default_factory=GridSpec)
    set: dict[str, Any] = Field(default_factory=dict)  # overrides for every run (e.g. a shorter horizon)
    members: dict[str, dict[str, RowSpec | str]]

    @field_validator("members")
    @classmethod
    def _some_rows(cls, members: dict[str, dict[str, RowSpec | str]]) -> dict[str, dict[str, RowSpec | str]]:
        if not members:
            raise ValueError("give at least one member, each with one scenario per controller "
                             "(e.g. acrobot: {hsmc: ../scenarios/class/acrobot_hsmc.yaml})")
        for member, rows in members.items():
            if not rows:
                raise ValueError(f"{member}: give at least one controller's scenario (e.g. hsmc: SCENARIO.yaml)")
        return members


def is_class_study(path: Path) -> bool:
    """Whether a study file says ``type: class`` (read bounded; any problem: not this kind)."""
    try:
        raw = load_yaml(read_text(Path(path)))
    except (InputError, OSError):
        return False
    return isinstance(raw, dict) and raw.get("type") == "class"


def load_class_study(path: Path) -> ClassStudy:
    """Read and validate a class study; scenario paths become absolute (relative to the file)."""
    source = str(path)
    try:
        raw = load_yaml(read_text(Path(path)))
        study = ClassStudy.model_validate(raw)
    except InputError as exc:
        raise ScenarioError(source, None, f"the study file {exc}") from None
    except ValidationError as exc:
        err = exc.errors()[0]
        key = ".".join(str(p) for p in err["loc"])
        message = "unknown key" if err["type"] == "extra_forbidden" else err["msg"].removeprefix("Value error, ")
        raise ScenarioError(source, key or None, message) from None
    folder = Path(path).resolve().parent
    members = {}
    for member, rows in study.members.items():
        members[member] = {}
        for ctl, spec in rows.items():
            spec = RowSpec(scenario=spec) if isinstance(spec, str) else spec
            spec = spec.model_copy(update={"set": _targets_from(folder, spec.set)})
            scenario = (folder / spec.scenario).resolve()
            if not scenario.is_file():
                raise ScenarioError(source, f"members.{member}.{ctl}", f"scenario {spec.scenario!r} not found (looked for {scenario})")
            members[member][ctl] = spec.model_copy(update={"scenario": str(scenario)})
    return study.model_copy(update={"members": members, "name": study.name or Path(path).stem})


def _targets_from(folder: Path, overrides: dict[str, Any]) -> dict[str, Any]:
    """A plug-in controller's ``target: file.py:Class`` given in the study is relative to the
    study file (the rows' scenarios live elsewhere): made absolute here."""
    ctl = overrides.get("controller")
    if not isinstance(ctl, dict) or not isinstance(ctl.get("target"), str):
        return overrides
    file, sep, name = ctl["target"].rpartition(":")
    if not sep or not file.endswith(".py") or Path(file).is_absolute():
        return overrides
    return {**overrides, "controller": {**ctl, "target": f"{(folder / file).resolve()}:{name}"}}


@dataclass
class Row:
    """One (member, controller) row of the table and its grid of starts."""

    member: str
    controller: str
    scenario: str
    in_class: bool = True
    reason: str | None = None
    kinds: tuple[str, ...] = ()
    names: tuple[str, ...] = ()
    seeds: list[dict[str, Any]] = field(default_factory=list)
    grid: list[dict[str, Any]] = field(default_factory=list)
    axes: tuple[list[float], list[float]] | None = None
    start: tuple[float, float] | None = None

    def summary(self) -> dict[str, Any]:
        out: dict[str, Any] = {"member": self.member, "controller": self.controller,
                               "scenario": self.scenario, "in_class": self.in_class, "reason": self.reason}
        if not self.in_class:
            return out
        ok = [r["success"] for r in self.seeds]
        lo, hi = wilson_interval(sum(ok), len(ok))
        settle = [r["settle"] for r in self.seeds if r["success"]]
        out.update(
            stabilized=sum(ok), runs=len(ok), rate=sum(ok) / len(ok), rate_lo=lo, rate_hi=hi,
            settle_median=float(np.median(settle)) if settle else None,
            settle_max=max(settle) if settle else None,
            max_abs_u=max(r["max_abs_u"] for r in self.seeds),
            chattering_late=float(np.median([r["chattering_late"] for r in self.seeds])) if ok and all(
                r["chattering_late"] is not None for r in self.seeds) else None,
            roa_share=sum(r["success"] for r in self.grid) / len(self.grid) if self.grid else None,
        )
        return out


def _row_identity(setup, resolved: dict) -> str:
    """What a worker keeps a row's built run under (:mod:`hsmc_mj.studies.reuse`): the row's
    resolved scenario, its compiled models and the versions, so no other row or edited file
    reuses it."""
    import hashlib

    from ..base.versions import versions
    from .identity import model_digest

    text = json.dumps({"scenario": resolved, "nominal": model_digest(setup.nominal_plant.model),
                       "stepped": model_digest(setup.stepped_plant.model), "versions": versions()},
                      sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def _settle(row: dict[str, Any], kinds: tuple[str, ...]) -> float | None:
    """When the last coordinate that is not a rotor entered its band for good (None: never)."""
    times = [row.get(f"settle_time.x{2 * i + 1}") for i, k in enumerate(kinds) if k != "rotor"]
    return None if any(t is None or (isinstance(t, float) and math.isnan(t)) for t in times) else max(times)


def _specs(study: ClassStudy, row: Row, x0: list[float], base_overrides: list[str]) -> list[RunSpec]:
    """The row's runs: the derived seeds at the scenario's start, then the grid of starts."""
    specs = [RunSpec(i, s, {"part": "seed"}, base_overrides + [encode_override("seed", s)])
             for i, s in enumerate(derived_seeds(study.seed, study.seeds))]
    reach = study.grid.scale * max(abs(x0[0]), abs(x0[2]) if len(x0) > 2 else 0.0)
    xs = list(np.linspace(-reach, reach, study.grid.num)) if study.grid.num > 1 else [x0[0]]
    ys = list(np.linspace(-reach, reach, study.grid.num)) if study.grid.num > 1 else [x0[2]]
    row.axes, row.start = (xs, ys), (x0[0], x0[2])
    k = len(specs)
    for a, y in enumerate(ys):
        for b, x in enumerate(xs):
            seed = stream_seed(study.seed, GRID_SEEDS, a * len(xs) + b)
            # entry by entry, so that a worker reuses the row's built run (hsmc_mj.studies.reuse)
            specs.append(RunSpec(k, seed, {"part": "grid", "x": float(x), "y": float(y)},
                                 base_overrides + [encode_override("seed", seed), encode_override("initial_state.0", float(x)),
                                                   encode_override("initial_state.2", float(y))]))
            k += 1
    return specs


def _plan_row(study: ClassStudy, member: str, controller: str, spec: RowSpec,
              source: str = "the class study") -> tuple[Row, list[RunSpec], Task | None]:
    """A row, its runs and their task; a row outside the class is refused with its reason (no
    runs). Any other problem is the study's: exit 2 naming ``source`` (the study file) and
    the row's entry, ``members.MEMBER.CONTROLLER``."""
    overrides = [encode_override(k, v) for k, v in {**study.set, **spec.set}.items()]
    row = Row(member, controller, spec.scenario)
    try:
        setup, resolved = prepare(spec.scenario, overrides)
    except OutsideClass as exc:  # refused before running: a b_i that vanishes at the origin
        row.in_class, row.reason = False, exc.detail
        return row, [], None
    except ScenarioError as exc:  # any other problem is the study's: say which row
        raise ScenarioError(source, f"members.{member}.{controller}", f"this row is invalid: {exc}") from None
    plant = setup.nominal_plant
    row.kinds, row.names = plant.kinds, plant.names
    if plant.n < 2:
        raise ScenarioError(spec.scenario, None, "a class row needs at least two coordinates (its grid is x1, x3)")
    success: dict[str, Any] = {"status": "completed"}
    success.update({f"settle_time.x{2 * i + 1}": {"ge": 0} for i, k in enumerate(plant.kinds) if k != "rotor"})
    x0 = [float(v) for v in setup.simulation.x0]
    return row, _specs(study, row, x0, overrides), Task(spec.scenario, success, identity=_row_identity(setup, resolved))


def run_class_study(study: ClassStudy, executor, progress=None, source: str = "the class study") -> list[Row]:
    """Every row's runs on ``executor`` (rows one after another, each row's runs in parallel).
    Every row is built first, so that a mistake in any row (``source``: the study file) is exit
    2 before a run (built as it went, a misspelt key in the last row ran all the rows before it)."""
    planned = [(member, controller, spec, *_plan_row(study, member, controller, spec, source))
               for member, controllers in study.members.items() for controller, spec in controllers.items()]
    rows = []
    for member, controller, spec, row, specs, task in planned:
        if task is not None:
            for result in executor.imap(task, specs):
                if result.get("status") in ("invalid", "error"):
                    raise ScenarioError(spec.scenario, None, f"a run of row {member}/{controller} could not run: {result.get('error')}")
                record = {"success": bool(result["success"]), "settle": _settle(result, row.kinds),
                          "max_abs_u": result.get("max_abs_u"), "chattering_late": result.get("chattering_late"),
                          "x": result.get("x"), "y": result.get("y")}
                (row.seeds if result["part"] == "seed" else row.grid).append(record)
                if progress is not None:
                    progress()
            row.grid.sort(key=lambda r: (r["y"], r["x"]))
        rows.append(row)
    return rows


def runs_in(study: ClassStudy) -> int:
    """How many runs the study makes (rows outside the class make none)."""
    per_row = study.seeds + study.grid.num ** 2
    return per_row * sum(len(c) for c in study.members.values())


def table_cells(rows: list[Row], study: ClassStudy) -> tuple[list[str], list[list[str]]]:
    """The class table's header and cells: a row per (member, controller)."""
    header = ["member", "controller", "in the class", f"stabilized ({study.seeds} seeds) [95% CI]", "settle [s] median (max)",
              "max |u| applied", "late chattering [u/s]", f"ROA share ({study.grid.num}x{study.grid.num}, +-{study.grid.scale:g}x start)"]
    cells = []
    for r in rows:
        s = r.summary()
        if not r.in_class:
            cells.append([r.member, r.controller, f"**no**: {_short(s['reason'])}", "—", "—", "—", "—", "—"])
            continue
        settle = "—" if s["settle_median"] is None else f"{s['settle_median']:.2f} ({s['settle_max']:.2f})"
        chat = "—" if s["chattering_late"] is None else f"{s['chattering_late']:.3g}"
        cells.append([r.member, r.controller, "yes", f"{s['stabilized']}/{s['runs']} [{100 * s['rate_lo']:.0f}%, {100 * s['rate_hi']:.0f}%]",
                      settle, f"{s['max_abs_u']:.3g}", chat, f"{100 * s['roa_share']:.0f}%"])
    return header, cells


#: what the table's "stabilized" counts (below the table)
STABILIZED = ("Stabilized: the run completes and every coordinate but a rotor settles into its band (angle 0.02 rad, "
              "position 0.05 m, rotor free).")


def table_markdown(rows: list[Row], study: ClassStudy, command: str) -> str:
    """The class table as Markdown: a row per (member, controller)."""
    header, cells = table_cells(rows, study)
    lines = ["| " + " | ".join(h.replace("|", "\\|") for h in header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(c) + " |" for c in cells]
    lines += ["", f"Regenerate: `{command}`. {STABILIZED}"]
    return "\n".join(lines) + "\n"


def write_outputs(rows: list[Row], study: ClassStudy, out: Path, command: str) -> dict[str, Path]:
    """table.md, rows.json (every run's outcome) and the figure, written whole."""
    from ..base.fileio import write_atomic

    out.mkdir(parents=True, exist_ok=True)
    paths = {role: out / name for role, name in CLASS_FILES.items()}
    text = table_markdown(rows, study, command)
    write_atomic(paths["table"], lambda fh: fh.write(text))
    data = [{**r.summary(), "coordinates": list(r.names), "kinds": list(r.kinds), "seeds": r.seeds, "grid": r.grid} for r in rows]
    blob = json.dumps(data, indent=1, default=float)
    write_atomic(paths["rows"], lambda fh: fh.write(blob))
    from .class_figure import draw, draw_members

    draw(rows, paths["figure"])
    if not draw_members(rows, paths["frames"]):
        del paths["frames"]
    return paths
