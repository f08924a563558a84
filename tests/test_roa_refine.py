"""Refined ROA maps (roa.refine): the map equals brute force start for start, simulating fewer.

The method is checked against known regions (a disk, a region with a hole, a band: the truth
is the shape's own formula) and on a reduced copy of the shipped ROA study against its brute
force, cell for cell."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
import yaml

from conftest import ROOT
from hsmc_mj.studies.engine import run_study
from hsmc_mj.studies.executors import ProcessExecutor, SerialExecutor
from hsmc_mj.studies.refine import RefinedMap, lattice
from hsmc_mj.studies.schema import load_study


def refine_shape(truth: np.ndarray, spacing: int) -> tuple[np.ndarray, int]:
    """The refined map of a known region, and how many starts it evaluated."""
    m = RefinedMap(*truth.shape, spacing)
    evaluated = 0
    while wanted := m.wanted():
        evaluated += len(wanted)
        m.learn({p: bool(truth[p]) for p in wanted})
    return m.outcomes(), evaluated


def grid(n: int):
    return np.meshgrid(np.linspace(-1, 1, n), np.linspace(-1, 1, n), indexing="ij")


SHAPES = {
    "disk": lambda x, y: x**2 + y**2 < 0.5,
    "off-centre ellipse": lambda x, y: ((x - 0.3) / 0.6) ** 2 + ((y + 0.2) / 0.35) ** 2 < 1,
    "ring (a hole wider than the spacing)": lambda x, y: (0.15 < x**2 + y**2) & (x**2 + y**2 < 0.7),
    "diagonal band": lambda x, y: np.abs(x - 0.8 * y) < 0.25,
    "empty": lambda x, y: x > 5,
    "everything": lambda x, y: x < 5,
}


@pytest.mark.parametrize("shape", SHAPES)
@pytest.mark.parametrize("n, spacing", [(41, 4), (41, 8), (30, 4), (9, 2)])
def test_refined_map_of_a_known_region_equals_the_region(shape, n, spacing):
    x, y = grid(n)
    truth = SHAPES[shape](x, y)
    found, evaluated = refine_shape(truth, spacing)
    assert np.array_equal(found, truth)
    if shape in ("disk", "empty", "everything") and n >= 30:
        assert evaluated < 0.6 * n * n  # the interior is not evaluated


def test_a_hole_narrower_than_the_spacing_that_every_simulated_start_misses_is_not_seen():
    # the documented assumption: one start inside a uniform cell, away from its corners
    truth = np.ones((17, 17), dtype=bool)
    truth[2, 2] = False
    found, _ = refine_shape(truth, 8)
    assert found.all()
    found, _ = refine_shape(truth, 2)  # a spacing finer than the hole's distance to a corner sees it
    assert np.array_equal(found, truth)


def test_the_coarse_lattice_ends_at_the_last_start():
    assert lattice(41, 8) == [0, 8, 16, 24, 32, 40]
    assert lattice(30, 8) == [0, 8, 16, 24, 29]
    assert lattice(1, 4) == [0]


def reduced_roa(tmp_path: Path, refine: int | None, num: int = 15, duration: float = 2) -> Path:
    """The shipped ROA study on a num x num grid with two of its panels and a shorter horizon."""
    study = yaml.safe_load((ROOT / "studies" / "roa_paper.yaml").read_text())
    study["base"] = str(ROOT / "scenarios" / "paper_fig3.yaml")
    study["set"]["timing.duration"] = duration
    variants = study["axes"][0]["variants"]
    study["axes"][0]["variants"] = {k: variants[k] for k in ("hsmc_compensator", "single_layer")}
    for axis in study["axes"][1:]:
        axis["grid"]["num"] = num
    study["roa"].pop("refine", None)
    if refine is not None:
        study["roa"]["refine"] = refine
    path = tmp_path / f"roa_{refine}.yaml"
    path.write_text(yaml.safe_dump(study, sort_keys=False))
    return path


def run(path: Path, out: Path, executor, **kw):
    study, p = load_study(path)
    with executor:
        return run_study(study, str(p), out, executor, progress=False, **kw)


def test_refined_roa_study_equals_brute_force_cell_for_cell(tmp_path):
    brute = run(reduced_roa(tmp_path, None), tmp_path / "brute", ProcessExecutor(2))
    refined = run(reduced_roa(tmp_path, 4), tmp_path / "refined", ProcessExecutor(2))
    assert [r["index"] for r in refined.rows] == [r["index"] for r in brute.rows]  # every start has a row
    simulated = [r for r in refined.rows if r["status"] != "inferred"]
    inferred = [r for r in refined.rows if r["status"] == "inferred"]
    assert inferred and len(simulated) < len(brute.rows)
    assert {r["success"] for r in brute.rows} == {True, False}  # the map has a boundary to find
    for a, b in zip(brute.rows, refined.rows):
        assert a["success"] == b["success"], f"start {a['index']} ({a['controller']}, {a['initial_state.0']:.3f}, {a['initial_state.2']:.3f})"
    by_index = {r["index"]: r for r in brute.rows}
    for r in simulated:  # a simulated start's row is brute force's own (its seed is its index's)
        assert {k: v for k, v in r.items() if k != "wall_s"} == {k: v for k, v in by_index[r["index"]].items() if k != "wall_s"}
    groups = refined.summary["groups"]
    assert {g: s["success"]["count"] for g, s in groups.items()} == {g: s["success"]["count"] for g, s in brute.summary["groups"].items()}
    assert sum(s["status"]["inferred"] for s in groups.values()) == len(inferred)
    # the pages count runs as runs: the starts taken from their cells apart (it said "450 of 450 runs")
    n = len(brute.rows)
    title = re.search(r"<title>(.*?)</title>", (tmp_path / "refined" / "study.html").read_text()).group(1)
    assert title.endswith(f": {len(simulated)} runs and {len(inferred)} starts inferred from their cells, {n} of {n} starts"), title
    assert re.search(r"<title>(.*?)</title>", (tmp_path / "brute" / "study.html").read_text()).group(1).endswith(f": {n} of {n} runs")
    assert "<p>Units: s (settle_time.x1, settle_time.x3, settle_time.x5); N (max_abs_u); rad² s (ise.angles); m² s (ise.cart)." in (tmp_path / "brute" / "study.html").read_text()
    # resumed, it has nothing left to run and the same rows
    again = run(reduced_roa(tmp_path, 4), tmp_path / "refined", SerialExecutor(), resume=True)
    assert again.ran == 0 and again.rows == refined.rows


def test_refine_refuses_an_axis_that_is_not_on_the_map(tmp_path):
    path = reduced_roa(tmp_path, 4)
    study = yaml.safe_load(path.read_text())
    study["axes"].append({"key": "seed", "range": {"stop": 2}})
    path.write_text(yaml.safe_dump(study, sort_keys=False))
    with pytest.raises(Exception, match="roa.refine"):
        load_study(path)


def test_a_refined_study_announces_starts_not_runs(tmp_path):
    """It said "338 runs on 2 worker(s)" and simulated 145 (found by an audit)."""
    from conftest import run_cli

    done = run_cli("sweep", reduced_roa(tmp_path, 2, num=5, duration=0.3), "--out", tmp_path / "out", "--jobs", "1",
                   "--no-progress")
    assert done.returncode == 0, done.stderr
    first = done.stdout.splitlines()[0]
    assert first.startswith("roa_paper: 50 starts, simulated where roa.refine needs them, on 1 worker(s)"), first
    ran = int(re.search(r"^ran (\d+) runs", done.stdout, re.M).group(1))
    assert ran < 50


def test_a_refined_maps_summary_md_and_plugin_cost_count_simulated_runs(tmp_path):
    """Found by an audit: a refined map's summary.md was headed "(8405 runs; ...)" for 1804
    runs, and a plug-in panel's cost line said "median wall time of 1681 runs" for the 418 it
    simulated: both counted the starts taken from their cells (no run, no wall time)."""
    import pyarrow.parquet as pq

    from conftest import run_cli

    path = reduced_roa(tmp_path, 2, num=5, duration=0.3)
    study = yaml.safe_load(path.read_text())
    shipped = yaml.safe_load((ROOT / "studies" / "roa_paper.yaml").read_text())["axes"][0]["variants"]["super_twisting"]
    shipped["controller"]["target"] = str(ROOT / "examples" / "super_twisting" / "super_twisting.py:SuperTwistingHSMC")
    study["axes"][0]["variants"] = {"hsmc_compensator": {}, "super_twisting": shipped}
    path.write_text(yaml.safe_dump(study, sort_keys=False))
    done = run_cli("sweep", path, "--out", tmp_path / "out", "--jobs", "1", "--no-progress")
    assert done.returncode == 0, done.stderr
    rows = pq.read_table(tmp_path / "out" / "runs").to_pylist()
    simulated = [r for r in rows if r["status"] != "inferred"]
    assert len(simulated) < len(rows) == 50
    head = (tmp_path / "out" / "summary.md").read_text().splitlines()[0]
    assert head == (f"**roa_paper** ({len(simulated)} runs and {len(rows) - len(simulated)} starts inferred from their "
                    "cells, 50 of 50 starts; success with a 95% Wilson interval)"), head
    plugin_runs = sum(r["controller"] == "super_twisting" for r in simulated)
    assert f"(median wall time of {plugin_runs} runs)" in done.stdout, done.stdout
