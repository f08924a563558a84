"""The paper's figures, drawn headless with matplotlib from recordings (never from memory).

* Fig. 3: angles and cart position, with (solid) and without (dashed) the compensator.
* Fig. 4: the control force u.
* Fig. 5: the layer surfaces S_i and the subsystem surfaces s_i, a panel each, with their
  RMS and total variation after settling.
* Fig. 6: single-layer SMC vs hierarchical SMC from the small initial state.

:func:`plot_run` draws one recording's panels; :func:`paper_figures` the four figures from the
recordings of the paper's scenarios. ``matplotlib.figure.Figure`` is used directly (no pyplot),
so nothing needs a display or global state.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..errors import RecordingError, ScenarioError
from ..base.fileio import write_atomic
from ..recorders.readback import Recording
from .. import palette
from ..analysis.pushes import scenario_pushes, steps as push_steps, viewer_pushes
from ..analysis.surface_stats import surface_smoothness

__all__ = ["plot_run", "run_figure", "paper_figures", "fig3", "fig4", "fig5", "fig6", "settled_from",
           "PAPER_SCENARIOS"]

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


def _kinds(rec: Recording) -> list[str]:
    """Each coordinate's kind as recorded (angle, rotor, position: its unit)."""
    return palette.kinds_of(rec.meta["coordinate_names"], rec.meta.get("coordinate_kinds"))


def _input(rec: Recording) -> dict:
    """What u is (quantity, unit, gear), as recorded; a force [N] in older recordings."""
    return rec.meta.get("input") or {"quantity": "force", "unit": "N", "gear": 1.0}


def _label(rec: Recording, k: int) -> str:
    """y label of paper state x_{k+1}: its name, coordinate and unit."""
    names = rec.meta["coordinate_names"]
    i = k // 2
    unit = palette.position_unit(_kinds(rec)[i]) + ("" if k % 2 == 0 else "/s")
    return f"{rec.meta['state_names'][k]} ({names[i]}{'' if k % 2 == 0 else ' rate'}) [{unit}]"


def _coordinate_panels(fig: Figure, runs: list[tuple[Recording, str, str]], title: str) -> None:
    """One panel per coordinate x1, x3, ..., each run a line style."""
    first = runs[0][0]
    n = len(first.meta["coordinate_names"])
    axes = fig.subplots(n, 1, sharex=True)
    for i, ax in enumerate(np.atleast_1d(axes)):
        for rec, label, style in runs:
            ax.plot(rec.t, rec.x[:, 2 * i], style, lw=1.4, color=palette.state_color(i), label=label)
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
        a.plot(rec.t, rec.u, lw=1.0, color=palette.force_color("u"))
        a.axhline(0, color="0.6", lw=0.6)
        a.grid(alpha=0.3)
        a.set_ylabel("u [N]")
    ax.set_title("Fig. 4: control force (HSMC with compensator)")
    early = rec.t <= 0.5
    zoom.set_xlim(0, 0.5)
    if early.any():
        lo, hi = rec.u[early].min(), rec.u[early].max()
        zoom.set_ylim(lo - 0.05 * (hi - lo), hi + 0.05 * (hi - lo))
    zoom.set_xlabel("t [s] (first 0.5 s)")
    return _save(fig, path)


def settled_from(rec: Recording) -> tuple[float, str]:
    """Start of the after-settling window: the latest settling time of the angles (from the
    recording's metrics), or half the run where an angle has not settled (a short run)."""
    m = rec.meta.get("metrics") or {}
    times = [m.get(f"settle_time.{rec.meta['state_names'][2 * i]}") for i, k in enumerate(_kinds(rec))
             if not palette.is_position(k)]
    if times and all(v is not None for v in times):
        return float(max(times)), "angles settled"
    return 0.5 * float(rec.t[-1]), "second half"


def _surface_labels(rec: Recording) -> tuple[list[str], list[str]]:
    """y labels of the layer surfaces (the coordinates each nests, eq. (7)) and the s_i (eq. (3))."""
    names = rec.meta["coordinate_names"]
    unit = {c: palette.rate_unit(k) for c, k in zip(names, _kinds(rec))}
    try:
        order = rec.resolved().get("controller", {}).get("ordering") or list(names)
    except RecordingError:  # an unreadable embedded scenario: the model's order
        order = list(names)
    layers = []
    for r, name in enumerate(rec.meta["layer_names"]):
        coords = order[: r + 1] if len(rec.meta["layer_names"]) == len(order) else []
        units = list(dict.fromkeys(unit[c] for c in coords if c in unit))  # in the coordinates' order
        if name == palette.LYAPUNOV["name"] and not coords:  # the LQR's V, not a surface
            layers.append(palette.LYAPUNOV["label"])
            continue
        layers.append(f"{name}" + (f" ({', '.join(coords)})\n[{', '.join(units)}]" if coords else ""))
    subs = [f"s{i + 1} ({c})\n[{unit[c]}]" for i, c in enumerate(names)]
    return layers, subs


def fig5(rec: Recording, path: Path) -> Path:
    """One row per layer surface S_i, then per subsystem surface s_i, each with its own scale:
    the whole run (left) and the window after settling (right), whose RMS and total variation
    (:func:`hsmc_mj.analysis.metrics.surface_smoothness`) head the panel."""
    t0, why = settled_from(rec)
    layer_labels, sub_labels = _surface_labels(rec)
    rows = [(rec.layers[:, j], lab, palette.layer_color(j)) for j, lab in enumerate(layer_labels)]
    rows += [(rec.surfaces[:, i], lab, palette.surface_color(i)) for i, lab in enumerate(sub_labels)
             if np.isfinite(rec.surfaces[:, i]).any()]
    fig = Figure(figsize=(11, 2.0 * len(rows) + 1), layout="constrained")
    axes = fig.subplots(len(rows), 2, sharex="col", squeeze=False)
    late = rec.t >= t0
    for (v, lab, color), (full, zoom) in zip(rows, axes):
        full.plot(rec.t, v, lw=1.0, color=color)
        full.axvspan(t0, rec.t[-1], color="0.9", lw=0)
        zoom.plot(rec.t[late], v[late], lw=0.6, color=color)
        for a in (full, zoom):
            a.axhline(0, color="0.6", lw=0.6)
            a.grid(alpha=0.3)
        full.set_ylabel(lab, fontsize=9)
        unit = lab.rpartition("\n")[2] if lab.endswith("]") else ""  # "[rad/s]": the zoom's scale is its own
        zoom.set_ylabel(unit, fontsize=9)
        try:
            st = surface_smoothness(rec.t, v, t0)
            zoom.set_title(f"RMS {st['rms']:.3g}, TV {st['tv']:.3g} ({st['tv_per_s']:.3g} /s)", fontsize=9)
        except ValueError:  # nothing finite after t0
            zoom.set_title("no samples after settling", fontsize=9)
    fig.suptitle("Fig. 5: layer surfaces S_i (eq. 7; S1 = s1) and subsystem surfaces s_i (eq. 3)\n"
                 f"left: the run (shaded: t >= {t0:.3g} s, {why}); right: that part, headed by its RMS and "
                 "total variation TV = sum |S[k+1] - S[k]|\n(both in the row's units; TV per second in parentheses)", fontsize=10)
    axes[-1, 0].set_xlabel("t [s]")
    axes[-1, 1].set_xlabel(f"t [s] (from {t0:.3g} s)")
    return _save(fig, path)


def fig6(hsmc: Recording, single: Recording, path: Path) -> Path:
    fig = Figure(figsize=(7, 7))
    _coordinate_panels(fig, [(hsmc, "hierarchical SMC", "-"), (single, "single-layer SMC", "--")],
                       "Fig. 6: single-layer vs hierarchical SMC from (pi/18, 0, pi/36, 0, 0, 0)")
    return _save(fig, path)


def _d_units(rec: Recording) -> dict[str, str]:
    """The unit of each d_i by coordinate (:func:`hsmc_mj.palette.disturbance_units`)."""
    try:
        resolved = rec.resolved()
    except RecordingError:
        resolved = {}
    names = rec.meta["coordinate_names"]
    return dict(zip(names, palette.disturbance_units(resolved, _kinds(rec))))


def _units(units) -> str:
    return ", ".join(dict.fromkeys(units))  # in order, once each


def _pushes(rec: Recording):
    """The run's pushes (the scenario's and the viewer's), from the recording."""
    try:
        resolved = rec.resolved()
    except RecordingError:
        resolved = {}
    end = float(rec.t[-1]) if rec.t.size else 0.0
    return scenario_pushes(resolved, end) + viewer_pushes(rec.events)


def _legend(ax) -> None:
    """The legend beside the panel, outside it: it never covers a curve (the 0-1 s transient)."""
    if any(not ln.get_label().startswith("_") for ln in ax.lines):
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, borderaxespad=0.0, frameon=False)


def _state_groups(names: list[str], kinds: list[str]) -> list[tuple[list[int], str]]:
    """The state panels: the coordinates of each kind the plant has, and the panel's label.
    Angles, the freely turning rotors (a wheel's 9 rad flattened a pendulum's 0.1 rad on a
    shared axis) and the positions [m] each on their own axes."""
    groups = []
    for kind, many, unit in (("angle", "angles", "rad"), ("rotor", "rotor angles", "rad"), ("position", "positions", "m")):
        coords = [i for i, k in enumerate(kinds) if k == kind]
        if coords:
            # "cart position" on the paper's plant, "ball position", "beam angle", "wheel angle"
            one = f"{names[coords[0]]} {'position' if kind == 'position' else 'angle'}"
            groups.append((coords, f"{one if len(coords) == 1 else many}\n[{unit}]"))
    return groups


def _state_panels(rec: Recording, axes, groups) -> None:
    for ax, (coords, label) in zip(axes, groups):
        for i in coords:
            color = palette.state_color(i)
            ax.plot(rec.t, rec.x[:, 2 * i], lw=1.2, color=color, label=_label(rec, 2 * i))
            if rec.y is not None:
                ax.plot(rec.t, rec.y[:, 2 * i], lw=0.7, ls=":", color=color, label=f"y{2 * i + 1} (measured)")
        ax.set_ylabel(label)


def _force_panel(rec: Recording, force) -> None:
    """The parts first (those the controller has: a part NaN throughout is not drawn), then
    u_cmd, then u on top (u is the sum of the parts: drawn last, it is not hidden under the
    equivalent part it mostly equals)."""
    for j, part in enumerate(rec.meta["part_names"]):
        if not np.isfinite(rec.parts[:, j]).any():  # a part the controller does not have (the LQR's)
            continue
        force.plot(rec.t, rec.parts[:, j], lw=0.8, alpha=0.8, color=palette.force_color(part, j), label=f"u_{part}")
    if rec.u_cmd is not None:
        force.plot(rec.t, rec.u_cmd, lw=1.0, ls="--", color=palette.force_color("u_cmd"), label="u_cmd (commanded)")
    force.plot(rec.t, rec.u, lw=1.3, color=palette.force_color("u"), label="u (applied)" if rec.u_cmd is not None else "u")
    if rec.u.size:  # the peak named on the panel: the paper's "exceeds 200 N" first step (Fig. 4)
        k = int(np.argmax(np.abs(rec.u)))
        note = palette.input_note(_input(rec))
        force.annotate(f"peak |u| {abs(rec.u[k]):.4g} {_input(rec)['unit']} at t = {rec.t[k]:.3g} s"
                       + (f"\n({note})" if note else ""), (rec.t[k], rec.u[k]),
                       xytext=(12, -14 if rec.u[k] > 0 else 14), textcoords="offset points", fontsize=7,
                       va="center", arrowprops={"arrowstyle": "->", "lw": 0.6, "color": "0.3"},
                       # on a white ground: over a chattering u's band it could not be read
                       bbox={"boxstyle": "round,pad=0.2", "facecolor": "white", "alpha": 0.85, "linewidth": 0})
    force.set_ylabel(f"{_input(rec)['quantity']}\n[{_input(rec)['unit']}]")


def _push_panel(rec: Recording, ax, pushes) -> None:
    """The scenario's and the viewer's pushes (``pushes``, none empty), a step line each."""
    for source, color in (("scenario", palette.push_color(None)), ("viewer", palette.push_color(0))):
        mine = [p for p in pushes if p.source == source]
        if mine:
            t, f = push_steps(mine, float(rec.t[0]) if rec.t.size else 0.0)
            t, f = np.append(t, rec.t[-1]), np.append(f, 0.0)
            ax.plot(t, f, lw=1.2, color=color, label=f"{source} push |F| ({', '.join(sorted({p.body for p in mine}))})")
    ax.set_ylabel("push |F|\n[N]")


def _controller_kind(rec: Recording) -> str:
    """The recorded scenario's ``controller.type`` (hsmc, single_layer, lqr, a plug-in's)."""
    try:
        return str((rec.resolved().get("controller") or {}).get("type") or "this")
    except RecordingError:
        return "this"


def _surface_panels(rec: Recording, layer_ax, sub_ax) -> None:
    """The controller's recorded layers (named and in units by what they are,
    :func:`hsmc_mj.palette.layer_signal`) and its subsystem surfaces s_i, if it has any."""
    names = rec.meta["coordinate_names"]
    layer_labels, sub_labels = _surface_labels(rec)
    for j, name in enumerate(rec.meta["layer_names"]):
        layer_ax.plot(rec.t, rec.layers[:, j], lw=1.2, color=palette.layer_color(j), label=layer_labels[j].replace("\n", " "))
    signal = palette.layer_signal(rec.meta["layer_names"], _kinds(rec))
    layer_ax.set_ylabel(f"{signal['quantity']}\n[{signal['unit']}]")
    if not layer_ax.lines:
        layer_ax.text(0.5, 0.5, f"no layer signals (the {_controller_kind(rec)} controller records none)",
                      transform=layer_ax.transAxes, ha="center", va="center", color="0.4")
    for i, name in enumerate(names):
        if np.isfinite(rec.surfaces[:, i]).any():
            sub_ax.plot(rec.t, rec.surfaces[:, i], lw=1.2, color=palette.surface_color(i), label=sub_labels[i].replace("\n", " "))
    sub_ax.set_ylabel(f"subsystem surfaces\n[{palette.rate_units(_kinds(rec))}]")
    if not sub_ax.lines:  # only the HSMC has s_i
        sub_ax.text(0.5, 0.5, f"no subsystem surfaces s_i (the {_controller_kind(rec)} controller has none)",
                    transform=sub_ax.transAxes, ha="center", va="center", color="0.4")


def run_figure(rec: Recording) -> Figure:
    """One recording's panels, each axis with its units, the time axes shared: the angles
    [rad] and the cart position [m] apart (and their measured values y, with sensors), the
    control force [N] (applied u, the commanded u_cmd with an actuator chain, its parts, the
    peak named), the pushes |F| [N] (only in a run that had any: an empty panel would take a
    panel's height from the others), the layer and subsystem surfaces, each disturbance d_i on
    a panel of its own (d1 is not hidden under d2). Colours: :mod:`hsmc_mj.palette`, as in
    Rerun. Legends sit outside the panels. A run that ended on an error (a divergence) or had
    warnings has a red line at that time on every panel, numbered; the messages are printed in
    full under the figure."""
    names = rec.meta["coordinate_names"]
    kinds = _kinds(rec)
    groups = _state_groups(names, kinds)
    pushes = _pushes(rec)
    middle = [2.0] + ([1.0] if pushes else []) + [1.6, 1.6]  # the force, the pushes, the surfaces
    n_state, n_middle, n = len(groups), len(middle), len(names)
    heights = [2.0] * n_state + middle + [1.0] * n
    fig = Figure(figsize=(10, 1.25 * sum(heights) + 1.5), layout="constrained")
    axes = fig.subplots(len(heights), 1, sharex=True, gridspec_kw={"height_ratios": heights})
    _state_panels(rec, axes, groups)
    force, *push_ax, layer_ax, sub_ax = axes[n_state:n_state + n_middle]
    _force_panel(rec, force)
    if pushes:
        _push_panel(rec, push_ax[0], pushes)
    _surface_panels(rec, layer_ax, sub_ax)
    d_units = _d_units(rec)
    for i, (ax, name) in enumerate(zip(axes[n_state + n_middle:], names)):
        ax.plot(rec.t, rec.d[:, i], lw=0.6, color=palette.disturbance_color(i), label=f"d{i + 1} ({name})")
        ax.set_ylabel(f"d{i + 1}\n[{d_units[name]}]")
    stops = [(t, text) for t, level, text in rec.events if level.upper().startswith(("ERROR", "WARN"))]
    for k, (t, text) in enumerate(stops):
        for ax in axes:
            ax.axvline(t, color="red", lw=1.0, ls=":")
        axes[0].annotate(f"({k + 1})", (t, 1.0), xycoords=("data", "axes fraction"), color="red", fontsize=7,
                         ha="left", va="bottom")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.axhline(0, color="0.6", lw=0.5)
        _legend(ax)
    m = rec.meta
    axes[0].set_title(f"{m['scenario']} ({m['run_id']}): {m['status']}, "
                      f"{'passed' if m['passed'] else 'FAILED'}, t end = {m['end_time']:.3g} s")
    axes[-1].set_xlabel("t [s]")
    if stops:
        import textwrap

        notes = [textwrap.fill(f"({k + 1}) t = {t:.4g} s: {text}", 150) for k, (t, text) in enumerate(stops)]
        fig.supxlabel("\n".join(notes), fontsize=7, color="darkred", ha="left", x=0.01)
    return fig


def plot_run(rec: Recording, out: Path) -> Path:
    """Draw :func:`run_figure` to ``<out>/<recording stem>.png``, or to ``out`` itself where it
    names a PNG (``--out fig.png``: not a folder ``fig.png/``)."""
    out = Path(out)
    target = out if out.suffix.lower() == ".png" and not out.is_dir() else out / f"{rec.path.stem}.png"
    return _save(run_figure(rec), target)


def paper_figures(recs: dict[str, Recording], out_dir: Path) -> list[Path]:
    """Figs 3-6 from the recordings keyed as in :data:`PAPER_SCENARIOS`."""
    out = Path(out_dir)
    return [
        fig3(recs["hsmc"], recs["no_compensator"], out / "fig3_angles_cart.png"),
        fig4(recs["hsmc"], out / "fig4_control_force.png"),
        fig5(recs["hsmc"], out / "fig5_surfaces.png"),
        fig6(recs["fig6_hsmc"], recs["fig6_single_layer"], out / "fig6_single_vs_hierarchical.png"),
    ]
