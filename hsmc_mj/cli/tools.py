"""``linearize``, ``validate`` and ``bench``: a scenario's plant linearized, a scenario checked
without running it, the closed loop's cost against bare MuJoCo."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Optional

import numpy as np
import typer
from rich.table import Table

from ..errors import ScenarioError
from .guard import _guard, console
from .options import SetOption


#: |x_i| beyond which ``linearize --at`` refuses a state (MuJoCo's mjMAXVAL, 1e10)
LINEARIZE_BOUND = 1e10


@_guard
def linearize(
    scenario: Annotated[Path, typer.Argument(help="Scenario YAML file (its plant is linearized).")],
    at: Annotated[Optional[str], typer.Option("--at", help="State to linearize at, paper coordinates, comma separated (pi/6 allowed). Default: the origin.")] = None,
    set_: SetOption = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON instead of tables.")] = False,
    plant: Annotated[str, typer.Option("--plant", help="nominal: the model file, which the controller is designed on "
                                       "(a plug-in's context.A, B); stepped: the plant MuJoCo steps, as plant.perturb makes it.")] = "nominal",
) -> None:
    """A and B of x' = A x + B u in the paper's coordinates, from MuJoCo's f and b; with a
    single-layer surface, its sliding-mode poles. The nominal model's unless --plant stepped:
    where the scenario perturbs the plant MuJoCo steps, the output says which it is."""
    from ..controllers.single_layer import SingleLayerSMC, sliding_poles
    from ..plant.dynamics import Dynamics
    from ..plant.dynamics import linearize as lin
    from ..base.expr import ExpressionError, parse_number
    from ..plant.model import input_facts, state_names
    from ..scenario.runner import prepare

    if plant not in ("nominal", "stepped"):
        raise ScenarioError("--plant", None, f"expected nominal or stepped, got {plant!r}")
    setup, _ = prepare(scenario, set_)
    n = setup.nominal_plant.n
    x0 = None
    if at is not None:
        try:
            x0 = np.array([parse_number(v) for v in at.split(",")])
        except ExpressionError as exc:
            raise ScenarioError("--at", None, f"cannot read {at!r}: {exc}") from None
        if x0.size != 2 * n:
            raise ScenarioError("--at", None, f"expected {2 * n} comma-separated values, got {x0.size}")
        huge = [f"x{i + 1}" for i, v in enumerate(x0) if abs(v) > LINEARIZE_BOUND]
        if huge:
            raise ScenarioError("--at", None, f"{', '.join(huge)} beyond {LINEARIZE_BOUND:g} in magnitude: MuJoCo "
                                "treats such a state as blown up (its mjMAXVAL), so A and B would mean nothing")
    # a perturbed plant (plant.perturb; a parameter event's copy) is not the model the law knows
    perturbed = setup.stepped_plant is not setup.nominal_plant
    studied = setup.stepped_plant if plant == "stepped" else setup.nominal_plant
    A, B = lin(Dynamics(studied), x0)
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B))):
        raise ScenarioError("--at" if x0 is not None else str(scenario), None,
                            "the linearization is not finite at this state (the dynamics overflow there)")
    out = {"state_names": state_names(n), "at": (x0 if x0 is not None else np.zeros(2 * n)).tolist(), "A": A.tolist(), "B": B.tolist(),
           "plant": plant, "perturbed": perturbed, **input_facts(studied.model)}
    ctrl = setup.simulation.controller
    if isinstance(ctrl, SingleLayerSMC):
        poles = sliding_poles(A, B, ctrl.C)
        out["surface"] = ctrl.C.tolist()
        out["sliding_poles"] = [[float(p.real), float(p.imag)] for p in poles]
    if as_json:
        print(json.dumps(out, indent=2))
        return
    if perturbed:  # say which of the two models the numbers are of (before, nothing told them apart)
        other = ("the nominal model (the controller's): --plant nominal" if plant == "stepped"
                 else "the plant MuJoCo steps: --plant stepped")
        console.print(f"{scenario}: MuJoCo steps a perturbed plant (plant.perturb, or a parameter event's copy); "
                      f"these are the {'stepped plant' if plant == 'stepped' else 'nominal model'}'s A and B "
                      f"(for {other})", highlight=False, soft_wrap=True, markup=False)
    for table in _matrix_tables(A, B, state_names(n), f"{out['at']}"):
        console.print(table)
    console.print(_input_line(out["input"], out["actuator_range"]), highlight=False, soft_wrap=True, markup=False)
    if "surface" in out:
        console.print("surface C: " + ", ".join(f"{v:.4f}" for v in ctrl.C))
        console.print("sliding-mode poles: " + ", ".join(f"{complex(p):.4g}" for p in poles))


def _input_line(u: dict, bounds: list[float] | None) -> str:
    """B's unit in words: per unit of u, the target's force or torque itself, or the actuator's
    ctrl and what its target gets of it (:func:`hsmc_mj.palette.input_note`); and the range of u
    the actuator applies, beyond which MuJoCo clamps it and B no longer holds."""
    from ..palette import input_note

    if u["unit"] == "ctrl":
        note = input_note(u)
        what = f"u is the actuator's ctrl, a command{f' ({note})' if note else ''}"
    else:
        what = f"u is the {u['quantity']} [{u['unit']}] the {u.get('target', 'joint')} gets"
    said = f"B is per unit of u: {what}"
    if bounds is not None:
        said += f"; the model's actuator applies u within [{bounds[0]:g}, {bounds[1]:g}] (MuJoCo clamps it beyond)"
    return said


def _matrix_tables(A: np.ndarray, B: np.ndarray, names: list[str], at: str) -> list[Table]:
    """[A | B] as one table where it fits the console, else in blocks of columns, each whole
    (an 80-column log cut n = 4's entries to '664.…', '-0.00…': found by an audit)."""
    from ..base.console import fits

    columns = [*names, "B"]
    values = np.column_stack([A, B])
    for per in range(len(columns), 0, -1):
        blocks = [list(range(k, min(k + per, len(columns)))) for k in range(0, len(columns), per)]
        tables = []
        for b, cols in enumerate(blocks):
            part = "" if len(blocks) == 1 else f", columns {columns[cols[0]]}..{columns[cols[-1]]}"
            table = Table(title=f"A (x' = A x + B u) at {at}{part}")
            table.add_column("")
            for c in cols:
                table.add_column(columns[c], justify="right", no_wrap=True)
            for i, name in enumerate(names):
                table.add_row(f"{name}'", *[f"{values[i, c]:.6g}" for c in cols])
            tables.append(table)
        if per == 1 or fits(console, *tables):
            return tables
    return tables


@_guard
def validate(
    scenario: Annotated[Path, typer.Argument(help="Scenario YAML file.")],
    set_: SetOption = None,
) -> None:
    """Check a scenario's schema and its model without running it."""
    from ..scenario.runner import prepare

    setup, _ = prepare(scenario, set_)
    p = setup.nominal_plant
    sim = setup.simulation
    console.print(
        f"{scenario}: ok — {setup.scenario.name}: model {p.path.name} (n = {p.n}: {', '.join(p.names)}), "
        f"controller {setup.scenario.controller.type}, {sim.steps} steps of {sim.timestep:g} s "
        f"({sim.integrator}), {len(setup.checks)} expectations"
    )


def bench(ctx: typer.Context) -> None:
    """Closed-loop cost per step against bare MuJoCo stepping, per integrator and engine
    (options --repeats N, --seconds S, --no-scaling: ``hsmc-mj bench --help``)."""
    from .bench import main as bench_main

    raise typer.Exit(bench_main(list(ctx.args)))
