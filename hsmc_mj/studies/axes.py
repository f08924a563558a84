"""Axis values: what each axis of a study takes, and the draws of its sampling axes.

Enumerating axes give a list of values; sampling axes give one column of a
``samples x dims`` table drawn once per study from generators seeded by the study seed (a
spawn key of its own, apart from the runs' seeds), so the draws are the same on every machine.
"""

from __future__ import annotations

import json
import warnings
from typing import Any

import numpy as np
from scipy.stats import qmc

from .schema import Axis, Study

__all__ = ["enumerated_values", "sampled_table", "column_type", "SAMPLE_STREAM"]

#: SeedSequence spawn keys: (0, i) seeds run i; (SAMPLE_STREAM,) draws the sampling axes.
SAMPLE_STREAM = 1


def enumerated_values(axis: Axis) -> list[Any]:
    """The values of a values / grid / range / variants axis (a variant's value is its name)."""
    if axis.values is not None:
        return list(axis.values)
    if axis.grid is not None:
        g = axis.grid
        return [float(v) for v in np.linspace(g.start, g.stop, g.num)]
    if axis.range is not None:
        r = axis.range
        return list(range(r.start, r.stop, r.step))
    if axis.variants is not None:
        return list(axis.variants)
    raise ValueError(f"axis {axis.name!r} samples; it has no enumerated values")


def sampled_table(study: Study) -> dict[str, np.ndarray]:
    """Axis name -> its ``samples`` draws, for the random and Sobol axes of the study."""
    axes = [a for a in study.axes if a.sampled]
    if not axes:
        return {}
    n = study.samples or 0
    seq = np.random.SeedSequence(study.seed, spawn_key=(SAMPLE_STREAM,))
    sobol_rng, random_rng = (np.random.default_rng(s) for s in seq.spawn(2))
    out: dict[str, np.ndarray] = {}
    sobol_axes = [a for a in axes if a.kind == "sobol"]
    if sobol_axes:
        engine = qmc.Sobol(d=len(sobol_axes), scramble=True, rng=sobol_rng)
        with warnings.catch_warnings():  # balance needs 2^m points; any n is still a valid design
            warnings.simplefilter("ignore", UserWarning)
            unit = engine.random(n)
        for j, a in enumerate(sobol_axes):
            out[a.name] = a.sobol.low + unit[:, j] * (a.sobol.high - a.sobol.low)
    for a in axes:
        if a.kind == "random":
            out[a.name] = random_rng.uniform(a.random.low, a.random.high, n)
    return out


def column_type(axis: Axis) -> str:
    """The results column type of an axis: float, int, bool or str (other values as JSON)."""
    if axis.kind in ("grid", "random", "sobol") or axis.relative:
        return "float"
    if axis.kind == "range":
        return "int"
    if axis.kind == "variants":
        return "str"
    values = axis.values
    if all(isinstance(v, bool) for v in values):
        return "bool"
    if all(isinstance(v, int) and not isinstance(v, bool) for v in values):
        return "int"
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        return "float"
    return "str"


def column_value(value: Any, kind: str) -> Any:
    """A value as stored in its results column."""
    if kind == "str" and not isinstance(value, str):
        return json.dumps(value)
    if kind == "float":
        return float(value)
    return value
