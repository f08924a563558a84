"""The .rrd's default blueprint (hsmc_mj.recorders.rerun_blueprint) at Rerun's default
1600x1000 web window: every plot tall enough for two y tick labels, every title whole, one
unit per panel. Seen in screenshots of `replay --web` (tests/web/screenshots.cjs): Rerun's y
ticks are powers of 10 at least 20 px apart, so paper_fig3's angles (-0.7..0.55 rad) showed a
lone "0" in a 230 px panel and show -0.7..0.5 in the ~390 px one here; three d panels side by
side in a 480 px column cut their titles to "d1 (low"."""

from __future__ import annotations

import re

import rerun.blueprint as rrb

from hsmc_mj import palette
from hsmc_mj.recorders.rerun_blueprint import COLUMN_SHARES, blueprint
from hsmc_mj.recorders.rerun_entities import ENTITY, coordinate_entity

PAPER = ["lower", "upper", "cart"]
#: the longest title a time-series panel shows whole in its 520 px column (the pushes' 61
#: characters, screenshot; tests/test_recordings.py: 58 in the 480 px panel it had)
TITLE_MAX = 61
#: a tab's title: three of them show whole side by side in the 560 px column (screenshot)
TAB_TITLE_MAX = 20


def _columns(bp: rrb.Blueprint):
    top, events = bp.root_container.contents
    assert isinstance(events, rrb.TextLogView)
    return top.contents


def _views(item):
    if isinstance(item, rrb.View):
        return [item]
    return [v for c in item.contents for v in _views(c)]


def _units(title: str) -> list[str]:
    return re.findall(r"\[([^\]]*)\]", title)


def test_the_disturbances_and_sensors_are_whole_titled_tabs_under_and_beside_the_3d_view():
    bp = blueprint(["S1", "S2", "S3"], ("y",), coordinate_names=PAPER, coordinate_kinds=["angle", "angle", "position"],
                   d_units=palette.disturbance_units({}, ["angle", "angle", "position"]))
    left, middle, right = _columns(bp)
    assert min(COLUMN_SHARES[1:]) / sum(COLUMN_SHARES) * 1600 >= 500  # a 61-character title whole
    beside, tabs = left.contents
    assert isinstance(tabs, rrb.Tabs)
    names = [v.name for v in tabs.contents]
    assert names == ["d1 (lower) [rad/s²]", "d2 (upper) [rad/s²]", "d3 (cart) [m/s²]"]
    assert all(len(n) <= TAB_TITLE_MAX for n in names), names
    # the sensors: one panel per unit, the measured y beside the true x (the same entity pair),
    # tabs beside the 3D view (shown first); the five titles whole in the 560 px column
    assert isinstance(beside, rrb.Tabs) and isinstance(beside.contents[0], rrb.Spatial3DView)
    measured = [v.name for v in beside.contents[1:]]
    assert measured == ["y1, y3 [rad]", "y5 [m]", "y2, y4 [rad/s]", "y6 [m/s]"]
    # ~5.3 px a character and 35 a tab in the ~460 px the tab bar has (screenshot: "plant (MuJoCo
    # body poses)" and these four overflowed it)
    assert sum(map(len, [beside.contents[0].name, *measured])) <= 50
    for name in measured:
        assert len(_units(name)) == 1 and "," not in _units(name)[0], name
    # without sensors, the 3D view alone above the disturbances
    plain = _columns(blueprint(["S1", "S2", "S3"], coordinate_names=PAPER))[0]
    assert isinstance(plain.contents[0], rrb.Spatial3DView)


def test_the_papers_figures_are_two_or_three_panels_a_column_the_angles_tallest():
    bp = blueprint(["S1", "S2", "S3"], coordinate_names=PAPER, coordinate_kinds=["angle", "angle", "position"])
    left, middle, right = _columns(bp)
    assert [v.name for v in _views(middle)] == ["angles x1 lower, x3 upper [rad] (Fig. 3)",
                                                 "positions x5 cart [m] (Fig. 3)",
                                                 "pushes: scenario |F| [N], viewer's generalized force [N, N m]"]
    assert [v.name for v in _views(right)] == ["control force u and its parts [N] (Fig. 4)",
                                                "layer surfaces S1, S2, S3 [rad/s, m/s] (Fig. 5)",
                                                "subsystem surfaces s_i [rad/s, m/s] (Fig. 5)"]
    # the plots' ~770 px at 1000 px high: the angles ~400 px (a 0.1 rad tick every 25 px over
    # the 1.25 rad swing), the cart ~250, each of the right column's ~257
    shares = list(middle.row_shares)
    assert shares[0] / sum(shares) >= 0.5 and shares[1] / sum(shares) >= 0.3
    assert len(right.contents) <= 3
    for view in _views(bp.root_container):
        if isinstance(view, rrb.TimeSeriesView):
            assert len(view.name) <= TITLE_MAX, view.name


def test_a_class_members_sensors_panels_carry_its_own_units():
    """The TORA (a cart [m] and a rotor [rad]): the measured panels and the state's say m and rad."""
    kinds = ["position", "rotor"]
    bp = blueprint(["S1", "S2"], ("y",), coordinate_names=["cart", "rotor"], coordinate_kinds=kinds,
                   d_units=palette.disturbance_units({}, kinds))
    left, middle, _ = _columns(bp)
    assert [v.name for v in left.contents[1].contents] == ["d1 (cart) [m/s²]", "d2 (rotor) [rad/s²]"]
    assert [v.name for v in left.contents[0].contents[1:]] == ["y3 [rad]", "y1 [m]", "y4 [rad/s]", "y2 [m/s]"]
    assert [v.name for v in _views(middle)][:2] == ["rotors x3 rotor [rad]", "positions x1 cart [m]"]
    assert not any("Fig." in v.name for v in _views(bp.root_container) if v.name)
    assert ENTITY["y_positions"] and ENTITY["rates"]  # the entities the measured panels overlay


def test_a_free_rotor_has_its_own_panel_apart_from_the_angles():
    """The reaction wheel: the wheel turns 9 rad while the pendulum stays within 0.1 rad; on one
    panel the pendulum was a flat line (found by an audit). Angles, rotors and positions each
    get a panel; with all three kinds, each still at least a fifth of the column."""
    bp = blueprint(["S1", "S2"], coordinate_names=["pendulum", "wheel"], coordinate_kinds=["angle", "rotor"])
    _, middle, _ = _columns(bp)
    assert [v.name for v in _views(middle)][:2] == ["angles x1 pendulum [rad]", "rotors x3 wheel [rad]"]
    three = _columns(blueprint(["S1", "S2", "S3"], coordinate_names=["arm", "wheel", "cart"],
                               coordinate_kinds=["angle", "rotor", "position"]))[1]
    assert [v.name for v in _views(three)][:3] == ["angles x1 arm [rad]", "rotors x3 wheel [rad]", "positions x5 cart [m]"]
    shares = list(three.row_shares)
    assert len(shares) == 4 and min(shares[:3]) / sum(shares) >= 0.2


def _legend_shown(view: rrb.TimeSeriesView) -> bool:
    legend = view.properties.get("PlotLegend")
    return legend is None or legend.visible is None or bool(legend.visible.as_arrow_array().to_pylist()[0])


def test_no_legend_lists_a_series_its_panel_hides():
    """Rerun 0.41 keeps a series hidden by ``SeriesLines(visible_series=...)`` in the legend,
    greyed (screenshot of replay --web: "x5 cart" under the angles, "x1 lower", "x3 upper"
    under the cart): a panel with a legend hides no series; the state and measured panels
    select their coordinates' entities, so their legends list just those."""
    kinds = ["angle", "angle", "position"]
    for bp in (blueprint(["S1", "S2", "S3"], ("y",), coordinate_names=PAPER, coordinate_kinds=kinds),
               blueprint(["S1", "S2"], ("y",), coordinate_names=["pendulum", "wheel"], coordinate_kinds=["angle", "rotor"])):
        for view in _views(bp.root_container):
            if not isinstance(view, rrb.TimeSeriesView) or not _legend_shown(view):
                continue
            hiding = [path for path, vis in view.visualizer_overrides.items()
                      for v in (vis if isinstance(vis, list) else [vis]) for batch in v.overrides or []
                      if batch.component_descriptor().component == "SeriesLines:visible_series"]
            assert not hiding, (view.name, hiding)
    _, middle, _ = _columns(blueprint(["S1", "S2", "S3"], coordinate_names=PAPER, coordinate_kinds=kinds))
    angles, cart = _views(middle)[:2]
    assert angles.contents == ["+ /" + coordinate_entity("positions", i) for i in (0, 1)]
    assert cart.contents == ["+ /" + coordinate_entity("positions", 2)]


def test_a_run_that_cannot_have_pushes_has_no_pushes_panel():
    """The pushes panel was on every .rrd, empty on a run without pushes (as the plot's was).
    The layout is written before the run: a run gets the panel where its scenario has timed
    pushes or it steps in MuJoCo's viewer (whose pushes it records), and the state panels
    keep their proportions without it."""
    from hsmc_mj.recorders.meta import RunInfo
    from hsmc_mj.recorders.rerun_blueprint import PUSHES_TITLE
    from hsmc_mj.recorders.rerun_recorder import has_pushes

    kinds = ["angle", "angle", "position"]
    with_panel = _columns(blueprint(["S1", "S2", "S3"], coordinate_names=PAPER, coordinate_kinds=kinds))[1]
    without = _columns(blueprint(["S1", "S2", "S3"], coordinate_names=PAPER, coordinate_kinds=kinds, pushes=False))[1]
    assert [v.name for v in _views(with_panel)][-1] == PUSHES_TITLE
    assert [v.name for v in _views(without)] == ["angles x1 lower, x3 upper [rad] (Fig. 3)", "positions x5 cart [m] (Fig. 3)"]
    assert list(without.row_shares) == list(with_panel.row_shares)[:2]
    one_kind = _columns(blueprint(["S1", "S2"], coordinate_names=["lower", "upper"], coordinate_kinds=["angle", "angle"],
                                  pushes=False))[1]
    assert [v.name for v in _views(one_kind)] == ["angles x1 lower, x3 upper [rad]"]

    def info(events, interactive=False):
        return RunInfo("s", "r", "s.yaml", {"events": events}, 0, {}, [], PAPER, [], [], 2.0, 1e-3, 1,
                       interactive=interactive)

    push = {"type": "push", "time": 1.0, "body": "cart", "force": [3.0, 0.0, 0.0]}
    late = dict(push, time=5.0)  # after the run's 2 s
    assert has_pushes(info([push])) and has_pushes(info([], interactive=True))
    assert not has_pushes(info([])) and not has_pushes(info([late])) and not has_pushes(info([{"type": "mass_scale"}]))
