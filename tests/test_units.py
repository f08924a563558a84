"""Every number a run's or a study's summary prints says its unit (before: the metrics table,
the state table and a study's metric tables had none, and a plant without a cart printed
``ise.cart 0``). The units are the metrics' definitions (analysis.metrics.compute_metrics): a
settling time in s, an ISE of x_k in [x_k]² s, |u| in the actuator's force unit, its total
variation per second in that unit per s; a coordinate by its kind."""

from __future__ import annotations

import os
import re
import subprocess
from pathlib import Path

import pytest

from conftest import ROOT, SCENARIOS, hsmc_mj_command
from hsmc_mj.analysis.metrics import metric_unit


def test_the_units_follow_the_coordinates_kinds_and_the_input():
    cart = ("angle", "angle", "position")  # the paper's plant, a force on its cart
    expected = {"settle_time.x5": "s", "final.x1": "rad", "final.x2": "rad/s", "max_abs.x5": "m", "max_abs.x6": "m/s",
                "ise.x1": "rad² s", "ise.x5": "m² s", "ise.angles": "rad² s", "ise.cart": "m² s", "max_abs_u": "N",
                "chattering": "N/s", "max_abs_x5": "m", "status": None, "diverged": None, "passed": None}
    assert {k: metric_unit(k, cart, "N") for k in expected} == expected
    assert metric_unit("max_abs_u", ("angle", "angle"), "N m") == "N m"  # a torque at a hinge (the Acrobot)
    assert metric_unit("final.x3", ("position", "rotor"), "N") == "rad"  # TORA's rotor
    # where the plant is not known (a study over members), both alternatives
    assert metric_unit("final.x1") == "rad or m" and metric_unit("ise.x3") == "rad² s or m² s"
    assert metric_unit("max_abs_u") == "N or N m"


def test_every_metric_a_run_computes_is_in_the_one_table_with_its_unit_and_type():
    """The names ``expect:`` accepts, their units and a study's column types come from one
    table (analysis.metrics.METRICS; before, metric_unit parsed key prefixes beside the list in
    metric_names, and the study worker kept its own set of flags). A run's metrics (the paper's
    plant and the TORA's, its rotor included) are exactly the table's keys for its plant; each
    number has a unit, each status or flag none; a rate's ISE is not a metric (it had a unit)."""
    from hsmc_mj.analysis.metrics import metric_names, metric_of
    from hsmc_mj.scenario.runner import prepare, run_setup
    from hsmc_mj.studies.worker import metric_columns

    for scenario in (SCENARIOS / "paper_fig3.yaml", SCENARIOS / "class" / "tora_hsmc.yaml"):
        setup, resolved = prepare(scenario, ["timing.duration=0.05"])
        plant = setup.nominal_plant
        metrics = run_setup(setup, resolved).metrics
        assert list(metrics) and set(metrics) == set(metric_names(plant)), scenario
        for key, value in metrics.items():
            unit = metric_unit(key, plant.kinds, "N")
            kind = metric_of(key).type
            assert (unit is None) == (kind in ("bool", "str")), key
            assert kind == {bool: "bool", str: "str"}.get(type(value), "float"), key
        columns = metric_columns(plant)
        assert {k for k, t in columns.items() if t == "bool"} == {"diverged", "failed", "interrupted"}
    assert metric_of("ise.x2") is None and metric_unit("ise.x2", ("angle",)) is None
    assert metric_of("settle_time.x0") is None and metric_of("bogus") is None


def _summary(scenario) -> list[str]:
    env = dict(os.environ, COLUMNS="100", NO_COLOR="1", CI="1")
    done = subprocess.run([*hsmc_mj_command(), "run", str(scenario), "--record", "none", "--set", "timing.duration=0.3"],
                          env=env, capture_output=True, text=True, timeout=300)
    assert "Traceback" not in done.stderr and done.stdout, done.stderr
    return done.stdout.splitlines()


def _cells(line: str) -> list[str]:
    return [c.strip() for c in re.split(r"[│┃]", line)]


@pytest.mark.parametrize("scenario, states, metrics", [
    (SCENARIOS / "paper_fig3.yaml", ["rad", "rad/s", "rad", "rad/s", "m", "m/s"],
     {"max_abs_u": "N", "ise.angles": "rad² s", "ise.cart": "m² s", "chattering": "N/s", "chattering_late": "N/s"}),
    # the Acrobot: a motor at its elbow (a torque), no cart: no ise.cart row
    (SCENARIOS / "class" / "acrobot_hsmc.yaml", ["rad", "rad/s", "rad", "rad/s"],
     {"max_abs_u": "N m", "ise.angles": "rad² s", "chattering": "N m/s", "chattering_late": "N m/s"}),
    # the TORA: a cart and a free rotor, no angle: its ISE by kind
    (SCENARIOS / "class" / "tora_hsmc.yaml", ["m", "m/s", "rad", "rad/s"],
     {"max_abs_u": "N m", "ise.rotors": "rad² s", "ise.cart": "m² s", "chattering": "N m/s", "chattering_late": "N m/s"}),
    # dm_control's cart-pole, unmodified: gear 10, so u (ctrl in [-1, 1]) is a command, not the
    # cart's force (it said "max_abs_u 1 N" where the cart gets 10 N: found by two audits)
    (SCENARIOS / "class" / "dm_cartpole_hsmc.yaml", ["m", "m/s", "rad", "rad/s"],
     {"max_abs_u": "ctrl", "ise.angles": "rad² s", "ise.positions": "m² s", "chattering": "ctrl/s", "chattering_late": "ctrl/s"}),
    # the ball on its beam: a position that is not a cart
    (SCENARIOS / "class" / "ball_beam_hsmc.yaml", ["rad", "rad/s", "m", "m/s"],
     {"max_abs_u": "N m", "ise.angles": "rad² s", "ise.positions": "m² s", "chattering": "N m/s", "chattering_late": "N m/s"}),
])
def test_a_runs_summary_gives_each_number_its_unit(scenario, states, metrics):
    lines = _summary(scenario)
    [unit_row] = [_cells(line) for line in lines if _cells(line)[0] == "unit"]
    assert unit_row[1:] == states
    start = next(i for i, line in enumerate(lines) if line.strip() == "metrics")
    shown = {}
    for line in lines[start + 3:]:
        cells = _cells(line)
        if len(cells) != 3:
            break
        shown[cells[0]] = cells[2]
    assert shown == metrics


def test_a_studys_summary_says_its_metrics_units():
    from hsmc_mj.studies.summary import summarize, summary_markdown, units_line

    rows = [{"status": "completed", "success": True, "controller": "a", "settle_time.x1": 1.0, "max_abs_u": 3.0,
             "ise.angles": 0.1, "ise.cart": 0.2}]
    summary = summarize(rows, ["controller"], ["settle_time.x1", "max_abs_u", "ise.angles", "ise.cart"])
    assert units_line(summary) == "s (settle_time.x1); N or N m (max_abs_u); rad² s (ise.angles); m² s (ise.cart)"
    assert f"Units: {units_line(summary)}" in summary_markdown(summary, "study")


def test_the_ise_of_a_free_rotor_is_not_summed_with_the_angles():
    """A rotor turns freely (no band): the TORA's ise.angles was its rotor's ISE alone (8.1 rad² s
    of a 2 s run while the cart, the regulated coordinate, moved millimetres). By kind now, each
    the rectangle rule of eq. ise.xk over the run's rows."""
    import numpy as np

    import hsmc_mj

    report = hsmc_mj.run(SCENARIOS / "class" / "tora_hsmc.yaml", ["timing.duration=1"])
    m, rows = report.metrics, report.trajectory
    timing = report.raw.setup.scenario.timing
    period = timing.control_period or timing.timestep  # default: a control step every physics step
    rotor = float(np.sum(rows["x3"].to_numpy()[:-1] ** 2) * period)  # the end row is the endpoint, no term
    cart = float(np.sum(rows["x1"].to_numpy()[:-1] ** 2) * period)
    assert m["ise.angles"] == 0.0 and rotor > 0.1
    np.testing.assert_allclose([m["ise.rotors"], m["ise.cart"], m["ise.positions"]], [rotor, cart, cart], rtol=1e-9)


def _dm_control_model(name: str) -> Path:
    import dm_control

    return Path(dm_control.__file__).parent / "suite" / name


@pytest.mark.parametrize("xml", [ROOT / "models" / "cart_pendulum.xml", _dm_control_model("cartpole.xml"),
                                 _dm_control_model("acrobot.xml")], ids=["cart_pendulum", "dm_cartpole", "dm_acrobot"])
def test_a_geared_motors_input_is_a_command_and_says_what_the_joint_gets(xml):
    """What the joint gets per unit of u, from MuJoCo itself (qfrc_actuator at ctrl = 1), is
    what input_quantity and its note say: u itself where gear and gain are 1, else a command."""
    import mujoco

    from hsmc_mj.palette import input_note
    from hsmc_mj.plant.model import input_quantity

    model = mujoco.MjModel.from_xml_path(str(xml))
    data = mujoco.MjData(model)
    data.ctrl[0] = 1.0
    mujoco.mj_forward(model, data)
    joint = model.actuator_trnid[0, 0]
    per_u = float(data.qfrc_actuator[model.jnt_dofadr[joint]])
    joint_unit = "N" if model.jnt_type[joint] == mujoco.mjtJoint.mjJNT_SLIDE else "N m"
    u = input_quantity(model)
    if per_u == 1.0:
        assert u["unit"] == joint_unit and input_note(u) == ""
    else:
        assert u["unit"] == "ctrl" and input_note(u) == f"joint gets {per_u:g} u [{joint_unit}]", (u, per_u)
