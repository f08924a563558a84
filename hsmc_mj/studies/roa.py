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
from ..plant.paper import PAPER_COORDINATES, PAPER_KINDS

__all__ = ["roa_grids", "draw_roa", "save_roa", "OUTCOMES", "outcome"]

#: a start's outcome on the map other than a simulated settled start (drawn in its settling
#: time), in legend order: its label; colours :data:`hsmc_mj.palette.ROA_OUTCOMES`
OUTCOMES = {
    "inferred_settles": "settles: inferred from its cell's simulated border (not simulated)",
    "inferred_unsettled": "does not settle: inferred from its cell's simulated border (not simulated)",
    "diverged": "diverged",
    "unsettled": "completed, not settled in the horizon",
    "success_unsettled": "a success by the study's rule, its settle metrics not reached in the horizon",
    "failed": "failed (control law undefined) or invalid",
}


def _axis(key: str, coords: list[tuple[str, str]] | None) -> tuple[str, float]:
    """An axis's label and the factor its values are drawn at: initial_state.k is x_{k+1}(0),
    named by its coordinate, an angle's or a rotor's in degrees (read faster), a position's in
    m, a rate in rad/s or m/s (a ball's position was drawn in 'deg': found by an audit); any
    other key as it is."""
    head, _, tail = key.partition(".")
    if head != "initial_state" or not tail.isdigit():
        return key, 1.0
    k = int(tail)
    coords = coords or list(zip(PAPER_COORDINATES, PAPER_KINDS))
    if k // 2 >= len(coords):
        return f"x{k + 1}(0)", 1.0
    name, kind = coords[k // 2]
    position = kind == "position"
    if k % 2:
        return f"x{k + 1}(0): {name} rate [{'m/s' if position else 'rad/s'}]", 1.0
    return (f"x{k + 1}(0): {name} [m]", 1.0) if position else (f"x{k + 1}(0): {name} [deg]", 180 / math.pi)


def outcome(row: dict[str, Any], settle: list[str] | None = None) -> str | None:
    """A row's :data:`OUTCOMES` key; None for a simulated start that settled. A success whose
    ``settle`` metrics are not all reached (the default rule, "it completed", on a short
    horizon) has its own: it was drawn white, the colour of a start not run."""
    ok, status = bool(row.get("success")), row.get("status")
    if status == "inferred":  # a refined map's start taken from its cell (roa.refine)
        return "inferred_settles" if ok else "inferred_unsettled"
    if ok:
        return "success_unsettled" if settle and any(row.get(m) is None for m in settle) else None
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
        g["outcome"][i, j] = codes.get(outcome(r, settle), np.nan)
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
             title: str, mark: list[float] | None = None, coords: list[tuple[str, str]] | None = None,
             mark_label: str = "paper's start", settle: list[str] | None = None, verb: str = "settle"):
    """The figure: one heat-map panel per controller, a shared settling-time colour bar.
    ``coords``: the plant's (name, kind) per coordinate, for the axes' names and units (default:
    the paper's plant); ``settle``: the metrics whose slowest is the colour; ``verb``: what a
    success is, in the panels' titles ("settle"; "succeed" where the rule is not settling)."""
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    names = list(grids)
    (x_label, sx), (y_label, sy) = _axis(x, coords), _axis(y, coords)
    dx = (xs[1] - xs[0]) / 2 if len(xs) > 1 else 0.5
    dy = (ys[1] - ys[0]) / 2 if len(ys) > 1 else 0.5
    extent = [(xs[0] - dx) * sx, (xs[-1] + dx) * sx, (ys[0] - dy) * sy, (ys[-1] + dy) * sy]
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
        ax.set_title(f"{name}\n{share:.0%} of {int(run.sum())} starts {verb}", fontsize=10)
        ax.set_label(name)
        if mark is not None:
            ax.plot([mark[0] * sx], [mark[1] * sy], marker="*", color="red", markeredgecolor="white", markeredgewidth=0.6,
                    markersize=11, linestyle="none")  # edged: legible on the vermillion of a divergence
        ax.set_xlabel(x_label)
    axes[0].set_ylabel(y_label)
    if image is not None:
        names = [k.removeprefix("settle_time.") for k in settle] if settle else ["x1", "x3"]
        which = names[0] if len(names) == 1 else f"slowest of {', '.join(names)}"  # one time is no slowest
        fig.colorbar(image, ax=list(axes), label=f"settling time [s] ({which})", shrink=0.9)
    shown = _outcomes_shown(grids)
    handles = [Patch(color=palette.ROA_OUTCOMES[k], label=OUTCOMES[k]) for k in shown]
    if mark is not None:
        handles.append(Line2D([], [], marker="*", color="red", markeredgecolor="white", linestyle="none",
                              markersize=11, label=mark_label))
    # below the panels, never over a cell (inside the last panel it hid settled starts)
    if handles:
        # one column under a single panel (a long entry ran past the figure's edges)
        fig.legend(handles=handles, loc="outside lower center", ncols=1 if len(names) == 1 else min(len(handles), 3),
                   fontsize=8, frameon=False)
    fig.suptitle(title, fontsize=11)
    _legible_ticks(fig, axes[0])
    return fig


def _overlapping(axis, renderer) -> bool:
    """Whether two neighbouring tick labels drawn along ``axis`` (those within its view) touch."""
    lo, hi = sorted(axis.get_view_interval())
    boxes = [t.get_window_extent(renderer) for loc, t in zip(axis.get_majorticklocs(), axis.get_majorticklabels())
             if lo <= loc <= hi and t.get_text()]
    return any(a.overlaps(b) for a, b in zip(boxes, boxes[1:]))


def _legible_ticks(fig, ax) -> None:
    """Fewer ticks along an axis whose labels, as the renderer lays them out, run into each
    other (a panel 0.2 m wide printed '-0.100-0.075-0.050' as one; found by an audit); an axis
    whose labels stand apart keeps matplotlib's ticks. The panels share their axes (and so
    these locators)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.ticker import MaxNLocator

    renderer = FigureCanvasAgg(fig).get_renderer()
    for axis in (ax.xaxis, ax.yaxis):
        bins = len(axis.get_majorticklocs())
        fig.draw(renderer)
        while bins > 2 and _overlapping(axis, renderer):
            bins -= 1
            axis.set_major_locator(MaxNLocator(nbins=bins, steps=[1, 2, 2.5, 5, 10]))
            fig.draw(renderer)


def save_roa(fig, path: Path) -> list[str]:
    """Write the PNG; its ``Panels`` metadata lists the heat-map axes actually in the figure."""
    panels = [ax.get_label() for ax in fig.axes if ax.images]
    path.parent.mkdir(parents=True, exist_ok=True)
    from .results import write_atomic  # whole or absent, like the results parts

    write_atomic(path, lambda fh: fig.savefig(fh, format="png", dpi=110,
                                              metadata={"Panels": json.dumps(panels), "Software": "hsmc-mj sweep"}))
    return panels
