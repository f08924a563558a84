"""Claims over seeds (``expect.over``): each check judged as a rate with its Wilson interval,
through the real CLI; the per-seed results are real runs (rerun one seed alone: the same)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.stats import binomtest

from hsmc_mj.analysis.claims import derived_seeds
from hsmc_mj.studies.summary import wilson_interval

from conftest import SCENARIOS


def _scenario(tmp_path, body: str, name: str = "claim") -> str:
    path = tmp_path / f"{name}.yaml"
    path.write_text(f"extends: {SCENARIOS / 'paper_fig3.yaml'}\nname: {name}\ntiming: {{duration: 3}}\n" + body)
    return path


def test_derived_seeds_follow_the_scenarios_seed_alone():
    a = derived_seeds(0, 20)
    assert len(set(a)) == 20 and a == derived_seeds(0, 20)
    assert derived_seeds(0, 5) == a[:5]  # more seeds extend the list, never reshuffle it
    assert not set(derived_seeds(1, 20)) & set(a)
    assert all(0 <= s < 2**32 for s in a)


@pytest.mark.parametrize("k,n", [(0, 20), (7, 20), (19, 20), (20, 20), (1, 3), (37, 40)])
def test_the_interval_is_scipys_wilson_interval(k, n):
    ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    np.testing.assert_allclose(wilson_interval(k, n), (ci.low, ci.high), atol=1e-12)


def test_a_rate_claim_passes_or_fails_by_its_share_of_seeds(tmp_path, cli):
    """A threshold between the seeds' values of settle_time.x1 (3 s runs) makes a check hold on
    some seeds only: its rate is what the per-seed runs say, and the claim is judged on it."""
    # x1 settles within 3 s in its 0.02 rad band on every seed; its settling times vary
    probe2 = _scenario(tmp_path, "expect:\n  over: {seeds: 12}\n  settle_time.x1: {lt: 100}\n", "probe2")
    out2 = tmp_path / "probe2.json"
    assert cli("check", probe2, "--json", out2).returncode == 0
    times = [r["checks"][1]["actual"] for r in json.loads(out2.read_text())["scenarios"][0]["runs"]]
    assert [r["seed"] for r in json.loads(out2.read_text())["scenarios"][0]["runs"]] == derived_seeds(0, 12)
    assert len(set(times)) > 3, "the seeds must give different settling times"
    threshold = float(np.median(times))
    holds = sum(t < threshold for t in times)
    assert 0 < holds < 12

    for need, code in ((holds / 12, 0), (holds / 12 + 0.01, 1)):
        path = _scenario(tmp_path, f"expect:\n  over: {{seeds: 12}}\n  settle_time.x1: {{lt: {threshold}, rate: {{ge: {need}}}}}\n",
                         f"rate_{code}")
        js = tmp_path / f"rate_{code}.json"
        proc = cli("check", path, "--json", js)
        assert proc.returncode == code, proc.stdout + proc.stderr
        rec = json.loads(js.read_text())["scenarios"][0]
        check = next(c for c in rec["checks"] if c["key"] == "settle_time.x1")
        assert check["holds_on"] == holds and check["seeds"] == 12
        np.testing.assert_allclose(check["ci95"], wilson_interval(holds, 12))
        assert f"{holds}/12" in proc.stdout and "Wilson" in proc.stdout
        failing = {r["seed"] for r in rec["runs"] if not r["checks"][1]["passed"]}
        assert set(check["failing_seeds"]) == failing and len(failing) == 12 - holds

    # one failing seed rerun alone, as a user would: the same value, the same verdict
    seed = sorted(failing)[0]
    alone = tmp_path / "alone.json"
    cli("run", path, "--set", f"seed={seed}", "--record", "none", "--json", alone)
    one = json.loads(alone.read_text())
    expected = next(r for r in rec["runs"] if r["seed"] == seed)["checks"][1]["actual"]
    assert one["metrics"]["settle_time.x1"] == expected


def test_without_a_rate_a_check_must_hold_on_every_seed_and_a_set_rate_relaxes_it(tmp_path, cli):
    every = _scenario(tmp_path, "expect:\n  over: {seeds: 6}\n  final_abs.x5: {lt: 0.0}\n", "every")
    proc = cli("check", every)
    assert proc.returncode == 1 and "0/6" in proc.stdout and "every seed" in proc.stdout
    relaxed = _scenario(tmp_path, "expect:\n  over: {seeds: 6, rate: {ge: 0.0}}\n  final_abs.x5: {lt: 0.0}\n", "relaxed")
    proc = cli("check", relaxed)
    assert proc.returncode == 0, proc.stdout
    assert "every check without its own rate" in proc.stdout


def test_one_run_of_a_rate_claim_is_a_sample_not_a_verdict(tmp_path, cli):
    """`run` runs one seed: a check that must hold on every seed decides it; a rate does not."""
    path = _scenario(tmp_path, "expect:\n  over: {seeds: 4}\n  final_abs.x5: {lt: 0.0, rate: {ge: 0.5}}\n")
    proc = cli("run", path, "--record", "none")
    assert proc.returncode == 0, proc.stdout
    assert "misses" in proc.stdout and "claims over 4 seeds" in proc.stdout
    strict = _scenario(tmp_path, "expect:\n  over: {seeds: 4}\n  final_abs.x5: {lt: 0.0}\n", "strict")
    assert cli("run", strict, "--record", "none").returncode == 1


@pytest.mark.parametrize("body,key", [
    ("over: {seeds: 0}", "expect.over.seeds"),
    ("over: {seeds: 2.5}", "expect.over.seeds"),
    ("over: {seeds: 100000000}", "expect.over.seeds"),
    ("over: {samples: 3}", "expect.over"),
    ("over: {seeds: 3, rate: {ge: 1.5}}", "expect.over.rate"),
    ("over: {seeds: 3}\n  max_abs_u: {gt: 1, rate: {at_least: 0.5}}", "expect.max_abs_u.rate"),
    ("max_abs_u: {gt: 1, rate: {ge: 0.5}}", "expect.max_abs_u.rate"),
    ("max_abs_u: {gt: 1, source: 3}", "expect.max_abs_u.source"),
    ("max_abs_u: {gt: 1, source: ''}", "expect.max_abs_u.source"),
    ("max_abs_u: {gt: 1, source: \"two\\nlines\"}", "expect.max_abs_u.source"),
])
def test_a_bad_claim_is_a_clear_error(tmp_path, cli, body, key):
    path = _scenario(tmp_path, "expect:\n  " + body + "\n")
    proc = cli("check", path)
    assert proc.returncode == 2
    assert key in proc.stdout and "claim.yaml" in proc.stdout and "Traceback" not in proc.stdout + proc.stderr


def test_a_studys_success_is_per_run(tmp_path, cli):
    study = tmp_path / "s.yaml"
    study.write_text(f"name: s\nbase: {SCENARIOS / 'paper_fig3.yaml'}\nsuccess: {{over: {{seeds: 3}}, status: completed}}\n"
                     "axes:\n  - {key: seed, values: [1, 2]}\n")
    proc = cli("sweep", study, "--out", tmp_path / "out")
    assert proc.returncode == 2 and "success.over" in proc.stderr + proc.stdout


def test_a_check_says_where_its_threshold_comes_from(tmp_path, cli):
    """``source:`` on a check: in run's table, check's tables and every JSON record of it."""
    paper, measured = "paper, Fig. 4: exceeds 200 N", "measured: seeds 0-39 settle at 1.80-2.49 s"
    claim = _scenario(tmp_path, f"expect:\n  over: {{seeds: 2}}\n  max_abs_u: {{gt: 200, source: '{paper}'}}\n"
                      f"  settle_time.x1: {{lt: 0.5, source: '{measured}'}}\n")
    single = _scenario(tmp_path, f"expect:\n  settle_time.x1: {{lt: 0.5, source: '{measured}'}}\n", "single")
    js = tmp_path / "c.json"
    proc = cli("check", claim, single, "--json", js)
    assert proc.returncode == 1, proc.stdout + proc.stderr  # x1 does not settle within 0.5 s
    over, one = json.loads(js.read_text())["scenarios"]
    sources = {c["key"]: c["source"] for c in over["checks"]}
    assert sources == {"status": None, "max_abs_u": paper, "settle_time.x1": measured}
    assert [c["passed"] for c in over["checks"]] == [True, True, False]
    assert {e["key"]: e["source"] for e in one["expectations"]} == {"status": None, "settle_time.x1": measured}
    said = " ".join(proc.stdout.split())
    assert paper in said and f"settle_time.x1 < 0.5 (source: {measured})" in said
    run = cli("run", claim, "--record", "none", "--json", tmp_path / "r.json")
    assert paper in " ".join(run.stdout.split()) and measured in " ".join(run.stdout.split())
    report = json.loads((tmp_path / "r.json").read_text())
    assert {e["key"]: e["source"] for e in report["expectations"]}["max_abs_u"] == paper


def test_every_threshold_of_the_shipped_scenarios_says_where_it_comes_from():
    """The paper states no settling time or band: each threshold of every shipped scenario
    (scenarios/**/*.yaml, its own checks or those it inherits) says whether it is the paper's,
    a measured separator, or a limit the scenario or its model sets (an actuator's range,
    which the applied u must respect)."""
    from hsmc_mj.scenario.runner import prepare

    paths = sorted(p for p in SCENARIOS.rglob("*.yaml") if not p.name.startswith("_"))
    claimed = {path: [c for c in prepare(path)[0].checks if not c.implicit] for path in paths}
    claimed = {path: checks for path, checks in claimed.items() if checks}
    assert len(claimed) >= 40, sorted(p.name for p in claimed)  # the glob found the scenarios
    assert {p.parent.name for p in claimed} >= {"scenarios", "class", "realism"}
    assert all(p.name in {q.name for q in claimed} for p in SCENARIOS.glob("paper_*.yaml"))
    # the examples' claims too (a plug-in's, measured like the shipped scenarios')
    examples = [p for p in (SCENARIOS.parent / "examples").rglob("*.yaml") if "expect:" in p.read_text()]
    assert examples
    claimed.update({path: [c for c in prepare(path)[0].checks if not c.implicit] for path in examples})
    for path, checks in claimed.items():
        for c in checks:
            assert c.source and c.source.startswith(("paper", "measured:", "limit:")), (
                str(path.relative_to(SCENARIOS.parent)), c.key, c.source)


def test_check_json_has_the_documented_layout(tmp_path, cli):
    """`check --json` of a claim over seeds, a one-run scenario and an invalid file: each entry
    has exactly the keys docs/scenarios.md lists for its shape (an audit found them undocumented
    and the one line about them wrong), and a claim's rate is its count over the seeds."""
    claim = _scenario(tmp_path, "expect: {over: {seeds: 3}, settle_time.x1: {lt: 4}}\n")
    one = _scenario(tmp_path, "expect: {settle_time.x1: {lt: 4}}\n", name="one")
    bad = tmp_path / "bad.yaml"
    bad.write_text("controller: {kk: 1}\n")
    out = tmp_path / "deeper" / "c.json"  # its missing folder is made, as documented
    done = cli("check", claim, one, bad, "--json", out, "--set", "timing.duration=0.3")
    assert done.returncode == 2, done.stderr
    doc = json.loads(out.read_text())
    assert set(doc) == {"passed", "failed", "invalid", "scenarios"} and doc["invalid"] == 1
    by = {s["source"]: s for s in doc["scenarios"]}
    assert set(by[str(bad)]) == {"source", "invalid"}
    single = by[str(one)]
    assert set(single) == {"scenario", "source", "seed", "status", "reason", "traceback", "end_time", "passed", "expectations",
                           "input", "actuator_range"}
    assert {k for e in single["expectations"] for k in e} == {"key", "check", "expected", "actual", "passed", "implicit",
                                                              "decides", "source", "past_the_end"}
    over = by[str(claim)]
    assert set(over) == {"scenario", "source", "base_seed", "over", "passed", "checks", "joint", "runs",
                         "input", "actuator_range"}
    # the paper's cart: u is the force [N] on the cart, without a limit (a scenario's saturation is its own stage)
    for entry in (single, over):
        assert entry["input"] == {"quantity": "force", "unit": "N", "gear": 1.0, "target": "joint"}
        assert entry["actuator_range"] is None
    assert set(over["over"]) == {"seeds", "rate"} and isinstance(over["over"]["rate"], str)
    for c in over["checks"]:
        assert set(c) == {"key", "check", "claim", "holds_on", "seeds", "rate", "ci95", "failing_seeds", "passed",
                          "implicit", "source", "actual"}
        assert c["rate"] == c["holds_on"] / c["seeds"] and tuple(c["ci95"]) == wilson_interval(c["holds_on"], c["seeds"])
    for r in over["runs"]:
        assert set(r) == {"seed", "status", "end_time", "reason", "traceback", "checks"}
        assert all(set(k) == {"key", "actual", "passed"} for k in r["checks"])
