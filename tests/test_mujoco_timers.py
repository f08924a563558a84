"""MuJoCo's profiling timers are off while the compiled engine steps, and only then: MuJoCo's
own clock is back after the run, a callback someone else installed is left as it is, and
nested or concurrent blocks share one installation (hsmc_mj.loop.mujoco_timers)."""

from __future__ import annotations

import ctypes
import threading

import mujoco
import pytest

from hsmc_mj.scenario.runner import prepare

from conftest import SCENARIOS

STEP = int(mujoco.mjtTimer.mjTIMER_STEP)


def _run(engine: str, duration: float = 0.05):
    setup, _ = prepare(SCENARIOS / "paper_fig3.yaml", [f"timing.duration={duration}"])
    sim = setup.simulation
    sim.engine = engine
    result = sim.run()
    assert result.status == "completed", result.reason
    return sim, result


def test_a_compiled_run_steps_untimed_and_puts_mujocos_clock_back(compiled_engine):
    from hsmc_mj.loop import mujoco_timers

    assert mujoco.get_mjcb_time() is None
    sim, result = _run("compiled")
    assert result.engine == "compiled"
    timer = sim.data.timer[STEP]
    assert timer.number == sim.steps and timer.duration == 0.0  # timed by the callback's zeros
    assert mujoco.get_mjcb_time() is None and not mujoco_timers.active()  # MuJoCo's own clock again
    sim, result = _run("python")
    assert result.engine == "python"
    assert sim.data.timer[STEP].number == sim.steps and sim.data.timer[STEP].duration > 0.0


def test_a_time_callback_someone_installed_is_left_alone(compiled_engine):
    calls = []

    @ctypes.CFUNCTYPE(ctypes.c_double)
    def clock():
        calls.append(1)
        return float(len(calls))

    mujoco.set_mjcb_time(clock)
    try:
        sim, result = _run("compiled", duration=0.01)
        assert result.engine == "compiled"
        assert calls and mujoco.get_mjcb_time() is clock  # their clock timed the run, and stays
        assert sim.data.timer[STEP].duration > 0.0
    finally:
        mujoco.set_mjcb_time(None)


def test_nested_and_concurrent_blocks_put_the_clock_back_once_the_last_ends(compiled_engine):
    from hsmc_mj.loop.mujoco_timers import active, timers_off, zero_clock

    inside, leave = threading.Event(), threading.Event()

    def other():
        with timers_off():
            inside.set()
            assert leave.wait(60)

    with timers_off():
        assert mujoco.get_mjcb_time() is zero_clock() and active()
        worker = threading.Thread(target=other)
        worker.start()
        assert inside.wait(60)
        with timers_off():
            pass
        assert mujoco.get_mjcb_time() is zero_clock()  # the inner block's end kept it
    assert mujoco.get_mjcb_time() is zero_clock()  # the other thread's block still runs
    leave.set()
    worker.join(60)
    assert mujoco.get_mjcb_time() is None and not active()


def test_a_failing_block_puts_the_clock_back(compiled_engine):
    from hsmc_mj.loop.mujoco_timers import timers_off

    with pytest.raises(KeyboardInterrupt):
        with timers_off():
            raise KeyboardInterrupt
    assert mujoco.get_mjcb_time() is None


def test_without_the_callback_a_run_steps_with_mujocos_clock(compiled_engine, monkeypatch):
    """The callback is only a speed-up: where it cannot be made, the run steps as MuJoCo ships."""
    from hsmc_mj.loop import mujoco_timers

    def broken():
        raise RuntimeError("no compiler here")

    monkeypatch.setattr(mujoco_timers, "zero_clock", broken)
    sim, result = _run("compiled", duration=0.01)
    assert result.engine == "compiled" and sim.data.timer[STEP].duration > 0.0
    assert mujoco.get_mjcb_time() is None and not mujoco_timers.active()
