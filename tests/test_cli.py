"""The command line as users and CI call it: run, check, linearize, validate."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from hsmc_mj.scenario.runner import run_file

from conftest import DATA, SCENARIOS


def test_check_runs_the_papers_claims(cli, tmp_path, compiled_engine):
    """The paper's section 4, encoded in the scenarios' expect: blocks, through the real CLI
    (two scenarios at a time, as a user's CI on two cores would). On the compiled engine: its
    140 runs cost a third of the Python engine's, and the engines' trajectories are the same
    bit for bit (tests/test_engine_parity.py)."""
    out = tmp_path / "check.json"
    proc = cli("check", "scenarios", "--jobs", "2", "--json", out)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    # each paper scenario is a claim over 20 seeds derived from its own: every check, every seed
    claims = {r["scenario"]: r for r in json.loads(out.read_text())["scenarios"] if "over" in r}
    for name in ("paper_fig3", "paper_fig3_no_compensator", "as_printed_compensator", "paper_fig6_hsmc",
                 "paper_fig6_single_layer", "paper_single_layer_large", "single_layer_from_poles"):
        assert len(claims[name]["runs"]) == 20 and claims[name]["passed"], name
        assert all(c["holds_on"] == 20 for c in claims[name]["checks"]), name
    for name in (
        "paper_fig3", "paper_fig3_no_compensator", "paper_fig6_hsmc", "paper_fig6_single_layer",
        "paper_single_layer_large", "as_printed_compensator",
    ):
        assert name in proc.stdout
    assert "0 failed, 0 invalid" in proc.stdout


def test_the_realism_claims_hold_on_a_seed_nobody_tuned_them_on(cli, compiled_engine):
    """The realism scenarios' expectations for another base seed a user might give (the paper
    scenarios already run 20 derived seeds each above): one run each, or 20 derived seeds
    where the claim is a rate."""
    proc = cli("check", SCENARIOS / "realism", "--set", "seed=20261216", "--jobs", "2")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "0 failed, 0 invalid" in proc.stdout
    assert "derived from seed 20261216" in " ".join(proc.stdout.split())


def test_late_max_abs_is_the_largest_deviation_over_the_second_half():
    rep = run_file(SCENARIOS / "paper_fig3.yaml", ["timing.duration=3"])
    tr = rep.result.trajectory
    late = tr.t >= 1.5
    for k in range(6):
        assert rep.metrics[f"late_max_abs.x{k + 1}"] == float(np.max(np.abs(tr.x[late, k])))
    assert run_file(SCENARIOS / "paper_single_layer_large.yaml").metrics["late_max_abs.x1"] is None  # diverged


def test_check_fails_when_an_expectation_fails(tmp_path, cli):
    bad = tmp_path / "wrong_claim.yaml"
    bad.write_text(f"extends: {SCENARIOS / 'paper_fig6_hsmc.yaml'}\ntiming: {{duration: 1}}\nexpect:\n  max_abs_u: {{gt: 200}}\n")
    good = tmp_path / "right_claim.yaml"
    good.write_text(f"extends: {SCENARIOS / 'paper_fig6_hsmc.yaml'}\ntiming: {{duration: 1}}\nexpect:\n  max_abs_u: {{lt: 200}}\n")
    invalid = tmp_path / "typo.yaml"
    invalid.write_text("timing: {durration: 1}\n")
    for jobs in ("1", "2"):
        proc = cli("check", bad, good, "--jobs", jobs)
        assert proc.returncode == 1
        assert "FAIL" in proc.stdout and "max_abs_u > 200" in proc.stdout and "1 passed, 1 failed" in proc.stdout
    proc = cli("check", good, invalid, "--jobs", "2")
    assert proc.returncode == 2 and "INVALID" in proc.stdout and "durration" in proc.stdout


def test_run_writes_json_and_trajectory(tmp_path, cli):
    out, traj = tmp_path / "r.json", tmp_path / "t.csv"
    proc = cli("run", SCENARIOS / "paper_fig3.yaml", "--set", "timing.duration=2", "--json", out, "--trajectory", traj, "--out", tmp_path)
    report = json.loads(out.read_text())
    for key in ("scenario", "diverged", "final_state", "max_abs_u", "metrics", "expectations", "passed"):
        assert key in report
    assert report["scenario"] == "paper_fig3" and len(report["final_state"]) == 6
    # a 2 s run cannot meet the 10 s run's cart expectation: exit 1, and the report says why
    assert proc.returncode == (0 if report["passed"] else 1)
    assert report["resolved_scenario"]["timing"]["duration"] == 2
    assert report["versions"]["mujoco"]
    # the report names the engine that ran, and why not the compiled one when it did not
    assert report["engine"] in ("python", "compiled")
    assert (report["engine_reason"] is None) == (report["engine"] == "compiled")
    with traj.open() as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["t", "x1", "x2", "x3", "x4", "x5", "x6", "u"]
    data = np.array(rows[1:], dtype=float)
    assert data.shape == (2000 + 1, 8)  # every control step and the end row
    np.testing.assert_allclose(data[0, 1:7], [np.pi / 6, 0, np.pi / 18, 0, 0, 0], atol=1e-15)
    assert data[-1, 0] == 2.0 and np.array_equal(data[-1, 1:7], report["final_state"])
    assert np.max(np.abs(data[:, 7])) == pytest.approx(report["max_abs_u"])
    assert "expectations" in proc.stdout and "paper_fig3" in proc.stdout


def test_run_exit_code_follows_the_expectations(cli):
    ok = cli("run", SCENARIOS / "paper_fig6_hsmc.yaml", "--record", "none", "--set", "timing.duration=1", "--set", "expect={status: completed}")
    assert ok.returncode == 0, ok.stdout
    bad = cli("run", SCENARIOS / "paper_fig6_hsmc.yaml", "--record", "none", "--set", "timing.duration=1", "--set", "expect={max_abs_u: {gt: 1000}}")
    assert bad.returncode == 1 and "FAIL" in bad.stdout


def test_an_unexpected_divergence_fails_the_run(cli):
    proc = cli("run", SCENARIOS / "paper_single_layer_large.yaml", "--record", "none", "--set", "expect={max_abs_u: {gt: 0}}")
    assert proc.returncode == 1
    assert "diverged" in proc.stdout and "status == completed (implicit)" in proc.stdout


def test_disturbances_turn_off_in_one_line():
    rep = run_file(SCENARIOS / "paper_fig6_hsmc.yaml", ["disturbance.enabled=false", "timing.duration=1"])
    assert np.all(rep.result.trajectory.d == 0)
    on = run_file(SCENARIOS / "paper_fig6_hsmc.yaml", ["timing.duration=1"])
    assert np.all(np.abs(on.result.trajectory.d[:, 2]) > 0)


def test_disturbance_off_changes_the_plant_only_not_the_controllers_dbar():
    """d-bar is a design constant of the controller (eqs. 18, 24): with the disturbance off, the
    compensator is still the one for eq. (39)'s bound, the paper's (0.5872, 0.5872, 0.5)."""
    off = ["disturbance.enabled=false", "timing.duration=2"]
    implied = run_file(SCENARIOS / "paper_fig3.yaml", off).result.trajectory
    explicit = run_file(SCENARIOS / "paper_fig3.yaml", off + ["controller.dbar=[0.5872, 0.5872, 0.5]"]).result.trajectory
    # eq. (39)'s 0.0872 + 0.5 is one ulp below the printed 0.5872: equal to rounding, not bits
    np.testing.assert_allclose(implied.x, explicit.x, rtol=0, atol=1e-9)
    np.testing.assert_allclose(implied.u, explicit.u, rtol=0, atol=1e-9)
    assert np.all(implied.d == 0)
    # and the compensator acts: without it (or with a smaller dbar) the force differs
    none = run_file(SCENARIOS / "paper_fig3.yaml", off + ["controller.compensator=none"]).result.trajectory
    assert np.max(np.abs(none.u - implied.u)) > 1.0


def test_linearize_prints_the_papers_linear_model_and_poles(cli):
    proc = cli("linearize", SCENARIOS / "paper_fig6_single_layer.yaml", "--json")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    A, B = np.array(out["A"]), np.array(out["B"])
    np.testing.assert_allclose(A[1], [441.45, 0, -147.15, 0, 0, 0], atol=1e-5)
    np.testing.assert_allclose(B[1::2], [-10, 10 / 3, 7 / 9], rtol=1e-9)
    poles = np.sort_complex([complex(re, im) for re, im in out["sliding_poles"]])
    # eq. (40) was designed for the poles -13, -9, -5 +- 5j, -1 (C rounded to 4 decimals)
    expected = np.sort_complex([-13, -9, -5 - 5j, -5 + 5j, -1])
    np.testing.assert_allclose(poles, expected, atol=0.02)
    at = cli("linearize", SCENARIOS / "paper_fig3.yaml", "--at", "pi/6,0,pi/18,0,0,0", "--json")
    assert json.loads(at.stdout)["at"][0] == pytest.approx(np.pi / 6)
    assert "sliding_poles" not in json.loads(at.stdout)


def test_linearize_of_a_perturbed_scenario_says_which_model_and_gives_the_stepped_one_on_request(cli):
    """realism/mass_plus_20 scales every body's mass and inertia by 1.2: M(q) and the gravity
    terms scale alike, so the stepped plant's A is the nominal one and its B is B / 1.2 (the
    analytic consequence). linearize printed the nominal model's A and B without saying so
    (found by an audit): it now says which, and --plant stepped gives the stepped plant's."""
    scenario = SCENARIOS / "realism" / "mass_plus_20.yaml"
    nominal, stepped = (json.loads(cli("linearize", scenario, "--json", *extra).stdout) for extra in ((), ("--plant", "stepped")))
    assert (nominal["plant"], nominal["perturbed"], stepped["plant"]) == ("nominal", True, "stepped")
    np.testing.assert_allclose(np.array(nominal["B"])[1::2], [-10, 10 / 3, 7 / 9], rtol=1e-9)
    np.testing.assert_allclose(stepped["A"], nominal["A"], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(stepped["B"], np.array(nominal["B"]) / 1.2, rtol=1e-9)
    shown = cli("linearize", scenario)
    assert shown.returncode == 0 and "perturbed plant" in shown.stdout and "nominal model's A and B" in shown.stdout
    plain = cli("linearize", SCENARIOS / "paper_fig3.yaml", "--json")
    assert json.loads(plain.stdout)["perturbed"] is False and "perturbed" not in cli("linearize", SCENARIOS / "paper_fig3.yaml").stdout
    bad = cli("linearize", scenario, "--plant", "true")
    assert bad.returncode == 2 and "--plant: expected nominal or stepped" in bad.stderr


def test_compensator_brings_the_cart_closer_than_no_compensator():
    """Fig. 3 (c): over several disturbance seeds, the cart ends nearer the origin with the
    robust compensator than without, and eq. (18) as printed leaves it far away."""
    final = {}
    for mode in ("robust", "none", "as_printed"):
        final[mode] = np.mean([
            run_file(SCENARIOS / "paper_fig3.yaml", [f"controller.compensator={mode}", f"seed={s}"]).metrics["final_abs.x5"]
            for s in range(3)
        ])
    assert final["robust"] < final["none"] < final["as_printed"]
    assert final["as_printed"] > 0.5


def test_fig6_hierarchical_moves_the_cart_less_than_single_layer():
    hsmc = run_file(SCENARIOS / "paper_fig6_hsmc.yaml").metrics
    single = run_file(SCENARIOS / "paper_fig6_single_layer.yaml").metrics
    assert hsmc["status"] == single["status"] == "completed"
    assert hsmc["max_abs.x5"] < single["max_abs.x5"]


def test_single_layer_from_poles_equals_the_given_surface():
    given = run_file(SCENARIOS / "paper_fig6_single_layer.yaml", ["timing.duration=0.01"]).setup.simulation.controller.C
    designed = run_file(SCENARIOS / "single_layer_from_poles.yaml", ["timing.duration=0.01"]).setup.simulation.controller.C
    np.testing.assert_allclose(designed, given, atol=5e-5)


@pytest.mark.parametrize("record", ["foo", "none", "rrd,mcap", ""])
def test_report_refuses_a_wrong_record_format_in_its_own_words(cli, tmp_path, record):
    """`report --record` takes one format, rrd or mcap: every other value gets the report's
    message (not run's, which offers rrd,mcap and none), before anything runs."""
    proc = cli("report", "--record", record, "--out", tmp_path / "fig", "--recordings", tmp_path / "rec", cwd=tmp_path)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert f"error: --record: expected rrd or mcap, got {record!r}" in " ".join(proc.stderr.split()), proc.stderr
    assert "none" not in proc.stderr.replace(repr(record), "") and not (tmp_path / "rec").exists()
