"""Controllers from outside the package: ``type: python`` and installed (entry-point) kinds.

A scenario names a plug-in controller in one of two ways::

    controller:
      type: python
      target: my_controller.py:MyController   # a .py file relative to the scenario, or pkg.module:Name
      params: {gain: 3.0}

    controller:
      type: my_smc             # an installed package's entry point in group hsmc_mj.controllers
      params: {gain: 3.0}

Either way the class is built as ``MyController(context, **params)`` with a
:class:`ControllerContext` (when the class has a pydantic model as its ``Config`` attribute, the
params are validated with it first, and its fields are the keyword arguments), and the object
it returns provides

* ``compute(x, f, b) -> float``: x the measured state in paper coordinates (length 2n), f and b
  the nominal model's f(x), b(x) of eq. (1) (length n), exactly what the built-in laws receive;
* optionally ``needs_dynamics = False`` (then f and b are None), ``reset()`` (called at the
  start of every run and episode), ``layer_names`` (a tuple of names of extra recorded signals,
  whose values it writes into ``self.layers``), ``parts`` (3 values: the equivalent, switching
  and compensator parts of u), ``surfaces`` (n values s_i) and ``compiled_law`` (forwarded
  unchanged, for the compiled engine).

:class:`PluginController` wraps the object in the package's ``Controller`` protocol
(:mod:`hsmc_mj.controllers.base`): it hands ``compute`` a copy of x (nothing the plug-in writes
reaches the recorded trajectory), checks every result (one finite number: a float, a numpy
scalar or an array of one number) and turns anything the plug-in raises, ``BaseException``
included, into :class:`PluginFailure` (a ``ControlUndefined``), so that the run ends ``failed``
with a bounded, clean reason naming the plug-in and the line of the user's file
(:mod:`hsmc_mj.kinds.plugin_errors`). What cannot be built (no file, no module, no class, a
target that is not a class or Python function, a constructor that raises or refuses the
params, an object without ``compute``) is a ScenarioError at ``controller.target`` or
``controller.params`` before anything runs. A ``file.py`` target's folder goes on ``sys.path``
(the plug-in imports the modules beside it). While its code runs,
:data:`hsmc_mj.loop.stops.in_plugin` is set: a stuck ``compute`` is ended by a second stop
signal (:mod:`hsmc_mj.loop.stops`).
"""

from __future__ import annotations

import re
from typing import Any, Literal

from pydantic import Field, field_validator

from . import registry
from .registry import BuildContext, register
from ..base.config import Part
from .plugin_controller import ControllerContext, PluginController, PluginFailure  # noqa: F401 - the plug-in API
from .plugin_targets import instantiate, is_file_target, load_target
from ..base.safe_input import excerpt

__all__ = ["ControllerContext", "PluginController", "PluginFailure", "PythonControllerConfig",
           "InstalledControllerConfig", "load_target", "register_installed"]


_TARGET = re.compile(r"^.+:[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*$", re.S)
#: what a target's error says is expected
_FORM = "expected file.py:ClassName (a file relative to the scenario) or package.module:ClassName"


def _without_drive(where: str) -> str:
    """``where`` without a Windows drive (``C:``), whose colon is not the target's."""
    return where[2:] if re.match(r"^[A-Za-z]:[\\/]", where) else where


class PythonControllerConfig(Part):
    """A controller class from a .py file (relative to the scenario) or an importable module,
    built as ``Class(context, **params)``."""

    type: Literal["python"]
    """Your own controller class, built as `Class(context, **params)` (see [Your controller](plugins.md))."""
    target: str  # my_controller.py:MyController or pkg.module:Name
    """`my_controller.py:MyController` (a file relative to the scenario) or `package.module:Name`."""
    params: dict[str, Any] = Field(default_factory=dict)  # keyword arguments of the constructor
    """Keyword arguments of its constructor."""

    @field_validator("target", mode="before")
    @classmethod
    def _text(cls, target: Any) -> Any:
        """A target that YAML did not read as text: ``--set controller.target=p.py:`` (or an
        unquoted ``p.py: ``) is the mapping {p.py: null}, a number is a number."""
        if isinstance(target, str):
            return target
        if isinstance(target, dict) and len(target) == 1 and next(iter(target.values())) is None:
            read = (f"YAML read it as the mapping {excerpt(target, 60)} (a colon at the end starts a mapping): "
                    "the class's name after the colon is missing")
        else:
            read = f"got {type(target).__name__} {excerpt(target, 60)}"
        raise ValueError(f"{_FORM}, as text; {read}")

    @field_validator("target")
    @classmethod
    def _form(cls, target: str) -> str:
        if "\x00" in target or not _TARGET.match(target):
            raise ValueError(f"{_FORM}, got {target[:120]!r}")
        where = target.rpartition(":")[0]
        if ":" in _without_drive(where) and (".py:" in where or not is_file_target(where)):
            # 'p.py:Base:extra' would import the module 'p.py:Base' (no module named 'p')
            raise ValueError(f"{_FORM}: one colon, before the class's name (a nested class is Outer.Inner), "
                             f"got {target[:120]!r}")
        return target

    @field_validator("params")
    @classmethod
    def _names(cls, params: dict) -> dict:
        bad = [k for k in params if not k.isidentifier()]
        if bad:
            raise ValueError(f"params are keyword arguments: {bad[0][:60]!r} is not a Python name")
        return params


@register("controller", "python", PythonControllerConfig)
def build_python(cfg: PythonControllerConfig, ctx: BuildContext) -> PluginController:
    """The ``target`` class built as ``Class(context, **params)``."""
    factory, _ = load_target(cfg.target, ctx.scenario_dir, ctx.source)
    return instantiate(factory, f"plug-in controller {cfg.target}", dict(cfg.params), ctx)


class InstalledControllerConfig(Part):
    """A controller kind an installed package adds (entry-point group ``hsmc_mj.controllers``):
    ``{type: <its name>, params: {...}}``."""

    type: str
    """The name an installed package registers (entry-point group `hsmc_mj.controllers`)."""
    params: dict[str, Any] = Field(default_factory=dict)
    """Keyword arguments of its constructor."""

    @field_validator("type")
    @classmethod
    def _installed(cls, name: str) -> str:
        try:
            if registry.find("controller", name) is None:
                raise ValueError(f"unknown type {name!r}; expected one of {registry.allowed('controller')}")
        except registry.EntryPointError as exc:
            raise ValueError(str(exc)) from None
        return name


def _build_installed(factory: Any, name: str, origin: str, cfg: InstalledControllerConfig, ctx: BuildContext):
    return instantiate(factory, f"controller kind {name!r} ({origin})", dict(cfg.params), ctx, key="controller.type")


def register_installed(name: str, factory: Any, origin: str) -> None:
    """Register an installed package's controller class as kind ``name``."""
    from functools import partial

    register("controller", name, InstalledControllerConfig, partial(_build_installed, factory, name, origin), origin)


def _load_entry_point(name: str) -> None:
    """Load the installed entry point ``name`` (group ``hsmc_mj.controllers``), if there is one,
    and register its class as a controller kind; one that does not import is an EntryPointError."""
    for ep in registry._entry_points():  # through the module: a test replaces it
        if ep.name != name:
            continue
        try:
            target = ep.load()
        except Exception as exc:  # an installed package that does not import
            raise registry.EntryPointError(f"the entry point {ep.name} = {ep.value} (group {registry.ENTRY_POINT_GROUP}) "
                                           f"cannot be loaded: {type(exc).__name__}: {exc}") from None
        with registry._lock:
            if name in registry.kinds("controller"):
                return
        register_installed(name, target, f"entry point {ep.value}")
        return


registry.set_installer(_load_entry_point, InstalledControllerConfig)
