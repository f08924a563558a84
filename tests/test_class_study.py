"""The class table (``type: class`` studies) and every member of the class through the tool's
front doors: recordings, plug-ins and make_env (issue 19, parts 7 and 8)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import ROOT, SCENARIOS

import hsmc_mj
from hsmc_mj.analysis.claims import derived_seeds
from hsmc_mj.loop.actuators import model_range
from hsmc_mj.scenario.runner import prepare, run_setup

CLASS = SCENARIOS / "class"
MEMBERS = ["acrobot", "pendubot", "tora", "ball_beam", "furuta", "reaction_wheel", "dm_acrobot", "dm_cartpole"]
SUPER_TWISTING = ROOT / "examples" / "super_twisting" / "super_twisting.py"


def _stabilized(metrics: dict, kinds) -> bool:
    """Completed, and every coordinate but a rotor settled (the table's definition), from a
    single run's own metrics."""
    return metrics["status"] == "completed" and all(
        metrics[f"settle_time.x{2 * i + 1}"] is not None for i, k in enumerate(kinds) if k != "rotor")


def test_a_class_row_is_the_runs_of_its_seeds_and_an_outside_member_is_refused(tmp_path, cli):
    study = tmp_path / "mini.yaml"
    study.write_text(f"""type: class
seed: 7
seeds: 3
grid: {{num: 2, scale: 2.0}}
members:
  furuta:
    hsmc: {CLASS / 'furuta_hsmc.yaml'}
  ball_beam_pivot:
    hsmc: {{scenario: {CLASS / 'ball_beam_hsmc.yaml'}, set: {{plant.model: ball_beam_pivot.xml}}}}
""")
    done = cli("sweep", study, "--out", tmp_path / "out", "--jobs", "1", "--no-progress")
    assert done.returncode == 0, done.stdout + done.stderr
    rows = {r["member"]: r for r in json.loads((tmp_path / "out" / "rows.json").read_text())}
    furuta, pivot = rows["furuta"], rows["ball_beam_pivot"]
    assert not pivot["in_class"] and "b_i vanishes at the origin for ['ball']" in pivot["reason"]
    table = (tmp_path / "out" / "table.md").read_text()
    assert "**no**: b_i vanishes" in table
    # the table says how to regenerate it into the same folder (its --out, not the default one)
    assert f"Regenerate: `hsmc-mj sweep {study} --out {tmp_path / 'out'}`." in table
    # the row's seed runs are `hsmc-mj check`'s derived seeds, each as a run of its own gives it
    alone = []
    for seed in derived_seeds(7, 3):
        setup, resolved = prepare(CLASS / "furuta_hsmc.yaml", [f"seed={seed}"])
        alone.append(run_setup(setup, resolved))
    kinds = alone[0].setup.nominal_plant.kinds
    assert [s["success"] for s in furuta["seeds"]] == [_stabilized(r.metrics, kinds) for r in alone]
    assert furuta["max_abs_u"] == max(r.metrics["max_abs_u"] for r in alone)
    assert furuta["stabilized"] == sum(_stabilized(r.metrics, kinds) for r in alone)
    assert len(furuta["grid"]) == 4 and furuta["roa_share"] == sum(c["success"] for c in furuta["grid"]) / 4
    assert (tmp_path / "out" / "class_benchmark.png").stat().st_size > 10_000
    # the terminal's table in 80 columns: every name, header and number whole on a line (the
    # Markdown it printed cut them: "ball_be…", "stabili…")
    import os
    import subprocess

    from conftest import hsmc_mj_command

    narrow = subprocess.run([*hsmc_mj_command(), "sweep", str(study), "--out", str(tmp_path / "out80"), "--jobs", "1",
                             "--no-progress"], env=dict(os.environ, COLUMNS="80", NO_COLOR="1", CI="1"),
                            capture_output=True, text=True, timeout=300)
    assert narrow.returncode == 0, narrow.stderr
    lines = narrow.stdout.splitlines()
    assert "…" not in narrow.stdout
    assert max(len(line) for line in lines if str(tmp_path) not in line) <= 80  # a path is printed whole
    cells = [line.split("|")[1:-1] for line in (tmp_path / "out" / "table.md").read_text().splitlines()[2:] if line.startswith("| ")]
    assert len(cells) == 2
    for member, controller, *values in ([c.strip() for c in row] for row in cells):
        assert f"{member} / {controller}" in lines
        for value in (v.replace("**", "") for v in values if v != "—"):
            if len(value) <= 40:  # a number, a rate with its interval: whole on a line
                assert any(value in line for line in lines), (value, narrow.stdout)
            else:  # a reason, wrapped at its spaces
                assert value in " ".join(line.strip() for line in lines), (value, narrow.stdout)
    assert str(tmp_path / "out80" / "class_benchmark.png") in lines[-1]  # the paths whole, to copy
    # a wide terminal's table: its headers as written ("settle [s] median (max)" lost its "[s]" as markup)
    from rich.console import Console

    from hsmc_mj.cli.studies import class_table

    header = [h.strip().replace("\\|", "|") for h in (tmp_path / "out" / "table.md").read_text().splitlines()[0].split(" | ")]
    header[0], header[-1] = header[0].lstrip("| "), header[-1].rstrip(" |")
    wide = Console(width=250, record=True, color_system=None)
    [table] = class_table(header, [[c.strip() for c in row] for row in cells], 250)
    wide.print(table)
    shown = wide.export_text()
    assert all(h in shown for h in header) and "settle [s] median (max)" in header, shown
    for header in ("stabilized (3 seeds) [95% CI]", "settle [s] median (max)", "ROA share (2x2, +-2x start)"):
        assert any(line.strip().startswith(header) for line in lines), header


@pytest.mark.parametrize("member", MEMBERS)
def test_every_member_records_runs_a_plug_in_and_steps_as_an_environment(member, tmp_path, cli):
    scenario = CLASS / f"{member}_hsmc.yaml"
    done = cli("run", scenario, "--set", "timing.duration=0.3", "--record", "rrd,mcap", "--out", tmp_path, "-q")
    assert done.returncode in (0, 1), done.stderr
    files = sorted(tmp_path.glob("*.mcap")) + sorted(tmp_path.glob("*.rrd"))
    assert len(files) == 2, files
    setup, _ = prepare(scenario)
    bounds = model_range(setup.stepped_plant.model)
    for path in files:  # what both recordings say was applied is within the actuator's range
        u = hsmc_mj.load(path).to_pandas()["u"].to_numpy()
        assert len(u) > 100 and np.all(np.isfinite(u))
        if bounds is not None:
            assert bounds[0] <= u.min() and u.max() <= bounds[1]
    # the super-twisting plug-in on the member's HSMC poles and ordering
    ctl = setup.scenario.controller
    poles = [str(p) for p in ctl.poles]
    plug = cli("run", scenario, "--set", "timing.duration=0.3", "--record", "none", "--set",
               "controller=" + json.dumps({"type": "python", "target": f"{SUPER_TWISTING}:SuperTwistingHSMC",
                                           "params": {"poles": poles, "ordering": list(ctl.ordering)}}))
    assert plug.returncode in (0, 1) and "failed" not in plug.stdout.split("\n")[0], plug.stdout + plug.stderr
    env = hsmc_mj.make_env(scenario, ["timing.duration=0.05"])
    step = env.reset()
    while not step.last():
        step = env.step(np.zeros(1))
    assert np.all(np.isfinite(step.observation["state"] if isinstance(step.observation, dict) else step.observation))


def test_a_class_row_with_a_bad_key_is_exit_2_naming_the_study_and_row_before_any_row_runs(tmp_path):
    """Found by an audit: rows were built one by one as the study went, so a misspelt key in a
    later row ran every row before it (lost: exit 2 writes no table) and then said only
    'error: --set controller.kk=3 (on .../paper_fig3.yaml): ... (row m/hsmc of the class
    study)', naming neither the study file nor its entry."""
    from hsmc_mj.errors import ScenarioError
    from hsmc_mj.studies.class_benchmark import load_class_study, run_class_study

    class Counting:
        calls = 0

        def imap(self, task, specs):
            Counting.calls += 1
            return iter(())

    path = tmp_path / "typo.yaml"
    path.write_text(f"type: class\nseeds: 1\ngrid: {{num: 2, scale: 1.0}}\nmembers:\n"
                    f"  first:\n    hsmc: {SCENARIOS / 'cart_pendulum_hsmc.yaml'}\n"
                    f"  m:\n    hsmc: {{scenario: {SCENARIOS / 'paper_fig3.yaml'}, set: {{controller.kk: 3}}}}\n")
    with pytest.raises(ScenarioError) as info:
        run_class_study(load_class_study(path), Counting(), source=str(path))
    said = str(info.value)
    assert said.startswith(f"{path}: members.m.hsmc:") and "controller.kk" in said and "unknown key" in said, said
    assert Counting.calls == 0  # no row ran
