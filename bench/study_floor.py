"""Studies against their physics floor: wall time vs simulated steps x bare MuJoCo per step / workers.

For each study (default: a grid sweep, a Monte Carlo and the ROA study), an evenly spaced
subset of its runs goes through a warm pool of local processes, rows to a results folder as
in ``hsmc-mj sweep``. Its floor is the steps those runs simulated (their ``end_time`` over
the timestep) times the cost of one bare ``mj_step`` of the study's model, integrator and
timestep (MuJoCo's profiling timers off, as the study's compiled runs step), measured in the
same pool's workers at the same time (all of them stepping at once,
so a busy machine slows the floor as it slows the study) before and after the study, divided
by the workers. The ratio is what a study spends beyond its physics (target 1.3x).

Then the whole shipped ROA study refined (``roa.refine``, as shipped) against the floor of
its brute force (target: less than half of it): the brute-force steps are those of a
brute-force results folder (``--brute DIR``, e.g. from ``hsmc-mj sweep studies/roa_paper.yaml
--out DIR`` with ``roa.refine`` removed), or else a lower bound: the refined map's simulated
steps plus a whole horizon for every start it inferred to settle (a start that settles runs
to the horizon; one that does not is counted as no steps at all). Prints the load average
before and after: on a shared machine every figure moves with it.

    python bench/study_floor.py [--runs 240] [--jobs N] [--study NAME ...] [--brute DIR] [--no-roa]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hsmc_mj.studies.engine import run_study  # noqa: E402
from hsmc_mj.studies.executors import ProcessExecutor, default_jobs  # noqa: E402
from hsmc_mj.studies.plan import Plan  # noqa: E402
from hsmc_mj.studies.results import ResultWriter, read_meta, read_rows  # noqa: E402
from hsmc_mj.studies.schema import load_study  # noqa: E402
from hsmc_mj.studies.worker import Task, row_columns  # noqa: E402

STUDIES = {"grid sweep": "compensator_paper", "Monte Carlo": "monte_carlo_paper", "ROA (brute force)": "roa_paper"}
TARGET = 1.3


def step_us(model_path: str, integrator: str, timestep: float, steps: int) -> float:
    """One bare ``mj_step`` [us] of the model (runs in a pool worker), with MuJoCo's profiling
    timers off as the study's compiled runs step (:mod:`hsmc_mj.loop.mujoco_timers`)."""
    from hsmc_mj.cli.bench import floor_us

    return floor_us(Path(model_path), integrator, timestep, steps, untimed=True)


def pool_floor_us(pool: ProcessExecutor, model: str, integrator: str, h: float, steps: int = 20_000) -> float:
    """Every worker steps the bare model at once; the median of their costs per step [us]."""
    futures = [pool._pool.submit(step_us, model, integrator, h, steps) for _ in range(pool.workers)]
    return statistics.median(f.result() for f in futures)


def load() -> str:
    return "/".join(f"{v:.1f}" for v in os.getloadavg())


def measure(pool: ProcessExecutor, name: str, runs: int) -> dict:
    study, path = load_study(ROOT / "studies" / f"{name}.yaml")
    plan = Plan(study, str(path))
    setup = plan.validate()
    step = max(1, len(plan) // runs)
    specs = [plan.spec(i) for i in range(0, len(plan), step)][:runs]
    task = Task(study.base, study.success, identity=f"bench {name}")  # as a sweep: variants built once
    t = setup.scenario.timing
    model, h = str(setup.stepped_plant.path), t.timestep
    for _ in pool.imap(task, specs[: 4 * pool.workers]):  # warm: the workers' first builds
        pass
    before = pool_floor_us(pool, model, t.integrator, h)
    with tempfile.TemporaryDirectory() as tmp:
        writer = ResultWriter(Path(tmp) / "runs", row_columns(plan.columns(), setup.nominal_plant))
        start = time.perf_counter()
        steps = 0
        with writer:
            for row in pool.imap(task, specs):
                writer.write(row)
                steps += round((row.get("end_time") or 0.0) / h)
        wall = time.perf_counter() - start
    after = pool_floor_us(pool, model, t.integrator, h)
    floor = statistics.mean([before, after])
    return {"study": name, "runs": len(specs), "of": len(plan), "steps": steps, "wall": wall, "us": floor,
            "floor": steps * floor * 1e-6 / pool.workers}


def steps_of(rows: list[dict], h: float) -> int:
    return sum(round((r.get("end_time") or 0.0) / h) for r in rows if r.get("status") != "inferred")


def refined_roa(pool: ProcessExecutor, brute: Path | None) -> dict:
    """The whole shipped ROA study, refined, in a fresh folder: its wall time, its simulated
    steps, and the floor of its brute force (exact from ``brute``'s rows, else a lower bound)."""
    study, path = load_study(ROOT / "studies" / "roa_paper.yaml")
    setup = Plan(study, str(path)).validate()
    t = setup.scenario.timing
    h = t.timestep
    horizon = round(float(study.set.get("timing.duration", t.duration)) / h)
    floor_before = pool_floor_us(pool, str(setup.stepped_plant.path), t.integrator, h)
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        outcome = run_study(study, str(path), Path(tmp) / "roa", pool, progress=False)
        wall = time.perf_counter() - start
    floor_after = pool_floor_us(pool, str(setup.stepped_plant.path), t.integrator, h)
    us = statistics.mean([floor_before, floor_after])
    rows = outcome.rows
    simulated = [r for r in rows if r["status"] != "inferred"]
    settled = sum(1 for r in rows if r["status"] == "inferred" and r["success"])
    if brute is not None:
        columns = read_meta(brute / "study.json")["columns"]
        brute_steps, exact = steps_of(read_rows(brute / "runs", columns), h), True
    else:
        brute_steps, exact = steps_of(simulated, h) + settled * horizon, False
    return {"runs": len(simulated), "of": len(rows), "steps": steps_of(simulated, h), "us": us, "wall": wall,
            "refine": study.roa.refine, "brute_steps": brute_steps, "exact": exact,
            "brute_floor": brute_steps * us * 1e-6 / pool.workers, "floor": steps_of(simulated, h) * us * 1e-6 / pool.workers}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=240, help="runs per study (evenly spaced indices)")
    ap.add_argument("--jobs", type=int, default=default_jobs())
    ap.add_argument("--study", action="append", help="a study name in studies/ (repeatable; default: three)")
    ap.add_argument("--brute", type=Path, help="a brute-force results folder of the ROA study (its exact steps)")
    ap.add_argument("--no-roa", action="store_true", help="skip the whole refined ROA study")
    args = ap.parse_args()
    names = {n: n for n in args.study} if args.study else STUDIES
    print(f"load average {load()} (1/5/15 min) on {os.cpu_count()} cores; {args.jobs} workers")
    print(f"{'study':<20}{'name':<20}{'runs':>11}{'steps':>11}{'floor us':>9}{'floor s':>9}{'wall s':>8}{'ratio':>7}{'target':>8}")
    with ProcessExecutor(args.jobs) as pool:
        for label, name in names.items():
            r = measure(pool, name, args.runs)
            print(f"{label:<20}{name:<20}{r['runs']:>5} of {r['of']:<5}{r['steps']:>9}{r['us']:>9.2f}{r['floor']:>9.2f}"
                  f"{r['wall']:>8.2f}{r['wall'] / r['floor']:>6.2f}x{TARGET:>7.1f}x")
        if not args.no_roa:
            r = refined_roa(pool, args.brute)
            print(f"{'ROA (refined)':<20}{'roa_paper':<20}{r['runs']:>5} of {r['of']:<5}{r['steps']:>9}{r['us']:>9.2f}"
                  f"{r['floor']:>9.2f}{r['wall']:>8.2f}{r['wall'] / r['floor']:>6.2f}x")
            bound = "" if r["exact"] else "at least "
            print(f"the whole ROA study refined (roa.refine: {r['refine']}): {r['wall']:.1f} s; its brute force simulates "
                  f"{bound}{r['brute_steps']} steps, a floor of {bound}{r['brute_floor']:.1f} s: "
                  f"{r['wall'] / r['brute_floor']:.2f}x of it{' at most' if bound else ''} (target < 0.5x)")
    print(f"load average {load()} after")


if __name__ == "__main__":
    main()
