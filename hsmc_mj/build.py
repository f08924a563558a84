"""From a validated scenario to the objects of a run: plant, controller, disturbance, loop.

Every check that needs the model (vector lengths, the subsystem ordering, state names in
``limits``) happens here, before anything runs, and raises a ScenarioError (exit code 2).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .controllers.base import ControlUndefined
from .controllers.hsmc import HierarchicalSMC
from .controllers.single_layer import SingleLayerSMC, ackermann_surface
from .disturbances import Constant, Disturbance, PaperEq39, Profile, Sine, Step, UniformNoise
from .dynamics import Dynamics, linearize
from .errors import ModelError, ScenarioError
from .expectations import Check, parse_expectations
from .metrics import DEFAULT_TOLERANCE, metric_names
from .plant import Plant, state_names
from .resources import resolve_model_path
from .scenario import Scenario
from .simulation import DEFAULT_LIMITS, Observer, Simulation

__all__ = ["RunSetup", "build", "load_plant", "per_state"]


@dataclass
class RunSetup:
    scenario: Scenario
    source: str
    plant: Plant
    simulation: Simulation
    checks: list[Check]
    tolerances: list[float]
    A: np.ndarray | None = None
    B: np.ndarray | None = None


def load_plant(scenario: Scenario, source: str, scenario_dir: Path) -> Plant:
    cfg = scenario.plant
    path = resolve_model_path(cfg.model, scenario_dir)
    if path is None:
        raise ScenarioError(
            source, "plant.model",
            f"model file {cfg.model!r} not found (looked relative to {scenario_dir}, the working "
            "folder and the bundled models/)",
        )
    try:
        return Plant.from_file(path, cfg.coordinates, cfg.coordinate_map)
    except ModelError as exc:
        key = "plant.coordinate_map" if "map" in str(exc) else "plant.model"
        raise ScenarioError(source, key, f"{path.name}: {exc}") from None


def per_state(values: dict[str, float], plant: Plant, source: str, key: str, defaults: dict[str, float | None]) -> list[float | None]:
    """Resolve a {angle:, position:, rate:, x5:} mapping into one value per paper state."""
    names = state_names(plant.n)
    kinds = {"angle", "position", "rate"}
    for k in values:
        if k not in kinds and k not in names:
            raise ScenarioError(source, f"{key}.{k}", f"expected one of {', '.join(sorted(kinds))} or a state name {names[0]}..{names[-1]}")
    merged = {**defaults, **values}
    out = []
    for j, name in enumerate(names):
        kind = plant.kinds[j // 2] if j % 2 == 0 else "rate"
        out.append(merged.get(name, merged.get(kind)))
    return out


def _vector(values: list[float], n: int, source: str, key: str, what: str) -> np.ndarray:
    if len(values) != n:
        raise ScenarioError(source, key, f"expected {n} values ({what}), got {len(values)}")
    return np.asarray(values, dtype=float)


def _disturbance(scenario: Scenario, n: int, source: str) -> Disturbance:
    cfg = scenario.disturbance
    profiles: list[Profile] = []
    if cfg.enabled:
        for j, term in enumerate(cfg.terms):
            key = f"disturbance.terms.{j}"
            vec = lambda name: _vector(getattr(term, name), n, source, f"{key}.{name}", "one per paper coordinate")
            if term.type == "paper_eq39":
                profiles.append(PaperEq39(vec("offset"), vec("amplitude")))
            elif term.type == "constant":
                profiles.append(Constant(vec("value")))
            elif term.type == "step":
                profiles.append(Step(vec("value"), term.time, term.until))
            elif term.type == "sine":
                profiles.append(Sine(vec("amplitude"), term.frequency, term.phase))
            elif term.type == "uniform":
                profiles.append(UniformNoise(vec("amplitude")))
    bound = None
    if cfg.bound is not None:
        bound = _vector(cfg.bound, n, source, "disturbance.bound", "dbar, one per paper coordinate")
    return Disturbance(n, profiles, cfg.injection, bound)


def build(scenario: Scenario, source: str, scenario_dir: Path, observers: list[Observer] | None = None) -> RunSetup:
    plant = load_plant(scenario, source, scenario_dir)
    n = plant.n
    names = state_names(n)
    x0 = _vector(scenario.initial_state, 2 * n, source, "initial_state", f"the paper's state {names[0]}..{names[-1]}")
    disturbance = _disturbance(scenario, n, source)
    ctrl = scenario.controller
    dbar = disturbance.bound
    if ctrl.dbar is not None:
        dbar = _vector(ctrl.dbar, n, source, "controller.dbar", "one bound per paper coordinate")
    A = B = None
    sw = ctrl.switching
    if ctrl.type == "hsmc":
        ordering = ctrl.ordering if ctrl.ordering is not None else list(plant.names)
        unknown = [o for o in ordering if o not in plant.names]
        missing = [p for p in plant.names if p not in ordering]
        if unknown or missing or len(ordering) != n:
            problems = []
            if unknown:
                problems.append(f"unknown {unknown}")
            if missing:
                problems.append(f"missing {missing}")
            if len(ordering) != n and not (unknown or missing):
                problems.append("a subsystem appears twice")
            raise ScenarioError(
                source, "controller.ordering",
                f"expected each of the model's subsystems {list(plant.names)} exactly once ({'; '.join(problems)})",
            )
        c = _vector(ctrl.c, n, source, "controller.c", "one slope c_i per subsystem")
        lambdas = _vector(ctrl.lambdas, n - 1, source, "controller.lambdas", "lambda_1..lambda_{n-1}")
        controller = HierarchicalSMC(
            [plant.index(o) for o in ordering], c, lambdas, ctrl.k, ctrl.eta, dbar,
            ctrl.compensator, sw.function, sw.phi or 0.0, ctrl.singular_tol,
        )
    else:
        A, B = linearize(Dynamics(plant))
        if ctrl.surface is not None:
            C = _vector(ctrl.surface, 2 * n, source, "controller.surface", "C of eq. (40), one per state")
        else:
            if len(ctrl.poles) != 2 * n - 1:
                raise ScenarioError(source, "controller.poles", f"expected {2 * n - 1} sliding-mode poles (2n-1), got {len(ctrl.poles)}")
            try:
                C = ackermann_surface(A, B, ctrl.poles)
            except ValueError as exc:
                raise ScenarioError(source, "controller.poles", str(exc)) from None
        try:
            controller = SingleLayerSMC(A, B, C, ctrl.k, ctrl.eta, dbar, ctrl.compensator, sw.function, sw.phi or 0.0)
        except ControlUndefined as exc:
            raise ScenarioError(source, "controller.surface", str(exc)) from None

    limits_list = per_state(scenario.limits, plant, source, "limits", DEFAULT_LIMITS)
    limits = {j: v for j, v in enumerate(limits_list) if v is not None}
    tolerances = per_state(scenario.metrics.tolerance, plant, source, "metrics.tolerance", DEFAULT_TOLERANCE)

    try:
        checks = parse_expectations(scenario.expect)
    except ValueError as exc:
        key, message = exc.args
        raise ScenarioError(source, f"expect.{key}", message) from None
    known = set(metric_names(plant))
    for check in checks:
        if check.key not in known:
            raise ScenarioError(source, f"expect.{check.key}", "unknown metric; expected one of " + ", ".join(sorted(known)))

    t = scenario.timing
    sim = Simulation(
        plant, controller, disturbance, x0, t.duration, t.timestep, t.control_every,
        t.integrator, limits=limits, seed=scenario.seed, observers=observers,
    )
    return RunSetup(scenario, source, plant, sim, checks, tolerances, A, B)
