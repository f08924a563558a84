"""One registry for every kind a scenario names with ``type:``.

A kind is one :class:`Kind` entry: its group (``controller``, ``actuator``, ``disturbance``,
``event``), its ``type:`` name, its pydantic config class and its builder function. The
built-in kinds register themselves with :func:`register` exactly as a plug-in does
(:mod:`hsmc_mj.kinds.controllers`, :mod:`hsmc_mj.kinds.actuators`,
:mod:`hsmc_mj.kinds.disturbances`, :mod:`hsmc_mj.kinds.events`); from the registry follow

* the scenario schema's discriminated unions (:func:`union`, used by :mod:`hsmc_mj.scenario.schema`),
* the "allowed types" of its error messages (:func:`allowed`),
* the builders :mod:`hsmc_mj.scenario.build` calls (:func:`kind`): no dispatch on ``type`` there.

Installed packages add controller kinds through the entry-point group ``hsmc_mj.controllers``
(``my_smc = my_smc:MySMC``). Entry points are read lazily: only when a scenario names a type
that no registered kind has (:func:`find`), never at import. Such a kind validates as the
schema's member :data:`INSTALLED_TAG` (``{type: my_smc, params: {...}}``) and builds through
the entry registered for it.

Builders have one signature per group (``ctx`` is a :class:`BuildContext`, ``key`` the
scenario key of the entry, e.g. ``actuator.2``):

* controller: ``builder(cfg, ctx) -> Controller``;
* actuator: ``builder(cfg, ctx, key) -> (Stage, sub_period_steps)``;
* disturbance: ``builder(cfg, ctx, key) -> Profile``;
* event: ``builder(cfg, ctx, key) -> Event``.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Callable, Union

__all__ = ["Kind", "BuildContext", "length_message", "register", "kind", "kinds", "find", "allowed", "union", "tags",
           "GROUPS", "ENTRY_POINT_GROUP", "INSTALLED_TAG"]

GROUPS = ("controller", "actuator", "disturbance", "event")
#: the entry-point group through which installed packages add controller kinds
ENTRY_POINT_GROUP = "hsmc_mj.controllers"
#: the schema's union member that holds every controller kind registered after the schema
INSTALLED_TAG = "installed"
#: the ``type`` a mapping without one has, per group (None: the key is required)
DEFAULT_TYPE = {"controller": "hsmc"}


@dataclass(frozen=True)
class Kind:
    """One ``type:`` of one group: its config class and its builder."""

    group: str
    name: str
    config: type
    builder: Callable
    origin: str = "built-in"  # or "entry point <value>" for an installed kind


@dataclass
class BuildContext:
    """What a builder may use: the scenario, where it came from, the plants and dbar.

    ``nominal_plant`` is the model the controller knows; ``stepped_plant`` the one MuJoCo
    steps (None until it is built: disturbance terms and controllers do not need it);
    ``dbar`` the disturbance bound (None while the disturbance itself is being built)."""

    scenario: Any
    source: str
    scenario_dir: Path
    n: int
    nominal_plant: Any = None
    stepped_plant: Any = None
    dbar: Any = None
    #: (A, B) of the nominal model at the origin, once a builder asked for it
    _linearization: tuple | None = field(default=None, repr=False)

    def linearization(self):
        """(A, B) of the nominal model at the origin, paper coordinates (computed once)."""
        if self._linearization is None:
            from ..plant.dynamics import Dynamics, linearize

            self._linearization = linearize(Dynamics(self.nominal_plant))
        return self._linearization

    @property
    def linearized(self) -> bool:
        return self._linearization is not None

    def vector(self, values, key: str, what: str, length: int | None = None):
        """``values`` as a float array of ``length`` (default n), else a ScenarioError at ``key``."""
        import numpy as np

        from ..errors import ScenarioError

        length = self.n if length is None else length
        if len(values) != length:
            raise ScenarioError(self.source, key, length_message(self.scenario, key, length, what, len(values)))
        return np.asarray(values, dtype=float)


def length_message(scenario, key: str, length: int, what: str, got: int) -> str:
    """A vector of the wrong length at ``key``; where the scenario does not give it, that it is
    the default, the paper's plant's (a scenario of another plant met the paper's six-value
    initial_state and three offsets as errors at keys it did not write: found by an audit)."""
    from ..base.config import given

    said = f"expected {length} values ({what}), got {got}"
    if scenario is None or given(scenario, key):
        return said
    return (f"{said}: the default, made for the paper's plant (n = 3), not a value this scenario gives; "
            f"give {key} for this plant, or extend a shipped scenario of a plant like it")


_KINDS: dict[str, dict[str, Kind]] = {g: {} for g in GROUPS}
_lock = threading.Lock()
_entry_points_read = False
#: what loads an installed package's controller kind by name and registers it, and the schema's
#: member config for such kinds: :mod:`hsmc_mj.kinds.plugins` sets both when it is imported
#: (``hsmc_mj.kinds`` imports it), so the registry never imports the plug-in code above it
_installer: Callable[[str], None] | None = None
_installed_config: type | None = None


def set_installer(load: Callable[[str], None], config: type) -> None:
    """Install the loader of entry-point controller kinds and their config class."""
    global _installer, _installed_config
    _installer, _installed_config = load, config


def register(group: str, name: str, config: type, builder: Callable | None = None, origin: str = "built-in"):
    """Register kind ``name`` of ``group``: ``config`` (a pydantic model with a ``type``
    literal) built by ``builder``. Without ``builder`` it returns a decorator for one. A name
    registered twice is refused (a plug-in cannot replace a built-in kind)."""
    if group not in GROUPS:
        raise ValueError(f"unknown kind group {group!r}; expected one of {', '.join(GROUPS)}")
    if builder is None:
        return lambda fn: (register(group, name, config, fn, origin), fn)[1]
    with _lock:
        if name in _KINDS[group]:
            raise ValueError(f"the {group} kind {name!r} is registered already ({_KINDS[group][name].origin})")
        _KINDS[group][name] = Kind(group, name, config, builder, origin)
    return builder


def kinds(group: str) -> dict[str, Kind]:
    """The kinds of a group registered so far, in registration order (built-ins first)."""
    return dict(_KINDS[group])


def kind(group: str, name: str) -> Kind:
    """The kind ``name`` of ``group`` (reading entry points if it is not registered)."""
    found = find(group, name)
    if found is None:
        raise KeyError(f"no {group} kind {name!r}")
    return found


def find(group: str, name: str) -> Kind | None:
    """The kind, or None. An unknown controller name reads the installed packages' entry
    points once (and loads the one of that name)."""
    if not isinstance(name, str):
        return None
    found = _KINDS[group].get(name)
    if found is None and group == "controller" and _installer is not None:
        _installer(name)
        found = _KINDS[group].get(name)
    return found


def _entry_points():
    from importlib.metadata import entry_points

    return list(entry_points(group=ENTRY_POINT_GROUP))


class EntryPointError(Exception):
    """An installed entry point of this name exists but cannot be loaded."""


def installed_names() -> list[str]:
    """The controller kinds installed packages offer (read from their entry points)."""
    return sorted({ep.name for ep in _entry_points()} - set(_KINDS["controller"]) | {
        k.name for k in _KINDS["controller"].values() if k.origin != "built-in"})


def allowed(group: str) -> str:
    """The ``type:`` names a group accepts, as an error message states them."""
    names = ", ".join(repr(k) for k, v in _KINDS[group].items() if v.origin == "built-in")
    if group != "controller":
        return names
    extra = installed_names()
    return (f"{names} or a kind an installed package adds (entry-point group {ENTRY_POINT_GROUP}"
            + (f": {', '.join(map(repr, extra))})" if extra else "; none installed)"))


def _discriminate(group: str, static: frozenset[str], value: Any) -> str | None:
    default = DEFAULT_TYPE.get(group)
    if isinstance(value, dict):
        tag = value.get("type", default)
    else:
        tag = getattr(value, "type", default)
    if tag in static or not isinstance(tag, str):
        return tag
    if group == "controller":
        try:
            if find(group, tag) is not None:
                return INSTALLED_TAG
        except EntryPointError:
            return INSTALLED_TAG  # the member's validator states why
    return tag


def union(group: str, extra: dict[str, type] | None = None):
    """The discriminated union of a group's registered config classes (plus ``extra``
    members by tag), for a pydantic field."""
    from pydantic import Discriminator, Tag

    members = {k.name: k.config for k in _KINDS[group].values()}
    members.update(extra or {})
    tagged = tuple(Annotated[cls, Tag(name)] for name, cls in members.items())
    static = frozenset(members)

    def discriminate(value: Any) -> str | None:
        return _discriminate(group, static, value)

    discriminate.__name__ = f"{group}_type"
    return Annotated[Union[tagged], Discriminator(discriminate)]


def config_of(tag: str) -> type | None:
    """The config class of the schema's union member tagged ``tag`` (any group)."""
    if tag == INSTALLED_TAG:
        return _installed_config
    for g in GROUPS:
        if tag in _KINDS[g]:
            return _KINDS[g][tag].config
    return None


def group_of(tag: str) -> str | None:
    """The group whose kinds include ``tag`` (or whose discriminator names it)."""
    for g in GROUPS:
        if tag in _KINDS[g] or tag.startswith(f"{g}_type"):
            return g
    return "controller" if tag == INSTALLED_TAG else None


def tags() -> set[str]:
    """Every registered ``type:`` name and the installed member's tag (they appear in
    pydantic's error locations, never as keys of the scenario)."""
    return {name for g in GROUPS for name in _KINDS[g]} | {INSTALLED_TAG}
