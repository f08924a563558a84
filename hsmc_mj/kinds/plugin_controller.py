"""A plug-in controller inside the package's ``Controller`` protocol, and what it is built with.

:class:`PluginController` wraps the object a plug-in's class returns
(:mod:`hsmc_mj.kinds.plugins` says what that object provides): it hands ``compute`` a copy of x,
checks every result (one finite number) and turns anything the plug-in raises into
:class:`PluginFailure`, worded with the user's own frames (:mod:`hsmc_mj.kinds.plugin_errors`).
:func:`users_interrupt` and ``_building`` tell a user's Ctrl-C from a plug-in's own
KeyboardInterrupt while its code runs.
"""

from __future__ import annotations

import json
import math
import numbers
import re
import signal
import threading
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..controllers.base import ControlUndefined
from ..loop import stops
from .plugin_errors import COMPILE_HINT, clean, describe, full_traceback, user_frames, where

__all__ = ["ControllerContext", "PluginController", "PluginFailure", "users_interrupt", "excerpt"]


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


def compiled_law_problem(offer: Any) -> str | None:
    """Why ``offer`` (what a plug-in's ``compiled_law()`` returned) is not a
    :class:`~hsmc_mj.controllers.base.CompiledLaw` the kernel can take, or None."""
    from ..compilable import is_compilable

    if not isinstance(offer, tuple) or len(offer) != 3:
        return f"returned {excerpt(offer, 60)}, not CompiledLaw(law, params, state)"
    law, params, state = offer
    if not (hasattr(law, "py_func") or is_compilable(law)):
        return (f"returned a law {excerpt(law, 60)} that is neither @hsmc_mj.compilable.compilable nor a numba "
                "njit function")
    if not isinstance(params, tuple):
        return f"returned params {excerpt(params, 60)}, not a tuple of numbers and numpy arrays"
    if not (isinstance(state, np.ndarray) and state.dtype == np.float64 and state.ndim == 1):
        return f"returned state {excerpt(state, 60)}, not a 1-D float64 numpy array"
    return None


class PluginController:
    """An outside controller object in the ``Controller`` protocol (see the module docstring).

    Everything the object does is the plug-in's: an exception of any kind (``SystemExit``,
    ``KeyboardInterrupt`` and other ``BaseException`` included) in its ``compute``, ``reset``,
    ``compiled_law`` or an attribute's property becomes a :class:`PluginFailure` whose reason
    names the plug-in and the line in the user's file, so the run ends ``failed`` with its
    summary, ``--json`` and recordings. ``compute`` gets a copy of the state: what it writes
    into its ``x`` never reaches the recorded trajectory."""

    def __init__(self, obj: Any, label: str, n: int, source_files: tuple[str, ...] = (), params: dict | None = None):
        self.obj = obj
        self.label = label
        self.params = dict(params or {})  # as the constructor got them (its Config's checks and defaults)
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

    def gains(self) -> dict:
        """What ``--json``'s ``controller_gains`` says of a plug-in: the params it was built with,
        as its constructor got them (after its ``Config``'s validation, defaults included), as
        JSON values (anything else as its text)."""
        return {"params": json.loads(json.dumps(self.params, default=str))}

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
            law = offer() if callable(offer) else None
        except stops.Stopped:
            return None  # the stop flag is set: the run ends at its first step
        except BaseException as exc:  # noqa: BLE001
            self._compiled_failure = self._pending = self._failure("compiled_law()", exc)
            return None
        finally:
            running[0] = False
        problem = None if law is None else compiled_law_problem(law)
        if problem is not None:  # fails the run at its first step, as one that raises does
            self._compiled_failure = self._pending = PluginFailure(f"{self.label}: compiled_law() {problem}; {COMPILE_HINT}")
            return None
        return law

    def compile_failure(self, exc: BaseException) -> PluginFailure:
        """The run's failure when numba cannot compile the kernel with this plug-in's law (the
        first lines of numba's message: its typing error, where in the law)."""
        head = " ".join(str(exc).split("\n")[:3])
        return PluginFailure(f"{self.label}: its compiled law does not compile with numba ({clean(head, 300)}); "
                             f"{COMPILE_HINT}")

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
