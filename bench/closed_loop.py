"""Closed-loop cost per step against bare MuJoCo stepping (see hsmc_mj/cli/bench.py).

    python bench/closed_loop.py [--repeats 5] [--seconds 2] [--no-scaling]   (= hsmc-mj bench)
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hsmc_mj.cli.bench import main  # noqa: E402

if __name__ == "__main__":
    raise SystemExit(main())
