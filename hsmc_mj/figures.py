"""The paper's figures, drawn headless with matplotlib from recordings (never from memory).

* Fig. 3: angles and cart position, with (solid) and without (dashed) the compensator.
* Fig. 4: the control force u.
* Fig. 5: the layer surfaces S_i and the subsystem surfaces s_i.
* Fig. 6: single-layer SMC vs hierarchical SMC from the small initial state.

:func:`plot_run` draws one recording's panels; :func:`paper_figures` the four figures from the
recordings of the paper's scenarios. ``matplotlib.figure.Figure`` is used directly (no pyplot),
so nothing needs a display or global state.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from .errors import ScenarioError
from .fileio import write_atomic
from .readback import Recording

__all__ = ["plot_run", "run_figure", "paper_figures", "fig3", "fig4", "fig5", "fig6", "PAPER_SCENARIOS"]

#: the scenarios `hsmc-mj report` runs, by their role in the figures
PAPER_SCENARIOS = {
    "hsmc": "paper_fig3",
    "no_compensator": "paper_fig3_no_compensator",
    "fig6_hsmc": "paper_fig6_hsmc",
    "fig6_single_layer": "paper_fig6_single_layer",
}

_DPI = 120


def _save(fig: Figure, path: Path) -> Path:
    """Write through a temporary file, synced, then rename (never a half-written PNG; the mode
    by the umask). A failed write (a full disk) is a ScenarioError naming ``--out`` and the file."""
    try:
        return write_atomic(path, lambda fh: fig.savefig(fh, format="png", dpi=_DPI, bbox_inches="tight"), binary=True)
    except OSError as exc:
        raise ScenarioError("--out", None, f"writing {path} failed: {exc.strerror or exc}") from None


def _label(rec: Recording, k: int) -> str:
    """y label of paper state x_{k+1}: its name, coordinate and unit."""
    names = rec.meta["coordinate_names"]
    i = k // 2
    kind = "position" if names[i] == "cart" else "angle"
    unit = ("m" if kind == "position" else "rad") + ("" if k % 2 == 0 else "/s")
    return f"{rec.meta['state_names'][k]} ({names[i]}{'' if k % 2 == 0 else ' rate'}) [{unit}]"


def _coordinate_panels(fig: Figure, runs: list[tuple[Recording, str, str]], title: str) -> None:
    """One panel per coordinate x1, x3, ..., each run a line style."""
    first = runs[0][0]
    n = len(first.meta["coordinate_names"])
    axes = fig.subplots(n, 1, sharex=True)
    for i, ax in enumerate(np.atleast_1d(axes)):
        for rec, label, style in runs:
            ax.plot(rec.t, rec.x[:, 2 * i], style, lw=1.4, label=label)
        ax.axhline(0, color="0.6", lw=0.6)
        ax.set_ylabel(_label(first, 2 * i))
        ax.grid(alpha=0.3)
    axes = np.atleast_1d(axes)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[0].set_title(title)
    axes[-1].set_xlabel("t [s]")


def fig3(with_comp: Recording, without: Recording, path: Path) -> Path:
    fig = Figure(figsize=(7, 7))
    _coordinate_panels(fig, [(with_comp, "HSMC with compensator", "-"), (without, "HSMC without compensator", "--")],
                       "Fig. 3: pendulum angles and cart position")
    return _save(fig, path)


def fig4(rec: Recording, path: Path) -> Path:
    fig = Figure(figsize=(7, 5))
    ax, zoom = fig.subplots(2, 1, gridspec_kw={"height_ratios": [2, 1]})
    for a in (ax, zoom):
        a.plot(rec.t, rec.u, lw=1.0, color="C0")
        a.axhline(0, color="0.6", lw=0.6)
        a.grid(alpha=0.3)
        a.set_ylabel("u [N]")
    ax.set_title("Fig. 4: control force (HSMC with compensator)")
    early = rec.t <= 0.5
    zoom.set_xlim(0, 0.5)
    if early.any():
        lo, hi = rec.u[early].min(), rec.u[early].max()
        zoom.set_ylim(lo - 0.05 * (hi - lo), hi + 0.05 * (hi - lo))
    zoom.set_xlabel("t [s] (first 0.5 s below)")
    return _save(fig, path)


def fig5(rec: Recording, path: Path) -> Path:
    fig = Figure(figsize=(7, 6))
    top, bottom = fig.subplots(2, 1, sharex=True)
    for j, name in enumerate(rec.meta["layer_names"]):
        top.plot(rec.t, rec.layers[:, j], lw=1.2, label=name)
    for i, name in enumerate(rec.meta["coordinate_names"]):
        if np.isfinite(rec.surfaces[:, i]).any():
            bottom.plot(rec.t, rec.surfaces[:, i], lw=1.2, label=f"s{i + 1} ({name})")
    top.set_title("Fig. 5: layer surfaces (top) and subsystem surfaces (bottom)")
    for a, lab in ((top, "S_i"), (bottom, "s_i")):
        a.axhline(0, color="0.6", lw=0.6)
        a.grid(alpha=0.3)
        a.legend(loc="upper right", fontsize=8)
        a.set_ylabel(lab)
    bottom.set_xlabel("t [s]")
    return _save(fig, path)


def fig6(hsmc: Recording, single: Recording, path: Path) -> Path:
    fig = Figure(figsize=(7, 7))
    _coordinate_panels(fig, [(hsmc, "hierarchical SMC", "-"), (single, "single-layer SMC", "--")],
                       "Fig. 6: single-layer vs hierarchical SMC from (pi/18, 0, pi/36, 0, 0, 0)")
    return _save(fig, path)


def run_figure(rec: Recording) -> Figure:
    """One recording's panels: angles and cart position (and their measured values y, with
    sensors), the control force (applied u, and the commanded u_cmd with an actuator chain)
    and its parts, surfaces, disturbances."""
    fig = Figure(figsize=(8, 11))
    axes = fig.subplots(5, 1, sharex=True)
    n = len(rec.meta["coordinate_names"])
    for i in range(n):
        line, = axes[0].plot(rec.t, rec.x[:, 2 * i], lw=1.2, label=_label(rec, 2 * i))
        if rec.y is not None:
            axes[0].plot(rec.t, rec.y[:, 2 * i], lw=0.7, ls=":", color=line.get_color(),
                         label=f"y{2 * i + 1} (measured)")
    if rec.u_cmd is not None:
        axes[1].plot(rec.t, rec.u_cmd, lw=1.0, ls="--", color="0.3", label="u_cmd (commanded)")
        axes[1].plot(rec.t, rec.u, lw=1.0, color="C0", label="u (applied)")
    else:
        axes[1].plot(rec.t, rec.u, lw=1.0, label="u")
    for j, part in enumerate(rec.meta["part_names"]):
        axes[1].plot(rec.t, rec.parts[:, j], lw=0.8, alpha=0.7, label=f"u_{part}")
    for j, name in enumerate(rec.meta["layer_names"]):
        axes[2].plot(rec.t, rec.layers[:, j], lw=1.2, label=name)
    for i, name in enumerate(rec.meta["coordinate_names"]):
        if np.isfinite(rec.surfaces[:, i]).any():
            axes[3].plot(rec.t, rec.surfaces[:, i], lw=1.2, label=f"s{i + 1} ({name})")
        axes[4].plot(rec.t, rec.d[:, i], lw=1.0, label=f"d{i + 1}")
    for ax, lab in zip(axes, ("state", "force [N]", "layer surfaces", "subsystem surfaces", "disturbances")):
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3)
        if ax.lines:
            ax.legend(loc="upper right", fontsize=7)
    for t, level, text in rec.events:
        if level.upper().startswith(("ERROR", "WARN")):
            for ax in axes:
                ax.axvline(t, color="red", lw=0.8, ls=":")
    m = rec.meta
    axes[0].set_title(f"{m['scenario']} ({m['run_id']}): {m['status']}, "
                      f"{'passed' if m['passed'] else 'FAILED'}, t end = {m['end_time']:.3g} s")
    axes[-1].set_xlabel("t [s]")
    return fig


def plot_run(rec: Recording, out_dir: Path) -> Path:
    """Draw :func:`run_figure` to ``<out_dir>/<recording stem>.png``."""
    return _save(run_figure(rec), Path(out_dir) / f"{rec.path.stem}.png")


def paper_figures(recs: dict[str, Recording], out_dir: Path) -> list[Path]:
    """Figs 3-6 from the recordings keyed as in :data:`PAPER_SCENARIOS`."""
    out = Path(out_dir)
    return [
        fig3(recs["hsmc"], recs["no_compensator"], out / "fig3_angles_cart.png"),
        fig4(recs["hsmc"], out / "fig4_control_force.png"),
        fig5(recs["hsmc"], out / "fig5_surfaces.png"),
        fig6(recs["fig6_hsmc"], recs["fig6_single_layer"], out / "fig6_single_vs_hierarchical.png"),
    ]
