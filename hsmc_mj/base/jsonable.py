"""Results as strict JSON: numpy scalars as Python numbers, a non-finite float as null."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["clean"]


def clean(obj: Any) -> Any:
    """``obj`` with every mapping and sequence walked: numpy numbers as Python ones, NaN and
    ±inf as None (what ``json.dump`` can write as strict JSON), tuples as lists."""
    if isinstance(obj, dict):
        return {k: clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [clean(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj
