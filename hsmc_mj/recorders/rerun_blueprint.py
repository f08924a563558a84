"""The .rrd's default blueprint: the 3D view of the plant beside two columns of time-series
panels laid out like the paper's figures, and the events table (docs/viewing.md)."""

from __future__ import annotations

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from .. import palette
from ..plant.paper import is_paper
from .rerun_entities import ENTITY, coordinate_entity

__all__ = ["blueprint", "eye_controls", "input_title", "warm", "COLUMN_SHARES", "D_COLORS", "EYE_DIRECTION", "EYE_DISTANCE"]

#: the default 3D camera: from the -y side (the rods swing in the x-z plane), a little above,
#: at EYE_DISTANCE times the size of the cart and rods (so the cart's travel stays in view)
EYE_DIRECTION = np.array([0.0, -1.0, 0.3])
EYE_DISTANCE = 3.0
#: the disturbances' series: a colour each (the one palette, :mod:`hsmc_mj.palette`)
D_COLORS = [palette.rgb(c) for c in palette.DISTURBANCES]
#: the columns' widths: the 3D view (tabbed with the sensors' panels) over the disturbances'
#: tabs, the states, the force and surfaces (the pushes' 61-character title shows whole in a
#: 520 px panel at 1600 px)
COLUMN_SHARES = [3.5, 3.25, 3.25]
#: the pushes panel's title (the scenario's timed pushes and the viewer's)
PUSHES_TITLE = "pushes: scenario |F| [N], viewer's generalized force [N, N m]"
#: the measured y beside the true x: the same colour, y with this alpha (of 255), each this line
#: width [ui points]: y faint and thin over x
MEASURED_ALPHA, MEASURED_WIDTH, TRUE_WIDTH = 110, 0.75, 1.75


def eye_controls(model) -> rrb.EyeControls3D:
    """The 3D view's camera framing the cart and rods of ``model`` at its reference pose."""
    from .geometry import plant_frame

    lo, hi = plant_frame(model)
    target = (lo + hi) / 2
    size = float(max(hi - lo))
    eye = target + EYE_DISTANCE * size * EYE_DIRECTION / np.linalg.norm(EYE_DIRECTION)
    return rrb.EyeControls3D(kind="Orbital", position=eye.tolist(), look_target=target.tolist(), eye_up=[0, 0, 1])


def _plots(whole) -> callable:
    """A time-series view maker: the whole run, x axes linked across panels (one zoom, one
    time range for all), the legend in the top right corner (away from the 0-1 s transient).
    ``visible`` hides series of the origin's entity; Rerun still lists them, greyed, in the
    legend, so only a panel without a legend (a disturbance's tab) uses it."""

    def plot(origin: str, name: str, visible: list[bool] | None = None, contents=None, legend: bool = True,
             overrides: dict | None = None):
        if visible is not None and overrides is None:
            overrides = {"/" + origin: rr.SeriesLines(visible_series=visible).visualizer()}
        return rrb.TimeSeriesView(origin=origin, name=name, time_ranges=whole, overrides=overrides,
                                  contents=contents if contents is not None else "$origin/**",
                                  axis_x=rrb.TimeAxis(link="LinkToGlobal"),
                                  plot_legend=rrb.PlotLegend(corner="RightTop", visible=legend))

    return plot


def _coordinates(key: str, picked: list[bool]) -> list[str]:
    """A panel's contents: the entities of the picked coordinates' series of ``ENTITY[key]``
    (its legend then lists only those: :data:`.rerun_entities.PER_COORDINATE`)."""
    return ["+ /" + coordinate_entity(key, i) for i, p in enumerate(picked) if p]


def _events_view() -> rrb.TextLogView:
    """The events table: sim time, level and the whole message (no entity path, no step)."""
    from rerun.blueprint.encodings import TextLogColumn, TimelineColumn

    columns = rrb.TextLogColumns(
        timeline_columns=[TimelineColumn("sim_time"), TimelineColumn("step", visible=False)],
        text_log_columns=[TextLogColumn("LogLevel"), TextLogColumn("Body"), TextLogColumn("EntityPath", visible=False)])
    return rrb.TextLogView(origin=ENTITY["events"], name="events (t [s], level, message)", columns=columns)


def input_title(u: dict | None) -> str:
    """The force panel's title: what u is and its unit (a torque [N m] on a hinge, a force [N],
    a command with a gain), and what the actuator and the joint get where that is not u itself
    (:func:`hsmc_mj.palette.input_note`)."""
    u = u or {"quantity": "force", "unit": "N", "gear": 1.0}
    note = palette.input_note(u)
    if u.get("quantity") == "command":  # a gain or a gear: what it makes comes first (Rerun cuts a long title)
        return f"command u [{u['unit']}] and parts: {note}"
    return f"control {u['quantity']} u and its parts [{u['unit']}]" + (f", {note}" if note else "")


def blueprint(layer_names: list[str], extras: tuple[str, ...] = (), model=None,
              coordinate_names: list[str] | None = None, d_units: list[str] | None = None,
              coordinate_kinds: list[str] | None = None, u: dict | None = None, pushes: bool = True) -> rrb.Blueprint:
    """The 3D view over tabs of the disturbances (each d_i a plot of its own: d1 and d2 are
    often equal, and noise at the control rate hides whatever lies below it), beside two
    columns of time-series panels laid out like the paper's figures: angles [rad] and
    positions [m] (by the coordinates' kinds) each on their own axes, and the pushes (where
    the run may have any: ``pushes``); the input u with its parts in its unit (a force [N] or a torque [N m]), the layer and
    subsystem surfaces. With sensors, the measured state y beside the true x, one panel per
    unit, tabs beside the 3D view. The events table across the bottom (wide enough for whole
    messages). At Rerun's default 1600x1000 web window every title shows whole and every plot
    is tall enough for two y tick labels (tests/test_blueprint_layout.py). The paper's figure
    numbers appear on the paper's plant only. With the MuJoCo ``model``, the 3D camera frames
    its bodies. The time panel shows ``sim_time``, every plot the whole run (not a window
    about the cursor)."""
    whole = rrb.VisibleTimeRanges([rr.VisibleTimeRange(timeline, start=rr.TimeRangeBoundary.infinite(),
                                                       end=rr.TimeRangeBoundary.infinite())
                                   for timeline in ("sim_time", "step")])
    plot = _plots(whole)
    names = list(coordinate_names or [])
    kinds = palette.kinds_of(names, coordinate_kinds)
    n = len(names)
    paper = is_paper(names)

    def fig(k: int) -> str:
        return f" (Fig. {k})" if paper else ""

    state = []
    if names:  # by kind: a freely turning rotor's radians apart from the angles the law holds up
        for kind, what, unit in (("angle", "angles", "rad"), ("rotor", "rotors", "rad"), ("position", "positions", "m")):
            picked = [k == kind for k in kinds]
            if any(picked):
                shown = ", ".join(f"x{2 * i + 1} {c}" for i, c in enumerate(names) if picked[i])
                state.append(plot(ENTITY["positions"], f"{what} {shown} [{unit}]{fig(3)}",
                                  contents=_coordinates("positions", picked)))
    else:
        state.append(plot(ENTITY["positions"], "angles [rad] and cart position [m]"))

    def disturbances():
        if not names:
            return plot(ENTITY["d"], "disturbances d_i")
        units = d_units or palette.disturbance_units({}, kinds)
        return [plot(ENTITY["d"], f"d{i + 1} ({c}) [{units[i]}]", visible=[j == i for j in range(n)],
                     legend=False)  # the title (its tab's, whole) names its one series and its unit
                for i, c in enumerate(names)]

    def measured():
        """With sensors: the measured y beside the true x, one panel per unit (angles [rad],
        positions [m], their rates [rad/s], [m/s]), each titled by its y and unit ("y1, y3
        [rad]"; the legend names y "(measured)" and x); x in the palette's colours, y the same
        colours faint and thin (Rerun 0.41's SeriesLines has no dash style)."""
        if "y" not in extras:
            return []
        if not names:
            return [plot("signals/measured", "measured state y (sensors)")]
        panels = []
        for rate in (False, True):
            for want in (False, True):
                picked = [palette.is_position(k) == want for k in kinds]
                if not any(picked):
                    continue
                unit = ("m" if want else "rad") + ("/s" if rate else "")
                ys = ", ".join(f"y{2 * i + 1 + rate}" for i in range(n) if picked[i])
                x, y = ("rates", "y_rates") if rate else ("positions", "y_positions")
                overrides = {}
                for i in (i for i in range(n) if picked[i]):
                    faint = [*palette.rgb(palette.state_color(i)), MEASURED_ALPHA]
                    overrides["/" + coordinate_entity(x, i)] = rr.SeriesLines(widths=[TRUE_WIDTH]).visualizer()
                    overrides["/" + coordinate_entity(y, i)] = rr.SeriesLines(colors=[faint], widths=[MEASURED_WIDTH]).visualizer()
                # a tab's title: short, so that the four and the 3D view's show whole side by side
                panels.append(plot(ENTITY[y], f"{ys} [{unit}]", overrides=overrides,
                                   contents=_coordinates(x, picked) + _coordinates(y, picked)))
        return panels

    force = plot("signals/control", input_title(u) + fig(4) + (", commanded u_cmd" if "u_cmd" in extras else ""))
    rates = f" [{palette.rate_units(kinds)}]" if names else ""
    d = disturbances()
    # at 1600x1000 every plot is tall enough for two y tick labels (Rerun's ticks are powers
    # of 10 at least 20 px apart: the angles' 1.25 rad swing needs ~300 px): two or three
    # panels a column, the disturbances tabs under the 3D view, the sensors' tabs beside it
    tabs = rrb.Tabs(*(d if isinstance(d, list) else [d]), active_tab=0)
    sensed = measured()
    view3d = rrb.Spatial3DView(origin="world", name="plant 3D" if sensed else "plant (MuJoCo body poses)",
                               eye_controls=eye_controls(model) if model is not None else None)  # a tab: short
    top_left = rrb.Tabs(view3d, *sensed, active_tab=0) if sensed else view3d
    shares = {1: [3], 2: [3.2, 2]}.get(len(state), [2.6, 2, 2])
    if pushes:  # the scenario's or the viewer's (else no empty panel: rerun_recorder.has_pushes)
        middle = rrb.Vertical(*state, plot("signals/disturbances", PUSHES_TITLE, contents=[
            "+ /" + ENTITY["push"] + "/**", "+ /" + ENTITY["push_scenario"] + "/**"]), row_shares=[*shares, 1])
    else:
        middle = rrb.Vertical(*state, row_shares=shares)
    right = rrb.Vertical(force, plot(ENTITY["layers"], "layer surfaces " + ", ".join(layer_names) + rates + fig(5)),
                         plot(ENTITY["surfaces"], "subsystem surfaces s_i" + rates + fig(5)))
    return rrb.Blueprint(
        rrb.Vertical(
            rrb.Horizontal(
                rrb.Vertical(top_left, tabs),
                middle,
                right,
                column_shares=COLUMN_SHARES,
            ),
            _events_view(),
            row_shares=[5, 1],
        ),
        rrb.TimePanel(timeline="sim_time", state="collapsed"),
        collapse_panels=True,
    )


def warm() -> None:
    """Do now what Rerun leaves to its first use (building a blueprint's first Arrow arrays: ~10
    ms in a writer process, where pandas is not imported, :func:`.writer_child.without_pandas`;
    in one that has pyarrow import it, as long as importing Rerun itself). A writer process
    calls this while it waits for its run's job (:mod:`.writer`), so that opening the file does
    not."""
    blueprint(["S1"], coordinate_names=["q"])
