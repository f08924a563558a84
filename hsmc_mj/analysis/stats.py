"""The statistics a claim and a study share: derived seeds and the Wilson interval."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["stream_seed", "wilson_interval"]


def stream_seed(root: int, stream: int, index: int) -> int:
    """A uint32 seed from ``SeedSequence(root, spawn_key=(stream, index))``: streams keep the
    seeds of different uses apart (0: a study's runs; claims.SCENARIO_SEEDS: a claim's seeds)."""
    return int(np.random.SeedSequence(root, spawn_key=(stream, index)).generate_state(1, np.uint32)[0])


def wilson_interval(successes: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion (95% by default); (0, 1) for n = 0.
    Unlike the normal approximation it stays inside [0, 1] and is sound at 0 or n successes."""
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return max(0.0, centre - half), min(1.0, centre + half)
