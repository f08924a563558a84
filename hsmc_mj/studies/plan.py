"""A study's runs: index -> (axis values, seed, overrides), computed on demand.

Run i's point is the i-th of the Cartesian product of the enumerating axes (first axis
outermost) with the sample index standing in for the sampling axes. Its scenario seed is drawn
from ``SeedSequence(study.seed, spawn_key=(0, i))``, so it depends on the study seed and i alone
- not on which worker runs it, nor in what order - unless an axis or ``set`` gives ``seed``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..analysis.stats import stream_seed
from ..errors import ScenarioError
from ..scenario.build import RunSetup
from ..scenario.runner import prepare
from .axes import column_type, column_value, enumerated_values, sampled_table
from .identity import CODE_KEYS, controller_files
from .keys import controller_kinds, key_problem
from .schema import Axis, Study

__all__ = ["RunSpec", "Plan", "run_seed", "encode_override"]


#: runs a study may have (its plan, draws and results stay in memory as lists of this length)
MAX_RUNS = 10_000_000


def axis_length(axis: Axis) -> int:
    """How many values an enumerating axis takes, without enumerating them."""
    if axis.values is not None:
        return len(axis.values)
    if axis.grid is not None:
        return axis.grid.num
    if axis.range is not None:
        r = axis.range  # len(range()) overflows beyond 2**63
        return max(0, (r.stop - r.start + r.step - 1) // r.step)
    return len(axis.variants or {})


def check_size(study: Study, source: str) -> None:
    """Refuse, before any value is enumerated or drawn, an axis or a product of axes of more
    than MAX_RUNS runs (a grid of 1e12 points would take terabytes before the first run)."""
    total = 1
    for a in study.axes:
        if a.sampled:
            continue
        size = axis_length(a)
        if size > MAX_RUNS:
            raise ScenarioError(source, f"axes.{a.name}", f"{size} values; a study has at most {MAX_RUNS} runs")
        total *= size
    if any(a.sampled for a in study.axes):
        if (study.samples or 0) > MAX_RUNS:
            raise ScenarioError(source, "samples", f"{study.samples} draws; a study has at most {MAX_RUNS} runs")
        total *= study.samples or 0
    if total > MAX_RUNS:
        raise ScenarioError(source, "axes", f"the axes make {total} runs; a study has at most {MAX_RUNS} "
                            "(split it into several studies)")


def run_seed(study_seed: int, index: int) -> int:
    """Run ``index``'s scenario seed (a uint32), from the study seed and the index alone."""
    return stream_seed(study_seed, 0, index)


def encode_override(key: str, value: Any) -> str:
    """``key=value`` for runner.prepare; JSON is YAML, so any value (lists, mappings) survives."""
    return f"{key}={json.dumps(value)}"


@dataclass(frozen=True)
class RunSpec:
    """One run: its index, seed, the values of its axes (results columns) and its overrides."""

    index: int
    seed: int
    values: dict[str, Any]
    overrides: list[str] = field(default_factory=list)


def lookup(resolved: Any, key: str) -> Any:
    """The value at a dotted key path (list entries by index) of a resolved scenario."""
    node = resolved
    for part in key.split("."):
        node = node[int(part)] if isinstance(node, list) else node[part]
    return node


class Plan:
    """The runs of a sweep or ROA study, with its checks done up front (:meth:`validate`)."""

    def __init__(self, study: Study, source: str = "study"):
        check_size(study, source)
        self.study = study
        self.source = source
        self.enumerated = [a for a in study.axes if not a.sampled]
        self.sampled = [a for a in study.axes if a.sampled]
        self.table = sampled_table(study)
        # the dimensions of the product: enumerating axes, and the sample index in the place
        # of the first sampling axis
        self.dims: list[tuple[Axis | None, list[Any] | int]] = []
        placed = False
        for a in study.axes:
            if not a.sampled:
                self.dims.append((a, enumerated_values(a)))
            elif not placed:
                self.dims.append((None, study.samples))
                placed = True
        self.sizes = [len(v) if isinstance(v, list) else v for _, v in self.dims]
        self.base_values: dict[str, float] = {}
        #: the plug-in controllers' source files of the runs :meth:`validate` built
        self.code_files: list[str] = []

    def __len__(self) -> int:
        return math.prod(self.sizes)

    def columns(self) -> dict[str, str]:
        """Axis columns and their types, in axis order."""
        return {a.name: column_type(a) for a in self.study.axes}

    def spec(self, index: int) -> RunSpec:
        if not 0 <= index < len(self):
            raise IndexError(index)
        position = np.unravel_index(index, self.sizes) if self.sizes else ()
        values: dict[str, Any] = {}
        assigned: list[tuple[str, Any]] = [(k, v) for k, v in self.study.set.items()]
        for (axis, choices), j in zip(self.dims, position):
            j = int(j)
            if axis is None:
                for a in self.sampled:
                    v = float(self.table[a.name][j])
                    values[a.name] = v
                    assigned.append((a.key, self._scaled(a, v)))
            elif axis.variants is not None:
                name = choices[j]
                values[axis.name] = name
                assigned += list(axis.variants[name].items())
            else:
                v = choices[j]
                values[axis.name] = column_value(v, column_type(axis))
                assigned.append((axis.key, self._scaled(axis, v)))
        seed = run_seed(self.study.seed, index)
        for key, v in assigned:
            if key == "seed" and isinstance(v, int) and not isinstance(v, bool):
                seed = v
        # the derived seed comes first: a seed given by set, an axis or a variant overrides it
        overrides = [encode_override("seed", run_seed(self.study.seed, index))]
        overrides += [encode_override(k, v) for k, v in assigned]
        return RunSpec(index, seed, values, overrides)

    def _scaled(self, axis: Axis, value: Any) -> Any:
        return value * self.base_values[axis.key] if axis.relative else value

    # ------------------------------------------------------------------------------------------
    def keys(self) -> list[str]:
        """Every scenario key the study sets (its ``set``, axes and variants)."""
        return list(dict.fromkeys(key for _, key in self.key_places()))

    def key_places(self) -> list[tuple[str, str]]:
        """(where in the study file, scenario key) of every key the study sets: ``set.KEY``,
        ``axes.N.key``, ``axes.N.variants.NAME.KEY`` (an error names the entry at fault)."""
        places = [(f"set.{k}", k) for k in self.study.set]
        for i, a in enumerate(self.study.axes):
            if a.key:
                places.append((f"axes.{i}.key", a.key))
            else:
                places += [(f"axes.{i}.variants.{name}.{k}", k) for name, v in a.variants.items() for k in v]
        return places

    def assignments(self) -> list[tuple[str, Any]]:
        """(key, value) of everything the study assigns: its set, each value of its values
        axes, its variants' overrides (:func:`controller_kinds` reads its controllers there)."""
        out = list(self.study.set.items())
        for a in self.study.axes:
            out += [(a.key, v) for v in a.values or []]
            out += [item for v in (a.variants or {}).values() for item in v.items()]
        return out

    def validate(self) -> RunSetup:
        """Check the study before anything runs; raises ScenarioError (exit 2) if a key does not
        exist in the scenario schema, if the first run cannot be built, or if a variant cannot
        (variants are the study's own definitions, e.g. the controllers of an ROA map).
        Returns the setup of the first run (its plant fixes the metric columns)."""
        for where, key in self.key_places():
            if key_problem(key) is not None:  # said with the keys of this study's controllers
                raise ScenarioError(self.source, where, key_problem(key, controller_kinds(self.study.base, self.assignments())))
        base = self.study.base
        try:
            _, base_resolved = prepare(base, [encode_override(k, v) for k, v in self.study.set.items()])
        except ScenarioError as exc:
            raise ScenarioError(self.source, "set", f"the base scenario with the study's set is invalid: {exc}") from None
        for a in self.study.axes:
            if a.relative:
                try:
                    value = lookup(base_resolved, a.key)
                except (KeyError, IndexError, ValueError):
                    value = None
                if isinstance(value, bool) or not isinstance(value, (int, float)):
                    raise ScenarioError(self.source, f"axes.{a.name}", f"relative: the base value at {a.key} is not a number ({value!r})")
                self.base_values[a.key] = float(value)
        if len(self) == 0:
            raise ScenarioError(self.source, "axes", "the study has no runs")
        first = self.spec(0)
        try:
            setup, _ = prepare(base, first.overrides)
        except ScenarioError as exc:
            raise ScenarioError(self.source, "axes", f"the study's first run (index 0) is invalid: {exc}") from None
        self.code_files = list(controller_files(setup))
        for a in self.study.axes:
            for name, overrides in (a.variants or {}).items():
                try:
                    variant, _ = prepare(base, first.overrides + [encode_override(k, v) for k, v in overrides.items()])
                except ScenarioError as exc:
                    raise ScenarioError(self.source, f"axes.{a.name}.{name}", f"this variant is invalid: {exc}") from None
                self.code_files += controller_files(variant)
            if a.key in CODE_KEYS:  # an axis over which law runs: each value's plug-in code
                for v in a.values or []:
                    try:
                        other, _ = prepare(base, first.overrides + [encode_override(a.key, v)])
                    except ScenarioError as exc:
                        raise ScenarioError(self.source, f"axes.{a.name}", f"the value {v!r} is invalid: {exc}") from None
                    self.code_files += controller_files(other)
        return setup
