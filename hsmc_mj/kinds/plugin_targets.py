"""Finding and building a plug-in controller: the ``file.py:Class`` or ``package.module:Name``
target imported (:func:`load_target`), its params validated against its ``Config``, and the
class built as ``Class(context, **params)`` (:func:`instantiate`); what cannot be built is a
ScenarioError at ``controller.target`` or ``controller.params`` before anything runs.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import inspect
import re
import sys
from pathlib import Path
from typing import Any


from ..errors import ScenarioError
from .plugin_errors import clean, describe, user_frames, where
from .registry import BuildContext
from .plugin_controller import ControllerContext, PluginController, _building, _read_only, excerpt, users_interrupt

__all__ = ["load_target", "instantiate", "split_target", "is_file_target"]



def _context(ctx: BuildContext) -> ControllerContext:
    from ..plant.model import state_names

    A, B = ctx.linearization()
    t = ctx.scenario.timing
    plant = ctx.nominal_plant
    return ControllerContext(
        n=plant.n, state_names=tuple(state_names(plant.n)), coordinate_names=tuple(plant.names),
        timestep=float(t.timestep), control_period=float(t.period),
        duration=float(t.duration), A=_read_only(A), B=_read_only(B), dbar=_read_only(ctx.dbar),
        seed=int(ctx.scenario.seed), scenario_file=str(ctx.source),
    )


def _file_module(path: Path, source: str):
    """The module of a .py file, imported under a name unique to its path and contents (the
    same file gives the same module in every process; an edited file, a new one)."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ScenarioError(source, "controller.target", f"cannot read {path}: {exc.strerror or exc}") from None
    digest = hashlib.sha256(str(path).encode() + b"\0" + data).hexdigest()[:16]
    name = f"hsmc_mj_plugin_{re.sub(r'[^A-Za-z0-9_]', '_', path.stem)}_{digest}"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise ScenarioError(source, "controller.target", f"{path} cannot be imported as a Python module")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    _importable(path.parent)
    try:
        with _building():
            spec.loader.exec_module(module)
    except BaseException as exc:  # noqa: BLE001 - SystemExit too: the plug-in's
        del sys.modules[name]
        if users_interrupt(exc):
            raise
        raise ScenarioError(source, "controller.target", f"importing {path} failed: {_said(exc, path.parent)}") from None
    return module


def _importable(folder: Path) -> None:
    """The plug-in's folder on ``sys.path``, first, as Python puts a script's folder: the
    plug-in imports the modules beside it (``import my_helpers``) as it would run alone."""
    entry = str(folder)
    if entry not in sys.path:
        sys.path.insert(0, entry)


def _said(exc: BaseException, folder: Path | None = None) -> str:
    """A plug-in's exception as ``Type: message (at file:line in function: code)``."""
    frames = user_frames(exc.__traceback__, (str(folder),) if folder else ())
    return describe(exc) + (f" (at {where(frames[-1])})" if frames else "")


def split_target(target: str) -> tuple[str, str]:
    """``file.py:Name`` or ``pkg.module:Name`` -> (where, attribute path)."""
    where, sep, attr = target.rpartition(":")
    return where, attr


def is_file_target(where: str) -> bool:
    return where.endswith(".py") or "/" in where or "\\" in where


def load_target(target: str, scenario_dir: Path, source: str) -> tuple[Any, str]:
    """The object ``target`` names, and where it was found (an absolute file, or a module).

    ``file.py:Name`` resolves relative to ``scenario_dir`` (the scenario file's folder)."""
    where, attr = split_target(target)
    if is_file_target(where):
        path = Path(where).expanduser()
        path = (path if path.is_absolute() else Path(scenario_dir) / path).resolve()
        if not path.is_file():
            what = "is not a file" if path.exists() else "does not exist"
            raise ScenarioError(source, "controller.target", f"{path} {what} (a .py file is looked for relative "
                                f"to the scenario's folder {scenario_dir})")
        module, found = _file_module(path, source), str(path)
    else:
        try:
            with _building():
                module = importlib.import_module(where)
        except ModuleNotFoundError as exc:
            raise ScenarioError(source, "controller.target", f"no module named {clean(str(exc.name), 200)!r} "
                                f"(importing {where!r}; is its package installed, or is the .py file's path meant?)") from None
        except BaseException as exc:  # noqa: BLE001 - SystemExit too: the plug-in's
            if users_interrupt(exc):
                raise
            raise ScenarioError(source, "controller.target", f"importing {where} failed: {_said(exc)}") from None
        found = where
    obj: Any = module
    for i, part in enumerate(attr.split(".")):
        if not hasattr(obj, part):
            holder = found if i == 0 else f"{found}:{'.'.join(attr.split('.')[:i])}"
            names = [n for n in dir(obj) if not n.startswith("_")]
            shown = ", ".join(names[:20]) + (" ..." if len(names) > 20 else "")
            raise ScenarioError(source, "controller.target", f"{holder} has no attribute {part!r} "
                                f"(it defines: {shown or 'nothing public'})")
        obj = getattr(obj, part)
    return obj, found


def _source_files(factory: Any) -> tuple[str, ...]:
    """The file that defines ``factory`` (its module's), if it has one."""
    module = sys.modules.get(getattr(factory, "__module__", "") or "")
    path = getattr(module, "__file__", None)
    return (str(Path(path).resolve()),) if path else ()


def _validated(factory: Any, params: dict, source: str, label: str, key: str = "controller.target") -> dict:
    """``params`` checked by the class's pydantic ``Config``, when it has one (its fields then
    are the keyword arguments), else as they are. A ``Config`` that is not a pydantic model
    class (``Config = 42``, a plain class, a model instance) is an error: left unused, the
    params it was meant to check would reach the constructor unchecked."""
    from pydantic import BaseModel, ValidationError

    schema = getattr(factory, "Config", None)
    if schema is None:
        return params
    if not (isinstance(schema, type) and issubclass(schema, BaseModel)):
        what = (f"the class {clean(schema.__name__, 80)}" if isinstance(schema, type)
                else f"the {clean(type(schema).__name__, 80)} {excerpt(schema, 60)}")
        raise ScenarioError(source, key, f"{label}: its Config is {what}, not a pydantic model; "
                            "Config, when a plug-in has one, must be a subclass of pydantic.BaseModel (its fields "
                            "validate the params and are the constructor's keyword arguments), or leave it out")
    try:
        checked = schema.model_validate(params)
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = ".".join(str(p) for p in err["loc"])
        key = f"controller.params.{loc}" if loc else "controller.params"
        more = f" ({exc.error_count() - 1} more)" if exc.error_count() > 1 else ""
        what = "unknown parameter" if err["type"] == "extra_forbidden" else err["msg"].removeprefix("Value error, ")
        raise ScenarioError(source, key, what + more) from None
    return {k: getattr(checked, k) for k in type(checked).model_fields}


def _not_a_controller_factory(factory: Any) -> str | None:
    """Why ``factory`` cannot be what builds a controller, or None: only a class or a function
    written in Python can (``sys:exit``, ``os:system`` or ``builtins:print`` are built-ins, an
    exception class builds an exception); the target is never called otherwise."""
    if inspect.isclass(factory):
        if issubclass(factory, BaseException):
            return f"an exception class ({clean(factory.__name__, 80)})"
        return None
    if inspect.isfunction(factory):
        return None
    return f"a {clean(type(factory).__name__, 80)} ({excerpt(factory, 60)})"


def instantiate(factory: Any, label: str, params: dict, ctx: BuildContext,
                key: str = "controller.target") -> PluginController:
    """``factory(context, **params)`` wrapped in a :class:`PluginController`; ``key`` is the scenario
    key that names the factory in messages (an installed kind's: ``controller.type``)."""
    source = ctx.source
    if not callable(factory):
        raise ScenarioError(source, key, f"{label} is a {clean(type(factory).__name__, 80)}, not "
                            "a class or function to build a controller with")
    refused = _not_a_controller_factory(factory)
    if refused:
        raise ScenarioError(source, key, f"{label} is {refused}, not a class or function to build a "
                            "controller with (a class defined in Python, built as Class(context, **params))")
    params = _validated(factory, params, source, label, key)
    context = _context(ctx)
    try:
        signature = inspect.signature(factory)
    except (TypeError, ValueError):
        signature = None
    if signature is not None:
        try:
            signature.bind(context, **params)
        except TypeError as exc:
            raise ScenarioError(source, "controller.params", f"{label}{signature} does not take these params "
                                f"({', '.join(params) or 'none'}): {exc}") from None
    files = _source_files(factory)
    own = Path(files[0]).parent if files else None
    try:
        with _building():
            obj = factory(context, **params)
            compute = getattr(obj, "compute", None)
    except BaseException as exc:  # noqa: BLE001 - SystemExit too: the plug-in's
        if users_interrupt(exc):
            raise
        raise ScenarioError(source, "controller.params" if params else key,
                            f"{label}(context, **params) raised {_said(exc, own)}") from None
    if not callable(compute):
        raise ScenarioError(source, key, f"{label} built a {clean(type(obj).__name__, 80)} without "
                            "a callable compute(x, f, b) (the method that returns the force u)")
    try:
        with _building():
            return PluginController(obj, label, ctx.n, files, params)
    except ValueError as exc:
        raise ScenarioError(source, key, f"{label}: {exc}") from None
