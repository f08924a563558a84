"""Study files: the YAML schema (pydantic; unknown keys are rejected).

A study names a base scenario, overrides that hold for every run (``set``), and axes over any
scenario key. Axes that enumerate (``values``, ``grid``, ``range``, ``variants``) multiply into
a Cartesian product, in the order listed; axes that sample (``random``, ``sobol``) share one
sample index of ``samples`` draws, which takes the place of the first sampling axis.
``type: roa`` adds a region-of-attraction map; ``type: tune`` is a gain search instead.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import AfterValidator, BaseModel, BeforeValidator, ConfigDict, Field, ValidationError, field_validator, model_validator

from ..errors import ScenarioError
from ..base.expr import ExpressionError, parse_number
from ..base.safe_input import InputError, excerpt, load_yaml, read_text

__all__ = ["Axis", "Study", "RoaConfig", "TuneConfig", "load_study", "AXIS_KINDS"]


def _number(value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise ValueError(f"expected a number, got {value!r}")
    try:
        return parse_number(value)
    except ExpressionError as exc:
        raise ValueError(f"expected a number or arithmetic on pi such as 'pi/6': {exc}") from None


Number = Annotated[float, BeforeValidator(_number)]


def _number_if_written_as_one(value: Any) -> Any:
    """A value text only to YAML (PyYAML reads ``1e3`` and ``pi/6`` as text; a scenario's
    numbers read them as numbers) as the number it denotes, by :func:`_number`; any other value
    (``robust``, a list) as it is. Else ``[2e-2, 0.03]`` made a text column ("2e-2", "0.03")."""
    if not isinstance(value, str):
        return value
    try:
        return _number(value)
    except ValueError:
        return value


#: the largest |weight| of a cost term and the largest penalty (a cost of such terms stays finite)
MAX_WEIGHT = 1e150


def _weight(value: float) -> float:
    if not math.isfinite(value):
        raise ValueError(f"expected a finite number, got {value}")
    if abs(value) > MAX_WEIGHT:
        raise ValueError(f"{value:.3g} is too large: at most {MAX_WEIGHT:g} in size (a cost is a sum of weight x "
                         "metric, which must stay a number)")
    return value


# written as a number or as arithmetic ('1/3', 'pi/6'), as a scenario's numbers are
Weight = Annotated[float, BeforeValidator(lambda v: _number(v) if isinstance(v, str) else v), AfterValidator(_weight)]


class Part(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Grid(Part):
    """``num`` evenly spaced values from ``start`` to ``stop`` (both included)."""

    start: Number
    stop: Number
    num: Annotated[int, Field(ge=1)]


class IntRange(Part):
    """Integers ``start, start + step, ...`` below ``stop`` (Python's range), e.g. seeds."""

    start: int = 0
    stop: int
    step: Annotated[int, Field(ge=1)] = 1

    @model_validator(mode="after")
    def _not_empty(self):
        if self.stop <= self.start:
            raise ValueError(f"range is empty: stop ({self.stop}) must exceed start ({self.start})")
        return self


class Interval(Part):
    """A uniform draw (or a scrambled Sobol coordinate) in [low, high)."""

    low: Number
    high: Number

    @model_validator(mode="after")
    def _ordered(self):
        if self.high <= self.low:
            raise ValueError(f"high ({self.high}) must exceed low ({self.low})")
        return self


AXIS_KINDS = ("values", "grid", "range", "variants", "random", "sobol")
SAMPLED = ("random", "sobol")


class Axis(Part):
    """One axis: a scenario ``key`` (dotted path, list indices as numbers: ``initial_state.0``)
    with exactly one of the kinds, or ``variants``: named sets of overrides (a controller each)."""

    key: str | None = None
    name: str | None = None  # the results column; default: the key
    values: list[Any] | None = None
    grid: Grid | None = None
    range: IntRange | None = None
    random: Interval | None = None
    sobol: Interval | None = None
    variants: dict[str, dict[str, Any]] | None = None
    # numbers multiply the base scenario's value at the key (e.g. 0.9..1.1 for +-10%)
    relative: bool = False

    @model_validator(mode="after")
    def _one_kind(self):
        given = [k for k in AXIS_KINDS if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(f"give exactly one of {', '.join(AXIS_KINDS)} (got {', '.join(given) or 'none'})")
        if self.variants is not None:
            if self.key is not None:
                raise ValueError("a variants axis has a name, not a key: each variant sets its own keys")
            if not self.variants:
                raise ValueError("variants: give at least one named set of overrides")
            if self.name is None:
                self.name = "variant"
        elif self.key is None:
            raise ValueError("needs a 'key' (the scenario key it varies)")
        if self.values is not None and not self.values:
            raise ValueError("values: give at least one value")
        if self.relative and (self.values is None and self.kind not in ("grid", "random", "sobol")):
            raise ValueError("relative applies to numeric axes (values, grid, random, sobol)")
        if self.values is not None and not self.relative:
            self.values = [_number_if_written_as_one(v) for v in self.values]
        if self.relative and self.values is not None:
            # factors of the base value, read as numbers: PyYAML reads 1e3 or pi/6 as text
            for j, v in enumerate(self.values):
                try:
                    self.values[j] = _number(v)
                except ValueError as exc:
                    raise ValueError(f"values.{j}: a relative axis's values are factors of the base value: {exc}") from None
        if self.name is None:
            self.name = self.key
        return self

    @property
    def kind(self) -> str:
        return next(k for k in AXIS_KINDS if getattr(self, k) is not None)

    @property
    def sampled(self) -> bool:
        return self.kind in SAMPLED


class RoaConfig(Part):
    """Which axes a region-of-attraction map draws: x, y (axis names) and one panel per value of
    ``panels`` (a variants axis); a run counts as settled by the study's ``success`` checks."""

    x: str = "initial_state.0"
    y: str = "initial_state.2"
    panels: str | None = None  # default: the study's variants axis, if it has one
    # the metrics whose slowest is a start's colour; default: settle_time.x1 and .x3 but a free
    # rotor's, by the plant (hsmc_mj.studies.engine.default_roa_settle)
    settle: list[str] | None = None
    mark: list[Number] | None = None  # a point to mark on every panel, e.g. the paper's start
    # simulate every refine-th start along x and y first, then only where neighbouring starts
    # disagree (hsmc_mj.studies.refine; docs/studies.md: the method and its assumption);
    # None: every start (brute force)
    refine: Annotated[int, Field(ge=1)] | None = None

    @field_validator("mark")
    @classmethod
    def _a_point(cls, mark: list[float] | None) -> list[float] | None:
        """The marked start is one point of the map: its x and its y (a single number ran the
        whole study, then the map's drawing failed as an internal error)."""
        if mark is not None and len(mark) != 2:
            raise ValueError(f"give two numbers, the marked start's x and y in the axes' values (e.g. [pi/6, pi/18]); "
                             f"got {len(mark)}")
        return mark


class CostConfig(Part):
    """cost = sum(weight * metric) averaged over the cases; a candidate that diverges or whose
    max |u| exceeds ``force_bound`` costs ``penalty`` plus how far it missed (so the optimizer
    can still rank infeasible candidates)."""

    # finite and at most MAX_WEIGHT in size: a sum of weight * metric stays a number
    # default: by the plant (studies.tune.default_cost_terms)
    terms: dict[str, Weight] | None = None
    force_bound: Annotated[float, Field(gt=0, allow_inf_nan=False)] | None = None
    penalty: Annotated[Weight, Field(gt=0)] = 1e3


class OptimizerConfig(Part):
    method: Literal["differential_evolution", "nelder_mead"] = "differential_evolution"
    maxiter: Annotated[int, Field(ge=1)] = 30
    popsize: Annotated[int, Field(ge=1)] = 8  # differential_evolution: population = popsize * dims
    tol: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 0.01


class TuneConfig(Part):
    """The gain search: bounds per scenario key, the cost, the optimizer and the cases each
    candidate runs (named sets of overrides; default: the base scenario alone)."""

    parameters: dict[str, Annotated[list[Number], Field(min_length=2, max_length=2)]]
    cases: dict[str, dict[str, Any]] = Field(default_factory=lambda: {"base": {}})
    cost: CostConfig = Field(default_factory=CostConfig)
    optimizer: OptimizerConfig = Field(default_factory=OptimizerConfig)
    # the search's start, within the parameters' bounds (default: the base's values, clipped)
    start: dict[str, Number] | None = None

    @field_validator("cases")
    @classmethod
    def _some_case(cls, cases: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
        if not cases:
            raise ValueError("give at least one named case (its overrides; {} runs the base as it is), or leave "
                             "'cases' out for the base scenario alone")
        return cases

    @model_validator(mode="after")
    def _bounds(self):
        if not self.parameters:
            raise ValueError("parameters: give at least one key with [low, high] bounds")
        for key, (low, high) in self.parameters.items():
            if high <= low:
                raise ValueError(f"parameters.{key}: high ({high}) must exceed low ({low})")
        self._check_start()
        return self

    def _check_start(self) -> None:
        """A given start names tuned parameters, each within its bounds (a key not tuned was
        ignored without a word, a value outside clipped to the bound)."""
        for key, value in (self.start or {}).items():
            if key not in self.parameters:
                raise ValueError(f"start.{key}: not one of the tuned parameters ({', '.join(self.parameters)})")
            low, high = self.parameters[key]
            if not low <= value <= high:
                raise ValueError(f"start.{key}: {value:g} is outside its bounds [{low:g}, {high:g}]")


class Study(Part):
    """A whole study. ``seed`` is the study's: run i's scenario seed derives from it and i alone."""

    name: str | None = None
    description: str = ""
    type: Literal["sweep", "roa", "tune"] = "sweep"
    base: str
    seed: Annotated[int, Field(ge=0)] = 0
    set: dict[str, Any] = Field(default_factory=dict)
    axes: list[Axis] = Field(default_factory=list)
    samples: Annotated[int, Field(ge=1)] | None = None
    # checks (the expect: format) on a run's metrics that make it a success; default: it completed
    success: dict[str, Any] = Field(default_factory=dict)
    # default: by the plant (studies.engine.default_summary_metrics)
    summary_metrics: list[str] | None = None
    roa: RoaConfig | None = None
    tune: TuneConfig | None = None

    @model_validator(mode="after")
    def _consistent(self):
        names = [a.name for a in self.axes]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"axes: two axes share the name {dup[0]!r}; give one a 'name'")
        reserved = {"index", "seed", "status", "error", "success", "passed", "wall_s"} & set(names)
        if reserved and not (reserved == {"seed"} and any(a.key == "seed" and a.name == "seed" for a in self.axes)):
            raise ValueError(f"axes: the name {sorted(reserved)[0]!r} is a results column; give the axis another 'name'")
        sampled = any(a.sampled for a in self.axes)
        if sampled and self.samples is None:
            raise ValueError("random or sobol axes need 'samples' (how many draws)")
        if self.samples is not None and not sampled:
            raise ValueError("'samples' is given but no axis is random or sobol")
        if self.type == "roa":
            roa = self.roa or RoaConfig()
            for which in ("x", "y"):
                axis = next((a for a in self.axes if a.name == getattr(roa, which)), None)
                if axis is None or axis.kind not in ("grid", "values", "range"):
                    raise ValueError(f"roa.{which}: {getattr(roa, which)!r} must name a grid, values or range axis")
            variants = [a.name for a in self.axes if a.kind == "variants"]
            if roa.panels is None and variants:
                roa = roa.model_copy(update={"panels": variants[0]})
            if roa.panels is not None and roa.panels not in names:
                raise ValueError(f"roa.panels: no axis is named {roa.panels!r}")
            others = [a.name for a in self.axes if a.name not in (roa.x, roa.y, roa.panels)]
            if others and roa.refine is not None:
                raise ValueError(f"roa.refine: a refined map has one run per start and panel; the axis "
                                 f"{others[0]!r} is neither roa.x, roa.y nor roa.panels")
            if others:  # each cell drew the last of its runs, while the summary pooled them all
                raise ValueError(f"roa: a map has one run per start and panel; the axis {others[0]!r} is neither "
                                 f"roa.x, roa.y nor roa.panels, so each start would have several runs and the map "
                                 f"one of them (make it the panels, roa.panels: {others[0]}, or the study a sweep)")
            self.roa = roa
        elif self.roa is not None:
            raise ValueError("'roa' is only for type: roa")
        if self.type == "tune":
            if self.tune is None:
                raise ValueError("type: tune needs a 'tune' block (parameters, cost, optimizer)")
            if self.axes:
                raise ValueError("type: tune has no axes; its candidates come from the optimizer")
        elif self.tune is not None:
            raise ValueError("'tune' is only for type: tune")
        return self


def _format(exc: ValidationError) -> tuple[str, str]:
    err = exc.errors()[0]
    loc = ".".join(str(p) for p in err["loc"] if not (isinstance(p, str) and p.startswith("function-")))
    msg = "unknown key" if err["type"] == "extra_forbidden" else err["msg"].removeprefix("Value error, ")
    more = f" ({len(exc.errors()) - 1} more errors)" if len(exc.errors()) > 1 else ""
    return loc or "(top level)", msg + more


def load_study(path: str | Path) -> tuple[Study, Path]:
    """Read and validate a study file; raises ScenarioError (exit 2) naming the file and key.
    The base scenario's path is made absolute (it is relative to the study file)."""
    path = Path(path)
    source = str(path)
    try:  # bounded: a regular UTF-8 file, YAML aliases and nesting limited (hsmc_mj.base.safe_input)
        raw = load_yaml(read_text(path))
    except InputError as exc:
        text = str(exc)
        raise ScenarioError(source, None, text if text.startswith("not valid YAML") else f"the study file {text}") from None
    if not isinstance(raw, dict):
        raise ScenarioError(source, None, "expected a mapping of study keys")
    try:
        study = Study.model_validate(raw)
    except ValidationError as exc:
        key, message = _format(exc)
        raise ScenarioError(source, key, message) from None
    base = (path.resolve().parent / study.base).resolve()
    if not base.exists():
        raise ScenarioError(source, "base", f"base scenario {study.base!r} not found (looked for {base})")
    if not base.is_file():  # it was blamed on the study's set, whose merge onto it failed
        raise ScenarioError(source, "base", f"base scenario {study.base!r} ({base}) is "
                            f"{'a folder' if base.is_dir() else 'not a regular file'}: give the scenario's YAML file")
    name = study.name if study.name is not None else path.stem
    problem = _not_a_folder_name(name)
    if problem:
        raise ScenarioError(source, "name", f"the study's name {name[:200]!r} {problem}: it names the "
                            "results folder study-results/NAME, so it is one folder name (letters, digits "
                            f"and any of {NAME_PUNCTUATION!r}, not starting with '.'); give --out to write elsewhere")
    study = study.model_copy(update={"base": str(base), "name": name})
    return study, path


#: the characters of a study's name besides letters and digits (it becomes a folder's name)
NAME_PUNCTUATION = "-_.+=@, "
#: the longest study name (a folder name has at most 255 bytes; the results' files add theirs)
MAX_NAME_CHARS = 128


def _not_a_folder_name(name: str) -> str | None:
    """Why ``name`` cannot be the results folder's name under study-results/ (None if it can):
    an absolute path, ``..`` or a separator would write outside it (``name: /home/me``
    overwrote that folder's summary.md)."""
    if not name.strip():
        return "is empty"
    if name != name.strip():
        return "starts or ends with a space"
    if name in (".", "..") or name.startswith("."):
        return "starts with '.' (a hidden or parent folder)"
    if len(name) > MAX_NAME_CHARS:
        return f"is {len(name)} characters long (at most {MAX_NAME_CHARS})"
    bad = sorted({c for c in name if not (c.isalnum() or c in NAME_PUNCTUATION)})
    if bad:
        return f"holds {excerpt(''.join(bad), 30)}"
    return None
