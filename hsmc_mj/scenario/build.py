"""From a validated scenario to the objects of a run: plant, controller, disturbance, loop.

Every check that needs the model (vector lengths, the subsystem ordering, state names in
``limits``, b_i at the origin, body and joint names of perturbations) happens here, before
anything runs, and raises a ScenarioError (exit code 2).

Two plants: the *nominal* one, loaded from the file, is what the controller knows (its f, b,
its linearization); the *stepped* one is what MuJoCo integrates. They are the same object
unless ``plant.perturb`` or a parameter event asks for a mismatch; then the stepped plant is
compiled from the same file with PyMJCF (:mod:`hsmc_mj.plant.perturbation`).

Each ``type:`` of the scenario is built by the builder its kind registered
(:mod:`hsmc_mj.kinds.registry`) with a :class:`~hsmc_mj.kinds.registry.BuildContext`; nothing here
dispatches on a type name.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any
from pathlib import Path

import numpy as np

from ..loop import actuators as act
from ..kinds import registry
from ..loop.disturbances import Disturbance, Profile
from ..errors import ModelError, ScenarioError
from ..analysis.expectations import Check, Over, parse_expectations, parse_over
from ..analysis.metrics import DEFAULT_TOLERANCE, MetricsAccumulator, metric_names
from ..plant.perturbation import compile_perturbed
from ..plant.model import Plant, state_names
from ..kinds.registry import BuildContext
from ..plant.resources import resolve_model_path, where_looked
from .schema import PerturbConfig, Scenario
from ..loop.sensors import Sensor, encoder_resolution
from ..loop.simulation import DEFAULT_LIMITS, Observer, Simulation

__all__ = ["RunSetup", "build", "load_plant", "per_state", "stepped_plant", "make_controller",
           "make_actuator", "make_sensor", "make_events", "compile_perturbed"]


@dataclass
class RunSetup:
    """A run ready to go: the scenario, its built simulation and its checks.

    ``nominal_plant`` is the model the controller knows (its f, b and linearization);
    ``stepped_plant`` the one MuJoCo integrates: the same object unless ``plant.perturb`` or a
    parameter event asks for a mismatch. (A, B) is the nominal linearization at the origin
    when a builder used it."""

    scenario: Scenario
    source: str
    nominal_plant: Plant
    stepped_plant: Plant
    simulation: Simulation
    checks: list[Check]
    tolerances: list[float]
    A: np.ndarray | None = None
    B: np.ndarray | None = None
    over: Over | None = None  # expect.over: the checks are claims over this many seeds
    #: the report of the run last judged (:func:`hsmc_mj.scenario.runner.judge`): made once per run
    report: Any = field(default=None, repr=False, compare=False)


#: the trajectory block a run may hold in memory (every row, unless ``timing.keep_rows``)
MAX_TRAJECTORY_BYTES = 2 << 30


def load_plant(scenario: Scenario, source: str, scenario_dir: Path) -> Plant:
    from ..plant.mujoco_log import install

    install()  # MuJoCo's warnings to stderr, never a MUJOCO_LOG.TXT in the working folder
    cfg = scenario.plant
    if "\x00" in cfg.model:
        raise ScenarioError(source, "plant.model", "the path holds a NUL character")
    path = resolve_model_path(cfg.model, scenario_dir)
    if path is None:
        odd = _not_a_file(cfg.model, scenario_dir)
        raise ScenarioError(
            source, "plant.model",
            odd or f"model file {cfg.model!r} not found ({where_looked(cfg.model, scenario_dir)})",
        )
    try:
        return Plant.from_file(path, cfg.coordinates, cfg.coordinate_map, cfg.kinds)
    except ModelError as exc:
        key = f"plant.{exc.key}" if exc.key else "plant.model"
        raise ScenarioError(source, key, f"{path.name}: {exc}") from None


def _not_a_file(name: str, scenario_dir: Path) -> str | None:
    """Why a model path that exists is no model file (a folder, a device), if it exists."""
    import stat

    p = Path(name).expanduser()
    for c in [p] if p.is_absolute() else [scenario_dir / p, Path.cwd() / p]:
        try:
            mode = c.stat().st_mode
        except OSError:
            continue
        kind = "a folder" if stat.S_ISDIR(mode) else "not a regular file (a device, FIFO or socket)"
        return f"{c} is {kind}; expected an MJCF model file"
    return None


def stepped_plant(scenario: Scenario, nominal: Plant, source: str) -> Plant:
    """The plant MuJoCo steps: the nominal one, or a PyMJCF-perturbed copy of the same file when
    ``plant.perturb`` is set or a parameter event will rewrite it during the run."""
    perturb = scenario.plant.perturb
    changes = any(getattr(ev, "changes_plant", False) for ev in scenario.events)
    if perturb == PerturbConfig() and not changes:
        return nominal
    return compile_perturbed(nominal, perturb, source, "plant.perturb")


def per_state(values: dict[str, float], plant: Plant, source: str, key: str, defaults: dict[str, float | None]) -> list[float | None]:
    """Resolve a {angle:, position:, rate:, x5:} mapping into one value per paper state."""
    names = state_names(plant.n)
    kinds = {"angle", "rotor", "position", "rate"}
    for k in values:
        if k not in kinds and k not in names:
            raise ScenarioError(source, f"{key}.{k}", f"expected one of {', '.join(sorted(kinds))} or a state name {names[0]}..{names[-1]}")
    merged = {**defaults, **values}
    out = []
    for j, name in enumerate(names):
        kind = plant.kinds[j // 2] if j % 2 == 0 else "rate"
        out.append(merged.get(name, merged.get(kind)))
    return out


def _vector(values: list[float], n: int, source: str, key: str, what: str, scenario: Scenario | None = None) -> np.ndarray:
    if len(values) != n:
        raise ScenarioError(source, key, registry.length_message(scenario, key, n, what, len(values)))
    return np.asarray(values, dtype=float)


def _context(scenario: Scenario, source: str, n: int, scenario_dir: Path | None = None, **plants) -> BuildContext:
    return BuildContext(scenario, source, Path(scenario_dir) if scenario_dir is not None else Path.cwd(), n, **plants)


def make_disturbance(scenario: Scenario, ctx: BuildContext) -> Disturbance:
    """The scenario's d(t) and its bound dbar. ``enabled: false`` changes the plant only: the
    terms still give dbar (a design constant of the controller in the paper, eq. 18/24), so
    the compensator is the one designed for the disturbance that was switched off."""
    cfg, n, source = scenario.disturbance, ctx.n, ctx.source
    if not cfg.enabled:
        try:  # the bound of the terms switched off; terms that do not fit this plant bound nothing
            bound = make_disturbance(scenario.model_copy(update={"disturbance": cfg.model_copy(update={"enabled": True})}),
                                     ctx).bound
        except ScenarioError:
            bound = np.zeros(n) if cfg.bound is None else _vector(
                cfg.bound, n, source, "disturbance.bound", "dbar, one per paper coordinate")
        return Disturbance(n, [], cfg.injection, bound)
    profiles: list[Profile] = [registry.kind("disturbance", term.type).builder(term, ctx, f"disturbance.terms.{j}")
                               for j, term in enumerate(cfg.terms)]
    if cfg.bound is not None:
        bound = _vector(cfg.bound, n, source, "disturbance.bound", "dbar, one per paper coordinate", scenario)
    else:
        bound = sum((p.bound for p in profiles), np.zeros(n))
    return Disturbance(n, profiles, cfg.injection, bound)


def _disturbance(scenario: Scenario, n: int, source: str) -> Disturbance:
    """:func:`make_disturbance` for a plant of n subsystems (what :mod:`hsmc_mj.env` calls)."""
    return make_disturbance(scenario, _context(scenario, source, n))


def build(scenario: Scenario, source: str, scenario_dir: Path, observers: list[Observer] | None = None) -> RunSetup:
    """Every object of a run, each ``type:`` built by its registered kind (:mod:`hsmc_mj.kinds.registry`)."""
    nominal = load_plant(scenario, source, scenario_dir)
    n = nominal.n
    names = state_names(n)
    x0 = _vector(scenario.initial_state, 2 * n, source, "initial_state", f"the paper's state {names[0]}..{names[-1]}", scenario)
    ctx = BuildContext(scenario, source, Path(scenario_dir), n, nominal_plant=nominal)
    disturbance = make_disturbance(scenario, ctx)
    ctx.dbar = disturbance.bound
    controller = registry.kind("controller", scenario.controller.type).builder(scenario.controller, ctx)
    ctx.stepped_plant = stepped = stepped_plant(scenario, nominal, source)
    actuator = _actuator(scenario, ctx)
    sensor = make_sensor(scenario, nominal, source)
    events = _events(scenario, ctx)
    limits_list = per_state(scenario.limits, nominal, source, "limits", DEFAULT_LIMITS)
    limits = {j: v for j, v in enumerate(limits_list) if v is not None}
    tolerances = per_state(scenario.metrics.tolerance, nominal, source, "metrics.tolerance", DEFAULT_TOLERANCE)

    checks, over = _checks(scenario, nominal, source)
    t = scenario.timing
    _check_memory(scenario, nominal, controller, actuator, sensor, source)
    sim = Simulation(
        stepped, controller, disturbance, x0, t.duration, t.timestep, t.control_every,
        t.integrator, nominal=nominal, limits=limits, seed=scenario.seed, observers=observers,
        actuator=actuator, sensor=sensor, events=events, keep_rows=t.keep_rows,
        accumulator=MetricsAccumulator(2 * n, tolerances, t.duration) if t.keep_rows else None,
    )
    A, B = ctx.linearization() if ctx.linearized else (None, None)
    return RunSetup(scenario, source, nominal, stepped, sim, checks, tolerances, A, B, over=over)


def _human(nbytes: float) -> str:
    for unit in ("bytes", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if nbytes < 1024 or unit == "PiB":
            return f"{nbytes:.3g} {unit}" if unit != "bytes" else f"{int(nbytes)} bytes"
        nbytes /= 1024
    return f"{nbytes:.3g} EiB"


def trajectory_limit() -> int:
    """The bytes a run's trajectory block may take: MAX_TRAJECTORY_BYTES, or half the
    machine's physical memory when that is less."""
    try:
        physical = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        physical = 0
    return min(MAX_TRAJECTORY_BYTES, physical // 2) if physical > 0 else MAX_TRAJECTORY_BYTES


def _check_memory(scenario: Scenario, plant: Plant, controller, actuator, sensor, source: str) -> None:
    """Refuse, before anything is allocated, a run whose trajectory block would not fit in
    memory: rows (one per control step; with ``timing.keep_rows``, twice the window: the block
    and the copy of the window it handed over last, from which the result gives its last rows)
    x columns x 8 bytes."""
    from ..loop.trajectory import Trajectory, run_size

    t = scenario.timing
    _, rows = run_size(t.duration, t.timestep, t.control_every)
    windowed = t.keep_rows is not None and t.keep_rows < rows
    kept = 2 * t.keep_rows if windowed else rows
    extras = (("u_cmd",) if actuator else ()) + (("y",) if sensor is not None else ())
    width = Trajectory(0, plant.n, len(controller.layer_names), extras=extras).width
    need, limit = kept * width * 8, trajectory_limit()
    if need <= limit:
        return
    if windowed:
        raise ScenarioError(source, "timing.keep_rows", f"a window of {t.keep_rows} rows of {width} values takes "
                            f"{_human(need)} (the block and the window it handed over last), more than the "
                            f"{_human(limit)} a run may hold in memory; keep at most {limit // (2 * width * 8)} rows")
    raise ScenarioError(
        source, "timing.duration",
        f"{t.duration:g} s at a control period of {t.period:g} s is {rows} rows of {width} "
        f"values: {_human(need)} in memory, more than the {_human(limit)} a run may hold; set timing.keep_rows "
        f"(e.g. 100000) to keep only the last rows in memory (the metrics and the recordings still take "
        f"every row), or shorten timing.duration",
    )


def _actuator(scenario: Scenario, ctx: BuildContext) -> act.ActuatorChain:
    stages: list[act.Stage] = []
    switch = 0  # physics steps into the control period at which the applied force changes
    for j, st in enumerate(scenario.actuator):
        stage, rest = registry.kind("actuator", st.type).builder(st, ctx, f"actuator.{j}")
        stages.append(stage)
        switch += rest
    every = scenario.timing.control_every
    if switch >= every:  # sub-period remainders that add up to whole periods
        stages.append(act.Delay(switch // every))
        switch %= every
    if ctx.stepped_plant is not None:  # last, the physical actuator's own limits (ctrlrange, ...)
        stages += act.model_stages(ctx.stepped_plant.model)
    return act.ActuatorChain(stages, switch)


def make_actuator(scenario: Scenario, source: str) -> act.ActuatorChain:
    """The chain of actuator stages, in the scenario's order, at the control period."""
    return _actuator(scenario, _context(scenario, source, 0))


def make_sensor(scenario: Scenario, plant: Plant, source: str) -> Sensor | None:
    """The measurement stage, or None when it would be exact (no noise, no quantization)."""
    cfg = scenario.sensors
    sigma = [s or 0.0 for s in per_state(cfg.noise, plant, source, "sensors.noise", {})]
    m = plant.model
    resolution = []
    for j in range(m.nv):
        hinge = int(m.jnt_type[m.dof_jntid[j]]) == 3  # mjJNT_HINGE
        if hinge:
            resolution.append(encoder_resolution(cfg.encoder_counts) if cfg.encoder_counts else 0.0)
        else:
            resolution.append(cfg.position_resolution or 0.0)
    if not any(sigma) and not any(resolution) and cfg.rates == "true":
        return None
    period = scenario.timing.period
    return Sensor(plant.T, sigma, resolution, scenario.seed, rates=cfg.rates, period=period, rate_filter=cfg.rate_filter)


def _events(scenario: Scenario, ctx: BuildContext) -> list:
    return [registry.kind("event", ev.type).builder(ev, ctx, f"events.{j}") for j, ev in enumerate(scenario.events)]


def make_events(scenario: Scenario, nominal: Plant, stepped: Plant, source: str) -> list:
    """Timed events compiled against the stepped plant (bodies by name, perturbed models)."""
    return _events(scenario, _context(scenario, source, nominal.n, nominal_plant=nominal, stepped_plant=stepped))



def _checks(scenario: Scenario, plant: Plant, source: str) -> tuple[list[Check], Over | None]:
    try:
        over = parse_over(scenario.expect)
        checks = parse_expectations(scenario.expect)
    except ValueError as exc:
        key, message = exc.args
        raise ScenarioError(source, f"expect.{key}", message) from None
    known = set(metric_names(plant))
    for check in checks:
        if check.key not in known:
            raise ScenarioError(source, f"expect.{check.key}", "unknown metric; expected one of " + ", ".join(sorted(known)))
    return checks, over


def make_controller(scenario: Scenario, plant: Plant, dbar: np.ndarray, source: str, scenario_dir: Path | None = None):
    """The scenario's controller on the nominal plant, and (A, B) when it used the linearization."""
    ctx = _context(scenario, source, plant.n, scenario_dir, nominal_plant=plant, dbar=dbar)
    controller = registry.kind("controller", scenario.controller.type).builder(scenario.controller, ctx)
    A, B = ctx.linearization() if ctx.linearized else (None, None)
    return controller, A, B
