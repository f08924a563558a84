"""What a study's results depend on, as a fingerprint ``--resume`` checks, and what changed.

A study's rows are only comparable if every run saw the same definition and the same plant.
The study file, the resolved scenario and the versions of hsmc-mj and MuJoCo are covered; the
plant needs more: the scenario names its model file, and the file (or a file it ``<include>``s, a
mesh it loads, the perturbation code, the MuJoCo version) can change while the name stays. So
the identity also holds the digest of every model the study steps, as MuJoCo compiled it (the
model's binary MJB image: every mass, inertia, option and asset the simulation reads, and
nothing a comment or the file layout changes), and the digest of each source file, which only
serves to say WHICH file changed.
"""

from __future__ import annotations

import hashlib
import json
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any, Iterable

import mujoco
import numpy as np

from ..errors import ScenarioError
from ..plant.resources import resolve_model_path

__all__ = ["model_digest", "model_sources", "study_identity", "controller_files", "CODE_KEYS", "fingerprint_of", "explain_change", "check_resumable"]


def model_digest(model: mujoco.MjModel) -> str:
    """SHA-256 of the compiled model's MJB image (the same for the same compiled model)."""
    buffer = np.empty(mujoco.mj_sizeModel(model), np.uint8)
    mujoco.mj_saveModel(model, None, buffer)
    return hashlib.sha256(buffer.tobytes()).hexdigest()


def _sha_file(path: Path) -> str:
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError:
        return "missing"


def model_sources(path: Path) -> dict[str, str]:
    """The model file and every file it includes (recursively), each with its SHA-256.

    MuJoCo resolves an include's ``file`` against the main model's folder; a file that cannot
    be found or parsed here is listed as it is (MuJoCo compiled the model, so the compiled
    digest is what decides; this list only names files)."""
    path = Path(path).resolve()
    top = path.parent
    seen: dict[str, str] = {}
    todo = [path]
    while todo:
        current = todo.pop()
        if str(current) in seen:
            continue
        seen[str(current)] = _sha_file(current)
        try:
            root = ET.parse(current).getroot()
        except (OSError, ET.ParseError):
            continue
        for inc in root.iter("include"):
            name = inc.get("file")
            if name:
                candidates = [top / name, current.parent / name]
                todo.append(next((c for c in candidates if c.is_file()), candidates[0]).resolve())
    return seen


def _model_names(study) -> list[str]:
    """Every value the study gives ``plant.model`` (its set, axes, variants and tune cases)."""
    names: list[Any] = []

    def take(key: str, value: Any) -> None:
        if key == "plant.model":
            names.append(value)
        elif key == "plant" and isinstance(value, dict) and "model" in value:
            names.append(value["model"])

    for k, v in study.set.items():
        take(k, v)
    tune = getattr(study, "tune", None)
    for overrides in (tune.cases.values() if tune is not None else []):
        for k, v in overrides.items():
            take(k, v)
    for a in study.axes:
        if a.key is not None:
            for v in a.values or []:
                take(a.key, v)
        for overrides in (a.variants or {}).values():
            for k, v in overrides.items():
                take(k, v)
    return [n for n in dict.fromkeys(names) if isinstance(n, str)]


def _compiled(path: Path) -> str:
    try:
        return model_digest(mujoco.MjModel.from_xml_path(str(path)))
    except ValueError as exc:  # the run that uses it is an invalid row; say so in the identity
        return f"invalid: {str(exc).strip()[:200]}"


#: the scenario keys that choose which law's code runs: an axis over them runs several plug-ins
CODE_KEYS = ("controller", "controller.type", "controller.target")


def controller_files(setup) -> list[str]:
    """The source file of ``setup``'s controller when it is a plug-in (the module that defines
    it: :mod:`hsmc_mj.kinds.plugin_targets`), else none."""
    return [str(f) for f in getattr(setup.simulation.controller, "source_files", ())]


def study_identity(study, setup, first_resolved: dict, definition: dict | None = None,
                   code_files: Iterable[str] = ()) -> dict[str, Any]:
    """The parts of a study's identity: its definition, the first run's resolved scenario, and
    every model it steps (the first run's nominal and stepped plants, and any other model file
    the study's set, axes, variants or tune cases name), by file, compiled digest and source
    files. ``definition`` is what of the study counts (default: all of it); ``code_files`` the
    plug-in controllers' source files of its other runs (its variants, tune cases, or an axis
    over :data:`CODE_KEYS`), besides the first run's."""
    scenario_dir = Path(setup.source).resolve().parent
    models: dict[str, dict[str, Any]] = {}
    nominal = setup.nominal_plant
    # the file as MuJoCo compiles it (before the scenario sets its timestep and integrator)
    models[str(nominal.path)] = {"compiled": _compiled(nominal.path), "sources": model_sources(nominal.path)}
    for name in _model_names(study):
        path = resolve_model_path(name, scenario_dir)
        if path is not None and str(path) not in models:
            models[str(path)] = {"compiled": _compiled(path), "sources": model_sources(path)}
    from ..base.versions import __version__

    identity = {
        # the code that runs the plant and the law: another version may give other numbers
        "versions": {"hsmc-mj": __version__, "mujoco": mujoco.__version__},
        "study": _digest(definition if definition is not None else study.model_dump(mode="json")),
        "scenario": _digest(first_resolved),
        "models": models,
        # the plant MuJoCo steps in the first run: the nominal one or a perturbed copy of it
        "stepped": model_digest(setup.stepped_plant.model),
    }
    # a plug-in controller's source files (hsmc_mj.kinds.plugins): an edited law is another study
    files = list(dict.fromkeys([*controller_files(setup), *code_files]))
    if files:
        identity["controller_sources"] = {str(f): _file_digest(f) for f in files}
    return identity


def _file_digest(path) -> str:
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError as exc:
        return f"unreadable: {exc.strerror or exc}"


def _digest(value: Any) -> str:
    return hashlib.sha256(json.dumps(value, sort_keys=True, default=str).encode()).hexdigest()


def fingerprint_of(identity: dict[str, Any]) -> str:
    """The short fingerprint ``study.json`` stores: the identity minus the source-file digests
    (a comment edited in a model file does not change the plant)."""
    plain = {k: v for k, v in identity.items() if k != "models"}
    plain["models"] = {p: m["compiled"] for p, m in identity["models"].items()}
    return _digest(plain)[:16]


def explain_change(old: dict[str, Any] | None, new: dict[str, Any]) -> str:
    """In words, what differs between the identity on disk and this study's."""
    if not old or not isinstance(old, dict) or "models" not in old:
        return "the folder was written by an older hsmc-mj, which did not record the model it used"
    reasons = []
    for name, version in new["versions"].items():
        before = (old.get("versions") or {}).get(name)
        if before != version:
            reasons.append(f"{name} is now version {version} (the results were run with {before})")
    if old.get("study") != new["study"]:
        reasons.append("the study file's definition changed")
    if old.get("scenario") != new["scenario"]:
        reasons.append("the base scenario (or a file it extends) changed")
    old_models = old.get("models") or {}
    mujoco_changed = (old.get("versions") or {}).get("mujoco") != new["versions"]["mujoco"]
    for path, model in new["models"].items():
        before = old_models.get(path)
        if before is None:
            reasons.append(f"the study now uses the model {path}, which the results did not")
            continue
        if before.get("compiled") == model["compiled"]:
            continue
        changed = [p for p, h in model["sources"].items() if (before.get("sources") or {}).get(p) != h]
        if changed == [path]:
            reasons.append(f"the model file {path} was edited (it compiles to another model)")
        elif changed:
            reasons.append(f"the model {path} changed: edited {', '.join(changed)}")
        elif not mujoco_changed:
            reasons.append(f"the model {path} compiles differently (an asset it loads changed)")
    for path in old_models:
        if path not in new["models"]:
            reasons.append(f"the results used the model {path}, which the study no longer does")
    for path, digest in (new.get("controller_sources") or {}).items():
        before = (old.get("controller_sources") or {}).get(path)
        if before is None:
            reasons.append(f"the study now runs the plug-in controller in {path}, whose code the results did not record")
        elif before != digest:
            reasons.append(f"the plug-in controller's source {path} changed")
    if not reasons and old.get("stepped") != new["stepped"]:
        reasons.append("the plant MuJoCo steps (the perturbed model) compiles differently")
    return "; ".join(reasons) or "its fingerprint differs"


def check_resumable(out: Path, what: str, meta: dict[str, Any] | None, identity: dict[str, Any], fingerprint: str) -> None:
    """Refuse (exit 2) to resume results in ``out`` that another study (or another version of
    this one, e.g. with an edited model) wrote, naming the folder and what changed."""
    if meta is not None and meta.get("fingerprint") == fingerprint:
        return
    why = explain_change(meta.get("identity") if meta else None, identity) if meta else "its study.json is missing"
    raise ScenarioError("--resume", None, f"the results in {out} belong to another {what} (or another version of it): "
                        f"{why}; resuming would mix rows of different plants or definitions. "
                        "Use a new --out, or --overwrite to start again")
