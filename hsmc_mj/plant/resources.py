"""Where the bundled MJCF models live (in the wheel, or in the source tree's models/)."""

from __future__ import annotations

from pathlib import Path

__all__ = ["models_dir", "resolve_model_path", "where_looked"]


def models_dir() -> Path:
    here = Path(__file__).resolve().parents[1]  # hsmc_mj/
    bundled = here / "models"  # the wheel ships models/ inside the package
    return bundled if bundled.is_dir() else here.parent / "models"


def package_path(name: str) -> Path | None:
    """``PACKAGE:PATH`` (``dm_control:suite/acrobot.xml``): PATH inside the installed package's
    folder, found without importing the package; None if ``name`` has no such form or the
    package is not installed."""
    import importlib.util

    package, sep, rest = name.partition(":")
    if not sep or not rest or not package.isidentifier():
        return None
    try:
        spec = importlib.util.find_spec(package)
    except (ImportError, ValueError):
        return None
    if spec is None or not spec.submodule_search_locations:
        return None
    return Path(list(spec.submodule_search_locations)[0]) / rest


def where_looked(name: str, scenario_dir: Path) -> str:
    """Where :func:`resolve_model_path` looked for ``name``, for the message that it is not there."""
    import importlib.util

    package, sep, rest = name.partition(":")
    if sep and rest and package.isidentifier():
        try:
            spec = importlib.util.find_spec(package)
        except (ImportError, ValueError):
            spec = None
        inside = package_path(name)
        if spec is None or not spec.submodule_search_locations:
            return f"read as PACKAGE:PATH, but no package {package!r} is installed: pip install it, or give a file path"
        if inside is not None:
            root = list(spec.submodule_search_locations)[0]
            return f"read as PACKAGE:PATH: the package {package!r} at {root} has no file {rest!r}"
    return f"looked relative to {scenario_dir}, the working folder and the bundled models/"


def resolve_model_path(name: str, scenario_dir: Path) -> Path | None:
    """``PACKAGE:PATH`` inside an installed package (:func:`package_path`, e.g. dm_control's
    suite models, used unmodified), else an absolute path, else relative to the scenario's
    folder, the working folder, or the bundled models (by file name). None if none exists."""
    inside = package_path(name)
    if inside is not None:
        return inside.resolve() if inside.is_file() else None
    p = Path(name).expanduser()
    candidates = [p] if p.is_absolute() else [scenario_dir / p, Path.cwd() / p, models_dir() / p.name]
    for c in candidates:
        if c.is_file():
            return c.resolve()
    return None
