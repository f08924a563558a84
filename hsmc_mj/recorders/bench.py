"""Benchmark: the 10 s paper_fig3 run with and without each recorder, and recording sizes.

    python -m hsmc_mj.recorders.bench [--repeats 5] [--engine python|compiled|auto] [--scenario ...]

Prints the median wall time of each configuration (creating the recorder and its files, the
run, and writing the files until they are complete) as a ratio to the run without recording
(target: both recorders <= 1.15), and the file sizes of runs of 2.5, 5 and 10 s (a
recording's size should grow linearly with its length).
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from ..scenario.runner import prepare, run_setup
from . import make_recorder

CONFIGS = {"none": (), "rrd": ("rrd",), "mcap": ("mcap",), "rrd+mcap": ("rrd", "mcap")}


def _run(scenario: Path, kinds: tuple[str, ...], out: Path, overrides: list[str] | None = None, engine: str = "auto"):
    setup, resolved = prepare(scenario, overrides)
    setup.simulation.engine = engine
    start = time.perf_counter()
    rec = make_recorder(setup, resolved, out, kinds)
    run_setup(setup, resolved)
    return time.perf_counter() - start, (rec.paths if rec else [])


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", type=Path, default=Path("scenarios/paper_fig3.yaml"))
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--engine", choices=("auto", "python", "compiled"), default="auto",
                    help="the simulation loop (auto: what `hsmc-mj run` uses for this run)")
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                    help="a scenario override, e.g. timing.integrator=euler (repeatable)")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        ov = args.overrides
        _run(args.scenario, CONFIGS["rrd+mcap"], out, ov, engine=args.engine)  # warm-up: imports, caches
        times: dict[str, list[float]] = {k: [] for k in CONFIGS}
        for _ in range(args.repeats):  # interleaved, so drifts of the machine hit all alike
            for name, kinds in CONFIGS.items():
                times[name].append(_run(args.scenario, kinds, out, ov, engine=args.engine)[0])
        base = statistics.median(times["none"])
        print(f"{args.scenario}{''.join(' ' + o for o in ov)}, engine {args.engine} ({args.repeats} runs each, median wall time)")
        for name in CONFIGS:
            med = statistics.median(times[name])
            print(f"  {name:9s} {med:7.3f} s   ratio {med / base:5.3f}")
        print("recording size by run length:")
        for duration in (2.5, 5.0, 10.0):
            _, paths = _run(args.scenario, CONFIGS["rrd+mcap"], out, [*ov, f"timing.duration={duration}"], engine=args.engine)
            sizes = "  ".join(f"{p.suffix[1:]} {p.stat().st_size / 1e6:6.2f} MB ({p.stat().st_size / duration / 1e3:5.0f} kB/s)" for p in paths)
            print(f"  {duration:5.1f} s   {sizes}")


if __name__ == "__main__":
    main()
