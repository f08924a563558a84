"""Recording overhead: a run with and without each recorder (see hsmc_mj/recorders/bench.py).

    python bench/recorders.py [--repeats 5]
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hsmc_mj.recorders.bench import main  # noqa: E402

if __name__ == "__main__":
    raise SystemExit(main())
