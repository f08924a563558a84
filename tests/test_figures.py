"""Figures are drawn headless from recordings: `hsmc-mj plot` and the paper's Figs 3-6."""

from __future__ import annotations

import os
import subprocess

import matplotlib.image as mpimg
import numpy as np
import pytest

from conftest import SCENARIOS, hsmc_mj_command
from hsmc_mj.figures import PAPER_SCENARIOS, paper_figures
from hsmc_mj.readback import load
from hsmc_mj.recorders import make_recorder
from hsmc_mj.runner import prepare, run_setup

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


def test_figures_show_the_recorded_data(paper_recordings, tmp_path, monkeypatch):
    """The figure's lines are the recording's arrays (drawn from the file, not recomputed)."""
    from matplotlib.figure import Figure

    import hsmc_mj.figures as figures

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
