"""Plant-model mismatch: the plant MuJoCo steps, built from the same MJCF file with PyMJCF.

The controller keeps the nominal (unperturbed) model; only the stepped plant changes. Every
change is made on dm_control's ``mjcf`` element tree, never on the XML text:

* ``mass: {body: s}``        m <- s m and the inertia tensor I <- s I (same shape, same density map;
                             a body without ``<inertial>`` as if each geom's density were s times)
* ``length: {body: s}``      the body's extent scales by s: its ``<inertial>`` pos, its geoms'
                             pos/fromto, its sites and its child bodies' positions move together,
                             and I <- s^2 I (mass kept; a thin rod's m l^2 / 12 scales with l^2)
* ``damping: {joint: c}``    joint viscous damping (N m s / rad, N s / m)
* ``frictionloss: {joint: F}`` joint dry friction (MuJoCo's friction-loss constraint)
* ``rail_friction: F``       dry friction on every slide joint (the cart's rail)
* ``rail_damping: c``        viscous damping on every slide joint
* ``gravity: g``             |gravity| <- g, direction kept

:func:`copy_parameters` writes one compiled model's parameters into another of the same
structure: a parameter change at time t in a running simulation.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import warnings

import mujoco
import numpy as np

from ..errors import ModelError, ScenarioError

__all__ = ["Perturbation", "perturbed_model", "compile_perturbed", "copy_parameters", "PerturbationError", "load_mjcf"]


def load_mjcf():
    """dm_control's ``mjcf`` module, imported on first use: its import pulls in dm_control's
    rendering, whose GLFW probe warns on a machine without a display (nothing here renders)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from dm_control import mjcf
    return mjcf


class PerturbationError(ValueError):
    """(key, message): a perturbation that names something the model does not have."""


@dataclass
class Perturbation:
    mass: dict[str, float] = field(default_factory=dict)
    length: dict[str, float] = field(default_factory=dict)
    damping: dict[str, float] = field(default_factory=dict)
    frictionloss: dict[str, float] = field(default_factory=dict)
    rail_friction: float | None = None
    rail_damping: float | None = None
    gravity: float | None = None

    @classmethod
    def of(cls, cfg) -> "Perturbation":
        """From a config with these fields (the scenario's ``plant.perturb``, an event's ``perturb``)."""
        return cls(dict(cfg.mass), dict(cfg.length), dict(cfg.damping), dict(cfg.frictionloss),
                   cfg.rail_friction, cfg.rail_damping, cfg.gravity)

    @property
    def empty(self) -> bool:
        return not (self.mass or self.length or self.damping or self.frictionloss) and all(
            v is None for v in (self.rail_friction, self.rail_damping, self.gravity)
        )


def _find(root, kind: str, name: str, key: str):
    element = root.find(kind, name)
    if element is None:
        known = [e.name for e in root.find_all(kind) if e.name]
        plural = {"body": "bodies"}.get(kind, kind + "s")
        raise PerturbationError(key, f"the model has no {kind} {name!r}; its {plural}: {', '.join(known)}")
    return element


def _inertial(body, key: str):
    if body.inertial is None:
        raise PerturbationError(
            key, f"body {body.name!r} has no <inertial>: give its mass properties explicitly to perturb them"
        )
    return body.inertial


def _scale_inertia(inertial, factor: float) -> None:
    if inertial.diaginertia is not None:
        inertial.diaginertia = np.asarray(inertial.diaginertia, dtype=float) * factor
    if inertial.fullinertia is not None:
        inertial.fullinertia = np.asarray(inertial.fullinertia, dtype=float) * factor


def _scaled(value, s: float):
    return None if value is None else np.asarray(value, dtype=float) * s


def _scale_mass(inertial, s: float) -> None:
    """m <- s m, I <- s I (``inertial``: a PyMJCF ``<inertial>`` or a :class:`_SpecInertial`)."""
    inertial.mass = float(inertial.mass) * s
    _scale_inertia(inertial, s)


def _mass_properties(root, body, key: str):
    """``body``'s ``<inertial>``; for a body whose mass MuJoCo infers from its geoms (no
    ``<inertial>``), one made from what MuJoCo compiles for it (pos, quat, mass and principal
    inertia of the nominal tree), so that m <- s m, I <- s I scales it as scaling every
    geom's density by s would. Where the compiler takes the mass from the geoms even over an
    ``<inertial>`` (``inertiafromgeom="true"``), PerturbationError."""
    if body.inertial is not None:
        return body.inertial
    if str(root.compiler.inertiafromgeom).lower() == "true":
        raise PerturbationError(key, f"body {body.name!r} takes its mass from its geoms (<compiler "
                                "inertiafromgeom=\"true\"> overrides any <inertial>): set its geoms' density or "
                                "mass instead, or remove inertiafromgeom=\"true\"")
    model = mujoco.MjModel.from_xml_string(root.to_xml_string(), assets=root.get_assets())
    compiled = model.body(body.full_identifier)
    body.add("inertial", pos=compiled.ipos.copy(), quat=compiled.iquat.copy(), mass=float(compiled.mass[0]),
             diaginertia=compiled.inertia.copy())
    return body.inertial


def apply(root, p: Perturbation, prefix: str = "plant.perturb"):
    """Apply ``p`` to the element tree in place (and return it)."""
    for name, s in p.mass.items():
        key = f"{prefix}.mass.{name}"
        _scale_mass(_mass_properties(root, _find(root, "body", name, key), key), s)
    for name, s in p.length.items():
        key = f"{prefix}.length.{name}"
        body = _find(root, "body", name, key)
        inertial = _inertial(body, key)
        inertial.pos = _scaled(inertial.pos, s)
        _scale_inertia(inertial, s * s)
        for geom in body.geom:
            geom.pos = _scaled(geom.pos, s)
            geom.fromto = _scaled(geom.fromto, s)
        for site in body.site:
            site.pos = _scaled(site.pos, s)
        for child in body.body:
            child.pos = _scaled(child.pos, s) if child.pos is not None else None
    for name, c in p.damping.items():
        _find(root, "joint", name, f"{prefix}.damping.{name}").damping = c
    for name, f in p.frictionloss.items():
        _find(root, "joint", name, f"{prefix}.frictionloss.{name}").frictionloss = f
    slides = [j for j in root.find_all("joint") if j.type == "slide"]
    for value, attr, key in ((p.rail_friction, "frictionloss", "rail_friction"), (p.rail_damping, "damping", "rail_damping")):
        if value is not None:
            if not slides:
                raise PerturbationError(f"{prefix}.{key}", "the model has no slide joint (no rail)")
            for j in slides:
                setattr(j, attr, value)
    if p.gravity is not None:
        g = np.asarray(root.option.gravity if root.option.gravity is not None else [0, 0, -9.81], dtype=float)
        norm = float(np.linalg.norm(g))
        root.option.gravity = g / norm * p.gravity if norm > 0 else np.array([0.0, 0.0, -p.gravity])
    return root


def perturbed_model(path: Path | str, p: Perturbation, prefix: str = "plant.perturb") -> mujoco.MjModel:
    """Compile the model at ``path`` with ``p`` applied (PyMJCF, from the same file).

    A perturbation of masses alone (a Monte Carlo's plants) skips PyMJCF's parsing and writing
    of the file, most of the cost of a run's build: the file's element tree is read once (per
    path and modification), and each plant is MuJoCo's spec of that tree's XML with the same
    m <- s m, I <- s I set on its bodies (the function :func:`apply` calls), compiled. That is
    the model compiling the perturbed XML gives, bit for bit (PyMJCF writes every float with
    17 digits, which MuJoCo reads back to the same double; ``tests/test_perturb_masses.py`` compares
    the two models' binaries). Anything else, or a body the fast path does not cover (a full
    inertia tensor), or a model MuJoCo refuses, goes the PyMJCF way (whose errors are the ones
    worded)."""
    if p.mass and Perturbation(mass=p.mass) == p:
        model = _mass_perturbed(Path(path), p.mass, prefix)
        if model is not None:
            return model
    return _pymjcf_perturbed(path, p, prefix)


def _pymjcf_perturbed(path: Path | str, p: Perturbation, prefix: str = "plant.perturb") -> mujoco.MjModel:
    root = apply(load_mjcf().from_path(str(path)), p, prefix)
    return mujoco.MjModel.from_xml_string(root.to_xml_string(), assets=root.get_assets())


#: (path, mtime, size) -> (its PyMJCF tree, MuJoCo's spec of the tree's XML), the last few files
_parsed: dict[tuple, tuple] = {}
_KEEP_PARSED = 4


def _parsed_file(path: Path):
    st = path.stat()
    key = (str(path.resolve()), st.st_mtime_ns, st.st_size)
    if key not in _parsed:
        root = load_mjcf().from_path(str(path))
        spec = mujoco.MjSpec.from_string(root.to_xml_string(), assets=root.get_assets())
        if len(_parsed) >= _KEEP_PARSED:
            _parsed.pop(next(iter(_parsed)))
        _parsed[key] = (root, spec)
    return _parsed[key]


class _SpecInertial:
    """A spec body's mass properties under the names of PyMJCF's ``<inertial>`` (diagonal inertia)."""

    def __init__(self, body):
        self._body = body
        self.fullinertia = None

    @property
    def mass(self) -> float:
        return self._body.mass

    @mass.setter
    def mass(self, value: float) -> None:
        self._body.mass = value

    @property
    def diaginertia(self) -> np.ndarray:
        return np.asarray(self._body.inertia, dtype=float)

    @diaginertia.setter
    def diaginertia(self, value) -> None:
        self._body.inertia = value


def _mass_perturbed(path: Path, mass: dict[str, float], prefix: str) -> mujoco.MjModel | None:
    """The mass-perturbed model from the spec, or None where the PyMJCF way must decide."""
    try:
        root, base = _parsed_file(path)
    except (OSError, ValueError):
        return None
    for name in mass:  # the same checks, and errors, as apply's
        element = _find(root, "body", name, f"{prefix}.mass.{name}").inertial
        if element is None or element.fullinertia is not None or element.diaginertia is None:
            return None  # mass from the geoms, or a full tensor: the PyMJCF way
    spec = base.copy()
    for name, s in mass.items():
        body = spec.body(name)
        if body is None or not np.isnan(body.fullinertia[0]):
            return None
        _scale_mass(_SpecInertial(body), s)
    try:
        return spec.compile()
    except ValueError:  # worded by the PyMJCF way
        return None


def copy_parameters(dst: mujoco.MjModel, src: mujoco.MjModel) -> None:
    """Make ``dst`` the compiled model ``src`` is (same structure, another perturbation): its
    arrays, statistics and gravity (:func:`copy_model_values`, plus the one option a
    perturbation sets), so that a parameter change mid-run is the same as having compiled the
    other model (what MuJoCo derives at compile time included: subtree masses, invweights,
    ``actuator_acc0``, the mean inertia the constraint solver scales by); the run's other
    options (timestep, integrator, flags) stay."""
    copy_model_values(dst, src)
    dst.opt.gravity[:] = src.opt.gravity


#: MuJoCo's model statistics (``mjStatistic``), derived from the masses at compile time
_STATISTICS = ("meaninertia", "meanmass", "meansize", "extent", "center")


_ARRAYS: list[str] = []


def _array_fields(model: mujoco.MjModel) -> list[str]:
    """The names of an MjModel's writeable arrays but its names' (``name_*adr``, ``names_map``:
    not parameters; a model PyMJCF wrote names more of its elements), the same for every model."""
    if not _ARRAYS:
        for name in dir(model):
            value = None if name.startswith(("_", "name_", "names")) else getattr(model, name)
            if isinstance(value, np.ndarray) and value.flags.writeable:
                _ARRAYS.append(name)
    return _ARRAYS


def copy_model_values(dst: mujoco.MjModel, src: mujoco.MjModel) -> None:
    """Make ``dst`` the model ``src`` is, but for its options (``opt``, which a run sets: the
    timestep, the integrator): every array and the statistics, for two models of the same
    structure (the same file, other masses). A study's worker reuses a built run this way for
    another plant of a Monte Carlo (:mod:`hsmc_mj.studies.reuse`); the result saves to the
    bytes ``src`` saves to with ``dst``'s options (``tests/test_perturb_masses.py``)."""
    if (dst.nbody, dst.njnt, dst.ngeom, dst.nv, dst.nu) != (src.nbody, src.njnt, src.ngeom, src.nv, src.nu):
        raise ValueError("the two models differ in structure")
    for name in _array_fields(src):
        value, target = getattr(src, name), getattr(dst, name)
        if target.shape != value.shape:
            raise ValueError(f"the two models differ in structure ({name})")
        target[...] = value
    for name in _STATISTICS:
        setattr(dst.stat, name, getattr(src.stat, name))


def compile_perturbed(nominal, cfg, source: str, prefix: str):
    """The :class:`~hsmc_mj.plant.model.Plant` of ``nominal``'s file perturbed by ``cfg`` (a
    config with :class:`Perturbation`'s fields), with the nominal's coordinates and map. What
    the model refuses is a ScenarioError naming ``source`` and the key under ``prefix``."""
    from .model import Plant

    try:
        model = perturbed_model(nominal.path, Perturbation.of(cfg), prefix)
    except PerturbationError as exc:
        key, message = exc.args
        raise ScenarioError(source, key, message) from None
    except ValueError as exc:  # MuJoCo rejects the perturbed model (e.g. a zero mass)
        raise ScenarioError(source, prefix, f"MuJoCo cannot compile the perturbed model: {str(exc).strip()}") from None
    try:
        return Plant.from_model(model, nominal.path, list(nominal.names), nominal.T, list(nominal.kinds))
    except ModelError as exc:  # e.g. a factor that makes a mass infinite
        raise ScenarioError(source, prefix, f"the perturbed model: {exc}") from None
