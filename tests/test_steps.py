"""Seconds to physics steps: a run's length and its events' steps follow their documented
rules whatever the binary form of ``seconds / h`` (hsmc_mj.loop.steps). The references are
decimal arithmetic on the numbers as written, not the float quotient."""

from __future__ import annotations

from decimal import ROUND_CEILING, ROUND_HALF_UP, Decimal

import mujoco
import numpy as np
import pytest

from hsmc_mj.loop.events import Push, schedule
from hsmc_mj.scenario.runner import prepare, run_setup

from conftest import MODEL, SCENARIOS

FIG3 = SCENARIOS / "paper_fig3.yaml"


def decimal_steps(seconds: str, h: str, rounding) -> int:
    return int((Decimal(seconds) / Decimal(h)).to_integral_value(rounding=rounding))


# 0.0035 / 0.001 is 3.5000000000000004 and 0.0105 / 0.001 is 10.499999999999998: Python's
# round gave them 4 and 10 steps (halves to even, and either side of the half)
@pytest.mark.parametrize("duration", ["0.0035", "0.0105", "0.0025", "0.0045", "0.3", "0.0104", "0.0106"])
def test_a_runs_steps_are_its_duration_in_steps_a_half_rounded_up(duration):
    setup, resolved = prepare(FIG3, [f"timing.duration={duration}", "timing.timestep=0.001",
                                     "disturbance.enabled=false"])
    result = run_setup(setup, resolved).result
    expected = decimal_steps(duration, "0.001", ROUND_HALF_UP)
    assert result.status == "completed"
    assert result.steps == expected
    assert result.end_time == pytest.approx(expected * 0.001, abs=1e-12)


@pytest.mark.parametrize("time, duration", [("0.0024", "0.0012"), ("0.0025", "0.001"), ("0.003", "0.002"),
                                            ("0.0031", "0.0001"), ("0.0105", "0.0035")])
def test_a_push_acts_on_the_steps_that_start_within_it(time, duration):
    """events.schedule: a push acts on the steps k with t <= k h < t + duration, at least one."""
    model = mujoco.MjModel.from_xml_path(str(MODEL))
    data = mujoco.MjData(model)
    model.opt.timestep = 0.001
    push = Push(time=float(time), body=1, force=np.array([1.0, 0.0, 0.0]), duration=float(duration))
    (on, act_on), (off, act_off) = schedule([push], model, data, 0.001)
    first = decimal_steps(time, "0.001", ROUND_CEILING)
    end = max(first + 1, decimal_steps(str(Decimal(time) + Decimal(duration)), "0.001", ROUND_CEILING))
    assert (on, off) == (first, end)
    act_on()
    assert data.xfrc_applied[1, 0] == 1.0
    act_off()
    assert data.xfrc_applied[1, 0] == 0.0
