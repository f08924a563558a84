"""What building a study's run costs a worker: CPU per run of ``reuse.setup_for``, in one process.

    python bench/study_build.py [--study monte_carlo_paper] [--runs 120] [--every 4]

Builds the runs ``0, every, 2 every, ...`` of the study as a worker does (its variants kept,
:mod:`hsmc_mj.studies.reuse`) after a few to warm up, and prints the median and mean CPU time
per run [ms] (``time.process_time``: what the machine's other programs move least) and the
share the workers' reuse served. A Monte Carlo over masses builds every run (each is another
plant); a grid over seeds or starts builds each variant once.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hsmc_mj.studies import reuse  # noqa: E402
from hsmc_mj.studies.plan import Plan  # noqa: E402
from hsmc_mj.studies.schema import load_study  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--study", default="monte_carlo_paper", help="a study name in studies/")
    ap.add_argument("--runs", type=int, default=120)
    ap.add_argument("--every", type=int, default=4, help="take every N-th run of the study")
    args = ap.parse_args()
    study, path = load_study(ROOT / "studies" / f"{args.study}.yaml")
    plan = Plan(study, str(path))
    plan.validate()
    specs = [plan.spec(i) for i in range(0, len(plan), max(1, args.every))]
    for spec in specs[:6]:  # warm: imports, the first variants
        reuse.setup_for("bench", study.base, spec.overrides)
    reuse.stats.update(built=0, reused=0)
    cpu = []
    for spec in specs[: args.runs]:
        start = time.process_time()
        reuse.setup_for("bench", study.base, spec.overrides)
        cpu.append(time.process_time() - start)
    load = "/".join(f"{v:.1f}" for v in os.getloadavg())
    print(f"{args.study}: {len(cpu)} runs built, CPU per run median {statistics.median(cpu) * 1e3:.1f} ms, "
          f"mean {statistics.mean(cpu) * 1e3:.1f} ms; built {reuse.stats['built']}, reused {reuse.stats['reused']}; "
          f"load average {load}")


if __name__ == "__main__":
    main()
