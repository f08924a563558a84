"""Bad study input is a clear exit 2 naming the file and the key, before anything runs (found by
an audit): a search beyond a sweep's cap of runs, an empty ``cases`` or ``members``, a cost term
that is not a number, weights that are not finite, and an axis's values written as ``1e3`` or
``pi/6`` (text to PyYAML), which are read as the numbers they denote.

Through the real CLI, under the memory limit and timeout of tests/test_hostile_input.py (a
search of 1e9 x 1e9 grew to 7.6 GB in 20 s); slow by the fast loop's rule (each starts the CLI).
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import pytest
import yaml

from conftest import ROOT
from test_hostile_input import assert_clear_error, bounded_cli
from hsmc_mj.errors import ScenarioError
from hsmc_mj.studies.plan import MAX_RUNS, Plan
from hsmc_mj.studies.schema import load_study
from hsmc_mj.studies.tune import TunePlan, cost_said

BASE = str(ROOT / "scenarios" / "paper_fig3.yaml")
SHORT = {"timing.duration": 0.05, "expect": {}}


def tune_study(tmp_path: Path, name: str = "bad", **tune) -> Path:
    block = {"parameters": {"controller.k": [0.5, 3.0]}, "optimizer": {"maxiter": 1, "popsize": 1}, **tune}
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump({"type": "tune", "base": BASE, "set": SHORT, "tune": block}, sort_keys=False))
    return path


def refused(proc, path: Path | str | None, *fragments: str) -> str:
    err = assert_clear_error(proc, *fragments)
    if path is not None:
        assert str(Path(path).name) in err, err
    return err


# ---------------------------------------------------------------------------------------------
# 1. the size of a search


@pytest.mark.slow
def test_a_search_of_more_runs_than_a_sweeps_cap_is_exit_2_before_anything_runs(tmp_path):
    path = tune_study(tmp_path, optimizer={"maxiter": 1_000_000_000, "popsize": 1_000_000_000})
    out = tmp_path / "out"
    err = refused(bounded_cli("tune", path, "--out", out, "--jobs", "1", timeout=60), path,
                  "tune.optimizer.popsize", str(MAX_RUNS))
    assert "lower popsize" in err
    assert not out.exists()  # nothing ran, nothing was written


@pytest.mark.parametrize("optimizer, key", [
    ({"popsize": 10_000_000}, "tune.optimizer.popsize"),  # one generation is already too many
    ({"maxiter": 1_000_000_000}, "tune.optimizer.maxiter"),
    ({"method": "nelder_mead", "maxiter": 1_000_000_000}, "tune.optimizer.maxiter"),
    ({"maxiter": MAX_RUNS // 10, "popsize": 5}, "tune.optimizer.maxiter"),  # 2 cases x 5 x (maxiter + 1)
])
def test_the_cap_names_popsize_or_maxiter(tmp_path, optimizer, key):
    path = tune_study(tmp_path, optimizer=optimizer, cases={"a": {}, "b": {"controller.eta": 0.1}})
    study, p = load_study(path)
    with pytest.raises(ScenarioError) as info:
        TunePlan(study, str(p))
    assert info.value.key == key and str(MAX_RUNS) in info.value.detail


@pytest.mark.slow
def test_a_maxiter_option_beyond_the_cap_is_exit_2_before_anything_runs(tmp_path):
    path = tune_study(tmp_path, optimizer={"popsize": 4})
    out = tmp_path / "out"
    refused(bounded_cli("tune", path, "--out", out, "--jobs", "1", "--maxiter", "1000000000", timeout=60), None,
            "--maxiter", str(MAX_RUNS))
    assert not out.exists()


def test_the_shipped_search_and_the_defaults_stay_within_the_cap(tmp_path):
    from hsmc_mj.studies.tune import search_runs

    for path in (ROOT / "studies" / "tune_paper.yaml", tune_study(tmp_path, optimizer={})):
        study, p = load_study(path)
        TunePlan(study, str(p))  # refuses a search beyond the cap
    # scipy's count for the shipped search: 21 generations of 4 x 7 candidates, two cases
    assert search_runs("differential_evolution", 20, 4, 7, 2) == 21 * 28 * 2
    assert search_runs("differential_evolution", 30, 8, 1, 1) <= MAX_RUNS


def test_the_count_bounds_scipys_own_evaluations():
    """The bound is scipy's count: differential evolution's (maxiter + 1) * max(5, popsize * N)
    (polish off) and Nelder-Mead's N + 1 vertices plus at most N + 2 points an iteration."""
    import numpy as np
    from scipy.optimize import differential_evolution, minimize

    from hsmc_mj.studies.tune import search_runs

    calls = []

    def f(x):
        calls.append(1)
        return float(np.sum(np.sin(5 * np.asarray(x)) + np.asarray(x) ** 2))

    for popsize, n in ((1, 2), (3, 2), (2, 3)):
        calls.clear()
        differential_evolution(f, [(-2, 2)] * n, maxiter=4, popsize=popsize, tol=0, polish=False, rng=1)
        assert len(calls) <= search_runs("differential_evolution", 4, popsize, n, 1)
    for n in (1, 3):
        calls.clear()
        minimize(f, np.full(n, 1.5), method="Nelder-Mead", bounds=[(-2, 2)] * n,
                 options={"maxiter": 50, "xatol": 0, "fatol": 0})
        assert len(calls) <= search_runs("nelder_mead", 50, 8, n, 1)


# ---------------------------------------------------------------------------------------------
# 2-4. cases and the cost


@pytest.mark.slow
def test_a_search_with_no_cases_is_exit_2(tmp_path):
    path = tune_study(tmp_path, cases={})
    refused(bounded_cli("tune", path, "--out", tmp_path / "out", "--jobs", "1", timeout=60), path,
            "tune.cases", "at least one")


@pytest.mark.slow
@pytest.mark.parametrize("term", ["status", "diverged"])
def test_a_cost_term_on_a_metric_that_is_not_a_number_is_exit_2(tmp_path, term):
    path = tune_study(tmp_path, cost={"terms": {term: 1.0}})
    err = refused(bounded_cli("tune", path, "--out", tmp_path / "out", "--jobs", "1", timeout=60), path,
                  f"tune.cost.terms.{term}", "not a numeric metric")
    assert "ise.cart" in err  # the terms it can have


@pytest.mark.slow
def test_a_cost_weight_that_is_not_finite_is_exit_2(tmp_path):
    path = tune_study(tmp_path, cost={"terms": {"ise.angles": 1.0, "ise.cart": math.nan}})
    out = tmp_path / "out"
    refused(bounded_cli("tune", path, "--out", out, "--jobs", "1", timeout=60), path,
            "tune.cost.terms.ise.cart", "finite")
    assert not out.exists()


@pytest.mark.parametrize("cost, key", [
    ({"terms": {"ise.cart": math.inf}}, "tune.cost.terms.ise.cart"),
    ({"terms": {"ise.angles": 1.0, "ise.cart": -math.inf}}, "tune.cost.terms.ise.cart"),
    ({"terms": {"ise.cart": -1e308, "ise.angles": -1e308}}, "tune.cost.terms.ise.cart"),  # a sum that overflows
    ({"terms": {"ise.cart": "nan"}}, "tune.cost.terms.ise.cart"),
    ({"penalty": math.inf}, "tune.cost.penalty"),
    ({"penalty": 0}, "tune.cost.penalty"),
    ({"force_bound": math.nan}, "tune.cost.force_bound"),
    ({"force_bound": math.inf}, "tune.cost.force_bound"),
])
def test_cost_weights_penalty_and_bound_are_finite(tmp_path, cost, key):
    with pytest.raises(ScenarioError) as info:
        load_study(tune_study(tmp_path, cost=cost))
    assert info.value.key == key


def test_weights_in_the_projects_number_forms_and_up_to_1e150_are_taken(tmp_path):
    study, _ = load_study(tune_study(tmp_path, cost={"terms": {"ise.cart": "pi/6", "ise.angles": -1e150}, "penalty": 1e150}))
    assert study.tune.cost.terms == {"ise.cart": math.pi / 6, "ise.angles": -1e150}


# ---------------------------------------------------------------------------------------------
# 5. the class table


@pytest.mark.slow
def test_a_class_study_without_members_is_exit_2(tmp_path):
    path = tmp_path / "class_empty.yaml"
    path.write_text("type: class\nmembers: {}\n")
    out = tmp_path / "out"
    err = refused(bounded_cli("sweep", path, "--out", out, "--jobs", "1", timeout=60), path, "members",
                  "at least one member")
    assert "Value error" not in err
    assert not out.exists()


def test_a_class_member_without_controllers_is_exit_2(tmp_path):
    from hsmc_mj.studies.class_benchmark import load_class_study

    path = tmp_path / "class_empty.yaml"
    path.write_text("type: class\nmembers: {acrobot: {}}\n")
    with pytest.raises(ScenarioError) as info:
        load_class_study(path)
    assert info.value.key == "members" and "acrobot: give at least one controller" in info.value.detail


# ---------------------------------------------------------------------------------------------
# 6. a relative axis's values in the project's number forms


def relative_sweep(tmp_path: Path, name: str, values: str) -> tuple:
    path = tmp_path / f"{name}.yaml"  # written by hand: 1e3 and pi/6 unquoted, as a user writes them
    path.write_text(f"name: {name}\nbase: {BASE}\nseed: 3\nset: {{timing.duration: 0.05, expect: {{}}}}\n"
                    f"axes: [{{key: controller.k, values: {values}, relative: true}}]\n")
    out = tmp_path / name
    return path, out, bounded_cli("sweep", path, "--out", out, "--jobs", "1", "--format", "csv", "--no-progress")


def rows_of(out: Path) -> list[dict]:
    rows = []
    for part in sorted((out / "runs").glob("part-*.csv")):
        with part.open(newline="") as fh:
            rows += [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(fh)]
    return rows


@pytest.mark.slow
def test_a_relative_axis_reads_1e3_and_pi_over_6_as_the_numbers_they_denote(tmp_path):
    _, text_out, text = relative_sweep(tmp_path, "text", "[pi/6, 1e3]")
    _, float_out, floats = relative_sweep(tmp_path, "floats", f"[{math.pi / 6!r}, 1000.0]")
    for proc in (text, floats):
        assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
        assert "Traceback" not in proc.stderr and "internal error" not in proc.stderr
    rows = rows_of(text_out)
    assert len(rows) == 2 and rows == rows_of(float_out)
    assert [float(r["controller.k"]) for r in rows] == [math.pi / 6, 1000.0]
    assert all(r["status"] == "completed" for r in rows)


@pytest.mark.slow
def test_a_relative_axis_value_that_is_not_a_number_is_exit_2(tmp_path):
    path, out, proc = relative_sweep(tmp_path, "words", "[0.9, abc]")
    refused(proc, path, "axes.0", "values.1", "'abc'")
    assert not out.exists()


def test_a_values_axis_reads_1e3_and_pi_over_6_as_the_numbers_they_denote(tmp_path):
    """Only a relative axis read them: a plain values axis passed "2e-2" on as text, so its
    results column was text ("2e-2", "0.03"). Words stay words."""
    path = tmp_path / "plain.yaml"  # written by hand: 2e-2 and pi/6 unquoted, as a user writes them
    path.write_text(f"name: plain\nbase: {BASE}\nset: {{timing.duration: 0.05, expect: {{}}}}\naxes:\n"
                    "  - {key: controller.eta, values: [2e-2, 0.03, pi/6]}\n"
                    "  - {key: controller.compensator, values: [robust, none]}\n")
    study, _ = load_study(path)
    assert study.axes[0].values == [0.02, 0.03, math.pi / 6] and study.axes[1].values == ["robust", "none"]
    plan = Plan(study, str(path))
    assert plan.columns() == {"controller.eta": "float", "controller.compensator": "str"}
    assert plan.spec(0).values == {"controller.eta": 0.02, "controller.compensator": "robust"}
    assert "controller.eta=0.02" in plan.spec(0).overrides


@pytest.mark.parametrize("mark", [[1], [0.1, 0.2, 0.3], []])
def test_a_roa_mark_that_is_not_two_numbers_is_exit_2_before_anything_runs(tmp_path, mark):
    """Found by an audit: roa.mark: [1] ran every start, then drawing the map ended it with
    'internal error: IndexError: list index out of range' (exit 3)."""
    path = tmp_path / "mark.yaml"
    path.write_text(yaml.safe_dump({"name": "mark", "type": "roa", "base": BASE, "set": SHORT, "roa": {"mark": mark},
                                    "axes": [{"key": "initial_state.0", "values": [0.0, 0.1]},
                                             {"key": "initial_state.2", "values": [0.0, 0.1]}]}))
    with pytest.raises(ScenarioError) as info:
        load_study(path)
    said = str(info.value)
    assert said.startswith(f"{path}: roa.mark:") and "two numbers" in said and "\n" not in said, said


def test_a_base_that_is_a_folder_names_base(tmp_path):
    """Found by an audit: 'base: scenarios' (a folder) was blamed on the study's set ('set: the
    base scenario with the study's set is invalid: ... is a folder')."""
    path = tmp_path / "folder.yaml"
    path.write_text(yaml.safe_dump({"name": "folder", "base": str(ROOT / "scenarios"),
                                    "axes": [{"key": "controller.k", "values": [1.0]}]}))
    with pytest.raises(ScenarioError) as info:
        load_study(path)
    said = str(info.value)
    assert said.startswith(f"{path}: base:") and "folder" in said and str(ROOT / "scenarios") in said, said


@pytest.mark.parametrize("start, said", [
    ({"controller.eta": 0.5}, "start.controller.eta: not one of the tuned parameters (controller.k)"),
    ({"controller.k": 7}, "start.controller.k: 7 is outside its bounds [0.5, 3]"),
])
def test_a_tune_start_off_its_parameters_is_exit_2(tmp_path, start, said):
    """Found by an audit: a start on a key that is not tuned was ignored without a word (the
    search started from the base's k), and one outside its bounds was clipped to the bound."""
    path = tune_study(tmp_path, start=start, optimizer={"method": "nelder_mead", "maxiter": 1})
    with pytest.raises(ScenarioError) as info:
        load_study(path)
    assert str(info.value).startswith(f"{path}: tune: {said}"), str(info.value)


def test_a_roa_axis_off_the_map_is_exit_2(tmp_path):
    """Found by an audit: a seed axis beside an ROA map's x and y gave each start three runs;
    the map drew the last of them in each cell (its title's share from those) while the
    summary pooled all three. Only a refined map refused it."""
    path = tmp_path / "seeds.yaml"
    path.write_text(yaml.safe_dump({"name": "seeds", "type": "roa", "base": BASE, "set": SHORT,
                                    "axes": [{"key": "initial_state.0", "values": [0.0, 0.3]},
                                             {"key": "initial_state.2", "values": [0.0]},
                                             {"key": "seed", "range": {"start": 0, "stop": 3}}]}))
    with pytest.raises(ScenarioError) as info:
        load_study(path)
    said = str(info.value)
    assert "roa: a map has one run per start and panel; the axis 'seed' is neither roa.x, roa.y nor roa.panels" in said, said
    assert said.startswith(str(path)) and "\n" not in said


# ---------------------------------------------------------------------------------------------
# 7. tune's default cost is the plant's


@pytest.mark.parametrize("base, terms", [
    ("paper_fig3.yaml", {"ise.angles": 1.0, "ise.cart": 1.0, "max_abs_u": 1e-3}),  # as before, in this order
    ("class/acrobot_hsmc.yaml", {"ise.angles": 1.0, "max_abs_u": 1e-3}),
    ("class/ball_beam_hsmc.yaml", {"ise.angles": 1.0, "ise.positions": 1.0, "max_abs_u": 1e-3}),
    ("class/reaction_wheel_hsmc.yaml", {"ise.angles": 1.0, "max_abs_u": 1e-3}),  # a free rotor's left out
])
def test_tunes_default_cost_is_the_ise_of_what_the_plant_holds_at_0(tmp_path, base, terms):
    """The default cost was ise.angles + ise.cart + 0.001 max_abs_u on every plant: on one
    without a cart ise.cart is identically 0. Now it is the plant's (analysis.metrics.ise_keys);
    the paper's plant keeps its cost and its search's identity (a search started before resumes)."""
    path = tune_study(tmp_path)
    path.write_text(path.read_text().replace(BASE, str(ROOT / "scenarios" / base)))
    study, _ = load_study(path)
    plan = TunePlan(study, str(path))
    plan.validate()
    assert cost_said(plan).startswith("minimized: " + " + ".join(f"{w:g} {k}" for k, w in terms.items()) + ",")
    assert list(plan.terms.items()) == list(terms.items()) and study.tune.cost.terms is None
    assert plan.definition()["tune"]["cost"]["terms"] == terms
    named = study.model_copy(deep=True)  # the same study, naming those terms
    named.tune.cost.terms = dict(terms)
    named_plan = TunePlan(named, str(path))
    named_plan.validate()
    assert named_plan.fingerprint == plan.fingerprint



def test_sweep_and_tune_take_set_as_the_studys_own(tmp_path):
    """`sweep --set` and `tune --set` add to the study's set: (every run's scenario), the
    command line's value over the file's; the study's identity includes them, so a --resume
    without the same --set is refused, and one with it has nothing left to run."""
    import pyarrow.parquet as pq

    from conftest import run_cli

    study = tmp_path / "s.yaml"
    study.write_text(yaml.safe_dump({"name": "s", "base": BASE, "seed": 3, "set": {"timing.duration": 2.0, "expect": {}},
                                     "axes": [{"key": "initial_state.0", "values": [0.05, 0.1]}]}, sort_keys=False))
    out = tmp_path / "out"
    done = run_cli("sweep", study, "--out", out, "--jobs", "1", "--no-progress", "--set", "timing.duration=0.1")
    assert done.returncode == 0, done.stdout + done.stderr
    rows = pq.read_table(out / "runs").to_pylist()
    assert len(rows) == 2 and all(r["end_time"] == pytest.approx(0.1) for r in rows), rows  # not the file's 2 s
    again = run_cli("sweep", study, "--out", out, "--jobs", "1", "--no-progress", "--resume")
    assert again.returncode == 2 and "Traceback" not in again.stderr, again.stdout + again.stderr
    same = run_cli("sweep", study, "--out", out, "--jobs", "1", "--no-progress", "--resume", "--set", "timing.duration=0.1")
    assert same.returncode == 0 and "ran 0 runs" in same.stdout, same.stdout + same.stderr
    bad = run_cli("sweep", study, "--out", tmp_path / "bad", "--set", "timing.duration")
    assert bad.returncode == 2 and "--set timing.duration: expected key.path=value" in " ".join(bad.stderr.split()), bad.stderr
    tune = tune_study(tmp_path, name="t", parameters={"controller.k": [0.5, 3.0]},
                      optimizer={"method": "differential_evolution", "maxiter": 1, "popsize": 2})
    tuned = run_cli("tune", tune, "--out", tmp_path / "tuned", "--jobs", "1", "--set", "timing.duration=0.03")
    assert tuned.returncode == 0, tuned.stdout + tuned.stderr
    evaluations = pq.read_table(tmp_path / "tuned" / "evaluations").to_pylist()
    assert evaluations and all(r["end_time"] == pytest.approx(0.03) for r in evaluations), evaluations
