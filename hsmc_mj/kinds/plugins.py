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

import hashlib
import importlib
import importlib.util
import inspect
import math
import numbers
import re
import signal
import sys
import threading
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from pydantic import Field, field_validator

from ..controllers.base import ControlUndefined
from ..errors import ScenarioError
from ..loop import stops
from .plugin_errors import clean, describe, full_traceback, user_frames, where
from . import registry
from .registry import BuildContext, register
from ..base.config import Part

__all__ = ["ControllerContext", "PluginController", "PluginFailure", "PythonControllerConfig",
           "InstalledControllerConfig", "load_target", "register_installed"]


@dataclass(frozen=True)
class ControllerContext:
    """What a plug-in controller is built with (``MyController(context, **params)``).

    ``A`` (2n x 2n) and ``B`` (2n) are the nominal model's linearization x' = A x + B u at the
    origin in the paper's coordinates (:func:`hsmc_mj.plant.dynamics.linearize`, what
    ``hsmc-mj linearize`` prints); ``dbar`` (n) the disturbance bound of eq. (18). The arrays
    are read-only copies: no controller can change them under another."""

    n: int  # subsystems; the state has 2n entries x1..x2n
    state_names: tuple[str, ...]  # x1..x2n
    coordinate_names: tuple[str, ...]  # the model's subsystems, paper order
    timestep: float  # physics step [s]
    control_period: float  # the controller acts every control_period [s] (zero-order hold)
    duration: float  # of a run [s]
    A: Any  # np.ndarray (2n, 2n), read-only
    B: Any  # np.ndarray (2n,), read-only
    dbar: Any  # np.ndarray (n,), read-only
    seed: int  # the scenario's seed
    scenario_file: str  # the scenario the controller was built for


class PluginFailure(ControlUndefined):
    """A plug-in's ``compute`` (or ``reset``) raised, or returned something that is not a
    finite number: the run ends ``failed`` with this reason. ``frames``: the traceback's
    frames in the user's files (:func:`hsmc_mj.kinds.plugin_errors.user_frames`, [] when the
    plug-in raised nothing), ``full``: the whole traceback as text (None then)."""

    def __init__(self, message: str, frames: list | None = None, full: str | None = None):
        super().__init__(message)
        self.frames = list(frames or [])
        self.full = full


_sigint_came = [False]  # a real SIGINT came while a plug-in was imported or built (_building)


def _sigint_while_building(signum, frame):
    _sigint_came[0] = True
    raise KeyboardInterrupt


def _sigint_raises() -> bool:
    """Whether a real SIGINT would raise KeyboardInterrupt here and now: on the main thread
    with Python's default handler. Under the run's stop guard (:mod:`hsmc_mj.loop.stops`), in
    a study's worker that ignores SIGINT, or off the main thread, it cannot: a
    KeyboardInterrupt there is the plug-in's own."""
    if threading.current_thread() is not threading.main_thread():
        return False
    try:  # Python's own handler, or the hsmc-mj command's (stops.raise_on_stop), which raises too
        return signal.getsignal(signal.SIGINT) in (signal.default_int_handler, stops.raising_handler)
    except (ValueError, OSError):
        return True


@contextmanager
def _building():
    """While a plug-in's module is imported or its class built where SIGINT raises: a real
    Ctrl-C is told apart from a KeyboardInterrupt the plug-in raises itself (the handler
    notes the signal). Elsewhere nothing changes."""
    if not _sigint_raises():
        yield
        return
    _sigint_came[0] = False
    previous = signal.signal(signal.SIGINT, _sigint_while_building)
    try:
        yield
    except KeyboardInterrupt as exc:
        if not _sigint_came[0] and not stops.stopped():  # no stop signal came: the plug-in raised it
            exc._hsmc_mj_plugins_own = True
        raise
    finally:
        signal.signal(signal.SIGINT, previous)


def users_interrupt(exc: BaseException) -> bool:
    """Whether ``exc``, caught from a plug-in's code, is a stop of the user's and must pass
    (not the plug-in's failure): a :class:`~hsmc_mj.loop.stops.Stopped`, or a
    KeyboardInterrupt that a real Ctrl-C may have raised (:func:`_sigint_raises`; while the
    plug-in is built, :func:`_building` knows)."""
    if isinstance(exc, stops.Stopped):
        return True
    if not isinstance(exc, KeyboardInterrupt) or getattr(exc, "_hsmc_mj_plugins_own", False):
        return False
    return _sigint_raises() or stops.stopped()  # (SIGTERM, SIGHUP raise it too in the command)


def _read_only(a):
    import numpy as np

    out = np.array(a, dtype=float, copy=True)
    out.setflags(write=False)
    return out


_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_.-]{0,63}$")


def _as_force(u: Any) -> float | str:
    """u as a float, or why it is not a finite number (the plug-in's mistake, never ours):
    a Python or numpy number, or a numpy array of one number (``np.array([u])``)."""
    import numpy as np

    if isinstance(u, np.ndarray):
        if u.size != 1 or u.dtype.kind not in "fiu":
            return f"returned an array of shape {u.shape} and dtype {u.dtype}, not one number"
        u = u.reshape(-1)[0]
    if isinstance(u, (bool, np.bool_)) or not isinstance(u, numbers.Real):
        return f"returned {clean(type(u).__name__, 80)} {excerpt(u, 80)}, not a number"
    try:
        value = float(u)
    except (OverflowError, ValueError, TypeError):  # 10**400: no float holds it
        return f"returned u = {excerpt(u, 40)}, beyond any float"
    if not math.isfinite(value):
        return f"returned u = {value}, not a finite number"
    return value


def excerpt(value: Any, limit: int) -> str:
    from ..base.safe_input import excerpt as _excerpt

    return clean(_excerpt(value, limit), limit + 20)


class PluginController:
    """An outside controller object in the ``Controller`` protocol (see the module docstring).

    Everything the object does is the plug-in's: an exception of any kind (``SystemExit``,
    ``KeyboardInterrupt`` and other ``BaseException`` included) in its ``compute``, ``reset``,
    ``compiled_law`` or an attribute's property becomes a :class:`PluginFailure` whose reason
    names the plug-in and the line in the user's file, so the run ends ``failed`` with its
    summary, ``--json`` and recordings. ``compute`` gets a copy of the state: what it writes
    into its ``x`` never reaches the recorded trajectory."""

    def __init__(self, obj: Any, label: str, n: int, source_files: tuple[str, ...] = ()):
        self.obj = obj
        self.label = label
        self.source_files = tuple(source_files)  # the law's code (a study's identity digests it)
        # the user's folders, even inside site-packages (an installed kind's package)
        self._own = tuple(sorted({str(Path(f).parent) for f in self.source_files}))
        self.needs_dynamics = bool(self._attribute("needs_dynamics", True))
        names = self._attribute("layer_names", ())
        self.layer_names = tuple(names) if isinstance(names, (tuple, list)) else names
        if not isinstance(self.layer_names, tuple) or not all(isinstance(s, str) and _NAME.match(s) for s in self.layer_names) \
                or len(set(self.layer_names)) != len(self.layer_names):
            raise ValueError(f"layer_names must be a tuple of distinct names (letters, digits, _ . -; "
                             f"at most 64 characters), got {excerpt(names, 120)}")
        self.parts = [math.nan] * 3
        self.layers = [math.nan] * len(self.layer_names)
        self.surfaces = [math.nan] * n
        if self.layer_names and not self._attribute("layers", None, present=True):
            obj.layers = [math.nan] * len(self.layer_names)  # it writes its values here
        # what to copy from the object after each compute: (its attribute, our list)
        self._copies = [(name, buf) for name, buf in (("parts", self.parts), ("layers", self.layers),
                                                      ("surfaces", self.surfaces))
                        if buf and self._attribute(name, None, present=True)]
        for name, buf in self._copies:
            self._check_length(name, self._attribute(name, None), len(buf), ValueError)
        self._compute = obj.compute
        reset = self._attribute("reset", None)
        self._reset = reset if callable(reset) else None
        self._pending: PluginFailure | None = None  # a failure before the first step (reset)
        self._compiled_failure: PluginFailure | None = None  # compiled_law() raised (asked before reset)
        self.offers_compiled = self._attribute("compiled_law", None, present=True)

    def _attribute(self, name: str, default: Any, present: bool = False) -> Any:
        """The object's attribute (or whether it has it); a property that raises is the
        plug-in's error, said as a ValueError naming the attribute."""
        try:
            if present:
                return hasattr(self.obj, name)
            return getattr(self.obj, name, default)
        except BaseException as exc:  # noqa: BLE001 - the plug-in's, whatever it is
            self._reraise_users_interrupt(exc)
            raise ValueError(f"reading its {name} raised {self._say(exc)}") from None

    def _say(self, exc: BaseException) -> str:
        """``Type: message (at file:line in function: code)``, the innermost frame of the user's."""
        frames = user_frames(exc.__traceback__, self._own)
        return describe(exc) + (f" (at {where(frames[-1])})" if frames else "")

    @staticmethod
    def _reraise_users_interrupt(exc: BaseException) -> None:
        if users_interrupt(exc):
            raise exc

    def _failure(self, what: str, exc: BaseException) -> PluginFailure:
        self._reraise_users_interrupt(exc)
        frames = user_frames(exc.__traceback__, self._own)
        text = f"{self.label}: {what} raised {describe(exc)}" + (f" (at {where(frames[-1])})" if frames else "")
        return PluginFailure(text, frames, full_traceback(exc))

    def _check_length(self, name, values, length, error):
        try:
            got = len(values)
        except BaseException as exc:  # noqa: BLE001 - a __len__ of the plug-in's
            self._reraise_users_interrupt(exc)
            raise error(f"{self.label}: {name} must be a sequence of {length} numbers, got "
                        f"{clean(type(values).__name__, 80)}") from None
        if got != length:
            raise error(f"{self.label}: {name} must hold {length} value{'s' if length != 1 else ''}, got {got}")

    def reset(self) -> None:
        """The object's ``reset()``; an exception there fails the run at its first control step."""
        self._pending = self._compiled_failure
        if self._reset is not None:
            running = stops.in_plugin
            running[0] = True
            try:
                self._reset()
            except stops.Stopped:
                pass  # the stop flag is set: the run ends at its first step, with its files
            except BaseException as exc:  # noqa: BLE001 - SystemExit too: the plug-in's
                self._pending = self._failure("reset()", exc)
            finally:
                running[0] = False

    def compiled_law(self):
        """The object's ``compiled_law()``, or None (the Python engine) when it has none; one that
        raises fails the run at its first step, on the Python engine."""
        self._compiled_failure = None
        if not self.offers_compiled:
            return None
        running = stops.in_plugin
        running[0] = True
        try:
            offer = self.obj.compiled_law
            return offer() if callable(offer) else None
        except stops.Stopped:
            return None  # the stop flag is set: the run ends at its first step
        except BaseException as exc:  # noqa: BLE001
            self._compiled_failure = self._pending = self._failure("compiled_law()", exc)
            return None
        finally:
            running[0] = False

    def compute(self, x, f, b) -> float:
        """u from the object's ``compute(x, f, b)`` on a copy of x, checked to be a finite number."""
        if self._pending is not None:
            raise self._pending
        running = stops.in_plugin
        running[0] = True
        try:
            u = self._compute(x[:] if type(x) is list else list(x), f, b)
        except BaseException as exc:  # its own ControlUndefined too: the reason names the plug-in
            running[0] = False
            raise self._failure("compute", exc) from None
        running[0] = False
        if type(u) is not float:  # the common case is one test; the rest checks and says why
            u = _as_force(u)
            if type(u) is str:
                raise PluginFailure(f"{self.label}: compute {u}")
        elif not -math.inf < u < math.inf:
            raise PluginFailure(f"{self.label}: compute returned u = {u}, not a finite number")
        for name, buf in self._copies:
            try:
                values = getattr(self.obj, name)
            except BaseException as exc:  # noqa: BLE001 - a property of the plug-in's that raises
                raise self._failure(f"reading its {name}", exc) from None
            self._check_length(name, values, len(buf), PluginFailure)
            try:
                buf[:] = [float(v) for v in values]
            except BaseException as exc:  # noqa: BLE001 - not numbers (or their __float__ raises)
                self._reraise_users_interrupt(exc)
                raise PluginFailure(f"{self.label}: its {name} are not numbers ({describe(exc)})") from None
        return u


# ---------------------------------------------------------------------------------------------
# building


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


def _validated(factory: Any, params: dict, source: str) -> dict:
    """``params`` checked by the class's pydantic ``Config``, when it has one (its fields then
    are the keyword arguments), else as they are."""
    from pydantic import BaseModel, ValidationError

    schema = getattr(factory, "Config", None)
    if not (isinstance(schema, type) and issubclass(schema, BaseModel)):
        return params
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


def instantiate(factory: Any, label: str, params: dict, ctx: BuildContext) -> PluginController:
    """``factory(context, **params)`` wrapped in a :class:`PluginController`."""
    source = ctx.source
    if not callable(factory):
        raise ScenarioError(source, "controller.target", f"{label} is a {clean(type(factory).__name__, 80)}, not "
                            "a class or function to build a controller with")
    refused = _not_a_controller_factory(factory)
    if refused:
        raise ScenarioError(source, "controller.target", f"{label} is {refused}, not a class or function to build a "
                            "controller with (a class defined in Python, built as Class(context, **params))")
    params = _validated(factory, params, source)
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
        key = "controller.params" if params else "controller.target"
        raise ScenarioError(source, key, f"{label}(context, **params) raised {_said(exc, own)}") from None
    if not callable(compute):
        raise ScenarioError(source, "controller.target", f"{label} built a {clean(type(obj).__name__, 80)} without "
                            "a callable compute(x, f, b) (the method that returns the force u)")
    try:
        with _building():
            return PluginController(obj, label, ctx.n, files)
    except ValueError as exc:
        raise ScenarioError(source, "controller.target", f"{label}: {exc}") from None


_TARGET = re.compile(r"^.+:[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*$", re.S)


class PythonControllerConfig(Part):
    """A controller class from a .py file (relative to the scenario) or an importable module,
    built as ``Class(context, **params)``."""

    type: Literal["python"]
    """Your own controller class, built as `Class(context, **params)` (see [Your controller](plugins.md))."""
    target: str  # my_controller.py:MyController or pkg.module:Name
    """`my_controller.py:MyController` (a file relative to the scenario) or `package.module:Name`."""
    params: dict[str, Any] = Field(default_factory=dict)  # keyword arguments of the constructor
    """Keyword arguments of its constructor."""

    @field_validator("target")
    @classmethod
    def _form(cls, target: str) -> str:
        if "\x00" in target or not _TARGET.match(target):
            raise ValueError("expected file.py:ClassName (a file relative to the scenario) or "
                             f"package.module:ClassName, got {target[:120]!r}")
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
    return instantiate(factory, f"controller kind {name!r} ({origin})", dict(cfg.params), ctx)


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
