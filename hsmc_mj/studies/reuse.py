"""A worker's built variants: build a study variant once, then per run set only what changes.

Most of a short run's cost in a study is building it, not simulating it: reading and
validating the scenario (YAML, pydantic), compiling the MJCF, the controller's design (an
LQR's Riccati equation), the stages. A study's runs differ mostly in what its axes change per
run, the initial state and the seed, and share everything else (the variant: one controller
of an ROA map, one disturbance setting). So a worker keeps the runs it built, keyed by their
overrides *other than* the per-run keys (:data:`PER_RUN`), and for a run of a variant it holds
only sets those:

* ``initial_state.K``: the simulation's x0 (no builder reads the initial state);
* ``seed``: the simulation's seed (the disturbance's stream is drawn from it at every reset)
  and the sensor's; a controller built by a plug-in is handed the seed
  (``ControllerContext.seed``) and may keep state its reset misses, so it is built again;
* ``controller.FIELD`` or ``controller.FIELD.K`` of a built-in controller (a gain): its config
  is validated again by its own class and the controller alone is built again (with the
  variant's linearization of the nominal model), as a gain search (``hsmc-mj tune``) needs;
* ``plant.perturb.mass.BODY`` (a Monte Carlo's plants): the stepped model of those factors is
  compiled (from MuJoCo's spec of the file, parsed once: :func:`hsmc_mj.plant.perturbation.perturbed_model`)
  and its values copied into the variant's model, which then saves to the bytes the fresh
  build's does (:func:`~hsmc_mj.plant.perturbation.copy_model_values`), where the variant
  steps a model apart from the nominal one and no parameter change rewrites it mid-run;

then resets the MuJoCo data (``mj_resetData``: what a fresh ``MjData`` holds, so MuJoCo's
warning counters of the run before do not carry over) and runs. Each value goes through the
scenario schema's own field type (``Scenario.model_fields``), so x0 and the seed are what a
full build gives bit for bit (``tests/test_study_reuse.py`` compares every column of the
shipped studies' first runs built both ways, and a sweep of gains). Anything else (a length, a
duration, a kind installed by another package, a value the schema refuses) is a full build.
"""

from __future__ import annotations

import re
from pathlib import Path
from collections import OrderedDict
from dataclasses import dataclass
from typing import Annotated, Any

import mujoco
import numpy as np
from pydantic import TypeAdapter, ValidationError

from ..kinds import registry
from ..kinds.registry import BuildContext
from ..scenario.build import RunSetup
from ..scenario.runner import prepare
from ..base.safe_input import InputError, load_yaml
from ..plant.perturbation import Perturbation, PerturbationError, copy_model_values, perturbed_model
from ..scenario.schema import Scenario

__all__ = ["setup_for", "PER_RUN", "stats", "clear"]

#: the keys a run of a built variant may change: an entry of the initial state, the seed, and
#: a gain of a built-in controller (one of its fields, or an entry of one; not its type)
PER_RUN = re.compile(r"^(initial_state\.(\d+)|seed|controller\.(?!type$)([A-Za-z_]+(?:\.\d+)?)"
                     r"|plant\.perturb\.mass\.([^.]+))$")
#: variants a worker keeps (a study whose every run is another variant, e.g. a Monte Carlo of lengths
#: over masses, builds every run and keeps the last few)
KEEP = 16

_X0 = TypeAdapter(Annotated[Scenario.model_fields["initial_state"].annotation, Scenario.model_fields["initial_state"]])
_SEED = TypeAdapter(Annotated[int, *Scenario.model_fields["seed"].metadata])


@dataclass
class _Variant:
    setup: RunSetup
    resolved: dict
    replug: bool  # the controller is a plug-in's: it is built again for every run


_variants: OrderedDict[tuple, _Variant] = OrderedDict()
#: runs built fully / runs that reused a variant, in this process (tests read them)
stats = {"built": 0, "reused": 0}


def clear() -> None:
    _variants.clear()
    stats.update(built=0, reused=0)


def _split(overrides: list[str]) -> tuple[tuple, dict[int, Any], dict[str, Any], dict[str, Any], Any] | None:
    """(the variant's key, {K: initial_state.K's value}, {gain: value}, {body: mass factor},
    the seed's value or None), the values read as YAML like ``--set`` reads them; None if the
    per-run keys cannot be split off (an override that sets the whole initial state after an
    entry of it)."""
    rest: list[str] = []
    x0: dict[int, Any] = {}
    gains: dict[str, Any] = {}
    masses: dict[str, Any] = {}
    seed = None
    for assignment in overrides:
        key, sep, text = assignment.partition("=")
        match = PER_RUN.match(key.strip()) if sep else None
        head = key.strip().split(".")[0]
        if match is None:
            if (x0 and head == "initial_state") or (gains and head == "controller") or (masses and head == "plant"):
                return None  # it would override the per-run value set before it
            rest.append(assignment)
            continue
        try:
            value = _value(text)
        except InputError:
            return None
        if match.group(2) is not None:
            x0[int(match.group(2))] = value
        elif match.group(3) is not None:
            gains[match.group(3)] = value
        elif match.group(4) is not None:
            masses[match.group(4)] = value
        else:
            seed = value
    return (tuple(rest), tuple(sorted(x0)), tuple(gains), tuple(sorted(masses)), seed is not None), x0, gains, masses, seed


_values: dict[str, Any] = {}
_DECIMAL = re.compile(r"-?[0-9]+\.[0-9]+$")


def _value(text: str) -> Any:
    """``text`` read as ``--set`` reads it (YAML): a run's seed (digits: an int, no leading
    zero, which YAML 1.1 would read as octal) at once, other values once each (a grid's
    values repeat from run to run)."""
    if text.isdigit() and (text == "0" or text[0] != "0"):
        return int(text)
    if _DECIMAL.match(text):  # digits, a point, digits: YAML's float is Python's (a sampled factor)
        return float(text)
    if text not in _values:
        if len(_values) > 100_000:
            _values.clear()
        _values[text] = load_yaml(text)
    return _values[text]


def _own_kinds(setup: RunSetup) -> bool:
    """Whether every kind the run is built from, but its controller, is one of hsmc-mj's own
    (an installed kind's builder may read the seed or the initial state)."""
    s = setup.scenario
    used = [("disturbance", t.type) for t in s.disturbance.terms] + [("actuator", a.type) for a in s.actuator]
    used += [("event", e.type) for e in s.events]
    return all(registry.kind(group, name).origin == "built-in" for group, name in used)


def _plugged(setup: RunSetup) -> bool:
    kind = registry.kind("controller", setup.scenario.controller.type)
    return kind.origin != "built-in" or setup.scenario.controller.type == "python"


def setup_for(identity: str, base: str, overrides: list[str]) -> tuple[RunSetup, dict]:
    """The run's setup: a variant built for the study of fingerprint ``identity`` (its files
    and versions, :mod:`.identity`), with this run's initial state and seed, or a full build
    (``runner.prepare``; its ScenarioError propagates)."""
    split = _split(overrides)
    if split is not None:
        split = ((identity, split[0]),) + split[1:]
    held = _variants.get((base, split[0])) if split is not None else None
    if held is not None:
        _, x0, gains, masses, seed = split
        reused = _reuse(held, x0, gains, masses, seed)
        if reused is not None:
            _variants.move_to_end((base, split[0]))
            stats["reused"] += 1
            return reused
    setup, resolved = prepare(base, overrides)
    stats["built"] += 1
    if split is not None and _own_kinds(setup):
        _variants[(base, split[0])] = _Variant(setup, resolved, _plugged(setup))
        while len(_variants) > KEEP:
            _variants.popitem(last=False)
    return setup, resolved


def _gains(scenario: Scenario, gains: dict[str, Any]):
    """The scenario's controller config with ``gains`` ({field or field.K: value}) set, validated
    by its own class from what was set (``exclude_unset``: its checks see the fields given, as
    when the scenario was read); None if a path does not exist or a value is refused."""
    cfg = scenario.controller
    data = cfg.model_dump(exclude_unset=True)
    for path, value in gains.items():
        name, _, index = path.partition(".")
        if name not in type(cfg).model_fields:
            return None
        if index:
            entries = data.get(name, getattr(cfg, name))
            if not isinstance(entries, list) or int(index) >= len(entries):
                return None
            data[name] = list(entries)
            data[name][int(index)] = value
        else:
            data[name] = value
    try:
        return type(cfg).model_validate(data)
    except ValidationError:
        return None


def _reuse(v: _Variant, x0: dict[int, Any], gains: dict[str, Any], masses: dict[str, Any],
           seed: Any) -> tuple[RunSetup, dict] | None:
    """The variant's setup set to this run's x0, seed, gains and masses, or None (a full build
    decides)."""
    setup = v.setup
    scenario = setup.scenario
    update: dict[str, Any] = {}
    stepped = None
    if masses:
        perturbed = _perturbed(setup, masses)
        if perturbed is None:
            return None
        update["plant"], stepped = perturbed
    if gains:
        if v.replug:
            return None
        update["controller"] = _gains(scenario, gains)
        if update["controller"] is None:
            return None
    state = list(scenario.initial_state)
    if any(k >= len(state) for k in x0):
        return None
    for k, value in x0.items():
        state[k] = value
    try:
        state = _X0.validate_python(state)
        seed = scenario.seed if seed is None else _SEED.validate_python(seed)
    except ValidationError:
        return None  # the full build words the problem
    if isinstance(seed, bool) or not all(np.isfinite(state)):
        return None
    scenario = scenario.model_copy(update={"initial_state": state, "seed": seed, **update})
    sim = setup.simulation
    if v.replug or gains:
        # hsmc_mj.kinds.plugins hands the seed to the plug-in, and a plug-in may keep state
        # that its reset does not clear; gains are the controller's design: build it as a full
        # build would (a builder's refusal is worded by the full build)
        try:
            controller = _controller(setup, scenario)
        except Exception:  # noqa: BLE001 - the full build raises it again, attributed to its --set
            return None
        if len(controller.layer_names) != len(sim.controller.layer_names):
            return None  # another trajectory layout: a full build
        sim.controller = controller
    if stepped is not None:  # the stepped model becomes this run's plant, its options kept
        copy_model_values(sim.model, stepped)
    setup.scenario = scenario
    sim.x0 = np.asarray(state, dtype=float)
    sim.seed = seed
    if sim.sensor is not None:
        sim.sensor.seed = seed  # its generator is drawn again from the seed at every reset
    mujoco.mj_resetData(sim.model, sim.data)  # as a fresh MjData: no warnings, no warm start
    resolved = dict(v.resolved, initial_state=list(state), seed=seed)
    if gains:
        resolved["controller"] = scenario.controller.model_dump(mode="json")
    if masses:
        resolved["plant"] = scenario.plant.model_dump(mode="json")
    return setup, resolved


def _perturbed(setup: RunSetup, masses: dict[str, Any]):
    """(the scenario's plant config with these mass factors, the model MuJoCo compiles for it),
    or None: where the variant steps the nominal model itself or a parameter change rewrites
    its model mid-run, or a factor the schema or the model refuses (the full build words it)."""
    sim = setup.simulation
    if sim.shared_dynamics or sim._pristine is not None:
        return None
    plant = setup.scenario.plant
    perturb = plant.perturb
    try:
        cfg = type(perturb).model_validate({**perturb.model_dump(exclude_unset=True), "mass": {**perturb.mass, **masses}})
        model = perturbed_model(setup.nominal_plant.path, Perturbation.of(cfg))
    except (ValidationError, PerturbationError, ValueError):
        return None
    if not all(np.isfinite(a).all() for a in (model.body_mass, model.body_inertia, model.body_subtreemass)):
        return None  # what factors on masses can make infinite (the full build names the field)
    return plant.model_copy(update={"perturb": cfg}), model


def _controller(setup: RunSetup, scenario: Scenario):
    """The scenario's controller built as :func:`hsmc_mj.scenario.build.build` builds it, with
    the nominal model's linearization the variant's build computed (it does not depend on the
    seed or the initial state)."""
    ctx = BuildContext(scenario, setup.source, Path(setup.source).resolve().parent, setup.nominal_plant.n,
                       nominal_plant=setup.nominal_plant, dbar=setup.simulation.disturbance.bound)
    if setup.A is not None:
        ctx._linearization = (setup.A, setup.B)
    return registry.kind("controller", scenario.controller.type).builder(scenario.controller, ctx)
