"""Every performance figure against its floor, in one run, as one Markdown table (docs/performance.md).

* the compiled paper loop (HSMC + compensator + eq. (39)), Euler and RK4, against a bare
  ``mj_step`` loop of the same model with MuJoCo's profiling timers off, as the compiled engine
  steps (``hsmc-mj bench``'s untimed floor; interleaved medians);
* the realism scenarios (``hsmc_mj.cli.bench.REALISM``), each against the floor of its own
  stepped model and timestep;
* studies against their physics floor: a grid sweep, a Monte Carlo, the ROA study
  (bench/study_floor.py), and the whole ROA study refined against the floor of its brute force.

The load average is printed before and after (and in the table's heading): on a shared
machine it moves every figure. Recording throughput is bench/record_overhead.py's (whole
processes).

    python bench/report.py [--repeats 5] [--seconds 2] [--runs 240] [--brute DIR] [--jobs N]
"""

from __future__ import annotations

import argparse
import datetime
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

import study_floor  # noqa: E402
from hsmc_mj.cli import bench  # noqa: E402
from hsmc_mj.scenario.runner import prepare  # noqa: E402
from hsmc_mj.studies.executors import ProcessExecutor, default_jobs  # noqa: E402

#: the compiled paper loop against the floor (issue 24)
LOOP_TARGETS = {"rk4": 1.1, "euler": 1.25}


def loop_rows(seconds: float, repeats: int) -> list[tuple]:
    setup, _ = prepare(bench.SCENARIO)
    model, h = setup.nominal_plant.path, setup.scenario.timing.timestep
    steps = int(round(seconds / h))
    bench.closed_loop_us(["timing.duration=0.01"], engine="compiled")  # load the kernel once
    out = []
    for integ, target in LOOP_TARGETS.items():
        ov = [f"timing.integrator={integ}", f"timing.duration={seconds}"]
        fl, comp = bench.medians([lambda: bench.floor_us(model, integ, h, steps, untimed=True),
                                  lambda: bench.closed_loop_us(ov, engine="compiled")[0]], repeats)
        out.append((f"paper loop, compiled, {integ}", f"{fl:.2f} us/step", f"{comp:.2f} us/step", comp / fl, f"<= {target}x", comp / fl <= target))
    return out


def realism_rows(seconds: float, repeats: int) -> list[tuple]:
    out = []
    for name in bench.REALISM:
        scenario = ROOT / "scenarios" / "realism" / f"{name}.yaml"
        setup, _ = prepare(scenario)
        duration = max([seconds] + [ev.time + 1.0 for ev in setup.scenario.events])
        for integ, target in bench.REALISM_TARGETS.items():
            ov = [f"timing.integrator={integ}", f"timing.duration={duration}"]
            sim = prepare(scenario, ov)[0].simulation
            model, h, steps = sim.model, sim.timestep, sim.steps
            fl, comp = bench.medians([lambda: bench.model_floor_us(model, integ, h, steps, untimed=True),
                                      lambda: bench.closed_loop_us(ov, engine="compiled", scenario=scenario)[0]], repeats)
            out.append((f"{name}, compiled, {integ}", f"{fl:.2f} us/step", f"{comp:.2f} us/step", comp / fl, f"<= {target}x", comp / fl <= target))
    return out


def study_rows(runs: int, jobs: int, brute: Path | None) -> list[tuple]:
    out = []
    with ProcessExecutor(jobs) as pool:
        for label, name in study_floor.STUDIES.items():
            r = study_floor.measure(pool, name, runs)
            ratio = r["wall"] / r["floor"]
            out.append((f"study: {label} ({name}, {r['runs']} of {r['of']} runs, {jobs} workers)",
                        f"{r['floor']:.1f} s", f"{r['wall']:.1f} s", ratio, f"<= {study_floor.TARGET}x", ratio <= study_floor.TARGET))
        r = study_floor.refined_roa(pool, brute)
        bound = "" if r["exact"] else ">= "
        ratio = r["wall"] / r["brute_floor"]
        out.append((f"study: ROA refined (roa.refine: {r['refine']}, {r['runs']} of {r['of']} starts simulated) vs its brute force's floor",
                    f"{bound}{r['brute_floor']:.1f} s", f"{r['wall']:.1f} s", ratio, "< 0.5x", ratio < 0.5))
        out.append((f"study: ROA refined vs its own simulated steps' floor", f"{r['floor']:.1f} s", f"{r['wall']:.1f} s",
                    r["wall"] / r["floor"], f"<= {study_floor.TARGET}x", r["wall"] / r["floor"] <= study_floor.TARGET))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--seconds", type=float, default=2.0)
    ap.add_argument("--runs", type=int, default=240, help="runs per study subset")
    ap.add_argument("--jobs", type=int, default=default_jobs())
    ap.add_argument("--brute", type=Path, help="a brute-force results folder of the ROA study (its exact steps)")
    args = ap.parse_args()
    before = study_floor.load()
    print(f"load average {before} (1/5/15 min), {os.cpu_count()} cores", flush=True)
    rows = loop_rows(args.seconds, args.repeats)
    rows += realism_rows(args.seconds, args.repeats)
    print(f"load average {study_floor.load()} after the loops", flush=True)
    rows += study_rows(args.runs, args.jobs, args.brute)
    after = study_floor.load()
    today = datetime.date.today().isoformat()
    print(f"\n{today}, {os.cpu_count()} cores, load average {before} before and {after} after (1/5/15 min)\n")
    print("| figure | floor | measured | ratio | target | met |")
    print("|---|---|---|---|---|---|")
    for what, floor, measured, ratio, target, met in rows:
        print(f"| {what} | {floor} | {measured} | {ratio:.2f}x | {target} | {'yes' if met else '**no**'} |")


if __name__ == "__main__":
    main()
