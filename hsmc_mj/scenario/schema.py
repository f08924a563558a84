"""Scenario files: the YAML schema (pydantic), ``extends:`` composition and ``--set`` overrides.

A scenario is composed from parts - plant, timing, initial state, controller, disturbance,
limits, metrics and expectations - and every key has a default that reproduces the paper
(section 4). Unknown keys are rejected. ``extends: base.yaml`` (relative to the file) loads a
base scenario and deep-merges this file over it (mappings merge, lists and values replace;
an ``expect:`` block given in the variant replaces the base's whole block; the raw mapping is
composed in :mod:`.compose`, validated here). Numbers may be written as arithmetic on pi (``pi/6``, ``-pi/36``; see :mod:`hsmc_mj.base.expr`).

Every ``type:`` (controller, actuator stage, disturbance term, event) is a kind of
:mod:`hsmc_mj.kinds.registry`: the unions below, and the allowed types that error messages list,
come from the kinds registered there (the built-ins in the ``*_kinds`` modules).
"""

from __future__ import annotations

import math
import types
import typing
from pathlib import Path
from typing import Annotated, Any, Literal, Union

from pydantic import AfterValidator, BaseModel, Field, ValidationError, ValidationInfo, field_validator, model_validator

from ..kinds import registry
# the built-in kinds register themselves (config + builder) on import, as a plug-in does
from ..kinds import actuators as actuator_kinds, controllers as controller_kinds, disturbances as disturbance_kinds, events as event_kinds  # noqa: F401
from ..kinds.controllers import HSMCConfig, LQRConfig, SingleLayerConfig  # noqa: F401
from ..kinds.disturbances import Eq39Term
from ..errors import ScenarioError
from .compose import apply_override, attribute_to_override, read_scenario_yaml  # noqa: F401 - apply_override: importable from here
from ..kinds.plugins import InstalledControllerConfig, PythonControllerConfig  # noqa: F401
from ..base.safe_input import excerpt, non_text_key, printable_name, printable_text
from ..base.config import PAPER, NonNegative, Number, Part, PerturbConfig, Positive, SwitchingConfig, rectangular  # noqa: F401

__all__ = ["Scenario", "load_scenario", "apply_override", "PAPER"]


class PlantConfig(Part):
    """The MJCF model MuJoCo steps and, optionally, its coordinate map (else read from the model)."""

    model: str = "cart_double_pendulum.xml"
    """The MJCF file MuJoCo steps: relative to the scenario file, the working folder, or one of the bundled `models/`."""
    coordinates: list[str] | None = None
    """The paper's coordinate names in order (e.g. `[lower, upper, cart]`); default: the model's `hsmc:coordinates` custom data."""
    coordinate_map: list[list[Number]] | None = None
    """The map T from qpos to the paper's coordinates (p = T q), one row per coordinate; default: the model's `hsmc:map` custom data, else the identity."""
    kinds: list[Literal["angle", "rotor", "position"]] | None = None
    """One per coordinate: `angle` (an upright hinge), `rotor` (a freely turning hinge), `position` (a slide); default: the model's `hsmc:kinds`, else angle for hinges and position for slides."""
    perturb: PerturbConfig = Field(default_factory=PerturbConfig)
    """How the plant MuJoCo steps differs from the file's nominal model, which the controller keeps."""

    @field_validator("coordinate_map")
    @classmethod
    def _rectangular(cls, rows):
        return None if rows is None else rectangular(rows)


#: physics steps a run may have (1e12 steps of the paper's loop would take weeks)
MAX_STEPS = 1e12


class TimingConfig(Part):
    timestep: Positive = 1e-3
    """Physics step [s]; it replaces the model's own `<option timestep=>`."""
    integrator: Literal["rk4", "euler", "implicit", "implicitfast"] = "rk4"
    """MuJoCo's integrator; it replaces the model's own `<option integrator=>`."""
    control_period: Positive | None = None  # default: every physics step
    """Control period [s], a whole multiple of `timestep` (zero-order hold); default: every physics step."""
    duration: Positive = 10.0
    """Length of the run [s]: duration / timestep physics steps, to the nearest whole number (a half rounds up)."""
    # rows of the trajectory kept in memory (None: all). With a window, the metrics and the
    # recordings take the rows as they leave it, so memory stays flat however long the run;
    # the result's trajectory (and --trajectory) then holds only the last rows
    keep_rows: Annotated[int, Field(ge=1)] | None = None
    """Rows of the trajectory kept in memory; default: all. With a window the metrics and recordings take the rows as they leave it, so memory stays flat; the result's trajectory then holds the last rows only."""

    @field_validator("duration")
    @classmethod
    def _bounded_steps(cls, duration: float, info: ValidationInfo) -> float:
        timestep = info.data.get("timestep")
        if timestep:
            steps = duration / timestep
            if not math.isfinite(steps) or steps > MAX_STEPS:
                raise ValueError(f"{duration:g} s / timestep {timestep:g} s is {steps:.3g} physics steps; "
                                 f"a run has at most {MAX_STEPS:.0e}")
        return duration

    @model_validator(mode="after")
    def _period_is_multiple(self):
        if self.control_period is not None and self.control_period > self.duration:
            raise ValueError(f"control_period ({self.control_period:g}) is longer than the run "
                             f"(duration {self.duration:g})")
        if self.control_period is not None:
            ratio = self.control_period / self.timestep
            if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-6:
                raise ValueError(
                    f"control_period ({self.control_period}) must be a whole multiple of timestep "
                    f"({self.timestep})"
                )
        if self.duration < self.timestep:
            raise ValueError("duration must be at least one timestep")
        return self

    @property
    def control_every(self) -> int:
        """Physics steps per control step."""
        return 1 if self.control_period is None else int(round(self.control_period / self.timestep))

    @property
    def period(self) -> float:
        """The control period the loop runs [s]: ``control_every * timestep`` (the one place it
        is computed from a scenario: a control_period given as 0.0049 at a 1 ms step runs 0.005)."""
        return self.control_every * self.timestep


Controller = registry.union("controller", {registry.INSTALLED_TAG: InstalledControllerConfig})
ActuatorStage = registry.union("actuator")
Term = registry.union("disturbance")
Event = registry.union("event")


class SensorConfig(Part):
    """Measurement realism: Gaussian noise (standard deviation by kind or per state, e.g.
    {angle: 1e-3, rate: 1e-2, x5: 1e-4}), encoder quantization of the joints, and rates
    estimated from the measured positions."""

    noise: dict[str, NonNegative] = Field(default_factory=dict)
    """Gaussian noise, standard deviation by kind (`angle`, `rate`, `position`) or per state (`x5`), from its own seeded stream."""
    encoder_counts: Positive | None = None  # counts per revolution of each hinge encoder
    """Counts per revolution of each hinge encoder (quantum 2π / counts)."""
    position_resolution: Positive | None = None  # metres per count of each slide encoder
    """Metres per count of each slide encoder."""
    # true: the rates are T v (plus noise); difference: estimated from the measured positions,
    # backward difference over the control period through a low-pass of time constant rate_filter
    rates: Literal["true", "difference"] = "true"
    """`true`: the rates are T v (plus noise); `difference`: estimated from the measured positions over the control period."""
    rate_filter: NonNegative = 0.0  # [s]
    """Time constant [s] of the low-pass on differenced rates: (τ v[k-1] + p[k] - p[k-1]) / (τ + T_c)."""

    @field_validator("rates", mode="before")
    @classmethod
    def _rates_true_unquoted(cls, value):
        """``rates: true`` as the docs write it is YAML's boolean, not the word: it was refused
        ("Input should be 'true' or 'difference' (got True)"). The boolean true is the word."""
        return "true" if value is True else value


class DisturbanceConfig(Part):
    enabled: bool = True
    """Whether the disturbance acts on the plant (off changes the plant only: the controller's `dbar` stays the design's)."""
    injection: Literal["acceleration", "force"] = "acceleration"
    """`acceleration`: x2', x4', x6' get exactly d (qfrc_applied = M T⁻¹ d, every physics step); `force`: τ = Tᵀ d."""
    terms: list[Term] = Field(default_factory=lambda: [Eq39Term(type="paper_eq39")])
    """Disturbance terms, summed; each term's bound adds to the controller's `dbar`."""
    bound: list[NonNegative] | None = None  # default: the sum of the terms' bounds
    """The disturbance bound d̄ (n values) the controllers design with; default: the sum of the terms' bounds."""


class MetricsConfig(Part):
    # settling tolerance by kind (angle, rotor, position, rate) or per state (x1, x5, ...)
    # (defaults: hsmc_mj.analysis.metrics.DEFAULT_TOLERANCE; given keys override them)
    tolerance: dict[str, Positive] = Field(default_factory=dict)
    """Settling bands by kind (`angle`, `rotor`, `position`, `rate`) or per state (`x1`); given keys override the defaults."""


class RecordingConfig(Part):
    """What ``hsmc-mj run`` records (``--log-every`` overrides): every N-th control step."""

    log_every: Annotated[int, Field(ge=1)] = 1
    """`hsmc-mj run` records every N-th control step (`--log-every` overrides)."""


class Scenario(Part):
    """A whole experiment. Its defaults are the paper's Fig. 3 run with the robust compensator."""

    name: Annotated[str | None, AfterValidator(printable_name)] = None
    """The scenario's name (recordings, tables); default: the file name. No control characters."""
    description: Annotated[str, AfterValidator(printable_text)] = ""
    """One line on what the scenario is (or a few: newlines and tabs are the only control characters it may hold)."""
    extends: str | None = None
    """A base scenario file (relative to this one) deep-merged under this file: mappings merge, lists and values replace, a section whose `type` changes replaces the base's, an `expect:` block replaces the base's."""
    seed: Annotated[int, Field(ge=0, strict=True)] = 0
    """Seeds every random draw of the run: the same scenario and seed give bit-identical results."""
    plant: PlantConfig = Field(default_factory=PlantConfig)
    """The plant: its model, coordinates and perturbations."""
    timing: TimingConfig = Field(default_factory=TimingConfig)
    """Physics step, integrator, control period and duration."""
    initial_state: list[Number] = Field(default_factory=lambda: list(PAPER["initial_state"]))
    """x1..x2n at t = 0 in the paper's coordinates (angles in rad; `pi/6` allowed)."""
    controller: Controller = Field(default_factory=HSMCConfig)
    """The controller: one `type:` of the controller kinds below."""
    disturbance: DisturbanceConfig = Field(default_factory=DisturbanceConfig)
    """The mismatched disturbances d_i of eq. (1)."""
    actuator: list[ActuatorStage] = Field(default_factory=list)  # applied in order, at the control rate
    """Stages from the commanded to the applied force, in order, at the control rate."""
    sensors: SensorConfig = Field(default_factory=SensorConfig)
    """What the controller measures: noise, quantization, differenced rates; f and b are evaluated at the measured state."""
    events: list[Event] = Field(default_factory=list)
    """Timed pushes and parameter changes."""
    # defaults: hsmc_mj.loop.simulation.DEFAULT_LIMITS, which given keys override
    limits: dict[str, Positive] = Field(default_factory=dict)
    """|x| beyond which the run has diverged, by kind (`angle`, `rotor`, `position`, `rate`) or per state (`x5`); given keys override the defaults."""
    metrics: MetricsConfig = Field(default_factory=MetricsConfig)
    """How the metrics are measured (settling bands)."""
    recording: RecordingConfig = Field(default_factory=RecordingConfig)
    """What `hsmc-mj run` records."""
    expect: dict[str, Any] = Field(default_factory=dict)
    """Checks on the metrics (`settle_time.x1: {lt: 4}`), optionally a claim over seeds (`over: {seeds: 20}`); a failed check is exit 1. See [Scenarios](scenarios.md#expectations)."""


# ---------------------------------------------------------------------------------------------
# validation errors and loading


def _model_at(loc: tuple) -> type[BaseModel] | None:
    """The pydantic model class holding the last key of ``loc`` (pydantic's own error location,
    which names the chosen member of a discriminated union by its tag), to list allowed keys."""
    current: Any = Scenario
    for part in loc[:-1]:
        if isinstance(part, int):
            continue
        if isinstance(current, type) and issubclass(current, BaseModel) and part in current.model_fields:
            current = _strip(current.model_fields[part].annotation)
        elif isinstance(current, list):  # a discriminated union: this part is the tag
            tagged = [m for m in current if m is registry.config_of(part)]
            if not tagged:
                return None
            current = tagged[0]
        else:
            return None
    return current if isinstance(current, type) and issubclass(current, BaseModel) else None


def _strip(annotation: Any) -> Any:
    """Unwrap Annotated / Optional / list / dict; a union of models becomes a list of them."""
    for _ in range(8):
        origin = typing.get_origin(annotation)
        if origin is Annotated:
            annotation = typing.get_args(annotation)[0]
        elif origin in (list, dict):
            annotation = typing.get_args(annotation)[-1]
        elif origin in (Union, types.UnionType):
            members = [a for a in typing.get_args(annotation) if a is not type(None)]
            members = [typing.get_args(m)[0] if typing.get_origin(m) is Annotated else m for m in members]
            if len(members) == 1:
                annotation = members[0]
            else:
                return [m for m in members if isinstance(m, type) and issubclass(m, BaseModel)]
        else:
            break
    return annotation


def _format_validation(exc: ValidationError) -> tuple[str, str]:
    """(key path, message) for the first error, plus a count of the rest."""
    messages = []
    first_key = None
    for err in exc.errors():
        # pydantic names a BeforeValidator's branch 'function-before[...]': not a key
        raw_loc = tuple(p for p in err["loc"] if not (isinstance(p, str) and p.startswith("function-")))
        kind = err["type"]
        # a key YAML did not read as text (timing: {yes: 1} has the key True): pydantic's
        # location would name it by a number ('timing.1'); the mapping holding it is named
        dict_key = bool(raw_loc) and raw_loc[-1] == "[key]" and not isinstance(err.get("input"), str)
        at = raw_loc[:-2] if dict_key else raw_loc[:-1] if kind == "invalid_key" else raw_loc
        loc = tuple(p for p in at if not (isinstance(p, str) and p in registry.tags()))
        key = ".".join(str(p) for p in loc) or "(top level)"
        if kind == "invalid_key" or dict_key:
            holder = _model_at(raw_loc) if kind == "invalid_key" else None
            allowed = f"; allowed keys here: {', '.join(holder.model_fields)}" if holder else ""
            msg = f"{non_text_key(err.get('input'))}; keys here are names: quote the key to write the word{allowed}"
        elif kind == "extra_forbidden":
            holder = _model_at(raw_loc)
            allowed = f"; allowed keys here: {', '.join(holder.model_fields)}" if holder else ""
            msg = f"unknown key{allowed}"
        elif kind == "union_tag_invalid":
            tag = err["ctx"]["tag"]
            group = registry.group_of(str(err["ctx"]["expected_tags"]).split(",")[0].strip(" '\""))
            expected = registry.allowed(group) if group else err["ctx"]["expected_tags"]
            msg = f"unknown type {tag!r}; expected one of {expected}"
        elif kind == "union_tag_not_found":
            group = registry.group_of(str(err["ctx"].get("discriminator", "")))
            msg = f"needs a 'type' key; one of {registry.allowed(group) if group else err['ctx'].get('discriminator', 'type')}"
        elif kind == "missing":
            msg = "required key is missing"
        else:
            msg = err["msg"].removeprefix("Value error, ")
            if "input" in err and kind not in ("value_error",) and not isinstance(err["input"], dict):
                msg += f" (got {excerpt(err['input'], 80)})"
        if first_key is None:
            first_key = key
        messages.append(f"{key}: {msg}")
    shown = messages[1:6]
    rest = f"; and {len(messages) - 1 - len(shown)} more" if len(messages) > 1 + len(shown) else ""
    more = f" ({len(messages) - 1} more: " + "; ".join(shown) + rest + ")" if len(messages) > 1 else ""
    return first_key, messages[0].split(": ", 1)[1] + more


def load_scenario(path: str | Path, overrides: list[str] | None = None) -> tuple[Scenario, dict, Path]:
    """Read, compose (``extends``), override (``--set``) and validate a scenario file.

    Returns the validated scenario, the resolved raw mapping (what gets recorded) and the path.
    Raises :class:`ScenarioError` naming the file, the key path and what was expected.
    """
    path = Path(path)
    source = str(path)
    raw = read_scenario_yaml(path.resolve())
    raw.pop("extends", None)
    for assignment in overrides or []:
        apply_override(raw, assignment, source)
    try:
        scenario = Scenario.model_validate(raw)
    except ValidationError as exc:
        key, message = _format_validation(exc)
        raise attribute_to_override(ScenarioError(source, key, message), overrides) from None
    except RecursionError:  # a structure nested past what the schema holds (bounded by load_yaml)
        raise ScenarioError(source, None, "the scenario is nested deeper than its schema allows") from None
    if scenario.name is None:
        scenario = scenario.model_copy(update={"name": path.stem})
    raw = dict(raw)
    raw["name"] = scenario.name
    return scenario, raw, path
