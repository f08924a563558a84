"""Closed-loop cost per step against the floor of bare MuJoCo stepping, measured side by side.

    hsmc-mj bench [--repeats 5] [--seconds 2] [--no-scaling]   (also: python bench/closed_loop.py)

For the paper's model and each integrator (Euler, implicitfast, RK4) at the default timestep,
in this one process:

* floor: a bare ``mj_step`` loop over the same number of steps, same model and integrator,
  as MuJoCo ships (the Python engine's floor), and ``untimed``: the same loop with MuJoCo's
  profiling timers off, as the compiled engine steps (:mod:`hsmc_mj.loop.mujoco_timers`; the
  timers' clock reads are a third of this small model's step), the compiled engine's floor;
* closed loop: HSMC + compensator + the paper's disturbances, no recording, with each engine:
  ``python`` (the pure-Python loop) and ``compiled`` (hsmc_mj.loop.kernel, numba; when installed);
* realism scenarios (``REALISM``: the actuator chain, sensors, timed events, a perturbed plant,
  sampled control), RK4 and Euler: the floors of the scenario's own stepped model at its own
  timestep, the Python and the compiled engine, and the compiled engine's ratio to its
  (untimed) floor against ``REALISM_TARGETS`` (a run with events lasts past its last event);
* closed loop with recording: the paper's 10 s run with both recorders at the default
  logging rate (every control step) against the same run without, on each engine.

Prints microseconds per step (median of the repeats) and the ratio to the floor; with the
compiled engine also the floor without Python (the same ``mj_step`` loop compiled) and the
compiled loop's ratio to it, which is the controller's own cost. Then the
scaling: cost per step for run lengths 1 s, 10 s, 100 s (it must stay flat: cost grows linearly)
with the peak traced memory of the run, keeping every row (memory grows with the run) and
keeping a window of rows (``timing.keep_rows``: flat), and for the n = 2, 3, 4 models.
The machines are noisy: every figure is a median, and ratios are taken within one run.
"""

from __future__ import annotations

import argparse
import copy
import math
import os
import statistics
import tempfile
import time
import tracemalloc
from pathlib import Path

import mujoco

from ..scenario.runner import prepare, run_setup
from ..loop.simulation import INTEGRATORS

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "scenarios" / "paper_fig3.yaml"
TARGETS = {"rk4": 2.0, "euler": 3.0, "implicitfast": None}
#: rows kept by the window runs of the run-length table
WINDOW = 4096
#: the realism rows: scenarios/realism/<name>.yaml (the ones that diverge early, saturation_50N
#: and delay_5ms, are measured from their smaller initial tilt, where they run to the end)
REALISM = ("saturation_50N_smaller_tilt", "delay_5ms_small", "sensor_noise", "encoder_rates", "push_mid_run",
           "mass_change_mid_run", "sampled_1kHz_over_10kHz")
#: the compiled engine's cost per step on a realism scenario, at most this times its untimed floor
REALISM_TARGETS = {"rk4": 1.3, "euler": 1.5}
#: the target column's header: the ratio the targets apply to (the compiled engine's, against its untimed floor)
TARGET_HEADER = "target comp/untimed"
#: each ratio column's header: what it divides
RATIOS = {"py/floor": "python us / floor us", "comp/untimed": "compiled us / untimed us",
          "comp/C": "compiled us / C floor us"}


def legend(ratios) -> str:
    """The lines under a loop table: what its ratio columns divide, what its target column says."""
    return (", ".join(f"{r} = {RATIOS[r]}" for r in ratios) + ";\n"
            f"{TARGET_HEADER}: the largest comp/untimed allowed, met or NOT met by the row's comp/untimed as "
            "printed (n/a: no compiled engine)")


def target_cell(ratio: float | None, target: float | None) -> str:
    """A target column's cell, 12 characters: the target and whether ``ratio`` (the row's
    comp/untimed; None without the compiled engine: n/a) meets it, i.e. is at most it as printed
    (2 decimals)."""
    if target is None:
        return f"{'—':>4}{'':8}"
    verdict = "n/a" if ratio is None else "met" if round(ratio, 2) <= target else "NOT met"
    return f"{target:>3.1f}x {verdict:<7}"


def load_average() -> str:
    """The 1, 5 and 15 minute load averages (what else shares the cores while the bench runs)."""
    try:
        return "/".join(f"{v:.1f}" for v in os.getloadavg())
    except OSError:
        return "unknown"


def floor_us(model_path: Path, integrator: str, timestep: float, steps: int, untimed: bool = False) -> float:
    """A bare ``mj_step`` loop's cost per step [us] of the model at ``model_path``; ``untimed``:
    with MuJoCo's profiling timers off, as the compiled engine steps (:mod:`hsmc_mj.loop.mujoco_timers`)."""
    return model_floor_us(mujoco.MjModel.from_xml_path(str(model_path)), integrator, timestep, steps, untimed)


def model_floor_us(model: mujoco.MjModel, integrator: str, timestep: float, steps: int,
                   untimed: bool = False) -> float:
    """:func:`floor_us` on a copy of a built model (a scenario's stepped plant, perturbed or not)."""
    model = copy.copy(model)
    model.opt.integrator = INTEGRATORS[integrator]
    model.opt.timestep = timestep
    data = mujoco.MjData(model)
    data.qpos[1] = 0.3  # a moving state, not a resting one
    step = mujoco.mj_step
    with _timers(untimed):
        start = time.perf_counter()
        for _ in range(steps):
            step(model, data)
        return (time.perf_counter() - start) / steps * 1e6


def _timers(untimed: bool):
    """MuJoCo stepped as the compiled engine steps it (``untimed``: its profiling timers off)
    or as the Python engine does (as shipped)."""
    from ..loop.driver import Engine

    return Engine(untimed).stepping()


_stepper = None


def compiled_floor_us(model_path: Path, integrator: str, timestep: float, steps: int) -> float:
    """The floor without Python: the same bare ``mj_step`` loop in compiled code (numba calling
    libmujoco, with MuJoCo's timers off, as the compiled engine does). The closed loop's own
    cost is its time above this."""
    global _stepper
    if _stepper is None:
        from numba import njit, types

        from ..compilable import load_native

        load_native()  # loads libmujoco into llvm's symbol space
        mj_step = types.ExternalFunction("mj_step", types.void(types.uintp, types.uintp))

        @njit(nogil=True)
        def stepper(mp, dp, steps):
            for _ in range(steps):
                mj_step(mp, dp)

        _stepper = stepper
    model = mujoco.MjModel.from_xml_path(str(model_path))
    model.opt.integrator = INTEGRATORS[integrator]
    model.opt.timestep = timestep
    data = mujoco.MjData(model)
    data.qpos[1] = 0.3
    _stepper(model._address, data._address, 1)  # compiled on the first call
    with _timers(True):  # as the compiled engine steps
        start = time.perf_counter()
        _stepper(model._address, data._address, steps)
        return (time.perf_counter() - start) / steps * 1e6


def closed_loop_us(overrides: list[str], engine: str = "python", scenario: Path = SCENARIO) -> tuple[float, int]:
    """Microseconds per physics step of the closed loop of one run without recording (its
    ``Simulation.run``: the steps, the law, the stages, the rows), and its steps. Judging the run
    afterwards (its metrics and checks, ~0.2 us a step of a 2 s run) is a cost per run, not per
    step: the studies' figures (bench/study_floor.py) include it."""
    setup, _ = prepare(scenario, overrides)
    setup.simulation.engine = engine
    steps = setup.simulation.steps
    start = time.perf_counter()
    setup.simulation.run()
    return (time.perf_counter() - start) / steps * 1e6, steps


def run_s(overrides: list[str], record: tuple[str, ...] = (), out: Path | None = None, engine: str = "python") -> float:
    """Wall time of one run of the paper's scenario [s]: the recorder's creation (its files)
    and the run, which ends once every recording is written."""
    setup, resolved = prepare(SCENARIO, overrides)
    setup.simulation.engine = engine
    prepared = time.perf_counter()
    if record:
        from hsmc_mj.recorders import make_recorder

        make_recorder(setup, resolved, out, record)
    run_setup(setup, resolved)
    return time.perf_counter() - prepared


def median_of(fn, repeats: int) -> float:
    return statistics.median(fn() for _ in range(repeats))


def medians(fns, repeats: int) -> list[float]:
    """The median of each measurement, taken in turn within each repeat (interleaved, so that
    drifts of the machine hit them all alike)."""
    samples = [[] for _ in fns]
    for _ in range(repeats):
        for out, fn in zip(samples, fns):
            out.append(fn())
    return [statistics.median(v) for v in samples]


def realism_table(seconds: float, repeats: int, compiled: bool) -> None:
    """The realism rows: per scenario and integrator, the medians of the floors (its stepped
    model, its timestep; as shipped and untimed) and of each engine, and each engine's ratio
    to its floor."""
    print(f"\nrealism scenarios, median of {repeats}: each runs {seconds:g} s (--seconds), one with events "
          "to 1 s past its last event if that is later (duration s: the run's own)")
    header = f"{'scenario':<30}{'integrator':<11}{'duration s':>12}{'floor us':>10}{'python us':>11}{'py/floor':>10}"
    if compiled:
        header += f"{'untimed us':>12}{'compiled us':>13}{'comp/untimed':>14}"
    print(header + f"{TARGET_HEADER:>21}")
    for name in REALISM:
        scenario = ROOT / "scenarios" / "realism" / f"{name}.yaml"
        setup, _ = prepare(scenario)
        events = [ev.time for ev in setup.scenario.events]
        duration = max([seconds] + [t + 1.0 for t in events])
        for integ in REALISM_TARGETS:
            ov = [f"timing.integrator={integ}", f"timing.duration={duration}"]
            setup, _ = prepare(scenario, ov)
            sim = setup.simulation
            model, h, steps = sim.model, sim.timestep, sim.steps
            fns = [lambda: model_floor_us(model, integ, h, steps),
                   lambda: closed_loop_us(ov, scenario=scenario)[0]]
            if compiled:
                fns.append(lambda: model_floor_us(model, integ, h, steps, untimed=True))
                fns.append(lambda: closed_loop_us(ov, engine="compiled", scenario=scenario)[0])
            fl, py, *comp = medians(fns, repeats)
            line = f"{name:<30}{integ:<11}{steps * h:>12g}{fl:>10.2f}{py:>11.2f}{py / fl:>9.2f}x"
            ratio = None
            if compiled:
                bare, loop = comp
                ratio = loop / bare
                line += f"{bare:>12.2f}{loop:>13.2f}{ratio:>13.2f}x"
            print((line + f"{target_cell(ratio, REALISM_TARGETS[integ]):>21}").rstrip())
    print(legend(["py/floor", "comp/untimed"] if compiled else ["py/floor"]))


def recorders_available() -> bool:
    try:
        import hsmc_mj.recorders  # noqa: F401
    except ImportError:
        return False
    return True


#: the largest --repeats and --seconds: a bench of hours is a typo, not a measurement
MAX_REPEATS, MAX_SECONDS = 1000, 600.0


def _repeats(text: str) -> int:
    """--repeats: a whole number of measurements, 1..MAX_REPEATS (a median of none is nothing)."""
    try:
        value = int(text)
    except ValueError:
        value = 0
    if not 1 <= value <= MAX_REPEATS:
        raise argparse.ArgumentTypeError(f"expected a whole number from 1 to {MAX_REPEATS}, got {text!r}")
    return value


def _seconds(text: str) -> float:
    """--seconds: simulated seconds per measurement, finite, above zero, at most MAX_SECONDS."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and 0 < value <= MAX_SECONDS):
        raise argparse.ArgumentTypeError(f"expected simulated seconds above 0 and at most {MAX_SECONDS:g}, got {text!r}")
    return value


def _engine_table(args, model_path, h: float, steps: int, compiled: bool) -> dict[str, tuple[float, float]]:
    """Per integrator: bare MuJoCo stepping (the floor) against the closed loop on each engine:
    the Python engine against MuJoCo as shipped, the compiled one against the same stepping
    untimed (MuJoCo's profiling timers off, as it steps); returns the floors [us/step], (as
    shipped, untimed)."""
    header = f"{'integrator':<13}{'floor us':>9}{'python us':>11}{'py/floor':>10}"
    if compiled:
        header += f"{'untimed us':>12}{'compiled us':>13}{'comp/untimed':>14}{'C floor us':>12}{'comp/C':>8}"
    header += f"{TARGET_HEADER:>21}"
    print(header)
    floors: dict[str, tuple[float, float]] = {}
    for integ in ("euler", "implicitfast", "rk4"):
        ov = [f"timing.integrator={integ}", f"timing.duration={args.seconds}"]
        fns = [lambda: floor_us(model_path, integ, h, steps), lambda: closed_loop_us(ov)[0]]
        if compiled:
            fns.append(lambda: floor_us(model_path, integ, h, steps, untimed=True))
            fns.append(lambda: closed_loop_us(ov, engine="compiled")[0])
            fns.append(lambda: compiled_floor_us(model_path, integ, h, steps))
        fl, py, *comp = medians(fns, args.repeats)
        floors[integ] = (fl, comp[0] if compiled else fl)
        line = f"{integ:<13}{fl:>9.2f}{py:>11.2f}{py / fl:>9.2f}x"
        ratio = None
        if compiled:
            bare, loop, c_bare = comp
            ratio = loop / bare
            line += f"{bare:>12.2f}{loop:>13.2f}{ratio:>13.2f}x{c_bare:>12.2f}{loop / c_bare:>7.2f}x"
        print((line + f"{target_cell(ratio, TARGETS[integ]):>21}").rstrip())
    print(legend(RATIOS if compiled else ["py/floor"]))
    return floors


def _recording_table(args, setup, h: float, floors: dict[str, tuple[float, float]], compiled: bool, tmp: Path) -> None:
    """Per integrator and engine: the paper run's wall time with both recorders against without."""
    engines = ["python"] + (["compiled"] if compiled else [])
    for engine in engines:  # warm-up: the recorders' imports and first-use caches
        run_s(["timing.duration=0.1"], ("rrd", "mcap"), Path(tmp), engine=engine)
    run_steps = int(round(setup.scenario.timing.duration / h))
    print(f"\nrecording (both recorders, every control step; the {setup.scenario.timing.duration:g} s paper run, "
          f"{run_steps} steps; the wait a user sees is bench/record_overhead.py's, whole processes);")
    print("wall time from creating the recorder to complete files, per step and against the engine's floor:")
    print("us/floor over the floor us above (timers on, as the Python engine steps), us/untimed over the untimed us "
          "(timers off, as the compiled engine steps)")
    print(f"{'integrator':<13}" + "".join(f"{e + ' s':>12}{'+rec s':>8}{'+rec/s':>8}{'us/step':>9}"
                                          f"{'us/untimed' if e == 'compiled' else 'us/floor':>12}"
                                          for e in engines))
    for integ in ("euler", "implicitfast", "rk4"):
        ov = [f"timing.integrator={integ}"]
        line = f"{integ:<13}"
        for engine in engines:
            # interleaved, so that drifts of the machine hit both alike
            bare, rec = [], []
            for _ in range(args.repeats):
                bare.append(run_s(ov, engine=engine))
                rec.append(run_s(ov, ("rrd", "mcap"), Path(tmp), engine=engine))
            b, r = statistics.median(bare), statistics.median(rec)
            us = r / run_steps * 1e6
            floor = floors[integ][engine == "compiled"]  # each engine against its own stepping
            line += f"{b:>12.3f}{r:>8.3f}{r / b:>7.2f}x{us:>9.2f}{us / floor:>11.1f}x"
        print(line)


def _recording_by_length(args, best: str, tmp: Path) -> None:
    """The recording's cost by run length: mostly fixed, so it fades with longer runs."""
    # the recording's cost is mostly fixed (the writer's fork, closing the files): it
    # fades with the run's length where the writer keeps up with the rows
    print(f"\nrecording by run length ({best}): wall time with both recorders against without")
    print(f"{'integrator':<13}{'duration s':>11}{'s':>8}{'+rec s':>8}{'+rec/s':>8}{'+rec - s':>10}")
    for integ in ("euler", "rk4"):
        for seconds in (10, 100):
            ov = [f"timing.integrator={integ}", f"timing.duration={seconds}"]
            bare, rec = [], []
            for _ in range(args.repeats if seconds < 100 else 3):
                bare.append(run_s(ov, engine=best))
                rec.append(run_s(ov, ("rrd", "mcap"), Path(tmp), engine=best))
            b, r = statistics.median(bare), statistics.median(rec)
            print(f"{integ:<13}{seconds:>11}{b:>8.3f}{r:>8.3f}{r / b:>7.2f}x{(r - b) * 1e3:>8.0f} ms")


def _length_table(best: str) -> None:
    """Cost per step and peak traced memory by run length, every row kept and a window kept."""
    print(f"\nrun length (rk4, {best}): cost per step must stay flat; peak traced memory of the run,")
    print(f"keeping every row and keeping a window of {WINDOW} rows (timing.keep_rows)")
    print(f"{'duration s':>10}{'us/step':>10}{'peak MiB':>10}{'window us':>11}{'peak MiB':>10}")
    for seconds in (1, 10, 100):
        line = f"{seconds:>10}"
        for extra in ([], [f"timing.keep_rows={WINDOW}"]):
            ov = [f"timing.duration={seconds}", *extra]
            us = median_of(lambda: closed_loop_us(ov, engine=best)[0], 3 if seconds < 100 else 1)
            tracemalloc.start()
            closed_loop_us(ov, engine=best)
            peak = tracemalloc.get_traced_memory()[1] / 2**20
            tracemalloc.stop()
            line += f"{us:>10.2f}{peak:>10.2f}" if not extra else f"{us:>11.2f}{peak:>10.2f}"
        print(line)


def _models_table(args, h: float, steps: int, best: str) -> None:
    """Floor and loop per step for n = 2, 3, 4 subsystems."""
    print(f"\nmodels (rk4, {args.seconds:g} s, {best}): n = number of subsystems")
    for n, name in ((2, "cart_pendulum_hsmc.yaml"), (3, "paper_fig3.yaml"), (4, "cart_triple_pendulum_hsmc.yaml")):
        scenario = ROOT / "scenarios" / name
        if not scenario.exists():
            print(f"  n = {n}: {name} not found")
            continue
        model = prepare(scenario)[0].nominal_plant.path
        ov = [f"timing.duration={args.seconds}", f"timing.timestep={h}", "timing.integrator=rk4"]
        fl, loop = medians([lambda: floor_us(model, "rk4", h, steps, untimed=best == "compiled"),
                            lambda: closed_loop_us(ov, engine=best, scenario=scenario)[0]], args.repeats)
        what = "untimed floor" if best == "compiled" else "floor"
        print(f"  n = {n}: {what} {fl:.2f} us, loop {loop:.2f} us, ratio {loop / fl:.2f}x")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="hsmc-mj bench", description=__doc__.splitlines()[0] + " Prints the closed loop on each "
        "engine against its floor per integrator, the realism scenarios and the recording's cost; "
        "every figure is a median of --repeats.")
    parser.add_argument("--repeats", type=_repeats, default=5, metavar="N",
                        help=f"measurements of each figure, whose median is printed, 1 to {MAX_REPEATS} "
                             "(default: %(default)s)")
    parser.add_argument("--seconds", type=_seconds, default=2.0, metavar="S",
                        help=f"simulated seconds per measurement, above 0 and at most {MAX_SECONDS:g}; a "
                             "realism scenario with events runs at least to 1 s past its last (default: %(default)s)")
    parser.add_argument("--no-scaling", action="store_true",
                        help="skip the scaling tables (recording by run length, cost and memory by run length, "
                             "models n = 2, 3, 4), the slow part (default: off, they are printed)")
    args = parser.parse_args(argv)
    from hsmc_mj.loop import kernel

    setup, _ = prepare(SCENARIO)
    model_path, h = setup.nominal_plant.path, setup.scenario.timing.timestep
    steps = int(round(args.seconds / h))
    if steps < 1:
        parser.error(f"argument --seconds: {args.seconds:g} s is less than one timestep of the model ({h:g} s)")
    record = recorders_available()
    compiled = kernel.available() is None
    best = "compiled" if compiled else "python"
    if compiled:  # load the kernel once, outside the measurements (about a second)
        closed_loop_us(["timing.duration=0.01"], engine="compiled")
    else:
        print(f"compiled engine unavailable: {kernel.available()}")
    print(f"load average {load_average()} (1/5/15 min) on {os.cpu_count()} cores: every figure moves with it")
    print(f"paper model, timestep {h:g} s, {steps} steps per measurement, median of {args.repeats}")
    floors = _engine_table(args, model_path, h, steps, compiled)
    with tempfile.TemporaryDirectory() as tmp:
        realism_table(args.seconds, args.repeats, compiled)
        if record:
            _recording_table(args, setup, h, floors, compiled, Path(tmp))
        if record and not args.no_scaling:
            _recording_by_length(args, best, Path(tmp))
        if not args.no_scaling:
            _length_table(best)
            _models_table(args, h, steps, best)
    print(f"\nload average {load_average()} after")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
