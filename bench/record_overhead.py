"""What a user waits for: the whole `hsmc-mj run` process with each recording against none.

    python bench/record_overhead.py [--repeats 11] [--busy N] [--scenario scenarios/paper_fig3.yaml] [--set KEY=VALUE]
                                    [--config LABEL ...]

    HSMC_MJ_ENGINE=compiled python bench/record_overhead.py --set timing.duration=100 --config rrd,mcap   # a 100 s run, compiled

Runs the real command (``hsmc-mj run SCENARIO -q --record R --out TMP``) as a new process
for R in rrd,mcap | rrd | mcap | none, and rrd,mcap once more without writer processes
(``HSMC_MJ_RECORD_IN_PROCESS=1``: what the writers save), interleaved (each repeat runs
every configuration once, in turn, so drifts of the machine hit all alike), and prints each
configuration's median and minimum wall time and the median's ratio to the ``--record none``
median of the same session (target for rrd,mcap: at most 1.25). Then the simulation itself
(the scenario's ``Simulation.run`` in a warm process, median of ``--repeats``), against which
what ``rrd,mcap`` adds is judged (target: less than the simulation, issue 24). One warm-up round runs
first (disk caches, numba's and Python's bytecode caches). Timing is the whole process,
start to exit: the command returns only once its files are complete. ``--config LABEL``
(repeatable) picks configurations (``none`` is always measured: the ratios' base). Besides the wall
time, each configuration's median CPU time (user + system of the command and its writer
processes), which a busy machine moves less than the wall time. The load average is
printed before and after (on a shared machine every figure moves with it). ``--busy N`` keeps N
other CPU-bound processes running throughout (a busy machine: the writers then compete with
programs that are not hsmc-mj's, at whatever priority they have).
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: (label, --record, environment)
CONFIGS = (("rrd,mcap", "rrd,mcap", {}), ("rrd", "rrd", {}), ("mcap", "mcap", {}), ("none", "none", {}),
           ("rrd,mcap in process", "rrd,mcap", {"HSMC_MJ_RECORD_IN_PROCESS": "1"}))
TARGET = 1.25


def command() -> list[str]:
    """The installed console script beside this interpreter, else ``python -m hsmc_mj.cli.entry``."""
    script = Path(sys.executable).with_name("hsmc-mj")
    return [str(script)] if script.exists() else [sys.executable, "-m", "hsmc_mj.cli.entry"]


def run_once(scenario: Path, record: str, out: Path, overrides: list[str], env: dict | None = None) -> tuple[float, float]:
    """Wall time and CPU time (user + system, the writer processes' included) of one whole
    `hsmc-mj run` process [s] (an error if it fails)."""
    args = [*command(), "run", str(scenario), "-q", "--record", record, "--out", str(out)]
    for ov in overrides:
        args += ["--set", ov]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run(args, capture_output=True, text=True, env=dict(os.environ, NO_COLOR="1", **(env or {})))
    elapsed = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if done.returncode not in (0, 1):  # 1: the run's expectations failed, still a run
        raise SystemExit(f"`{' '.join(args)}` failed (exit {done.returncode}):\n{done.stderr}")
    shutil.rmtree(out, ignore_errors=True)
    return elapsed, cpu


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", type=Path, default=ROOT / "scenarios" / "paper_fig3.yaml")
    ap.add_argument("--repeats", type=int, default=11)
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--busy", type=int, default=0, metavar="N", help="N CPU-bound processes beside the runs")
    ap.add_argument("--config", action="append", metavar="LABEL",
                    help="a configuration to measure, by its label (repeatable; default: all)")
    args = ap.parse_args(argv)
    if args.repeats < 1 or args.busy < 0:
        ap.error("--repeats must be >= 1 and --busy >= 0")
    args.picked = _picked(args.config, ap)
    before = os.getloadavg()
    times: dict[str, list[float]] = {label: [] for label, _, _ in args.picked}
    cpus: dict[str, list[float]] = {label: [] for label, _, _ in args.picked}
    busy = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(args.busy)]
    try:
        _measure(args, times, cpus)
    finally:
        for proc in busy:
            proc.kill()
            proc.wait()
    base = statistics.median(times["none"])
    print(f"hsmc-mj run {args.scenario.name}{''.join(' --set ' + o for o in args.overrides)}: whole process, "
          f"median of {args.repeats} interleaved runs{f', {args.busy} busy processes beside' if args.busy else ''} "
          f"(target rrd,mcap <= {TARGET:.2f}x none)")
    print(f"{'--record':<22}{'median s':>9}{'min s':>8}{'ratio':>8}")
    for label, _, _ in args.picked:
        med = statistics.median(times[label])
        print(f"{label:<22}{med:>9.3f}{min(times[label]):>8.3f}{med / base:>7.2f}x")
    # the spread, the seconds each adds to none's, and the CPU time (a busy machine moves it less)
    cpu_base = statistics.median(cpus["none"])
    print(f"{'--record':<22}{'max s':>8}{'added s':>9}{'cpu s':>8}{'added cpu s':>12}")
    for label, _, _ in args.picked:
        med, cpu = statistics.median(times[label]), statistics.median(cpus[label])
        print(f"{label:<22}{max(times[label]):>8.3f}{med - base:>+9.3f}{cpu:>8.3f}{cpu - cpu_base:>+12.3f}")
    sim = statistics.median(_simulation_s(args) for _ in range(args.repeats))
    added = statistics.median(times["rrd,mcap"]) - base if "rrd,mcap" in times else None
    verdict = "" if added is None else (f"; rrd,mcap adds {added:.3f} s: {added / sim:.2f}x the simulation "
                                        f"(target: less than it, {'met' if added < sim else 'NOT met'})")
    print(f"the simulation itself (Simulation.run, the same scenario and engine, a warm process): {sim:.4f} s{verdict}")
    print(f"load average {_load(before)} before, {_load(os.getloadavg())} after (1/5/15 min, {os.cpu_count()} cores)")
    return 0


#: times one Simulation.run of the scenario in a fresh process, after a short warm-up run (the
#: compiled kernel loaded, as in the command): what the command's run costs without recording
_SIMULATION = """
import sys, time
from hsmc_mj.scenario.runner import prepare
scenario, overrides = sys.argv[1], sys.argv[2:]
prepare(scenario, overrides + ["timing.duration=0.01"])[0].simulation.run()
setup, _ = prepare(scenario, overrides)
start = time.perf_counter()
setup.simulation.run()
print(time.perf_counter() - start)
"""


def _simulation_s(args) -> float:
    """The wall time of the scenario's ``Simulation.run`` alone [s] (the engine as the
    environment chooses, as for the command)."""
    done = subprocess.run([sys.executable, "-c", _SIMULATION, str(args.scenario), *args.overrides],
                          capture_output=True, text=True, env=dict(os.environ, NO_COLOR="1"))
    if done.returncode != 0:
        raise SystemExit(f"timing the simulation failed:\n{done.stderr}")
    return float(done.stdout.split()[-1])


def _picked(labels: list[str] | None, ap) -> list[tuple]:
    """The configurations of ``labels`` (all if None), in :data:`CONFIGS`' order, with ``none``
    always among them."""
    known = [c[0] for c in CONFIGS]
    bad = [label for label in labels or () if label not in known]
    if bad:
        ap.error(f"--config: unknown {', '.join(map(repr, bad))}; the labels are {', '.join(map(repr, known))}")
    wanted = set(labels or known) | {"none"}
    return [c for c in CONFIGS if c[0] in wanted]


def _load(avg) -> str:
    return "/".join(f"{v:.1f}" for v in avg)


def _measure(args, times: dict[str, list[float]], cpus: dict[str, list[float]]) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "out"
        for _, record, env in args.picked:  # warm-up
            run_once(args.scenario, record, out, args.overrides, env)
        for _ in range(args.repeats):
            for label, record, env in args.picked:
                wall, cpu = run_once(args.scenario, record, out, args.overrides, env)
                times[label].append(wall)
                cpus[label].append(cpu)


if __name__ == "__main__":
    sys.exit(main())
