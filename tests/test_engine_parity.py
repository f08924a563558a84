"""Every shipped scenario runs on the compiled engine, bit for bit the Python engine's run.

Over the files themselves (scenarios/*.yaml and scenarios/realism/*.yaml): the actuator chain
(saturation, delay), the sensors (noise, quantization, differenced rates), timed pushes and
parameter changes, perturbed plants, sampled control. Each run is cut short where it is long,
with every feature's effect inside the window (the events at 5 s: runs to 5.5 s). Then the
stages no shipped file uses (slew rate, lag, dead zone, a delay shorter than a control period,
position quantization, unfiltered differences) and their combinations, on n = 2, 3, 4 and
every integrator."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hsmc_mj.loop import kernel
from hsmc_mj.scenario.runner import prepare, run_setup

from conftest import SCENARIOS


@pytest.fixture(autouse=True)
def _needs_the_kernel():
    if (why := kernel.available()) is not None:  # asked at run time: collecting loads nothing
        pytest.skip(f"the compiled engine is not available: {why}")


#: simulated seconds per file (default 1 s): past the events at 5 s
DURATION = {"push_mid_run.yaml": 5.5, "mass_change_mid_run.yaml": 5.5}
FILES = sorted(SCENARIOS.glob("*.yaml")) + sorted((SCENARIOS / "realism").glob("*.yaml"))

STAGES = "[{type: slew_rate, rate: 20000}, {type: lag, tau: 0.002}, {type: dead_zone, width: 0.5}, {type: saturation, u_max: 250}]"
SENSE = "{noise: {angle: 1e-3, rate: 1e-2, position: 1e-3}, encoder_counts: 4096, position_resolution: 1e-4, rates: difference, rate_filter: 0}"
COMBINED = [
    ("paper_fig3.yaml", [f"actuator={STAGES}"]),
    ("paper_fig3.yaml", [f"actuator={STAGES}", "timing.integrator=euler"]),
    ("paper_fig3.yaml", [f"sensors={SENSE}", "timing.integrator=implicitfast"]),
    # a delay of 1.75 ms over a 1 ms control period on a 0.25 ms physics step: one period and
    # 3 physics steps (ActuatorChain.switch_steps)
    ("paper_fig3.yaml", ["timing.timestep=2.5e-4", "timing.control_period=1e-3", "actuator=[{type: delay, time: 1.75e-3}]"]),
    ("paper_fig3.yaml", ["timing.timestep=2.5e-4", "timing.control_period=1e-3", "timing.integrator=euler",
                         "actuator=[{type: delay, time: 0.5e-3}, {type: saturation, u_max: 200}]", f"sensors={SENSE}"]),
    ("paper_fig6_single_layer.yaml", ["sensors={noise: {angle: 1e-3}, encoder_counts: 4096}",
                                      "actuator=[{type: saturation, u_max: 80}, {type: delay, steps: 2}]"]),
    ("realism/lqr_small.yaml", ["sensors={rates: difference, rate_filter: 2e-3, encoder_counts: 8192}", "actuator=[{type: lag, tau: 0.005}]"]),
    ("realism/push_mid_run.yaml", ["timing.duration=5.2", "timing.integrator=euler", "sensors={noise: {angle: 1e-3}}",
                                   "actuator=[{type: delay, steps: 1}]"]),
    ("realism/mass_change_mid_run.yaml", ["timing.duration=5.2", "timing.integrator=implicitfast", f"actuator={STAGES}"]),
    ("cart_pendulum_hsmc.yaml", [f"sensors={SENSE}", f"actuator={STAGES}"]),
    ("cart_pendulum_hsmc.yaml", [f"sensors={SENSE}", f"actuator={STAGES}", "timing.integrator=implicit"]),
    ("cart_triple_pendulum_hsmc.yaml", [f"sensors={SENSE}", "actuator=[{type: delay, steps: 3}, {type: saturation, u_max: 300}]"]),
    ("cart_triple_pendulum_hsmc.yaml", ["timing.integrator=euler", "sensors={noise: {angle: 1e-3}}",
                                        "events=[{type: push, time: 0.3, body: upper_rod, force: [5, 0, 0], duration: 0.01}]"]),
]


def run(path: Path, overrides: list[str], engine: str):
    setup, resolved = prepare(path, overrides)
    sim = setup.simulation
    sim.engine = engine
    if engine == "compiled":
        assert kernel.eligible(sim) is None
    assert sim.engine_for_run() == engine
    return run_setup(setup, resolved)


def assert_same_run(path: Path, overrides: list[str]) -> None:
    py = run(path, overrides, "python")
    co = run(path, overrides, "compiled")
    assert (co.result.status, co.result.reason, co.result.steps) == (py.result.status, py.result.reason, py.result.steps)
    assert co.result.trajectory.extras == py.result.trajectory.extras
    assert co.result.trajectory.length == py.result.trajectory.length > 0
    assert np.array_equal(co.result.trajectory.block, py.result.trajectory.block, equal_nan=True)
    assert np.array_equal(co.result.final_state, py.result.final_state)
    assert co.metrics == py.metrics


@pytest.mark.parametrize("path", FILES, ids=[str(p.relative_to(SCENARIOS)) for p in FILES])
def test_every_shipped_scenario_runs_compiled_bit_for_bit(path):
    assert_same_run(path, [f"timing.duration={DURATION.get(path.name, 1.0)}"])


@pytest.mark.parametrize("name, overrides", COMBINED, ids=[f"{c[0]}{c[1]}" for c in COMBINED])
def test_every_stage_runs_compiled_bit_for_bit(name, overrides):
    assert_same_run(SCENARIOS / name, ["timing.duration=1", *overrides])


def test_a_window_of_rows_with_stages_and_events_runs_compiled_bit_for_bit():
    """A run that keeps 300 rows (the block handed over and refilled 18 times), a sensor whose
    draws come in blocks, an actuator chain and a push: the kernel's chunks end at the window,
    at the event and at the end of the draws; the result is still the Python run's."""
    assert_same_run(SCENARIOS / "realism" / "push_mid_run.yaml",
                    ["timing.duration=5.5", "timing.keep_rows=300", f"sensors={SENSE}", f"actuator={STAGES}"])


def test_an_undefined_law_at_the_measured_state_fails_alike():
    """The law is undefined at the state the sensor measured: both engines word it alike."""
    ov = ["timing.duration=1", "controller.singular_tol=0.05", "initial_state=[0.44, 0, 0.17, 0, 0, 0]",
          "sensors={noise: {angle: 1e-3}}"]
    py = run(SCENARIOS / "paper_fig3.yaml", ov, "python").result
    co = run(SCENARIOS / "paper_fig3.yaml", ov, "compiled").result
    assert py.status == co.status == "failed" and co.reason == py.reason and "b_i" in co.reason
    assert np.array_equal(co.trajectory.block, py.trajectory.block, equal_nan=True)
