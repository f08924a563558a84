"""Where the bundled MJCF models live (in the wheel, or in the source tree's models/)."""

from __future__ import annotations

from pathlib import Path

__all__ = ["models_dir", "resolve_model_path"]


def models_dir() -> Path:
    here = Path(__file__).resolve().parents[1]  # hsmc_mj/
    bundled = here / "models"  # the wheel ships models/ inside the package
    return bundled if bundled.is_dir() else here.parent / "models"


def resolve_model_path(name: str, scenario_dir: Path) -> Path | None:
    """An absolute path, else relative to the scenario's folder, the working folder, or the
    bundled models (by file name). None if none exists."""
    p = Path(name).expanduser()
    candidates = [p] if p.is_absolute() else [scenario_dir / p, Path.cwd() / p, models_dir() / p.name]
    for c in candidates:
        if c.is_file():
            return c.resolve()
    return None
