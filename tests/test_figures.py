"""Figures are drawn headless from recordings: `hsmc-mj plot` and the paper's Figs 3-6."""

from __future__ import annotations

import os
import subprocess

import matplotlib.image as mpimg
import numpy as np
import pytest

from conftest import SCENARIOS, hsmc_mj_command
from hsmc_mj.analysis.figures import PAPER_SCENARIOS, paper_figures, settled_from
from hsmc_mj.recorders.readback import load
from hsmc_mj.recorders import make_recorder
from hsmc_mj.scenario.runner import prepare, run_setup
from hsmc_mj.analysis.surface_stats import surface_smoothness

ENV = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", "MPLBACKEND")}
ENV.update(CI="1", NO_COLOR="1", COLUMNS="200")


def _png_ok(path) -> np.ndarray:
    img = mpimg.imread(path)
    assert img.ndim == 3 and img.shape[0] > 300 and img.shape[1] > 400
    assert img[..., :3].std() > 0.05  # something is drawn, not a blank canvas
    return img


@pytest.fixture(scope="module")
def paper_recordings(tmp_path_factory):
    """Short (1.5 s) recordings of the four paper scenarios, loaded back from .rrd and .mcap."""
    out = tmp_path_factory.mktemp("paper")
    recs = {}
    for role, name in PAPER_SCENARIOS.items():
        setup, resolved = prepare(SCENARIOS / f"{name}.yaml", ["timing.duration=1.5"])
        rec = make_recorder(setup, resolved, out, ("rrd", "mcap"))
        run_setup(setup, resolved)
        recs[role] = rec.paths
    return recs


@pytest.mark.parametrize("fmt", [0, 1], ids=["rrd", "mcap"])
def test_paper_figures_from_recordings(paper_recordings, tmp_path, fmt):
    recs = {role: load(paths[fmt]) for role, paths in paper_recordings.items()}
    pngs = paper_figures(recs, tmp_path)
    assert [p.name for p in pngs] == ["fig3_angles_cart.png", "fig4_control_force.png", "fig5_surfaces.png",
                                      "fig6_single_vs_hierarchical.png"]
    for p in pngs:
        _png_ok(p)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_plot_cli_writes_a_png_headless(paper_recordings, tmp_path):
    rrd = paper_recordings["hsmc"][0]
    done = subprocess.run([*hsmc_mj_command(), "plot", str(rrd), "--out", str(tmp_path)], env=ENV,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    png = tmp_path / f"{rrd.stem}.png"
    assert png.is_file() and str(png) in done.stdout
    _png_ok(png)
    bad = subprocess.run([*hsmc_mj_command(), "plot", str(tmp_path / "none.rrd")], env=ENV,
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2
    # --out naming a PNG writes that file (it made a folder "fig.png/"), its page beside it; in a
    # 60-column terminal each path is whole on its line (it broke inside the name, ".pn" / "g")
    named = tmp_path / "named" / "fig.png"
    narrow = dict(ENV, COLUMNS="60")
    done = subprocess.run([*hsmc_mj_command(), "plot", str(rrd), "--out", str(named), "--html"], env=narrow,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert named.is_file() and named.with_suffix(".html").is_file()
    _png_ok(named)
    assert done.stdout.splitlines() == [f"wrote {named}", f"wrote {named.with_suffix('.html')}"]


def test_figures_show_the_recorded_data(paper_recordings, tmp_path, monkeypatch):
    """The figure's lines are the recording's arrays (drawn from the file, not recomputed)."""
    from matplotlib.figure import Figure

    import hsmc_mj.analysis.figures as figures

    rec = load(paper_recordings["hsmc"][0])
    captured = {}
    original = figures._save

    def keep(fig: Figure, path):
        captured[path.name] = fig
        return original(fig, path)

    monkeypatch.setattr(figures, "_save", keep)
    figures.fig4(rec, tmp_path / "f4.png")
    line = captured["f4.png"].axes[0].lines[0]
    np.testing.assert_array_equal(line.get_xdata(), rec.t)
    np.testing.assert_array_equal(line.get_ydata(), rec.u)


def _drawn(monkeypatch, draw, *args):
    """The Figure that ``draw(*args, path)`` saves (it is still saved, to a temporary path)."""
    import hsmc_mj.analysis.figures as figures

    captured = []
    original = figures._save
    monkeypatch.setattr(figures, "_save", lambda fig, path: (captured.append(fig), original(fig, path))[1])
    draw(*args)
    return captured[0]


def test_fig5_has_a_panel_per_layer_with_its_own_scale(paper_recordings, tmp_path, monkeypatch):
    """Each layer surface S_i (and each s_i) in a panel of its own, beside a zoom on the part
    after settling headed by that part's RMS and total variation."""
    import hsmc_mj.analysis.figures as figures

    rec = load(paper_recordings["hsmc"][0])
    fig = _drawn(monkeypatch, figures.fig5, rec, tmp_path / "f5.png")
    labels = [ax.get_ylabel() for ax in fig.axes]
    layer_axes = {name: [ax for ax in fig.axes if ax.get_ylabel().startswith(f"{name} ")] for name in ("S1", "S2", "S3")}
    assert {k: len(v) for k, v in layer_axes.items()} == {"S1": 1, "S2": 1, "S3": 1}, labels
    assert layer_axes["S2"][0].get_ylabel().startswith("S2 (lower, upper)")  # the coordinates it nests
    assert "[rad/s]" in layer_axes["S1"][0].get_ylabel() and "m/s" in layer_axes["S3"][0].get_ylabel()
    assert sum(lab.startswith(("s1 ", "s2 ", "s3 ")) for lab in labels) == 3
    t0, _ = settled_from(rec)
    late = rec.t >= t0
    spans = []
    for j, name in enumerate(("S1", "S2", "S3")):
        full = layer_axes[name][0]
        np.testing.assert_array_equal(full.lines[0].get_ydata(), rec.layers[:, j])
        zoom = fig.axes[fig.axes.index(full) + 1]  # the same row, right
        np.testing.assert_array_equal(zoom.lines[0].get_xdata(), rec.t[late])
        np.testing.assert_array_equal(zoom.lines[0].get_ydata(), rec.layers[late, j])
        st = surface_smoothness(rec.t, rec.layers[:, j], t0)
        assert zoom.get_title() == f"RMS {st['rms']:.3g}, TV {st['tv']:.3g} ({st['tv_per_s']:.3g} /s)"
        assert zoom.get_ylabel() == full.get_ylabel().split("\n")[1] == ("[rad/s]" if j < 2 else "[rad/s, m/s]")
        lo, hi = full.get_ylim()
        assert lo <= np.nanmin(rec.layers[:, j]) and np.nanmax(rec.layers[:, j]) <= hi
        spans.append(hi - lo)
    assert spans[2] < spans[0] / 10  # own scales: S3's panel is not stretched to S1's swing


def test_surface_smoothness_of_signals_with_known_rms_and_variation():
    """Against closed forms: a sine of amplitude A over P whole periods, sampled N times a
    period (N a multiple of 4, so the peaks are samples): RMS A/sqrt(2), TV 4 A P; a square
    wave of amplitude A with J jumps: RMS A, TV 2 A J. Rows before t0 (large) and the NaN end
    row of a recording are left out."""
    A, P, N = 0.3, 5, 400
    k = np.arange(P * N + 1)
    t = k / N  # 1 s periods, 0 .. P inclusive
    sine = A * np.sin(2 * np.pi * t)
    B, m = 2.0, 50  # square wave: blocks of m samples at +B, -B, ...
    square = B * np.where((k // m) % 2 == 0, 1.0, -1.0)
    jumps = np.count_nonzero(np.diff(square))
    assert jumps == (k.size - 1) // m
    before = np.arange(-10, 0) / N
    tt = np.concatenate((before, t, [t[-1] + 1 / N]))
    S = np.column_stack((sine, square))
    S = np.vstack((np.full((before.size, 2), 1e3), S, np.full((1, 2), np.nan)))
    st = surface_smoothness(tt, S, 0.0)
    assert (st["t0"], st["t1"]) == (0.0, P)
    # the sine's RMS over the P N + 1 samples: P N of whole periods (mean square A^2/2 exactly
    # for N > 2) and the endpoint, where it is 0
    np.testing.assert_allclose(st["rms"][0], A / np.sqrt(2) * np.sqrt(P * N / (P * N + 1)), rtol=1e-12)
    np.testing.assert_allclose(st["rms"][0], A / np.sqrt(2), rtol=1 / (P * N))
    np.testing.assert_allclose(st["tv"][0], 4 * A * P, rtol=1e-12)
    np.testing.assert_allclose(st["tv_per_s"][0], 4 * A, rtol=1e-12)
    np.testing.assert_allclose(st["rms"][1], B, rtol=1e-15)
    np.testing.assert_allclose(st["tv"][1], 2 * B * jumps, rtol=1e-15)
    # from a later t0: the sine's last two periods
    late = surface_smoothness(tt, S[:, 0], P - 2)
    np.testing.assert_allclose(late["tv"], 8 * A, rtol=1e-12)
    # a NaN inside the window is not skipped over
    S[before.size + 7, 0] = np.nan
    assert np.isnan(surface_smoothness(tt, S, 0.0)["tv"][0])
    with pytest.raises(ValueError):
        surface_smoothness(tt, S, P + 1.0)


@pytest.fixture(scope="module")
def fig3_full(tmp_path_factory):
    """paper_fig3 as the scenario stands (10 s, seed 0) on the python engine, recorded and
    loaded back (the module's fixtures are set up before the per-test engine is chosen)."""
    out = tmp_path_factory.mktemp("fig3full")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("HSMC_MJ_ENGINE", "python")
        setup, resolved = prepare(SCENARIOS / "paper_fig3.yaml")
        rec = make_recorder(setup, resolved, out, ("rrd",))
        run_setup(setup, resolved)
    return load(rec.paths[0])


def test_fig5_claim_s3_varies_least_after_settling(fig3_full):
    """The paper's Fig. 5 claim, "S_3 is smoother than S_2 and S_1": after the angles settle,
    S_3 has a smaller total variation and RMS than S_1 and S_2. (It held for seeds 0..19, TV
    S_3 / S_2 from 0.64 to 0.65, see docs/results.md.) What it does not mean: S_3 switches at the control
    rate, so relative to its size it varies the most (TV per second over RMS)."""
    t0, why = settled_from(fig3_full)
    assert why == "angles settled" and 1.0 < t0 < 9.0
    st = surface_smoothness(fig3_full.t, fig3_full.layers, t0)
    tv, rms = st["tv"], st["rms"]
    assert tv[2] < tv[1] and tv[2] < tv[0], tv
    assert rms[2] < rms[1] < rms[0], rms
    relative = st["tv_per_s"] / rms
    assert relative[2] > relative[1] > relative[0], relative


def _curves(ax) -> list:
    """The axes' data lines (not the zero line, whose label starts with "_")."""
    return [ln for ln in ax.lines if not ln.get_label().startswith("_")]


def _axes_by_label(fig) -> dict:
    return {ax.get_ylabel().split("\n")[0]: ax for ax in fig.axes}


def test_plot_has_units_on_every_axis_and_angles_apart_from_the_cart(paper_recordings):
    """`hsmc-mj plot`'s figure: each axis names its quantity and unit; the angles [rad] and the
    cart position [m] on axes of their own, each line its recorded column."""
    from hsmc_mj.analysis.figures import run_figure

    rec = load(paper_recordings["hsmc"][0])
    fig = run_figure(rec)
    units = {name: ax.get_ylabel().split("\n")[1] for name, ax in _axes_by_label(fig).items()}
    assert units == {"angles": "[rad]", "cart position": "[m]", "force": "[N]",  # no pushes: no push panel
                     "layer surfaces": "[rad/s, m/s]", "subsystem surfaces": "[rad/s, m/s]",
                     "d1": "[rad/s²]", "d2": "[rad/s²]", "d3": "[m/s²]"}
    assert fig.axes[-1].get_xlabel() == "t [s]"
    axes = _axes_by_label(fig)
    names = rec.meta["coordinate_names"]
    angle_cols = [2 * i for i, c in enumerate(names) if c != "cart"]
    assert [ln.get_label() for ln in _curves(axes["angles"])] == [f"x{k + 1} ({names[k // 2]}) [rad]" for k in angle_cols]
    for ln, k in zip(_curves(axes["angles"]), angle_cols):
        np.testing.assert_array_equal(ln.get_ydata(), rec.x[:, k])
    (cart,) = _curves(axes["cart position"])
    np.testing.assert_array_equal(cart.get_ydata(), rec.x[:, 2 * names.index("cart")])
    assert cart.get_label() == f"x{2 * names.index('cart') + 1} (cart) [m]"
    for i, c in enumerate(names):  # each d_i on its own axes (none hidden under another)
        (line,) = _curves(axes[f"d{i + 1}"])
        assert line.get_label() == f"d{i + 1} ({c})"
        np.testing.assert_array_equal(line.get_ydata(), rec.d[:, i])
    # the force panel reaches the first step's force (the paper's "exceeds 200 N", Fig. 4)
    lo, hi = axes["force"].get_ylim()
    assert hi >= np.max(rec.u) > 200


def test_a_free_rotor_is_drawn_on_axes_of_its_own(tmp_path):
    """The reaction wheel: the wheel turns ~9 rad while the pendulum stays within 0.1 rad, so
    on the shared angles axis the pendulum was a flat line (found by an audit). Each kind of
    coordinate has its axes, named by its one coordinate."""
    from hsmc_mj.analysis.figures import run_figure

    setup, resolved = prepare(SCENARIOS / "class" / "reaction_wheel_hsmc.yaml", ["timing.duration=0.5"])
    rec = make_recorder(setup, resolved, tmp_path, ("mcap",))
    run_setup(setup, resolved)
    r = load(rec.paths[0])
    axes = {ax.get_ylabel(): ax for ax in run_figure(r).axes}
    pendulum, wheel = axes["pendulum angle\n[rad]"], axes["wheel angle\n[rad]"]
    (p,), (w,) = _curves(pendulum), _curves(wheel)
    np.testing.assert_array_equal(p.get_ydata(), r.x[:, 0])
    np.testing.assert_array_equal(w.get_ydata(), r.x[:, 2])
    assert np.ptp(r.x[:, 2]) > 10 * np.ptp(r.x[:, 0])  # what made the shared axis unreadable
    lo, hi = pendulum.get_ylim()
    assert hi - lo < 3 * np.ptp(r.x[:, 0])  # the pendulum's axis is scaled to the pendulum


def test_plot_of_a_diverged_run_has_a_labelled_line_at_the_divergence(tmp_path):
    """A run that diverges: a vertical line at the divergence time on every axis, numbered,
    and the recorded event's message in full under the figure (not in a legend over the plot)."""
    from hsmc_mj.analysis.figures import run_figure

    setup, resolved = prepare(SCENARIOS / "paper_single_layer_large.yaml")
    rec = make_recorder(setup, resolved, tmp_path, ("mcap",))
    run_setup(setup, resolved)
    r = load(rec.paths[0])
    assert r.meta["status"] == "diverged"
    (t, _, text), = [e for e in r.events if e[1] == "ERROR"]
    fig = run_figure(r)
    for ax in fig.axes:
        vertical = [ln for ln in ax.lines if np.all(np.asarray(ln.get_xdata()) == t) and len(ln.get_xdata()) == 2]
        assert len(vertical) == 1, ax.get_ylabel()
    note = fig.get_supxlabel().replace("\n", " ")
    assert f"(1) t = {t:.4g} s: {text}" in note and "diverged" in text
    assert not any(text in tx.get_text() for ax in fig.axes if ax.get_legend() for tx in ax.get_legend().get_texts())


def test_a_scenario_push_is_drawn_in_the_push_panel_and_the_rrd(tmp_path):
    """A timed push (the scenario's events): `plot`'s push panel steps to |F| over its
    interval and is 0 elsewhere; the .rrd holds it as its own series for Rerun's push panel."""
    from rerun.chunk import RrdReader

    from hsmc_mj.analysis.figures import run_figure

    push = "events=[{type: push, time: 0.3, body: cart, force: [30, 0, 40], duration: 0.1}]"
    setup, resolved = prepare(SCENARIOS / "paper_fig3.yaml", ["timing.duration=0.6", push])
    rec = make_recorder(setup, resolved, tmp_path, ("rrd",))
    run_setup(setup, resolved)
    r = load(rec.paths[0])
    (line,) = _curves(_axes_by_label(run_figure(r))["push |F|"])
    t, f = np.asarray(line.get_xdata()), np.asarray(line.get_ydata())
    probe = np.array([0.1, 0.32, 0.38, 0.45, 0.55])  # |F| = |(30, 0, 40)| = 50 N from 0.3 s to 0.4 s
    expected = np.array([0, 50, 50, 0, 0])
    got = [f[np.searchsorted(t, p, side="right") - 1] for p in probe]
    np.testing.assert_allclose(got, expected)
    chunks = [c for c in RrdReader(rec.paths[0]).stream().to_chunks()
              if c.entity_path == "/signals/disturbances/push_scenario" and not c.is_static]
    values = np.concatenate([np.asarray(c.to_record_batch().column("Scalars:scalars").flatten()) for c in chunks])
    assert values.max() == 50.0 and values[-1] == 0.0


def test_only_a_run_with_pushes_has_a_push_panel(paper_recordings, tmp_path):
    """A run without pushes has no push panel (not an empty one saying so): its figure has one
    panel fewer than the same run with a push, which has the panel with the push's line."""
    from hsmc_mj.analysis.figures import run_figure

    without = run_figure(load(paper_recordings["hsmc"][0]))
    assert "push |F|" not in _axes_by_label(without)
    assert not [t for ax in without.axes for t in _texts(ax) if "push" in t]
    push = "events=[{type: push, time: 0.3, body: cart, force: [30, 0, 40], duration: 0.1}]"
    setup, resolved = prepare(SCENARIOS / "paper_fig3.yaml", ["timing.duration=0.6", push])
    rec = make_recorder(setup, resolved, tmp_path, ("rrd",))
    run_setup(setup, resolved)
    pushed = run_figure(load(rec.paths[0]))
    assert len(_curves(_axes_by_label(pushed)["push |F|"])) == 1
    assert len(pushed.axes) == len(without.axes) + 1
    assert [ax.get_ylabel() for ax in pushed.axes if ax.get_ylabel() != "push |F|\n[N]"] == \
        [ax.get_ylabel() for ax in without.axes]


def _texts(ax) -> list[str]:
    return [t.get_text() for t in ax.texts]


def test_plot_of_an_lqr_run_shows_what_an_lqr_has(tmp_path):
    """An LQR's recording: its one "layer" V = x^T P x is drawn as its Lyapunov value in its
    cost's units (not as a layer surface in rates), the force panel has no parts (an LQR has
    no equivalent, switching or compensator part) and the empty subsystem panel names the LQR,
    not a single-layer controller. The HSMC's panels keep their surfaces and parts."""
    from hsmc_mj import palette
    from hsmc_mj.analysis.figures import run_figure

    setup, resolved = prepare(SCENARIOS / "realism/lqr_small.yaml", ["timing.duration=0.2"])
    rec = make_recorder(setup, resolved, tmp_path, ("mcap",))
    run_setup(setup, resolved)
    r = load(rec.paths[0])
    assert r.meta["layer_names"] == ["V"] and not np.isfinite(r.parts).any()
    axes = _axes_by_label(run_figure(r))
    assert "layer surfaces" not in axes and "sliding surface" not in axes
    value = axes[palette.LYAPUNOV["quantity"]]
    assert value.get_ylabel().split("\n")[1] == f"[{palette.LYAPUNOV['unit']}]"
    (line,) = _curves(value)
    assert line.get_label() == palette.LYAPUNOV["label"]
    np.testing.assert_array_equal(line.get_ydata(), r.layers[:, 0])
    assert [ln.get_label() for ln in _curves(axes["force"])] == ["u"]
    (empty,) = _texts(axes["subsystem surfaces"])
    assert "lqr" in empty and "single-layer" not in empty


def test_plot_of_the_single_layer_smc_names_its_one_surface(paper_recordings):
    """The single-layer SMC's S_s is its sliding surface (in rates); its parts are drawn; the
    empty subsystem panel names it."""
    from hsmc_mj.analysis.figures import run_figure

    rec = load(paper_recordings["fig6_single_layer"][0])
    axes = _axes_by_label(run_figure(rec))
    assert axes["sliding surface"].get_ylabel().split("\n")[1] == "[rad/s, m/s]"
    assert [ln.get_label() for ln in _curves(axes["force"])][:3] == [f"u_{p}" for p in rec.meta["part_names"]]
    (empty,) = _texts(axes["subsystem surfaces"])
    assert "single_layer" in empty


def test_fig4s_zoom_panel_labels_its_own_time_axis(tmp_path, monkeypatch):
    """The lower, zoomed panel of Fig. 4 read 't [s] (first 0.5 s below)' on itself: its x label
    says what it shows, the first 0.5 s."""
    import hsmc_mj.analysis.figures as figures
    from conftest import recorded_paper_run

    rec = load(recorded_paper_run(tmp_path / "rec", 0.1, ENV)["rrd"])
    fig = _drawn(monkeypatch, figures.fig4, rec, tmp_path / "f4.png")
    assert [a.get_xlabel() for a in fig.axes] == ["", "t [s] (first 0.5 s)"]
    assert fig.axes[1].get_xlim() == (0, 0.5)
