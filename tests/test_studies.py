"""Studies: identical results on every executor and in any order, resume, failing runs,
validation before anything runs (through the real CLI), ROA figure panels, summaries, tune."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from conftest import ROOT, SCENARIOS, run_cli
from hsmc_mj.errors import ScenarioError
from hsmc_mj.studies.engine import run_study
from hsmc_mj.studies.executors import Executor, ProcessExecutor, SerialExecutor
from hsmc_mj.studies.plan import Plan, run_seed
from hsmc_mj.studies.schema import load_study
from hsmc_mj.studies.summary import cvar, wilson_interval
from hsmc_mj.studies.worker import Task

BASE = str(ROOT / "scenarios" / "paper_fig3.yaml")
SINGLE_LAYER = {"type": "single_layer", "surface": [-2.2296, -0.0121, 3.1639, 0.1982, 0.2026, 0.2813], "compensator": "none"}


def write_study(tmp_path: Path, name: str = "small", **fields) -> Path:
    study = {"name": name, "base": BASE, "seed": 7, "set": {"timing.duration": 0.5, "expect": {}}}
    study.update(fields)
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(study, sort_keys=False))
    return path


SMALL_AXES = [
    {"key": "initial_state.0", "grid": {"start": 0.1, "stop": 0.4, "num": 3}},
    {"key": "controller.compensator", "values": ["robust", "none"]},
]


def comparable(rows: list[dict]) -> list[dict]:
    """Rows without the wall-clock time, the one column that is not reproducible."""
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]


def run(path: Path, out: Path, executor: Executor, **kw):
    study, p = load_study(path)
    with executor:
        return run_study(study, str(p), out, executor, progress=False, **kw)


# ---------------------------------------------------------------------------------------------
# determinism across executors and order


def test_small_grid_identical_with_1_job_2_jobs_and_ray(tmp_path):
    path = write_study(tmp_path, axes=SMALL_AXES)
    serial = run(path, tmp_path / "serial", SerialExecutor())
    assert len(serial.rows) == 6 and [r["index"] for r in serial.rows] == list(range(6))
    assert len({r["seed"] for r in serial.rows}) == 6  # every run its own derived seed
    assert all(r["status"] == "completed" for r in serial.rows)
    two = run(path, tmp_path / "two", ProcessExecutor(2))
    assert comparable(two.rows) == comparable(serial.rows)
    ray = pytest.importorskip("ray", reason="ray is not installed (pip install 'hsmc-mj[ray]')")
    from hsmc_mj.studies.executors import RayExecutor

    assert not ray.is_initialized()
    on_ray = run(path, tmp_path / "ray", RayExecutor(None, jobs=2))  # starts (and stops) a local instance
    assert not ray.is_initialized()
    assert on_ray.executor == "ray"
    assert comparable(on_ray.rows) == comparable(serial.rows)


def test_order_does_not_matter(tmp_path):
    study, p = load_study(write_study(tmp_path, axes=SMALL_AXES))
    plan = Plan(study, str(p))
    plan.validate()
    task = Task(study.base, study.success)
    specs = [plan.spec(i) for i in range(len(plan))]
    forward = list(SerialExecutor().imap(task, specs))
    backward = sorted(SerialExecutor().imap(task, specs[::-1]), key=lambda r: r["index"])
    assert comparable(backward) == comparable(forward)


def test_seeds_derive_from_study_seed_and_index(tmp_path):
    study, _ = load_study(write_study(tmp_path, axes=SMALL_AXES))
    plan = Plan(study)
    seeds = [plan.spec(i).seed for i in range(len(plan))]
    assert seeds == [run_seed(7, i) for i in range(6)]
    assert plan.spec(4).overrides[0] == f"seed={seeds[4]}"
    other, _ = load_study(write_study(tmp_path, name="other", seed=8, axes=SMALL_AXES))
    assert [Plan(other).spec(i).seed for i in range(6)] != seeds
    # an axis on `seed` (disturbance seeds of a Monte Carlo study) wins over the derived one
    seeded, _ = load_study(write_study(tmp_path, name="seeded", axes=[{"key": "seed", "range": {"stop": 3}}]))
    plan = Plan(seeded)
    assert [plan.spec(i).seed for i in range(3)] == [0, 1, 2]
    assert plan.spec(2).overrides[-1] == "seed=2"


def test_sampled_axes_are_reproducible_and_in_bounds(tmp_path):
    axes = [{"key": "controller.k", "sobol": {"low": 1.0, "high": 2.0}},
            {"key": "controller.eta", "random": {"low": 0.0, "high": 0.1}},
            {"key": "controller.compensator", "values": ["robust", "none"]}]
    study, _ = load_study(write_study(tmp_path, axes=axes, samples=8))
    a, b = Plan(study), Plan(study)
    assert len(a) == 16
    ks = [a.spec(i).values["controller.k"] for i in range(16)]
    assert ks == [b.spec(i).values["controller.k"] for i in range(16)]
    assert all(1.0 <= k < 2.0 for k in ks) and len(set(ks)) == 8  # 8 draws, each for both values
    assert a.spec(0).values["controller.compensator"] == "robust" and a.spec(15).values["controller.compensator"] == "none"


def test_relative_axis_scales_the_base_value(tmp_path):
    study, p = load_study(write_study(tmp_path, axes=[{"key": "controller.k", "values": [0.9, 1.1], "relative": True}]))
    plan = Plan(study, str(p))
    plan.validate()
    assert plan.spec(1).overrides[-1] == f"controller.k={json.dumps(1.1 * 1.5)}"


# ---------------------------------------------------------------------------------------------
# interruption and resume


class StopAfter(Executor):
    """Serial, but Ctrl-C arrives after ``n`` rows (what the CLI sees on SIGINT)."""

    def __init__(self, n: int):
        self.n = n

    def imap(self, task, specs):
        for k, row in enumerate(SerialExecutor().imap(task, specs)):
            if k == self.n:
                raise KeyboardInterrupt
            yield row


def test_resumed_study_equals_uninterrupted(tmp_path):
    path = write_study(tmp_path, axes=SMALL_AXES)
    whole = run(path, tmp_path / "whole", SerialExecutor())
    stopped = run(path, tmp_path / "parts", StopAfter(2))
    assert stopped.interrupted and [r["index"] for r in stopped.rows] == [0, 1]  # finished runs kept
    with pytest.raises(ScenarioError, match="--resume"):  # never silently mixed with a new start
        run(path, tmp_path / "parts", SerialExecutor())
    resumed = run(path, tmp_path / "parts", ProcessExecutor(2), resume=True)
    assert resumed.ran == 4 and not resumed.interrupted
    assert comparable(resumed.rows) == comparable(whole.rows)
    assert resumed.summary == whole.summary
    # another study cannot resume these results
    changed = write_study(tmp_path, axes=SMALL_AXES, seed=99)
    with pytest.raises(ScenarioError, match="another study"):
        run(changed, tmp_path / "parts", SerialExecutor(), resume=True)


def test_csv_results_read_back_like_parquet(tmp_path):
    path = write_study(tmp_path, axes=SMALL_AXES[:1])
    pq = run(path, tmp_path / "pq", SerialExecutor(), fmt="parquet")
    csv = run(path, tmp_path / "csv", SerialExecutor(), fmt="csv")
    assert list((tmp_path / "csv" / "runs").glob("part-*.csv"))
    assert comparable(csv.rows) == comparable(pq.rows)


# ---------------------------------------------------------------------------------------------
# failing runs


def test_failing_runs_are_recorded_and_do_not_stop_the_study(tmp_path):
    axes = [{"key": "initial_state.0", "values": [0.2, 1.5]},  # 1.5 rad: the pendulum falls
            {"key": "timing.duration", "values": [0.5, -1]}]  # -1: an invalid override
    out = run(write_study(tmp_path, axes=axes), tmp_path / "out", ProcessExecutor(2))
    by = {(r["initial_state.0"], r["timing.duration"]): r for r in out.rows}
    assert len(out.rows) == 4
    ok, fell = by[(0.2, 0.5)], by[(1.5, 0.5)]
    assert ok["status"] == "completed" and ok["success"]
    assert fell["status"] == "diverged" and fell["diverged"] and not fell["success"]
    assert fell["end_time"] < 0.5 and "exceeds the limit" in fell["error"]
    for x in (0.2, 1.5):
        bad = by[(x, -1.0)]
        assert bad["status"] == "invalid" and not bad["success"]
        assert "timing.duration" in bad["error"] and bad["max_abs_u"] is None
    # grouped by the two values axes: one group per start and duration, each its one run's status
    groups = out.summary["groups"]
    assert out.summary["group_by"] == ["initial_state.0", "timing.duration"]
    assert set(groups) == {f"{x} / {d}" for x, d in by}
    for (x, d), r in by.items():
        assert groups[f"{x} / {d}"]["status"][r["status"]] == 1 and groups[f"{x} / {d}"]["runs"] == 1


def test_a_sweep_without_variants_is_summarized_by_the_alternatives_it_compares(tmp_path):
    """The docs' example (docs/studies.md: a compensator setting times a gain, four
    controllers) has no variants axis: its summary has a group per controller, not one group
    "all" pooling them. A grid, a range of seeds and sampled axes are conditions each
    controller is pooled over; an ROA map's x and y too."""
    from hsmc_mj.studies.summary import group_axes, grouping_line, pooled_axes, summarize

    axes = [{"key": "controller.compensator", "values": ["robust", "none"]},
            {"key": "controller.k", "values": [1.5, 3.0]},
            {"key": "initial_state.0", "grid": {"start": 0.1, "stop": 0.2, "num": 2}},
            {"key": "plant.perturb.mass.cart", "random": {"low": 0.9, "high": 1.1}},
            {"key": "seed", "values": [1, 2]}]
    study, _ = load_study(write_study(tmp_path, axes=axes, samples=2))
    assert group_axes(study) == ["controller.compensator", "controller.k"]
    # and the summary says what each group pooled (an audit: a group mixed two gains, unsaid)
    assert pooled_axes(study) == ["initial_state.0", "plant.perturb.mass.cart", "seed"]
    said = grouping_line({"group_by": group_axes(study), "pooled_over": pooled_axes(study)})
    assert said == "groups: controller.compensator, controller.k; each pooled over: initial_state.0, plant.perturb.mass.cart, seed"
    rows = [{"controller.compensator": c, "controller.k": k, "status": "completed", "success": True}
            for c in ("robust", "none") for k in (1.5, 3.0) for _ in range(3)]
    summary = summarize(rows, group_axes(study), [])
    assert len(summary["groups"]) == 4 and all(g["runs"] == 3 for g in summary["groups"].values())
    roa = {"x": "initial_state.0", "y": "initial_state.2"}
    xy = [{"key": "initial_state.0", "values": [0.0, 0.1]}, {"key": "initial_state.2", "values": [0.0, 0.1]}]
    roa_study, _ = load_study(write_study(tmp_path, name="roa", type="roa", roa=roa,
                                          axes=[{"name": "controller", "variants": {"a": {}, "b": {}}}, *xy]))
    assert group_axes(roa_study) == ["controller"]
    mc, _ = load_study(write_study(tmp_path, name="mc", axes=axes[3:4], samples=4))
    assert group_axes(mc) == []


# ---------------------------------------------------------------------------------------------
# validation before anything runs, through the real CLI


@pytest.mark.parametrize("axis, named", [
    ({"key": "plant.mass", "values": [1.0, 1.1]}, "plant.mass"),
    ({"key": "controller.gains.0", "values": [1.0]}, "controller.gains.0"),
    ({"name": "ctrl", "variants": {"ok": {}, "typo": {"controller.kk": 2}}}, "controller.kk"),
    ({"key": "initial_state.9", "values": [0.1]}, "initial_state"),
])
def test_an_axis_naming_a_missing_key_is_exit_2_before_anything_runs(tmp_path, axis, named):
    path = write_study(tmp_path, axes=[axis])
    out = tmp_path / "out"
    proc = run_cli("sweep", path, "--out", out, "--jobs", "1")
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert named in proc.stderr and "Traceback" not in proc.stderr
    assert not out.exists()  # nothing ran, nothing was written


def test_a_misspelt_gain_names_its_axis_and_the_keys_of_this_studys_controller(tmp_path):
    """An unknown key under controller. listed the keys of all five controller kinds and named
    'axes'; it names axes.N.key (or the variant's entry) and the keys of the study's kinds."""
    proc = run_cli("sweep", write_study(tmp_path, axes=[{"key": "controller.kk", "values": [1.0]}]), "--jobs", "1")
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    err = " ".join(proc.stderr.split())
    assert "axes.0.key: the scenario has no key 'controller.kk'" in err, err
    assert "allowed keys for type 'hsmc': type, ordering, c, lambdas" in err, err
    assert "surface" not in err and "Q, R" not in err, err  # single_layer's and lqr's keys
    variants = {"hsmc": {}, "single_layer": {"controller": SINGLE_LAYER}}
    study, p = load_study(write_study(tmp_path, name="two", axes=[
        {"name": "ctrl", "variants": variants}, {"key": "controller.etaa", "values": [0.1]}]))
    with pytest.raises(ScenarioError) as info:
        Plan(study, str(p)).validate()
    assert info.value.key == "axes.1.key" and "for type 'hsmc': type, ordering" in info.value.detail
    assert "for type 'single_layer': type, surface" in info.value.detail and "Q, R" not in info.value.detail
    variants["single_layer"] = {"controller.kk": 2}
    study, p = load_study(write_study(tmp_path, name="three", axes=[{"name": "ctrl", "variants": variants}]))
    with pytest.raises(ScenarioError) as info:
        Plan(study, str(p)).validate()
    assert info.value.key == "axes.0.variants.single_layer.controller.kk"
    from hsmc_mj.studies.tune import TunePlan

    tune = {"parameters": {"controller.kk": [0.5, 3.0]}, "optimizer": {"maxiter": 1, "popsize": 1}}
    study, p = load_study(write_study(tmp_path, name="tune_typo", type="tune", tune=tune))
    with pytest.raises(ScenarioError) as info:
        TunePlan(study, str(p)).validate()
    assert info.value.key == "tune.parameters.controller.kk" and "for type 'hsmc': type, ordering" in info.value.detail


def test_an_unknown_study_key_is_exit_2(tmp_path):
    proc = run_cli("sweep", write_study(tmp_path, axes=SMALL_AXES, sampels=3), "--jobs", "1")
    assert proc.returncode == 2 and "sampels" in proc.stderr and "Traceback" not in proc.stderr


# ---------------------------------------------------------------------------------------------
# region of attraction


def test_roa_figure_has_one_panel_per_controller(tmp_path):
    from PIL import Image

    from hsmc_mj.studies.roa import draw_roa, roa_grids

    panels = {"hsmc_robust": {}, "hsmc_none": {"controller.compensator": "none"}, "single_layer": {"controller": SINGLE_LAYER}}
    path = write_study(
        tmp_path, name="roa_small", type="roa",
        success={"settle_time.x1": {"ge": 0}, "settle_time.x3": {"ge": 0}},
        set={"timing.duration": 0.5, "expect": {}, "metrics.tolerance": {"angle": 0.5, "rate": 100}},
        axes=[{"name": "controller", "variants": panels},
              {"key": "initial_state.0", "grid": {"start": -0.2, "stop": 0.2, "num": 3}},
              {"key": "initial_state.2", "grid": {"start": -1.2, "stop": 0.2, "num": 2}}],
    )
    out = tmp_path / "out"
    figure = tmp_path / "docs" / "roa_small.png"
    proc = run_cli("sweep", path, "--out", out, "--jobs", "2", "--figure", figure)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert f"page: {out / 'study.html'} (a browser opens it: summary, success rule, map, files)" in proc.stdout
    png = Image.open(figure)
    assert json.loads(png.text["Panels"]) == list(panels)  # written from the figure's own axes
    assert png.size[0] > 2.5 * png.size[1]  # three panels side by side
    # the same grids drawn again: count the heat-map axes matplotlib holds
    import pyarrow.parquet as pq

    rows = pq.read_table(out / "runs").to_pylist()
    assert len(rows) == 18
    grids = roa_grids(rows, "initial_state.0", "initial_state.2", [-0.2, 0.0, 0.2], [-1.2, 0.2], "controller",
                      ["settle_time.x1", "settle_time.x3"])
    fig = draw_roa(grids, "initial_state.0", "initial_state.2", [-0.2, 0.0, 0.2], [-1.2, 0.2], "t")
    assert len([ax for ax in fig.axes if ax.images]) == 3
    # each panel shows its own runs: successes where the rows say so
    for name, g in grids.items():
        expected = sum(r["success"] for r in rows if r["controller"] == name)
        assert np.nansum(g["success"]) == expected
    assert any(r["success"] for r in rows) and not all(r["success"] for r in rows)
    # the map in Rerun: one success and one settle-time tensor per panel, laid out like the rows
    from rerun.chunk import RrdReader

    tensors = {}
    for chunk in RrdReader(out / "roa.rrd").stream().to_chunks():
        rb = chunk.to_record_batch()
        if "Tensor:data" in rb.schema.names:
            (t,) = rb.column("Tensor:data").to_pylist()[0]
            tensors[chunk.entity_path] = np.array(t["buffer"], dtype=float).reshape(t["shape"])
    assert sorted(tensors) == sorted(f"/roa/{p}/{q}" for p in panels for q in ("success", "settle_time"))
    for name in panels:
        success = tensors[f"/roa/{name}/success"]
        assert success.shape == (2, 3)
        for r in rows:
            if r["controller"] == name:
                i, j = [-1.2, 0.2].index(r["initial_state.2"]), [-0.2, 0.0, 0.2].index(r["initial_state.0"])
                assert success[i, j] == float(r["success"])


# ---------------------------------------------------------------------------------------------
# summaries


def test_wilson_interval_and_cvar():
    low, high = wilson_interval(5, 10)
    assert low == pytest.approx(0.2366, abs=1e-4) and high == pytest.approx(0.7634, abs=1e-4)
    low, high = wilson_interval(0, 20)
    assert low == 0.0 and high == pytest.approx(0.1611, abs=1e-4)
    assert wilson_interval(20, 20)[1] == 1.0 and wilson_interval(0, 0) == (0.0, 1.0)
    values = np.arange(1, 21, dtype=float)  # worst 10% of 20 values: 19 and 20
    assert cvar(values) == 19.5
    assert cvar(np.array([3.0, 1.0, 2.0])) == 3.0  # at least one value


# ---------------------------------------------------------------------------------------------
# gain search


def test_tune_runs_a_tiny_search_through_the_cli(tmp_path):
    path = write_study(
        tmp_path, name="tune_small", type="tune",
        tune={"parameters": {"controller.k": [0.5, 3.0], "controller.eta": [0.0, 0.2]},
              "cost": {"terms": {"ise.angles": 1.0, "max_abs_u": 1e-3}, "force_bound": 1000},
              "optimizer": {"method": "differential_evolution", "maxiter": 1, "popsize": 2}},
    )
    out = tmp_path / "out"
    proc = run_cli("tune", path, "--out", out, "--jobs", "2")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    result = json.loads((out / "tune.json").read_text())
    assert 0.5 <= result["best"]["controller.k"] <= 3.0 and 0.0 <= result["best"]["controller.eta"] <= 0.2
    assert result["feasible"] and math.isfinite(result["cost"])
    # what it minimized, on screen and in tune.json (it printed only "best cost ...")
    assert result["cost_terms"] == {"ise.angles": 1.0, "max_abs_u": 1e-3} and result["force_bound"] == 1000
    assert "minimized: 1 ise.angles + 0.001 max_abs_u, averaged over the cases; max |u| at most 1000" in proc.stdout
    import pyarrow.parquet as pq

    rows = pq.read_table(out / "evaluations").to_pylist()
    assert len(rows) == result["candidates"] >= 8  # initial population of 4, one generation of 4
    assert result["cost"] == pytest.approx(min(r["cost"] for r in rows))
    best = min(rows, key=lambda r: r["cost"])
    assert best["controller.k"] == pytest.approx(result["best"]["controller.k"])
    assert len({r["seed"] for r in rows}) == 1  # one case: one seed for every candidate


def test_tune_calls_its_best_feasible_only_if_every_cases_run_is(tmp_path):
    """Three cases, a force bound only the paper's start exceeds (its peak |u| is ~293 N at any
    eta, the smaller starts' far less): the best candidate's mean cost is below the penalty but
    it is not feasible. It was called feasible, judged by the mean alone. The reference is the
    evaluations file itself: the constraints checked run by run."""
    import pyarrow.parquet as pq

    bound = 290.0
    path = write_study(tmp_path, name="tune_cases", type="tune", set={"timing.duration": 1, "expect": {}},
                       tune={"parameters": {"controller.eta": [0.0, 0.5]},
                             "cases": {"paper_start": {}, "small_a": {"initial_state": ["pi/18", 0, "pi/36", 0, 0, 0]},
                                       "small_b": {"initial_state": ["pi/36", 0, "pi/36", 0, 0, 0]}},
                             "cost": {"terms": {"ise.angles": 1.0, "ise.cart": 1.0, "max_abs_u": 1e-3}, "force_bound": bound},
                             "optimizer": {"method": "differential_evolution", "maxiter": 1, "popsize": 3}})
    out = tmp_path / "out"
    proc = run_cli("tune", path, "--out", out, "--jobs", "2")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    result = json.loads((out / "tune.json").read_text())
    rows = pq.read_table(out / "evaluations").to_pylist()
    best = min(rows, key=lambda r: r["cost"])["candidate"]
    runs = [r for r in rows if r["candidate"] == best]
    met = [r["status"] == "completed" and r["max_abs_u"] <= bound for r in runs]
    assert len(runs) == 3 and sum(met) == 2, runs  # the case this test is about
    assert result["cost"] < 1e3  # the penalty: the mean alone would say feasible
    assert result["feasible"] is False and "INFEASIBLE" in proc.stderr + proc.stdout


def test_tune_cost_penalizes_divergence_and_force():
    from hsmc_mj.studies.tune import row_cost

    terms = {"ise.angles": 1.0}
    good = {"status": "completed", "ise.angles": 0.2, "max_abs_u": 100.0, "end_time": 1.0}
    assert row_cost(good, terms, 500, 1e3, 1.0) == pytest.approx(0.2)
    early = row_cost({**good, "status": "diverged", "end_time": 0.2}, terms, 500, 1e3, 1.0)
    late = row_cost({**good, "status": "diverged", "end_time": 0.9}, terms, 500, 1e3, 1.0)
    assert early > late > 1e3  # infeasible, and a candidate that fails later ranks better
    assert row_cost({**good, "max_abs_u": 600.0}, terms, 500, 1e3, 1.0) > 1e3


def test_ctrl_c_through_the_cli_keeps_finished_runs_and_resume_completes(tmp_path):
    import os
    import signal
    import subprocess

    from conftest import hsmc_mj_command, wait_until

    # 10 s runs: a worker reuses each variant's build, and 40 runs of 2 s could all end before the
    # stop (40 of 6 s ended ~1 s after the first, quiet, once the compiled runs stepped untimed)
    path = write_study(tmp_path, set={"timing.duration": 10, "expect": {}},
                       axes=[{"key": "initial_state.0", "grid": {"start": 0.0, "stop": 0.3, "num": 20}},
                             {"key": "controller.compensator", "values": ["robust", "none"]}])
    out = tmp_path / "out"
    env = dict(os.environ, COLUMNS="200", NO_COLOR="1")
    log = tmp_path / "sweep.err"
    with log.open("w") as err:
        proc = subprocess.Popen([*hsmc_mj_command(), "sweep", str(path), "--out", str(out), "--jobs", "2"],
                                cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=err, text=True)
    # a first run has finished (the progress line a log gets), most have not: stop it there
    wait_until(lambda: "runs done" in log.read_text(), "the first finished run", proc=proc)
    proc.send_signal(signal.SIGINT)
    stdout, _ = proc.communicate(timeout=120)
    stderr = log.read_text()
    assert proc.returncode == 130, stdout + stderr
    assert "interrupted" in stderr and "Traceback" not in stderr
    import pyarrow.parquet as pq

    kept = pq.read_table(out / "runs").to_pylist()
    assert 0 < len(kept) < 40 and len({r["index"] for r in kept}) == len(kept)
    resumed = run_cli("sweep", path, "--out", out, "--jobs", "2", "--resume")
    assert resumed.returncode == 0, resumed.stdout + resumed.stderr
    # a grid study's page has no map, and the line naming it does not promise one
    assert f"page: {out / 'study.html'} (a browser opens it: summary, success rule, files)" in resumed.stdout
    rows = pq.read_table(out / "runs").to_pylist()
    assert sorted(r["index"] for r in rows) == list(range(40))
    kept_by_index = {r["index"]: r for r in comparable(kept)}
    assert all(kept_by_index[r["index"]] == r for r in comparable(rows) if r["index"] in kept_by_index)
    again = run_cli("sweep", path, "--out", out, "--jobs", "2", "--resume")  # every run on disk: none runs
    assert again.returncode == 0 and "ran 0 runs in" in again.stdout, again.stdout + again.stderr
    assert "nan" not in again.stdout  # no pace of no runs (it said 'nan ms per run per worker')


def test_an_unreachable_ray_address_is_a_prompt_usage_error(tmp_path):
    """Ray would retry for minutes; the sweep says in one paragraph that nothing listens there."""
    import socket
    import time

    pytest.importorskip("ray", reason="ray is not installed (pip install 'hsmc-mj[ray]')")
    with socket.socket() as s:  # a port that was free a moment ago: nothing listens on it
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    path = write_study(tmp_path, axes=SMALL_AXES)
    start = time.monotonic()
    proc = run_cli("sweep", path, "--out", tmp_path / "out", "--executor", "ray", "--address", f"127.0.0.1:{port}")
    assert proc.returncode == 2, proc.stderr
    assert "--address" in proc.stderr and f"127.0.0.1:{port}" in proc.stderr and "Traceback" not in proc.stderr
    assert time.monotonic() - start < 60
    assert not (tmp_path / "out").exists()


def test_tune_resume_repeats_the_search_without_rerunning_it(tmp_path):
    """A search stopped part way and resumed ends where the uninterrupted search ends, taking
    the runs on disk instead of running them again; a changed search is refused."""
    import pyarrow.parquet as pq

    fields = dict(name="tune_small", type="tune",
                  tune={"parameters": {"controller.k": [0.5, 3.0], "controller.eta": [0.0, 0.2]},
                        "cost": {"terms": {"ise.angles": 1.0, "max_abs_u": 1e-3}, "force_bound": 1000},
                        "optimizer": {"method": "differential_evolution", "maxiter": 2, "popsize": 2}})
    path = write_study(tmp_path, **fields)
    whole = tmp_path / "whole"
    assert run_cli("tune", path, "--out", whole, "--jobs", "1").returncode == 0
    part = tmp_path / "part"
    assert run_cli("tune", path, "--out", part, "--jobs", "1", "--maxiter", "1").returncode == 0
    first = pq.read_table(part / "evaluations").to_pylist()
    refused = run_cli("tune", path, "--out", part, "--jobs", "1")
    assert refused.returncode == 2 and "--resume" in refused.stderr
    resumed = run_cli("tune", path, "--out", part, "--jobs", "1", "--resume")
    assert resumed.returncode == 0, resumed.stdout + resumed.stderr
    assert f"{len(first)} runs taken from the evaluations" in resumed.stdout
    a, b = (json.loads((p / "tune.json").read_text()) for p in (whole, part))
    assert (a["best"], a["cost"], a["candidates"]) == (b["best"], b["cost"], b["candidates"])
    rows = pq.read_table(part / "evaluations").to_pylist()
    assert len(rows) == b["candidates"] and len({r["candidate"] for r in rows}) == len(rows)  # no run twice
    changed = write_study(tmp_path, **{**fields, "set": {"timing.duration": 5}})
    other = run_cli("tune", changed, "--out", part, "--jobs", "1", "--resume")
    assert other.returncode == 2 and "another search" in other.stderr


@pytest.mark.parametrize("width", [80, 100, 200])
def test_the_summary_tables_show_every_name_and_number_whole(width):
    """In a terminal of 80 or 100 columns every group, metric, header and number is whole on
    one line: cut, the rows of settle_time.x1, .x3 and .x5 all read 'settle_time.…' (found by
    an audit); folded, they read 'settle_time.x' over '1', a CI '[27.8%' over ',' over
    '32.2%]', a header 'succes' over 's'. Where the tables are too wide, each group is stacked."""
    from rich.console import Console

    from hsmc_mj.studies.summary import metric_rows, success_rows, summarize, summary_table

    rows = [{"index": i, "status": "completed" if i < 3 else "diverged", "success": i < 3, "controller": name,
             "settle_time.x1": 1.5 + i, "settle_time.x3": 2.25, "settle_time.x5": 3.125, "max_abs_u": 2263.7 * (i + 1),
             "ise.angles": 0.000124 * (i + 1), "ise.cart": 0.0118}
            for name in ("hsmc_compensator", "hsmc_no_compensator") for i in range(4)]
    metrics = ["settle_time.x1", "settle_time.x3", "settle_time.x5", "max_abs_u", "ise.angles", "ise.cart"]
    summary = summarize(rows, ["controller"], metrics)
    console = Console(width=width, record=True, color_system=None)
    for table in summary_table(summary, "study", width):
        console.print(table)
    text = console.export_text()
    lines = text.splitlines()
    assert "…" not in text and max(map(len, lines)) <= width
    (success_header, successes), (metric_header, metric_cells) = success_rows(summary), metric_rows(summary)
    words = set(success_header + metric_header) - {"95% CI", "group", "success", "runs"}
    words |= {cell for r in successes + metric_cells for cell in r if cell}
    assert {"[30.1%, 95.4%]", "hsmc_no_compensator", "settle_time.x5", "2.26e+03", "0.000124"} <= words
    missing = sorted(w for w in words if not any(w in line for line in lines))
    assert not missing, f"split over lines or absent at {width} columns: {missing}"
    # the second group's metrics follow its name; the diverged runs' (max_abs_u 9.05e+03) are not summarized
    start = max(i for i, line in enumerate(lines) if "hsmc_no_compensator" in line)
    assert any("6.79e+03" in line for line in lines[start:]) and "9.05e+03" not in text


def test_the_roa_maps_legend_covers_no_cell():
    """The legend sits below the panels: inside the last one it hid settled starts (found by
    an audit on a 13 x 13 map)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from hsmc_mj.studies.roa import draw_roa

    n = 13
    success = np.ones((n, n))
    grids = {name: {"success": success, "settle": np.full((n, n), 2.0), "inferred": np.zeros((n, n), bool)}
             for name in ("hsmc", "lqr")}
    xs = ys = list(np.linspace(-0.7, 0.7, n))
    fig = draw_roa(grids, "initial_state.0", "initial_state.2", xs, ys, "map", mark=[0.52, 0.17])
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    [legend] = fig.legends
    box = legend.get_window_extent(renderer)
    panels = [ax for ax in fig.axes if ax.images]
    assert len(panels) == 2 and not any(box.overlaps(ax.get_window_extent(renderer)) for ax in panels)


def test_the_roa_map_tells_a_divergence_from_a_start_that_did_not_settle():
    """Each start that does not settle is drawn in its outcome's colour, and the legend lists
    only the outcomes on the map (before: one grey for diverged, unsettled and failed alike)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.colors import to_rgb

    from hsmc_mj.palette import ROA_OUTCOMES
    from hsmc_mj.studies.roa import OUTCOMES, draw_roa, outcome, roa_grids

    xs, ys = [0.0, 1.0, 2.0], [0.0, 1.0]
    cells = {(0, 0): ("completed", True), (1, 0): ("diverged", False), (2, 0): ("completed", False),
             (0, 1): ("failed", False), (1, 1): ("inferred", True), (2, 1): ("completed", True)}
    rows = [{"x": xs[j], "y": ys[i], "status": s, "success": ok, "settle": 1.5 if s == "completed" and ok else None}
            for (j, i), (s, ok) in cells.items()]
    assert [outcome(r) for r in rows] == [None, "diverged", "unsettled", "failed", "inferred_settles", None]
    assert outcome({"status": "inferred", "success": False}) == "inferred_unsettled"
    grids = roa_grids(rows, "x", "y", xs, ys, None, ["settle"])
    code = {name: k for k, name in enumerate(OUTCOMES)}
    expected = np.array([[np.nan, code["diverged"], code["unsettled"]],
                         [code["failed"], code["inferred_settles"], np.nan]])
    np.testing.assert_array_equal(grids["all"]["outcome"], expected)
    fig = draw_roa(grids, "x", "y", xs, ys, "map")
    [legend] = fig.legends
    assert [t.get_text() for t in legend.get_texts()] == [OUTCOMES[k] for k in
                                                          ("inferred_settles", "diverged", "unsettled", "failed")]
    # what a person sees: each cell's centre pixel in its outcome's colour
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    image = np.asarray(canvas.buffer_rgba())[..., :3] / 255.0
    [ax] = [a for a in fig.axes if a.images]
    height = image.shape[0]
    for (j, i), (s, ok) in cells.items():
        name = outcome({"status": s, "success": ok})
        if name is None:
            continue
        px, py = ax.transData.transform((xs[j], ys[i]))
        pixel = image[int(round(height - py)), int(round(px))]
        np.testing.assert_allclose(pixel, to_rgb(ROA_OUTCOMES[name]), atol=2 / 255)


def test_a_study_of_another_plant_is_summarized_and_mapped_in_its_own_terms(tmp_path):
    """Found by an audit of studies on the class members: the default summary_metrics, the
    paper's keys, refused every plant of two coordinates ('settle_time.x5' is not a metric); the
    units line was generic for a study of one plant; the ROA map drew a ball's position in
    degrees, called the mark the paper's start and the colour the slowest angle; a success
    whose settle metrics were not reached was white, the colour of a start not run."""
    from hsmc_mj.studies.roa import OUTCOMES, draw_roa, outcome

    tora = tmp_path / "tora.yaml"
    tora.write_text(f"name: tora\nbase: {SCENARIOS / 'class' / 'tora_hsmc.yaml'}\nset: {{timing.duration: 0.5}}\n"
                    "axes:\n  - {key: controller.k, values: [1.0, 1.5]}\n")
    done = run_cli("sweep", tora, "--out", tmp_path / "tora", "--jobs", "1", "--no-progress")
    assert done.returncode == 0, done.stderr
    summary = json.loads((tmp_path / "tora" / "summary.json").read_text())
    metrics = set(next(iter(summary["groups"].values()))["metrics"])
    assert metrics == {"settle_time.x1", "max_abs_u", "ise.rotors", "ise.cart"}  # no free rotor's settling
    assert "units: s (settle_time.x1); N m (max_abs_u); rad² s (ise.rotors); m² s (ise.cart)" in done.stdout
    coords = [("beam", "angle"), ("ball", "position")]
    grids = {"all": {"success": np.ones((2, 2)), "settle": np.array([[1.0, np.nan], [1.0, 1.0]]),
                     "outcome": np.array([[np.nan, float(list(OUTCOMES).index("success_unsettled"))], [np.nan, np.nan]])}}
    fig = draw_roa(grids, "initial_state.0", "initial_state.2", [-0.1, 0.1], [-0.2, 0.2], "map", [0.0, 0.1], coords=coords,
                   mark_label="marked start", settle=["settle_time.x1", "settle_time.x3"], verb="succeed")
    [ax] = [a for a in fig.axes if a.images]
    assert ax.get_xlabel() == "x1(0): beam [deg]" and ax.get_ylabel() == "x3(0): ball [m]"
    lo, hi = ax.get_ylim()
    assert (lo, hi) == pytest.approx((-0.4, 0.4))  # metres, not 180/pi times them
    assert ax.get_title().endswith("100% of 4 starts succeed")
    [legend] = fig.legends
    assert [t.get_text() for t in legend.get_texts()] == [OUTCOMES["success_unsettled"], "marked start"]
    [bar] = [a for a in fig.axes if a is not ax]
    assert bar.get_ylabel() == "settling time [s] (slowest of x1, x3)"
    assert outcome({"status": "completed", "success": True, "settle_time.x3": None}, ["settle_time.x3"]) == "success_unsettled"


def test_preparing_a_study_leaves_it_as_loaded_and_resolves_its_default_summary_metrics(tmp_path):
    """Found by a review: ``prepare`` wrote the plant's default summary_metrics into the Study
    it was given. Now the Study stays as loaded; the prepared study, study.json and the
    summary hold the plant's defaults, and the identity is that of a study naming them (so a
    study started before the change still resumes)."""
    from hsmc_mj.studies.engine import default_summary_metrics, prepare

    def study(extra: str = ""):
        path = tmp_path / f"s{len(extra)}.yaml"
        path.write_text(f"name: s\nbase: {SCENARIOS / 'class' / 'tora_hsmc.yaml'}\nset: {{timing.duration: 0.2}}\n"
                        f"axes:\n  - {{key: controller.k, values: [1.0]}}\n{extra}")
        return load_study(path)[0], str(path)

    loaded, source = study()
    prepared = prepare(loaded, source)
    assert loaded.summary_metrics is None
    defaults = default_summary_metrics(prepared.plan.validate().nominal_plant)
    assert prepared.summary_metrics == defaults == ["settle_time.x1", "max_abs_u", "ise.rotors", "ise.cart"]
    named, named_source = study("summary_metrics: [" + ", ".join(defaults) + "]\n")
    assert prepare(named, named_source).fingerprint == prepared.fingerprint
    outcome = run_study(loaded, source, tmp_path / "out", SerialExecutor(), progress=False)
    assert loaded.summary_metrics is None
    assert json.loads((tmp_path / "out" / "study.json").read_text())["study"]["summary_metrics"] == defaults
    assert list(next(iter(outcome.summary["groups"].values()))["metrics"]) == defaults


def test_a_stacked_summary_counts_one_run_in_the_singular():
    """The narrow summary of a group of one run said '1.0: 1 runs, success ...' (found running a
    four-value sweep on Ray); a group of two still says '2 runs'."""
    from rich.console import Console

    from hsmc_mj.studies.summary import summarize, summary_table

    rows = [{"index": i, "status": "completed", "success": True, "controller.k": k, "settle_time.x1": 0.2,
             "settle_time.x3": 0.3, "settle_time.x5": 0.4, "max_abs_u": 289.0 + i, "ise.angles": 0.1, "ise.cart": 0.004}
            for i, k in enumerate([1.0, 2.0, 2.0])]
    summary = summarize(rows, ["controller.k"], ["settle_time.x1", "settle_time.x3", "settle_time.x5", "max_abs_u",
                                                  "ise.angles", "ise.cart"])
    console = Console(width=80, record=True, color_system=None)
    for part in summary_table(summary, "study", 80):
        console.print(part)
    text = console.export_text()
    assert "1.0: 1 run, success 100.0%" in text and "2.0: 2 runs, success 100.0%" in text and "1 runs" not in text


def test_a_roa_map_of_a_plant_with_a_rotor_colours_the_starts_that_settle(tmp_path):
    """Found by an audit: roa.settle's default, settle_time.x1 and .x3, took a free rotor's
    settling time (TORA's x3), which a rotor not held at 0 almost never has, so every start of a
    TORA map was drawn 'its settle metrics not reached' and none in its settling time. Left out,
    roa.settle leaves a free rotor out, as the summary's default metrics do."""
    from rerun.chunk import RrdReader

    path = tmp_path / "tora_roa.yaml"
    path.write_text(yaml.safe_dump({
        "name": "tora_roa", "type": "roa", "base": str(SCENARIOS / "class" / "tora_hsmc.yaml"), "seed": 5,
        "set": {"timing.duration": 0.5, "expect": {}},
        "axes": [{"key": "initial_state.0", "values": [0.0, 0.05]}, {"key": "initial_state.2", "values": [-0.5, 0.5]}]}))
    done = run_cli("sweep", path, "--out", tmp_path / "out", "--jobs", "1", "--no-progress")
    assert done.returncode == 0, done.stderr
    import pyarrow.parquet as pq

    rows = pq.read_table(tmp_path / "out" / "runs").to_pylist()
    expected = np.full((2, 2), np.nan)  # the rows' own cart settling time where the run succeeded
    for r in rows:
        if r["success"] and r["settle_time.x1"] is not None:
            expected[[-0.5, 0.5].index(r["initial_state.2"]), [0.0, 0.05].index(r["initial_state.0"])] = r["settle_time.x1"]
    assert np.isfinite(expected).any()
    [settle] = [np.array(t["buffer"], dtype=float).reshape(t["shape"])
                for chunk in RrdReader(tmp_path / "out" / "roa.rrd").stream().to_chunks()
                if chunk.entity_path.endswith("/settle_time") and "Tensor:data" in chunk.to_record_batch().schema.names
                for (t,) in [chunk.to_record_batch().column("Tensor:data").to_pylist()[0]]]
    np.testing.assert_array_equal(settle, expected)


def test_the_roa_maps_tick_labels_do_not_run_into_each_other():
    """Found by an audit: a TORA map's cart axis (-0.1 to 0.1 m, two panels) printed
    '-0.100-0.075-0.050-0.025 0.000 ...' run together; each label's box, as the renderer lays
    it out, must be clear of its neighbours'."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from hsmc_mj.studies.roa import draw_roa

    xs, ys = list(np.linspace(-0.1, 0.1, 9)), list(np.linspace(-1.0, 1.0, 9))
    grids = {name: {"success": np.ones((9, 9)), "settle": np.ones((9, 9))} for name in ("hsmc", "lqr")}
    fig = draw_roa(grids, "initial_state.0", "initial_state.2", xs, ys, "map", coords=[("cart", "position"), ("rotor", "rotor")])
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    for ax in (a for a in fig.axes if a.images):
        for axis in (ax.xaxis, ax.yaxis):
            lo, hi = sorted(axis.get_view_interval())
            boxes = [t.get_window_extent(renderer) for loc, t in zip(axis.get_majorticklocs(), axis.get_majorticklabels())
                     if lo <= loc <= hi and t.get_text()]  # the ticks drawn: those within the panel
            if ax is not fig.axes[0] and not boxes:
                continue  # a shared y axis is labelled on the first panel only
            assert len(boxes) >= 3
            for a, b in zip(boxes, boxes[1:]):
                assert not a.overlaps(b), [t.get_text() for t in axis.get_ticklabels()]


def test_a_summary_gives_the_divergence_time_of_the_runs_that_diverged(tmp_path):
    """Found by an audit: studies/paper_section4.yaml summarizes diverged_time, but the summary
    took every metric over the completed runs only, where it is never defined: n = 0 and '—' for
    eq. (40) from pi/6, which diverges on all 20 seeds at 0.252-0.254 s."""
    path = write_study(tmp_path, name="falls", summary_metrics=["diverged_time", "max_abs_u"],
                       axes=[{"name": "controller", "variants": {"hsmc": {}, "single_layer": {"controller": SINGLE_LAYER}}},
                             {"key": "seed", "range": {"start": 0, "stop": 2}}])
    done = run_cli("sweep", path, "--out", tmp_path / "out", "--jobs", "1", "--no-progress")
    assert done.returncode == 0, done.stderr
    import pyarrow.parquet as pq

    rows = pq.read_table(tmp_path / "out" / "runs").to_pylist()
    fell = [r["end_time"] for r in rows if r["controller"] == "single_layer" and r["status"] == "diverged"]
    assert len(fell) == 2 and all(t < 0.5 for t in fell)
    groups = json.loads((tmp_path / "out" / "summary.json").read_text())["groups"]
    said = groups["single_layer"]["metrics"]["diverged_time"]
    assert said["n"] == 2 and said["p50"] == pytest.approx(float(np.median(fell))) and said["max"] == max(fell)
    assert groups["hsmc"]["metrics"]["diverged_time"]["n"] == 0  # every run completed
    assert groups["single_layer"]["metrics"]["max_abs_u"]["n"] == 0  # the others: the completed runs'
    assert "diverged_time: over the runs that ended early" in " ".join(done.stdout.split())


def test_a_roa_maps_colour_bar_names_a_single_settle_metric_as_it_is():
    """Found by an audit: a TORA map (roa.settle: the cart's alone) read 'settling time [s]
    (slowest of x1)': one time is no slowest."""
    from hsmc_mj.studies.roa import draw_roa

    grids = {"all": {"success": np.ones((2, 2)), "settle": np.ones((2, 2))}}
    fig = draw_roa(grids, "initial_state.0", "initial_state.2", [0.0, 0.1], [0.0, 0.1], "map",
                   coords=[("cart", "position"), ("rotor", "rotor")], settle=["settle_time.x1"])
    [bar] = [a for a in fig.axes if not a.images]
    assert bar.get_ylabel() == "settling time [s] (x1)"
