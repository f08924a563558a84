"""What the robust compensator (eq. 24's form of eq. 18) is: with sgn switching, exactly a larger
reaching gain; and the shipped study (studies/compensator_paper.yaml) that separates the
disturbance rejection from the gain."""

from __future__ import annotations

import json

import numpy as np
import yaml

from hsmc_mj.scenario.runner import run_file

from conftest import ROOT, SCENARIOS

FIG3 = SCENARIOS / "paper_fig3.yaml"
# the paper's lambdas a1, a2 (eq. 7) and eq. (39)'s bounds, written out here, not read back
A1, A2 = -0.06, 0.45
DBAR = np.array([0.0872 + 0.5, 0.0872 + 0.5, 0.5])


def test_the_robust_compensator_is_eta_raised_by_the_weighted_bound():
    """u_cn = -(sum |w_r| dbar_r) sgn(S_3) / sum w_r b_r (eq. 24) adds to eta's term of eq. (17):
    compensator none with eta = 0.02 + sum |w_r| dbar_r, w = (a1 a2, a2, 1), is the same law."""
    w = np.array([A1 * A2, A2, 1.0])
    eta = 0.02 + float(np.abs(w) @ DBAR)
    assert abs(eta - 0.8000944) < 1e-12
    seconds = ["timing.duration=3", "seed=5"]
    robust = run_file(FIG3, seconds).result.trajectory
    matched = run_file(FIG3, seconds + ["controller.compensator=none", f"controller.eta={eta!r}"]).result.trajectory
    plain = run_file(FIG3, seconds + ["controller.compensator=none"]).result.trajectory
    np.testing.assert_allclose(matched.u, robust.u, rtol=0, atol=1e-9)
    assert np.max(np.abs(plain.u - robust.u)) > 1.0


def test_the_compensator_study_separates_rejection_from_gain(tmp_path, cli):
    """The shipped study on 2 seeds: the matched gain equals the compensator run for run; with
    the disturbance off every seed gives the same run, and the compensator (= the gain) still
    cuts the cart's swing; the final offset without it grows only with the disturbance on."""
    study = yaml.safe_load((ROOT / "studies" / "compensator_paper.yaml").read_text())
    study["base"] = str(FIG3)
    study["axes"][-1] = {"key": "seed", "range": {"start": 0, "stop": 2}}
    path = tmp_path / "compensator.yaml"
    path.write_text(yaml.safe_dump(study))
    proc = cli("sweep", path, "--jobs", "2", "--out", tmp_path / "out", "--no-progress")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    groups = json.loads((tmp_path / "out" / "summary.json").read_text())["groups"]
    assert len(groups) == 10
    med = {g: {m: v["p50"] for m, v in s["metrics"].items()} for g, s in groups.items()}
    spread = {g: {m: (v["min"], v["max"]) for m, v in s["metrics"].items()} for g, s in groups.items()}
    for dist in ("on", "off"):
        for m in ("max_abs.x5", "final_abs.x5", "ise.cart"):
            np.testing.assert_allclose(med[f"{dist} / none_eta_matched"][m], med[f"{dist} / robust"][m], rtol=1e-6)
        assert med[f"{dist} / none"]["max_abs.x5"] > med[f"{dist} / robust"]["max_abs.x5"] + 0.05
        assert med[f"{dist} / as_printed"]["final_abs.x5"] > 0.5  # eq. (18) as printed
    for g in ("off / robust", "off / none"):  # no disturbance: the seed changes nothing
        lo, hi = spread[g]["final_abs.x5"]
        assert lo == hi
    assert med["on / none"]["final_abs.x5"] > 10 * med["off / none"]["final_abs.x5"]
