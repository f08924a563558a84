"""From a validated scenario to the objects of a run: plant, controller, disturbance, loop.

Every check that needs the model (vector lengths, the subsystem ordering, state names in
``limits``, b_i at the origin, body and joint names of perturbations) happens here, before
anything runs, and raises a ScenarioError (exit code 2).

Two plants: the *nominal* one, loaded from the file, is what the controller knows (its f, b,
its linearization); the *stepped* one is what MuJoCo integrates. They are the same object
unless ``plant.perturb`` or a parameter event asks for a mismatch; then the stepped plant is
compiled from the same file with PyMJCF (:mod:`hsmc_mj.perturbation`).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import actuators as act
from .controllers.base import ControlUndefined
from .controllers.hsmc import HierarchicalSMC, gains_from_surface
from .controllers.lqr import LQR, lqr_gain
from .controllers.single_layer import SingleLayerSMC, ackermann_surface
from .disturbances import Constant, Disturbance, PaperEq39, Profile, Sine, Step, UniformNoise
from .dynamics import Dynamics, linearize
from .errors import ModelError, ScenarioError
from .events import ParameterChange, Push
from .expectations import Check, Over, parse_expectations, parse_over
from .metrics import DEFAULT_TOLERANCE, MetricsAccumulator, metric_names
from .perturbation import Perturbation, PerturbationError, perturbed_model
from .plant import Plant, state_names
from .resources import resolve_model_path
from .scenario import PerturbConfig, Scenario
from .sensors import Sensor, encoder_resolution
from .simulation import DEFAULT_LIMITS, Observer, Simulation

__all__ = ["RunSetup", "build", "load_plant", "per_state", "stepped_plant", "make_controller",
           "make_actuator", "make_sensor", "make_events"]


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
    nominal: Plant | None = None  # what the controller knows (``plant`` is what MuJoCo steps)
    over: Over | None = None  # expect.over: the checks are claims over this many seeds


#: the trajectory block a run may hold in memory (every row, unless ``timing.keep_rows``)
MAX_TRAJECTORY_BYTES = 2 << 30


def load_plant(scenario: Scenario, source: str, scenario_dir: Path) -> Plant:
    from .mujoco_log import install

    install()  # MuJoCo's warnings to stderr, never a MUJOCO_LOG.TXT in the working folder
    cfg = scenario.plant
    if "\x00" in cfg.model:
        raise ScenarioError(source, "plant.model", "the path holds a NUL character")
    path = resolve_model_path(cfg.model, scenario_dir)
    if path is None:
        odd = _not_a_file(cfg.model, scenario_dir)
        raise ScenarioError(
            source, "plant.model",
            odd or f"model file {cfg.model!r} not found (looked relative to {scenario_dir}, the working "
            "folder and the bundled models/)",
        )
    try:
        return Plant.from_file(path, cfg.coordinates, cfg.coordinate_map)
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


def _perturbation(cfg: PerturbConfig) -> Perturbation:
    return Perturbation(
        dict(cfg.mass), dict(cfg.length), dict(cfg.damping), dict(cfg.frictionloss),
        cfg.rail_friction, cfg.rail_damping, cfg.gravity,
    )


def _compile_perturbed(nominal: Plant, cfg: PerturbConfig, source: str, prefix: str) -> Plant:
    try:
        model = perturbed_model(nominal.path, _perturbation(cfg), prefix)
    except PerturbationError as exc:
        key, message = exc.args
        raise ScenarioError(source, key, message) from None
    except ValueError as exc:  # MuJoCo rejects the perturbed model (e.g. a zero mass)
        raise ScenarioError(source, prefix, f"MuJoCo cannot compile the perturbed model: {str(exc).strip()}") from None
    try:
        return Plant.from_model(model, nominal.path, list(nominal.names), nominal.T)
    except ModelError as exc:  # e.g. a factor that makes a mass infinite
        raise ScenarioError(source, prefix, f"the perturbed model: {exc}") from None


def stepped_plant(scenario: Scenario, nominal: Plant, source: str) -> Plant:
    """The plant MuJoCo steps: the nominal one, or a PyMJCF-perturbed copy of the same file when
    ``plant.perturb`` is set or a parameter event will rewrite it during the run."""
    perturb = scenario.plant.perturb
    changes = any(ev.type == "parameter" for ev in scenario.events)
    if perturb == PerturbConfig() and not changes:
        return nominal
    return _compile_perturbed(nominal, perturb, source, "plant.perturb")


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
    """The scenario's d(t) and its bound dbar. ``enabled: false`` changes the plant only: the
    terms still give dbar (a design constant of the controller in the paper, eq. 18/24), so
    the compensator is the one designed for the disturbance that was switched off."""
    cfg = scenario.disturbance
    if not cfg.enabled:
        try:  # the bound of the terms switched off; terms that do not fit this plant bound nothing
            bound = _disturbance(scenario.model_copy(update={"disturbance": cfg.model_copy(update={"enabled": True})}),
                                 n, source).bound
        except ScenarioError:
            bound = np.zeros(n) if cfg.bound is None else _vector(
                cfg.bound, n, source, "disturbance.bound", "dbar, one per paper coordinate")
        return Disturbance(n, [], cfg.injection, bound)
    profiles: list[Profile] = []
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
    if cfg.bound is not None:
        bound = _vector(cfg.bound, n, source, "disturbance.bound", "dbar, one per paper coordinate")
    else:
        bound = sum((p.bound for p in profiles), np.zeros(n))
    return Disturbance(n, profiles, cfg.injection, bound)


def build(scenario: Scenario, source: str, scenario_dir: Path, observers: list[Observer] | None = None) -> RunSetup:
    plant = load_plant(scenario, source, scenario_dir)
    n = plant.n
    names = state_names(n)
    x0 = _vector(scenario.initial_state, 2 * n, source, "initial_state", f"the paper's state {names[0]}..{names[-1]}")
    disturbance = _disturbance(scenario, n, source)
    controller, A, B = make_controller(scenario, plant, disturbance.bound, source)
    plant_stepped = stepped_plant(scenario, plant, source)
    actuator = make_actuator(scenario, source)
    sensor = make_sensor(scenario, plant, source)
    events = make_events(scenario, plant, plant_stepped, source)
    limits_list = per_state(scenario.limits, plant, source, "limits", DEFAULT_LIMITS)
    limits = {j: v for j, v in enumerate(limits_list) if v is not None}
    tolerances = per_state(scenario.metrics.tolerance, plant, source, "metrics.tolerance", DEFAULT_TOLERANCE)

    checks, over = _checks(scenario, plant, source)
    t = scenario.timing
    _check_memory(scenario, plant, controller, actuator, sensor, source)
    sim = Simulation(
        plant_stepped, controller, disturbance, x0, t.duration, t.timestep, t.control_every,
        t.integrator, nominal=plant, limits=limits, seed=scenario.seed, observers=observers,
        actuator=actuator, sensor=sensor, events=events, keep_rows=t.keep_rows,
        accumulator=MetricsAccumulator(2 * plant.n, tolerances, t.duration) if t.keep_rows else None,
    )
    return RunSetup(scenario, source, plant, sim, checks, tolerances, A, B, nominal=plant, over=over)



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
    memory: rows (one per control step, or ``timing.keep_rows``) x columns x 8 bytes."""
    from .simulation import Trajectory

    t = scenario.timing
    steps = int(round(t.duration / t.timestep))
    rows = (steps + t.control_every - 1) // t.control_every
    kept = rows if t.keep_rows is None else min(rows, t.keep_rows)
    extras = (("u_cmd",) if actuator else ()) + (("y",) if sensor is not None else ())
    width = Trajectory(0, plant.n, len(controller.layer_names), extras=extras).width
    need, limit = kept * width * 8, trajectory_limit()
    if need <= limit:
        return
    if t.keep_rows is not None and t.keep_rows < rows:
        raise ScenarioError(source, "timing.keep_rows", f"a window of {t.keep_rows} rows of {width} values takes "
                            f"{_human(need)}, more than the {_human(limit)} a run may hold in memory; keep at most "
                            f"{limit // (width * 8)} rows")
    raise ScenarioError(
        source, "timing.duration",
        f"{t.duration:g} s at a control period of {t.control_every * t.timestep:g} s is {rows} rows of {width} "
        f"values: {_human(need)} in memory, more than the {_human(limit)} a run may hold; set timing.keep_rows "
        f"(e.g. 100000) to keep only the last rows in memory (the metrics and the recordings still take "
        f"every row), or shorten timing.duration",
    )


def _gains_from_poles(plant: Plant, poles, order: list[int], source: str):
    n = plant.n
    if len(poles) != 2 * n - 1:
        raise ScenarioError(source, "controller.poles", f"expected {2 * n - 1} sliding-mode poles (2n-1), got {len(poles)}")
    A, B = linearize(Dynamics(plant))
    try:
        c, lambdas = gains_from_surface(ackermann_surface(A, B, poles), order)
    except ValueError as exc:
        raise ScenarioError(source, "controller.poles", str(exc)) from None
    if min(c) <= 0:
        raise ScenarioError(source, "controller.poles", f"these poles give slopes c = {c}; eq. (3) needs every c_i > 0")
    return c, lambdas


def make_actuator(scenario: Scenario, source: str) -> act.ActuatorChain:
    """The chain of actuator stages, in the scenario's order, at the control period."""
    period = scenario.timing.control_every * scenario.timing.timestep
    steps_run = int(round(scenario.timing.duration / scenario.timing.timestep))
    control_steps = (steps_run + scenario.timing.control_every - 1) // scenario.timing.control_every
    stages: list[act.Stage] = []
    switch = 0  # physics steps into the control period at which the applied force changes
    for j, st in enumerate(scenario.actuator):
        if st.type == "saturation":
            stages.append(act.Saturation(st.u_max))
        elif st.type == "slew_rate":
            stages.append(act.SlewRate(st.rate, period))
        elif st.type == "lag":
            stages.append(act.Lag(st.tau, period))
        elif st.type == "delay":
            steps = st.steps
            if steps is None:  # a time: whole control periods, and physics steps of a period
                h, every = scenario.timing.timestep, scenario.timing.control_every
                ratio = st.time / h
                if abs(ratio - round(ratio)) > 1e-6:
                    raise ScenarioError(source, f"actuator.{j}.time", f"{st.time} s is not a whole number of physics "
                                        f"steps ({h:g} s); delays are resolved to the physics step")
                if ratio > 1e15:
                    raise ScenarioError(source, f"actuator.{j}.time", f"{st.time:g} s is longer than the run "
                                        f"({scenario.timing.duration:g} s)")
                steps, rest = divmod(int(round(ratio)), every)
                switch += rest
            if steps > control_steps:
                key = f"actuator.{j}.steps" if st.steps is not None else f"actuator.{j}.time"
                raise ScenarioError(source, key, f"a delay of {steps} control steps is longer than the run "
                                    f"({control_steps} control steps): the command would never arrive")
            stages.append(act.Delay(steps))
        elif st.type == "dead_zone":
            stages.append(act.DeadZone(st.width))
    every = scenario.timing.control_every
    if switch >= every:  # sub-period remainders that add up to whole periods
        stages.append(act.Delay(switch // every))
        switch %= every
    return act.ActuatorChain(stages, switch)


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
    period = scenario.timing.control_every * scenario.timing.timestep
    return Sensor(plant.T, sigma, resolution, scenario.seed, rates=cfg.rates, period=period, rate_filter=cfg.rate_filter)


def make_events(scenario: Scenario, nominal: Plant, stepped: Plant, source: str) -> list:
    """Timed events compiled against the stepped plant (bodies by name, perturbed models)."""
    import mujoco

    events = []
    duration, h = scenario.timing.duration, scenario.timing.timestep
    # an event after the run's end never happens (a run shortened with --set); its time is held
    # at one step past the end, so that its step index stays a small integer (time: 1e308)
    never = duration + h
    for j, ev in enumerate(scenario.events):
        time = min(ev.time, never)
        if ev.type == "push":
            body = mujoco.mj_name2id(stepped.model, mujoco.mjtObj.mjOBJ_BODY, ev.body)
            if body < 0:
                names = [mujoco.mj_id2name(stepped.model, mujoco.mjtObj.mjOBJ_BODY, i) for i in range(1, stepped.model.nbody)]
                raise ScenarioError(source, f"events.{j}.body", f"the model has no body {ev.body!r}; its bodies: {', '.join(names)}")
            if len(ev.force) != 3:
                raise ScenarioError(source, f"events.{j}.force", f"expected 3 values (a Cartesian force in N), got {len(ev.force)}")
            # a push that outlasts the run acts until its end: the same steps, a bounded count
            events.append(Push(time, body, np.asarray(ev.force, dtype=float), min(ev.duration, never)))
        else:
            changed = _compile_perturbed(nominal, ev.perturb, source, f"events.{j}.perturb")
            events.append(ParameterChange(time, changed.model))
    return events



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


def _b_at_origin_nonzero(plant: Plant, order: list[int], tol: float, source: str) -> None:
    """Eq. (6) divides by every b_i: the HSMC is undefined where one vanishes, and the origin is
    where it must work."""
    b = np.abs(np.array(Dynamics(plant).at_state(np.zeros(2 * plant.n))[1]))
    small = [plant.names[i] for i in order if b[i] <= tol * b.max()]
    if b.max() == 0.0 or small:
        raise ScenarioError(
            source, "plant.model",
            f"{plant.path.name}: b_i vanishes at the origin for {small or list(plant.names)} "
            f"(b(0) = {[float(f'{v:.4g}') for v in b]}): the force u does not reach "
            "that subsystem, so u_eq,i of eq. (6) is undefined; eq. (1) needs every b_i != 0",
        )


def make_controller(scenario: Scenario, plant: Plant, dbar: np.ndarray, source: str):
    """The scenario's controller on the nominal plant, and (A, B) when it uses the linearization."""
    n = plant.n
    ctrl = scenario.controller
    if getattr(ctrl, "dbar", None) is not None:
        dbar = _vector(ctrl.dbar, n, source, "controller.dbar", "one bound per paper coordinate")
    A = B = None
    if ctrl.type == "lqr":
        A, B = linearize(Dynamics(plant))
        if ctrl.Q and isinstance(ctrl.Q[0], list):
            Q = np.asarray(ctrl.Q, dtype=float)
            if Q.shape != (2 * n, 2 * n):
                raise ScenarioError(source, "controller.Q", f"expected a {2 * n}x{2 * n} matrix or {2 * n} diagonal weights")
            if not np.allclose(Q, Q.T) or np.min(np.linalg.eigvalsh(Q)) < -1e-12:
                raise ScenarioError(source, "controller.Q", "expected a symmetric positive semidefinite matrix")
        else:
            Q = np.diag(_vector(ctrl.Q, 2 * n, source, "controller.Q", "diagonal weights, one per state x1..x2n"))
        try:
            K, P = lqr_gain(A, B, Q, ctrl.R)
        except ValueError as exc:
            raise ScenarioError(source, "controller.Q", str(exc)) from None
        return LQR(K, P), A, B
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
        order = [plant.index(o) for o in ordering]
        _b_at_origin_nonzero(plant, order, ctrl.singular_tol, source)
        if ctrl.poles is not None:
            c, lambdas = _gains_from_poles(plant, ctrl.poles, order, source)
        else:
            c = _vector(ctrl.c, n, source, "controller.c", "one slope c_i per subsystem")
            lambdas = _vector(ctrl.lambdas, n - 1, source, "controller.lambdas", "lambda_1..lambda_{n-1}")
        controller = HierarchicalSMC(
            order, c, lambdas, ctrl.k, ctrl.eta, dbar,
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
    return controller, A, B