"""Region-of-attraction maps: over a grid of initial states, which runs a controller brings
home (the study's ``success`` checks) and how fast (the slowest of the ``settle`` metrics).

One panel per controller (the values of the ``panels`` axis), sharing the axes and the colour
scale; failed points are grey, points not run (an interrupted study) white. The PNG's text
metadata names the panels drawn (``Panels``, JSON), so a reader can check them without
trusting the code that drew them.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["roa_grids", "draw_roa", "save_roa"]


def _label(key: str) -> str:
    """initial_state.k is x_{k+1}(0), the paper's name for it."""
    head, _, tail = key.partition(".")
    return f"x{int(tail) + 1}(0)" if head == "initial_state" and tail.isdigit() else key


def _degrees(key: str) -> bool:
    # initial_state.0 and .2 are the angles x1, x3: show degrees, which people read faster
    return key in ("initial_state.0", "initial_state.2")


def roa_grids(rows: list[dict[str, Any]], x: str, y: str, xs: list[float], ys: list[float],
              panel: str | None, settle: list[str]) -> dict[str, dict[str, np.ndarray]]:
    """Panel -> {success: (ny, nx) of 1/0/nan (not run), settle: slowest settle time or nan}."""
    xi = {v: i for i, v in enumerate(xs)}
    yi = {v: i for i, v in enumerate(ys)}
    out: dict[str, dict[str, np.ndarray]] = {}
    for r in rows:
        name = str(r.get(panel)) if panel else "all"
        g = out.setdefault(name, {"success": np.full((len(ys), len(xs)), np.nan), "settle": np.full((len(ys), len(xs)), np.nan)})
        i, j = yi.get(r[y]), xi.get(r[x])
        if i is None or j is None:
            continue
        ok = bool(r.get("success"))
        g["success"][i, j] = 1.0 if ok else 0.0
        if r.get("status") == "inferred":  # a refined map's start taken from its cell: no settle time
            g.setdefault("inferred", np.zeros((len(ys), len(xs)), dtype=bool))[i, j] = True
        times = [r.get(m) for m in settle]
        if ok and all(t is not None for t in times):
            g["settle"][i, j] = max(times)
    return out


def draw_roa(grids: dict[str, dict[str, np.ndarray]], x: str, y: str, xs: list[float], ys: list[float],
             title: str, mark: list[float] | None = None):
    """The figure: one heat-map panel per controller, a shared settling-time colour bar."""
    from matplotlib.colors import ListedColormap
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
    grey = ListedColormap(["#b0b0b0"])
    pale = ListedColormap(["#cfe8c9"])
    image = None
    for ax, name in zip(axes, names):
        g = grids[name]
        failed = np.where(g["success"] == 0.0, 1.0, np.nan)
        ax.imshow(failed, origin="lower", extent=extent, aspect="auto", cmap=grey, interpolation="nearest")
        if "inferred" in g:  # settles by its cell's corners (roa.refine): not simulated, no time
            inside = np.where(g["inferred"] & (g["success"] == 1.0), 1.0, np.nan)
            ax.imshow(inside, origin="lower", extent=extent, aspect="auto", cmap=pale, interpolation="nearest")
        image = ax.imshow(g["settle"], origin="lower", extent=extent, aspect="auto", cmap="viridis",
                          vmin=0.0, vmax=vmax, interpolation="nearest")
        run = np.isfinite(g["success"])
        share = float(np.nansum(g["success"]) / run.sum()) if run.any() else float("nan")
        ax.set_title(f"{name}\n{share:.0%} of {int(run.sum())} starts settle", fontsize=10)
        ax.set_label(name)
        if mark is not None:
            ax.plot([mark[0] * scale], [mark[1] * scale], marker="*", color="red", markersize=10, linestyle="none")
        ax.set_xlabel(f"{_label(x)}{unit}")
    axes[0].set_ylabel(f"{_label(y)}{unit}")
    if image is not None:
        fig.colorbar(image, ax=list(axes), label="settling time [s] (slowest angle)", shrink=0.9)
    handles = [Patch(color="#b0b0b0", label="not settled in the horizon")]
    if any("inferred" in g for g in grids.values()):
        handles.append(Patch(color="#cfe8c9", label="settles (inside the region: not simulated)"))
    if mark is not None:
        handles.append(Line2D([], [], marker="*", color="red", linestyle="none", label="paper's start"))
    # below the panels, never over a cell (inside the last panel it hid settled starts)
    fig.legend(handles=handles, loc="outside lower center", ncols=len(handles), fontsize=8, frameon=False)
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
