"""The documentation's reference pages, generated from the code so that they cannot drift:
the scenario keys from the pydantic schema and the kind registry (type, default and meaning of
every key; every ``type:`` of every kind), the command line from the typer commands.

``docs/hooks.py`` puts them into the pages at build time (``mkdocs build``); ``python -m
hsmc_mj.reference scenario|cli`` prints them.
"""

from __future__ import annotations

import json
import types
import typing
from typing import Any, Literal, Union

from pydantic import BaseModel
from pydantic_core import PydanticUndefined

__all__ = ["scenario_reference", "cli_reference", "scenario_keys"]


# ---------------------------------------------------------------------------------------------
# types and defaults as a reader of a YAML file sees them


def _bounds(metadata) -> str:
    """`` > 0`` or `` ≥ 0`` from annotated-types constraints (also inside a FieldInfo)."""
    for m in metadata:
        for sub in [m, *getattr(m, "metadata", [])]:
            if getattr(sub, "gt", None) is not None:
                return f" > {sub.gt:g}"
            if getattr(sub, "ge", None) is not None:
                return f" ≥ {sub.ge:g}"
    return ""


def type_text(annotation: Any, metadata=()) -> str:
    """A field's type in words: ``number > 0``, ``list of number``, ``rk4 | euler``, ..."""
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    if origin is typing.Annotated:
        return type_text(args[0], [*metadata, *args[1:]])
    if origin in (Union, types.UnionType):
        members = [a for a in args if a is not type(None)]
        text = " or ".join(type_text(a) for a in members) if len(members) < 4 else "one of the kinds below"
        if any(typing.get_origin(a) is typing.Annotated and _is_kind(typing.get_args(a)[0]) for a in members):
            text = "one of the kinds below"
        return text + (" or null" if type(None) in args else "") + _bounds(metadata)
    if origin is Literal:
        return " or ".join(f"`{a}`" for a in args)
    if origin is list:
        return f"list of {type_text(args[0])}" if args else "list"
    if origin is dict:
        return f"mapping of name → {type_text(args[1])}" if args else "mapping"
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return "mapping (below)"
    names = {float: "number", int: "integer", str: "text", bool: "true | false", complex: "pole (number or `-5+5j`)"}
    if annotation is Any:
        return "any"
    return names.get(annotation, getattr(annotation, "__name__", str(annotation))) + _bounds(metadata)


def _is_kind(cls) -> bool:
    return isinstance(cls, type) and issubclass(cls, BaseModel) and "type" in cls.model_fields


#: keys whose defaults live in the code that applies them (the schema's default is {})
CODE_DEFAULTS = {"limits": ("hsmc_mj.loop.simulation", "DEFAULT_LIMITS"),
                 "metrics.tolerance": ("hsmc_mj.analysis.metrics", "DEFAULT_TOLERANCE")}


def default_text(field, key: str = "") -> str:
    if key in CODE_DEFAULTS:
        import importlib

        module, name = CODE_DEFAULTS[key]
        value = getattr(importlib.import_module(module), name)
        return f"`{json.dumps({k: v for k, v in value.items() if v is not None})}`"
    if field.is_required():
        return "required"
    value = field.default_factory() if field.default_factory is not None else field.default
    if value is PydanticUndefined:
        return "required"
    if isinstance(value, BaseModel):
        return "(below)" if not _is_kind(type(value)) else f"`type: {value.type}`"
    if isinstance(value, list) and value and isinstance(value[0], BaseModel):
        value = [v.model_dump(exclude_defaults=True) | {"type": v.type} for v in value]
    if value is None:
        return "null"
    return f"`{json.dumps(value, ensure_ascii=False, default=str)}`"


def _section(annotation):
    """The Part model a field opens as a section of its own (None for values and kinds)."""
    for _ in range(4):
        origin = typing.get_origin(annotation)
        if origin is typing.Annotated:
            annotation = typing.get_args(annotation)[0]
        elif origin in (Union, types.UnionType):
            members = [a for a in typing.get_args(annotation) if a is not type(None)]
            if len(members) != 1:
                return None
            annotation = members[0]
        else:
            break
    if isinstance(annotation, type) and issubclass(annotation, BaseModel) and not _is_kind(annotation):
        return annotation
    return None


def _rows(model: type[BaseModel], prefix: str, skip_type: bool = False) -> tuple[list[str], list[tuple[str, type]]]:
    """The table rows of ``model``'s keys under ``prefix`` and the sections nested in it."""
    rows, nested = [], []
    for name, field in model.model_fields.items():
        if name == "type" and skip_type:
            continue
        key = f"{prefix}{name}"
        sub = _section(field.annotation)
        if sub is not None:
            nested.append((key, sub))
        rows.append(f"| `{key}` | {_cell(type_text(field.annotation, field.metadata))} | {_cell(default_text(field, key))} | "
                    f"{_cell(field.description or '')} |")
    return rows, nested


def _cell(text: str) -> str:
    """One table cell: one line, Sphinx roles as code, ``|`` escaped."""
    import re

    text = re.sub(r":(?:mod|func|class|meth|data):`~?([^`]+)`", r"`\1`", " ".join(text.split()))
    return text.replace("|", "\\|")


def _table(rows: list[str]) -> list[str]:
    return ["| key | type | default | meaning |", "|---|---|---|---|", *rows, ""]


def _model_tables(model, prefix: str, level: str, skip_type: bool = False) -> list[str]:
    rows, nested = _rows(model, prefix, skip_type)
    out = _table(rows)
    for key, sub in nested:
        out += [f"{level} `{key}`", "", *_doc(sub), *_model_tables(sub, key + ".", level)]
    return out


def _doc(model) -> list[str]:
    doc = model.__doc__ if model.__doc__ and model.__doc__ != BaseModel.__doc__ else ""
    return [_cell(doc).replace("\\|", "|"), ""] if doc else []


GROUP_KEYS = {"controller": "controller", "actuator": "actuator[i]", "disturbance": "disturbance.terms[i]",
              "event": "events[i]"}


def scenario_reference() -> str:
    """Markdown: every scenario key (type, default, meaning), then every kind of every group."""
    from .kinds import registry
    from .scenario.schema import Scenario

    out = ["## Sections", "", *_model_tables(Scenario, "", "###"), "## Kinds", "",
           "Each entry of these keys names its kind with `type:`; the other keys are the kind's own.", ""]
    for group in registry.GROUPS:
        out += [f"### {group} kinds (`{GROUP_KEYS[group]}`)", ""]
        for name, k in registry.kinds(group).items():
            meaning = k.config.model_fields["type"].description  # else the class's docstring
            out += [f"#### `type: {name}`", "", *([_cell(meaning).replace("\\|", "|"), ""] if meaning else _doc(k.config))]
            out += _model_tables(k.config, f"{GROUP_KEYS[group]}.", "#####", skip_type=True)
    out += ["An installed package adds controller kinds of its own through the entry-point group "
            f"`{registry.ENTRY_POINT_GROUP}`: `{{type: <its name>, params: {{...}}}}`, the params validated by "
            "the class's own `Config` (see [Your controller](plugins.md)).", ""]
    return "\n".join(out) + "\n"


def scenario_keys() -> list[str]:
    """Every key path the reference names (``timing.duration``, ``controller.k``, ...)."""
    import re

    return re.findall(r"^\| `([^`]+)` \|", scenario_reference(), re.M)


# ---------------------------------------------------------------------------------------------
# the command line


def cli_reference() -> str:
    """Markdown: every ``hsmc-mj`` command, its usage, help and options, from the typer app
    (typer's own click: the contexts come from the command group's ``context_class``)."""
    import typer

    from .cli.app import app

    group = typer.main.get_command(app)
    ctx = group.context_class(group, info_name="hsmc-mj")
    out = []
    for name, cmd in group.commands.items():
        sub = cmd.context_class(cmd, info_name=name, parent=ctx)
        usage = " ".join(cmd.get_usage(sub).removeprefix("Usage:").split())
        for p in cmd.params:  # typer writes an argument {name}: as the table names it
            usage = usage.replace("{" + p.name + "}", p.name.upper())
        out += [f"### `hsmc-mj {name}`", "", "```text", usage, "```", "", " ".join((cmd.help or "").split()), ""]
        rows = []
        for p in cmd.params:
            if p.hidden if hasattr(p, "hidden") else False:
                continue
            if p.param_type_name == "argument":
                what = f"`{p.name.upper()}`"
                kind = "argument" + (", repeatable" if p.nargs == -1 else "")
            else:
                what = ", ".join(f"`{o}`" for o in [*p.opts, *p.secondary_opts])
                shown = p.display_type(sub).strip("<>")
                shown = {"list[str]": "text", "str": "text", "int range": "integer", "int": "integer",
                         "float range": "number", "float": "number",
                         "Path": "path"}.get(shown, shown)  # (a path option's parser: cli.options.path_parser)
                kind = "flag" if p.is_flag else shown + (", repeatable" if p.multiple else "")
            rows.append(f"| {what} | {_cell(kind)} | {_cell(_default(p))} | {_cell(p.help or '')} |")
        if rows:
            out += ["| argument or option | type | default | meaning |", "|---|---|---|---|", *rows, ""]
    return "\n".join(out) + "\n"


def _default(p) -> str:
    if p.default is None or (getattr(p, "is_flag", False) and p.default is False) or p.default in ((), []):
        return "—"
    return f"`{p.default}`"


if __name__ == "__main__":
    import sys

    print(scenario_reference() if sys.argv[1:] == ["scenario"] else cli_reference())
