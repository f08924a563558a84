"""Does a dotted key name a scenario key? Checked against the schema, before anything runs.

A study's axes may set values that turn out invalid for some runs (those runs are recorded as
invalid), but a key that the scenario schema does not have is a mistake in the study itself:
every run would fail, so the study stops with exit code 2 before it starts.
"""

from __future__ import annotations

import types
import typing
from typing import Annotated, Any, Union

from pydantic import BaseModel

from ..scenario.schema import Scenario

__all__ = ["key_problem"]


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


def key_problem(key: str) -> str | None:
    """None if ``key`` (``controller.c.0``, ``seed``, ``disturbance.terms.0.amplitude``) exists
    in the scenario schema (in any controller or disturbance kind), else what is wrong."""
    if not key or any(not p for p in key.split(".")):
        return f"{key!r} is not a dotted key path"
    current: list[Any] = [Scenario]
    parts = key.split(".")
    for i, part in enumerate(parts):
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
