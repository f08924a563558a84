"""A worker that builds a study variant once and sets each run's initial state and seed gives
the rows a fresh build of every run gives, column for column (hsmc_mj.studies.reuse)."""

from __future__ import annotations

import math

import pytest

from conftest import ROOT
from hsmc_mj.studies import reuse
from hsmc_mj.studies.plan import Plan
from hsmc_mj.studies.schema import load_study
from hsmc_mj.studies.worker import Task, execute


def same(a, b) -> bool:
    """Equal values, NaN equal to NaN (a run's undefined metric)."""
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return type(a) is type(b) and a == b


def spread(plan: Plan, per_variant: int) -> list[int]:
    """Runs of every block of the study's outermost axis (a controller each, say): its first
    ones and, alternating with them, the ones from its middle (an ROA map's centre, where runs
    settle, after its corner, where they diverge)."""
    block = len(plan) // plan.sizes[0]
    middle = block // 2
    picks = [j for i in range(per_variant) for j in (i, middle + i)]
    return [b * block + j for b in range(plan.sizes[0]) for j in dict.fromkeys(min(p, block - 1) for p in picks)]


@pytest.mark.parametrize("name, per_variant", [("roa_paper", 4), ("compensator_paper", 3), ("paper_section4", 3),
                                               ("monte_carlo_paper", 2)])
def test_rows_of_reused_variants_equal_fresh_builds(name, per_variant):
    study, path = load_study(ROOT / "studies" / f"{name}.yaml")
    plan = Plan(study, str(path))
    plan.validate()
    # short runs: the comparison is of the mechanism, and the ROA's starts still reach both
    # outcomes (a diverged run and one that settles); the same set for both paths
    specs = [plan.spec(i) for i in spread(plan, per_variant)]
    specs = [type(s)(s.index, s.seed, s.values, s.overrides + ["timing.duration=1.5"]) for s in specs]
    fresh = [execute(Task(study.base, study.success, reuse=False), s) for s in specs]
    reuse.clear()
    reused = [execute(Task(study.base, study.success, identity=name), s) for s in specs]
    # (a Monte Carlo's plants too: the masses are copied into the variant's model)
    assert reuse.stats["reused"] >= len(specs) // 2
    for a, b in zip(fresh, reused):
        diff = {k: (a[k], b[k]) for k in a if k != "wall_s" and not same(a[k], b[k])}
        assert not diff, f"run {a['index']} of {name}: {diff}"
    statuses = {r["status"] for r in fresh}
    assert not statuses & {"invalid", "error"}
    if name == "roa_paper":  # reuse after a run that blew up, and after one that settled
        assert {"diverged", "completed"} <= statuses and any(r["success"] for r in fresh)


def test_rows_of_a_gain_sweep_with_reused_variants_equal_fresh_builds(tmp_path):
    """Gains of built-in controllers (a field, an entry of one) change per run: the controller
    alone is built again; an LQR's weights too (on the variant's linearization)."""
    import yaml

    study = {"name": "gains", "base": str(ROOT / "scenarios" / "paper_fig3.yaml"), "seed": 3,
             "set": {"timing.duration": 1.0, "expect": {}}, "success": {"status": "completed"},
             "axes": [{"name": "controller", "variants": {"hsmc": {}, "lqr": {"controller": {"type": "lqr", "Q": [10, 1, 10, 1, 1, 1], "R": 0.1}}}},
                      {"key": "controller.k", "values": [1.0, 1.5, 3.0]},
                      {"key": "initial_state.0", "values": [0.3, 1.2]}]}
    path = tmp_path / "gains.yaml"
    path.write_text(yaml.safe_dump(study, sort_keys=False))
    loaded, p = load_study(path)
    plan = Plan(loaded, str(p))
    plan.validate()
    specs = [plan.spec(i) for i in range(len(plan))]
    lqr = {"key": "controller.R", "values": [0.1, 0.5]}  # and one the LQR has
    fresh = [execute(Task(loaded.base, loaded.success, reuse=False), s) for s in specs]
    reuse.clear()
    reused = [execute(Task(loaded.base, loaded.success, identity="gains"), s) for s in specs]
    for a, b in zip(fresh, reused):
        diff = {k: (a[k], b[k]) for k in a if k != "wall_s" and not same(a[k], b[k])}
        assert not diff, f"run {a['index']}: {diff}"
    hsmc = [r for r in fresh if r["controller"] == "hsmc"]
    assert len({(r["max_abs_u"], r["status"]) for r in hsmc}) > 3  # the gains changed the runs
    assert {r["status"] for r in fresh if r["controller"] == "lqr"} == {"invalid"}  # an LQR has no k
    assert reuse.stats["reused"] >= 5
    study["axes"][0]["variants"] = {"lqr": study["axes"][0]["variants"]["lqr"]}
    study["axes"][1] = lqr
    path.write_text(yaml.safe_dump(study, sort_keys=False))
    loaded, p = load_study(path)
    plan = Plan(loaded, str(p))
    plan.validate()
    specs = [plan.spec(i) for i in range(len(plan))]
    fresh = [execute(Task(loaded.base, loaded.success, reuse=False), s) for s in specs]
    reuse.clear()
    reused = [execute(Task(loaded.base, loaded.success, identity="lqr"), s) for s in specs]
    assert reuse.stats["reused"] == len(specs) - 1
    for a, b in zip(fresh, reused):
        assert not {k for k in a if k != "wall_s" and not same(a[k], b[k])}, a["index"]
    assert len({r["max_abs_u"] for r in fresh}) == len(fresh)


@pytest.mark.parametrize("text", ["0.95", "-1.25", "10.0", "0.9534765432109876", "00.5", "1.5e-3", "0", "17",
                                  "1_000.5", ".5", "1.", "yes", "0x1f"])
def test_a_runs_value_is_what_yaml_reads(text):
    """A run's values (a sampled mass factor, a seed) read without YAML where they are plain
    numbers, with YAML otherwise: either way the value ``--set`` would give."""
    from hsmc_mj.base.safe_input import load_yaml

    got, want = reuse._value(text), load_yaml(text)
    assert type(got) is type(want) and got == want
