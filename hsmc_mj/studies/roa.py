"""Region-of-attraction maps: over a grid of initial states, which runs a controller brings
home (the study's ``success`` checks) and how fast (the slowest of the ``settle`` metrics).

One panel per controller (the values of the ``panels`` axis), sharing the axes and the colour
scale; a start that does not settle has its outcome's colour (:data:`OUTCOMES`: diverged,
completed but not settled in the horizon, failed or invalid; a refined map's starts taken from
their cell apart), points not run (an interrupted study) white. The legend lists the outcomes
that appear. The PNG's text
metadata names the panels drawn (``Panels``, JSON), so a reader can check them without
trusting the code that drew them.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from .. import palette

__all__ = ["roa_grids", "draw_roa", "save_roa", "OUTCOMES", "outcome"]

#: a start's outcome on the map other than a simulated settled start (drawn in its settling
#: time), in legend order: its label; colours :data:`hsmc_mj.palette.ROA_OUTCOMES`
OUTCOMES = {
    "inferred_settles": "settles: inferred from its cell's simulated border (not simulated)",
    "inferred_unsettled": "does not settle: inferred from its cell's simulated border (not simulated)",
    "diverged": "diverged",
    "unsettled": "completed, not settled in the horizon",
    "failed": "failed (control law undefined) or invalid",
}


def _label(key: str) -> str:
    """initial_state.k is x_{k+1}(0), the paper's name for it."""
    head, _, tail = key.partition(".")
    return f"x{int(tail) + 1}(0)" if head == "initial_state" and tail.isdigit() else key


def _degrees(key: str) -> bool:
    # initial_state.0 and .2 are the angles x1, x3: show degrees, which people read faster
    return key in ("initial_state.0", "initial_state.2")


def outcome(row: dict[str, Any]) -> str | None:
    """A row's :data:`OUTCOMES` key; None for a simulated start that settled."""
    ok, status = bool(row.get("success")), row.get("status")
    if status == "inferred":  # a refined map's start taken from its cell (roa.refine)
        return "inferred_settles" if ok else "inferred_unsettled"
    if ok:
        return None
    return {"diverged": "diverged", "completed": "unsettled"}.get(status, "failed")


def roa_grids(rows: list[dict[str, Any]], x: str, y: str, xs: list[float], ys: list[float],
              panel: str | None, settle: list[str]) -> dict[str, dict[str, np.ndarray]]:
    """Panel -> {success: (ny, nx) of 1/0/nan (not run), settle: slowest settle time or nan,
    outcome: the index in :data:`OUTCOMES` of each start's :func:`outcome`, nan for a settled
    simulated start (or one not run)}; ``inferred`` (a mask) where a refined map took starts
    from their cells."""
    codes = {name: float(k) for k, name in enumerate(OUTCOMES)}
    xi = {v: i for i, v in enumerate(xs)}
    yi = {v: i for i, v in enumerate(ys)}
    out: dict[str, dict[str, np.ndarray]] = {}
    for r in rows:
        name = str(r.get(panel)) if panel else "all"
        g = out.setdefault(name, {key: np.full((len(ys), len(xs)), np.nan) for key in ("success", "settle", "outcome")})
        i, j = yi.get(r[y]), xi.get(r[x])
        if i is None or j is None:
            continue
        ok = bool(r.get("success"))
        g["success"][i, j] = 1.0 if ok else 0.0
        g["outcome"][i, j] = codes.get(outcome(r), np.nan)
        if r.get("status") == "inferred":  # a refined map's start taken from its cell: no settle time
            g.setdefault("inferred", np.zeros((len(ys), len(xs)), dtype=bool))[i, j] = True
        times = [r.get(m) for m in settle]
        if ok and all(t is not None for t in times):
            g["settle"][i, j] = max(times)
    return out


def _outcomes_shown(grids: dict[str, dict[str, np.ndarray]]) -> list[str]:
    """The :data:`OUTCOMES` some start of some panel has, in legend order."""
    codes = {int(c) for g in grids.values() if "outcome" in g for c in g["outcome"][np.isfinite(g["outcome"])]}
    return [name for k, name in enumerate(OUTCOMES) if k in codes]


def _draw_outcomes(ax, g: dict[str, np.ndarray], extent: list[float]) -> None:
    """Each start that did not settle, or was not simulated, in its outcome's colour."""
    from matplotlib.colors import ListedColormap

    if "outcome" not in g:
        return
    for k, name in enumerate(OUTCOMES):
        cells = np.where(g["outcome"] == k, 1.0, np.nan)
        if np.isfinite(cells).any():
            ax.imshow(cells, origin="lower", extent=extent, aspect="auto", cmap=ListedColormap([palette.ROA_OUTCOMES[name]]),
                      interpolation="nearest")


def draw_roa(grids: dict[str, dict[str, np.ndarray]], x: str, y: str, xs: list[float], ys: list[float],
             title: str, mark: list[float] | None = None):
    """The figure: one heat-map panel per controller, a shared settling-time colour bar."""
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    names = list(grids)
    scale = (180 / math.pi) if _degrees(x) and _degrees(y) else 1.0
    unit = " [deg]" if scale != 1.0 else ""
    dx = (xs[1] - xs[0]) / 2 if len(xs) > 1 else 0.5
    dy = (ys[1] - ys[0]) / 2 if len(ys) > 1 else 0.5
    extent = [(xs[0] - dx) * scale, (xs[-1] + dx) * scale, (ys[0] - dy) * scale, (ys[-1] + dy) * scale]
    finite = [g["settle"][np.isfinite(g["settle"])] for g in grids.values()]
    vmax = max((float(f.max()) for f in finite if f.size), default=1.0)
    fig = Figure(figsize=(4.2 * len(names) + 1.2, 4.4), layout="constrained")
    axes = fig.subplots(1, len(names), sharex=True, sharey=True, squeeze=False)[0]
    image = None
    for ax, name in zip(axes, names):
        g = grids[name]
        _draw_outcomes(ax, g, extent)
        image = ax.imshow(g["settle"], origin="lower", extent=extent, aspect="auto", cmap="viridis",
                          vmin=0.0, vmax=vmax, interpolation="nearest")
        run = np.isfinite(g["success"])
        share = float(np.nansum(g["success"]) / run.sum()) if run.any() else float("nan")
        ax.set_title(f"{name}\n{share:.0%} of {int(run.sum())} starts settle", fontsize=10)
        ax.set_label(name)
        if mark is not None:
            ax.plot([mark[0] * scale], [mark[1] * scale], marker="*", color="red", markeredgecolor="white", markeredgewidth=0.6,
                    markersize=11, linestyle="none")  # edged: legible on the vermillion of a divergence
        ax.set_xlabel(f"{_label(x)}{unit}")
    axes[0].set_ylabel(f"{_label(y)}{unit}")
    if image is not None:
        fig.colorbar(image, ax=list(axes), label="settling time [s] (slowest angle)", shrink=0.9)
    shown = _outcomes_shown(grids)
    handles = [Patch(color=palette.ROA_OUTCOMES[k], label=OUTCOMES[k]) for k in shown]
    if mark is not None:
        handles.append(Line2D([], [], marker="*", color="red", markeredgecolor="white", linestyle="none",
                              markersize=11, label="paper's start"))
    # below the panels, never over a cell (inside the last panel it hid settled starts)
    if handles:
        fig.legend(handles=handles, loc="outside lower center", ncols=min(len(handles), 3), fontsize=8, frameon=False)
    fig.suptitle(title, fontsize=11)
    return fig


def save_roa(fig, path: Path) -> list[str]:
    """Write the PNG; its ``Panels`` metadata lists the heat-map axes actually in the figure."""
    panels = [ax.get_label() for ax in fig.axes if ax.images]
    path.parent.mkdir(parents=True, exist_ok=True)
    from .results import write_atomic  # whole or absent, like the results parts

    write_atomic(path, lambda fh: fig.savefig(fh, format="png", dpi=110,
                                              metadata={"Panels": json.dumps(panels), "Software": "hsmc-mj sweep"}))
    return panels
