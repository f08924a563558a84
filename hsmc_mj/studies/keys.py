"""Does a dotted key name a scenario key? Checked against the schema, before anything runs.

A study's axes may set values that turn out invalid for some runs (those runs are recorded as
invalid), but a key that the scenario schema does not have is a mistake in the study itself:
every run would fail, so the study stops with exit code 2 before it starts.
"""

from __future__ import annotations

import types
import typing
from collections.abc import Iterable
from pathlib import Path
from typing import Annotated, Any, Union

from pydantic import BaseModel

from ..errors import ScenarioError
from ..kinds import registry
from ..scenario.compose import read_scenario_yaml
from ..scenario.schema import Scenario

__all__ = ["key_problem", "controller_kinds"]


def _members(annotation: Any) -> list[Any]:
    """The alternatives of an annotation, with Annotated / Optional unwrapped."""
    origin = typing.get_origin(annotation)
    if origin is Annotated:
        return _members(typing.get_args(annotation)[0])
    if origin in (Union, types.UnionType):
        out = []
        for arg in typing.get_args(annotation):
            if arg is not type(None):
                out += _members(arg)
        return out
    return [annotation]


def _step(annotation: Any, part: str) -> list[Any] | str:
    """The annotations that ``part`` leads to from ``annotation``, or why it leads nowhere."""
    found: list[Any] = []
    reasons: list[str] = []
    for member in _members(annotation):
        origin = typing.get_origin(member)
        if isinstance(member, type) and issubclass(member, BaseModel):
            if part in member.model_fields:
                found.append(member.model_fields[part].annotation)
            else:
                reasons.append(f"allowed keys here: {', '.join(member.model_fields)}")
        elif origin is list:
            if part.isdigit():
                found.append(typing.get_args(member)[0])
            else:
                reasons.append(f"a list, indexed by numbers (got {part!r})")
        elif origin is dict:
            found.append(typing.get_args(member)[1])
        elif member is Any:
            found.append(Any)
        else:
            reasons.append("a value, not a mapping")
    return found if found else "; or ".join(dict.fromkeys(reasons))


def controller_kinds(base: str, assignments: Iterable[tuple[str, Any]]) -> dict[str, type]:
    """The controller kinds (``type`` name -> config class) a study's runs use: the base
    scenario's, and each that one of ``assignments`` (key, value: its set, each value of its
    axes, its variants' or cases' overrides) names as ``controller.type`` or in a ``controller``
    mapping. Only for an unknown key's message; a kind that cannot be told is left out."""
    try:
        controller = read_scenario_yaml(Path(base)).get("controller")
    except ScenarioError:
        controller = None
    default = registry.DEFAULT_TYPE["controller"]
    base_type = controller.get("type", default) if isinstance(controller, dict) else default
    names = [base_type]
    for key, value in assignments:
        if key == "controller.type":
            names.append(value)
        elif key == "controller" and isinstance(value, dict):
            names.append(value.get("type", base_type))  # a mapping without a type merges into the base's
    found = {name: registry.find("controller", name) for name in dict.fromkeys(n for n in names if isinstance(n, str))}
    return {name: k.config for name, k in found.items() if k is not None}


def key_problem(key: str, controllers: dict[str, type] | None = None) -> str | None:
    """None if ``key`` (``controller.c.0``, ``seed``, ``disturbance.terms.0.amplitude``) exists
    in the scenario schema (in any controller or disturbance kind), else what is wrong.

    ``controllers`` (:func:`controller_kinds`) narrows the message of an unknown key under
    ``controller.`` to the keys of the study's own controller kinds: the keys of every kind
    (five lists for one misspelt gain) hid the few that could have been meant."""
    problem = _problem(key, [Scenario], 0)
    if problem and controllers and key.startswith("controller.") and len(key.split(".")) > 1:
        return _problem(key, list(controllers.values()), 1, names=list(controllers)) or problem
    return problem


def _problem(key: str, current: list[Any], start: int, names: list[str] | None = None) -> str | None:
    """:func:`key_problem` walking ``key``'s parts from ``start`` in the annotations ``current``
    (``names``: the controller kinds those are, to name each one's keys)."""
    if not key or any(not p for p in key.split(".")):
        return f"{key!r} is not a dotted key path"
    parts = key.split(".")
    if names and parts[start] not in {f for cls in current for f in cls.model_fields}:
        kinds = "; ".join(f"for type {name!r}: {', '.join(cls.model_fields)}" for name, cls in zip(names, current))
        return f"the scenario has no key {key!r} (controller: allowed keys {kinds})"
    for i, part in enumerate(parts[start:], start):
        nxt: list[Any] = []
        reason = ""
        for annotation in current:
            step = _step(annotation, part)
            if isinstance(step, str):
                reason = reason or step
            else:
                nxt += step
        if not nxt:
            where = ".".join(parts[:i]) or "the scenario"
            return f"the scenario has no key {key!r} ({where}: {reason})"
        current = nxt
    return None
