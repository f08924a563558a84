"""Plug-in controllers (``type: python``, installed entry-point kinds) and the one registry of
``type:`` kinds: a plug-in LQR written against the public protocol reproduces the built-in LQR
through the real CLI; the context, reset(), f and b are what the protocol says; bad targets are
exit 2 naming file and key; failing laws end the run ``failed`` naming the plug-in; sweeps over
``controller.params.*`` run in worker processes from another folder; recordings carry the
plug-in's named signals."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

from conftest import DATA, ROOT, run_cli
from hsmc_mj.kinds import registry
from hsmc_mj.plant.dynamics import Dynamics, linearize
from hsmc_mj.errors import ScenarioError
from hsmc_mj.scenario.runner import prepare, run_file, run_setup

PLUGINS = DATA / "plugins"
SITE = PLUGINS / "site"
LQR_SMALL = ROOT / "scenarios" / "realism" / "lqr_small.yaml"


def scenario(folder: Path, controller: dict, name: str = "plug", **extra) -> Path:
    """A short scenario file in ``folder`` with this controller (the probes beside it)."""
    folder.mkdir(parents=True, exist_ok=True)
    for f in ("probes.py", "lqr_plugin.py", "broken_import.py"):
        if not (folder / f).exists():
            shutil.copy(PLUGINS / f, folder / f)
    body = {"name": name, "initial_state": ["pi/18", 0, "pi/36", 0, 0, 0], "timing": {"duration": 0.2},
            "controller": controller, **extra}
    path = folder / f"{name}.yaml"
    path.write_text(yaml.safe_dump(body, sort_keys=False))
    return path


def trajectory(csv: Path) -> np.ndarray:
    return np.loadtxt(csv, delimiter=",", skiprows=1)


# ---------------------------------------------------------------------------------------------
# the plug-in LQR is the built-in LQR


def test_plugin_lqr_reproduces_the_builtin_lqr_through_the_cli(tmp_path):
    plug = run_cli("run", PLUGINS / "lqr_plugin.yaml", "--record", "none", "--trajectory", tmp_path / "plug.csv",
                   "--json", tmp_path / "plug.json", "-q", cwd=tmp_path)
    assert plug.returncode == 0, plug.stderr
    ref = run_cli("run", LQR_SMALL, "--set", "timing.duration=3", "--record", "none",
                  "--trajectory", tmp_path / "ref.csv", "-q", cwd=tmp_path)
    assert ref.returncode == 0, ref.stderr
    a, b = trajectory(tmp_path / "plug.csv"), trajectory(tmp_path / "ref.csv")
    assert a.shape == b.shape == (3001, 8)
    assert np.abs(b[:, 1:7]).max() > 1e-3  # the state moves: the comparison means something
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
    report = json.loads((tmp_path / "plug.json").read_text())
    assert report["status"] == "completed"
    assert report["resolved_scenario"]["controller"]["type"] == "python"


def test_context_is_the_nominal_linearization_and_read_only(tmp_path):
    setup, _ = prepare(scenario(tmp_path, {"type": "python", "target": "probes.py:Probe", "params": {"gain": 2}}))
    probe = setup.simulation.controller.obj
    ctx = probe.context
    A, B = linearize(Dynamics(setup.nominal_plant))
    np.testing.assert_array_equal(ctx.A, A)
    np.testing.assert_array_equal(ctx.B, B)
    assert ctx.n == 3 and ctx.state_names == ("x1", "x2", "x3", "x4", "x5", "x6")
    assert ctx.timestep == 1e-3 and ctx.control_period == 1e-3 and ctx.seed == 0
    np.testing.assert_array_equal(ctx.dbar, setup.simulation.disturbance.bound)
    for arr in (ctx.A, ctx.B, ctx.dbar):
        with pytest.raises(ValueError):
            arr[0] = 1.0
    with pytest.raises(AttributeError):
        ctx.n = 4  # frozen
    import hsmc_mj

    assert type(ctx) is hsmc_mj.ControllerContext
    assert probe.gain == 2


def test_reset_per_run_and_f_b_are_the_nominal_models(tmp_path):
    setup, resolved = prepare(scenario(tmp_path, {"type": "python", "target": "probes.py:Probe"}),
                              # u = 0: the pendulum falls, within the limits; no disturbance, so
                              # that a second run of the same simulation repeats the first
                              ["timing.duration=0.1", "disturbance.enabled=false"])
    probe = setup.simulation.controller.obj
    assert probe.resets == 0
    first = run_setup(setup, resolved)
    assert first.result.status == "completed" and probe.resets == 1
    seen = list(probe.seen)
    second = run_setup(setup, resolved)
    assert probe.resets == 2
    assert probe.seen == seen  # reset() started it afresh: the same calls again
    np.testing.assert_array_equal(first.result.trajectory.x, second.result.trajectory.x)
    dyn = Dynamics(setup.nominal_plant)
    assert len(seen) == 5
    for x, f, b in seen:
        f_ref, b_ref = dyn.at_state(np.array(x))
        np.testing.assert_allclose(f, f_ref, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(b, b_ref, rtol=1e-9, atol=1e-12)
    # and x is the trajectory's state at those control steps
    np.testing.assert_array_equal(np.array([s[0] for s in seen]), first.result.trajectory.x[:5])


def test_needs_dynamics_false_passes_none(tmp_path):
    setup, resolved = prepare(scenario(tmp_path, {"type": "python", "target": "probes.py:Probe",
                                                  "params": {"needs_dynamics": False}}))
    run_setup(setup, resolved)
    seen = setup.simulation.controller.obj.seen
    assert seen and all(f is None and b is None for _, f, b in seen)


# ---------------------------------------------------------------------------------------------
# what cannot be built: exit 2 before the run, file and key named, no traceback


BAD = [
    ("no such file", {"target": "missing.py:X"}, "controller.target", "missing.py does not exist"),
    ("no such module", {"target": "no_such_pkg_h1.mod:X"}, "controller.target", "no module named 'no_such_pkg_h1'"),
    ("no such class", {"target": "probes.py:Nope"}, "controller.target", "has no attribute 'Nope'"),
    ("not callable", {"target": "probes.py:not_a_class"}, "controller.target", "not a class"),
    ("import fails", {"target": "broken_import.py:X"}, "controller.target", "ImportError"),
    ("constructor raises", {"target": "probes.py:Raises", "params": {"gain": -1}}, "controller.params",
     "gain must be positive"),
    ("wrong params", {"target": "probes.py:Probe", "params": {"gian": 1}}, "controller.params", "gian"),
    ("missing params", {"target": "probes.py:Raises"}, "controller.params", "gain"),
    ("no compute", {"target": "probes.py:NoCompute"}, "controller.target", "compute"),
    ("malformed target", {"target": "probes.py"}, "controller.target", "file.py:ClassName"),
    ("params its Config refuses", {"target": "probes.py:Validated", "params": {"gain": -2}}, "controller.params.gain",
     "greater than 0"),
    ("a param its Config lacks", {"target": "probes.py:Validated", "params": {"gian": 2}}, "controller.params.gian",
     "unknown parameter"),
]


@pytest.mark.parametrize("what,ctrl,key,words", BAD, ids=[b[0] for b in BAD])
def test_a_bad_target_is_exit_2_naming_file_and_key(tmp_path, what, ctrl, key, words):
    path = scenario(tmp_path / "scen", {"type": "python", **ctrl})
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    out = run_cli("run", path, "--record", "none", cwd=elsewhere)
    assert out.returncode == 2, (out.stdout, out.stderr)
    assert f"{path}: {key}:" in out.stderr.replace("\n", " ")
    assert words in out.stderr.replace("\n", " ")
    assert "Traceback" not in out.stderr + out.stdout
    assert not (elsewhere / "recordings").exists()


# ---------------------------------------------------------------------------------------------
# laws that fail while running: status failed, the plug-in named


@pytest.mark.parametrize("target,words", [
    ("probes.py:ComputeRaises", "compute raised ZeroDivisionError: the plug-in divided by zero"),
    ("probes.py:ComputeNaN", "compute returned u = nan, not a finite number"),
    ("probes.py:ComputeText", "compute returned str '1.5', not a number"),
    ("probes.py:ResetRaises", "reset() raised RuntimeError: no reset today"),
])
def test_a_failing_compute_ends_the_run_failed(tmp_path, target, words):
    report = run_file(scenario(tmp_path, {"type": "python", "target": target}))
    assert report.result.status == "failed"
    assert f"plug-in controller {target}" in report.result.reason
    assert words in report.result.reason
    assert report.metrics["failed"] is True


def test_a_failing_compute_through_the_cli(tmp_path):
    path = scenario(tmp_path, {"type": "python", "target": "probes.py:ComputeRaises", "params": {"after": 10}})
    out = run_cli("run", path, "--record", "none", "--json", tmp_path / "r.json", cwd=tmp_path)
    assert out.returncode == 1, out.stderr
    assert "Traceback" not in out.stderr
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["status"] == "failed" and "ZeroDivisionError" in report["reason"]
    assert report["end_time"] == pytest.approx(10e-3)  # the 11th control step


# ---------------------------------------------------------------------------------------------
# studies: controller.params.* as an axis, in worker processes, from another folder


def test_a_sweep_over_plugin_params_in_worker_processes_from_another_folder(tmp_path):
    base = scenario(tmp_path / "scen", {"type": "python", "target": "lqr_plugin.py:PluginLQR",
                                        "params": {"Q": [100, 1, 100, 1, 10, 1], "R": 0.01}}, name="base")
    study = {"name": "plug_sweep", "base": str(Path("..") / "scen" / base.name), "seed": 3,
             "set": {"timing.duration": 0.3, "expect": {}},
             "axes": [{"key": "controller.params.R", "values": [0.01, 0.1, 1.0]}]}
    (tmp_path / "study").mkdir()
    (tmp_path / "study" / "s.yaml").write_text(yaml.safe_dump(study, sort_keys=False))
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    out = run_cli("sweep", tmp_path / "study" / "s.yaml", "-j", "2", "--out", tmp_path / "res", "--format", "csv",
                  "--no-progress", cwd=elsewhere)
    assert out.returncode == 0, out.stdout + out.stderr
    import csv

    rows = [r for part in sorted((tmp_path / "res").rglob("*.csv")) for r in csv.DictReader(part.open())
            if "controller.params.R" in r]
    rows.sort(key=lambda r: float(r["controller.params.R"]))
    assert [float(r["controller.params.R"]) for r in rows] == [0.01, 0.1, 1.0]
    assert all(r["status"] == "completed" for r in rows), rows
    peaks = [float(r["max_abs_u"]) for r in rows]
    assert peaks[0] > peaks[1] > peaks[2]  # a costlier force: a gentler law
    # each row is the run of that R, as one run in this process gives it
    one = run_file(base, ["timing.duration=0.3", "controller.params.R=0.1", "expect={}", f"seed={rows[1]['seed']}"])
    assert one.metrics["max_abs_u"] == pytest.approx(peaks[1], rel=1e-12)
    assert one.metrics["final.x1"] == pytest.approx(float(rows[1]["final.x1"]), rel=1e-12, abs=1e-15)


def test_study_keys_accept_controller_params():
    from hsmc_mj.studies.keys import key_problem

    assert key_problem("controller.params.gain") is None
    assert key_problem("controller.target") is None
    assert key_problem("controller.paramz.gain") is not None


# ---------------------------------------------------------------------------------------------
# installed kinds (entry points), read lazily


def test_an_installed_kind_through_its_entry_point(tmp_path, monkeypatch):
    old = os.environ.get("PYTHONPATH")
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(SITE), *([old] if old else [])]))
    out = run_cli("run", PLUGINS / "my_smc.yaml", "--record", "none", "--json", tmp_path / "r.json", cwd=tmp_path)
    bad = run_cli("run", PLUGINS / "my_smc.yaml", "--record", "none", "--set", "controller.params.k=-1", cwd=tmp_path)
    typo = run_cli("run", PLUGINS / "my_smc.yaml", "--record", "none", "--set", "controller.params.kk=1", cwd=tmp_path)
    if old is None:
        monkeypatch.delenv("PYTHONPATH")
    else:
        monkeypatch.setenv("PYTHONPATH", old)
    assert out.returncode == 0, out.stderr
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["status"] == "completed" and report["passed"]
    assert report["metrics"]["final_abs.x1"] < 0.05
    assert report["controller_gains"] == {"params": {"surface": [-2.2296, -0.0121, 3.1639, 0.1982, 0.2026, 0.2813],
                                                     "k": 2.0, "phi": 0.05}}
    assert bad.returncode == 2 and "controller.params.k" in bad.stderr and "greater than 0" in bad.stderr
    assert typo.returncode == 2 and "controller.params.kk" in typo.stderr
    # without the package on the path the kind is unknown, and the message says where kinds come from
    gone = run_cli("run", PLUGINS / "my_smc.yaml", "--record", "none", cwd=tmp_path)
    assert gone.returncode == 2 and "unknown type 'my_smc'" in gone.stderr
    assert "hsmc_mj.controllers" in gone.stderr and "Traceback" not in gone.stderr


def test_entry_points_are_read_only_for_an_unknown_type(monkeypatch):
    """Built-in scenarios never read the installed packages' metadata."""
    from hsmc_mj.scenario.schema import load_scenario

    def refuse():
        raise AssertionError("entry points read for a built-in kind")

    monkeypatch.setattr(registry, "_entry_points", refuse)
    for path in [*sorted((ROOT / "scenarios").glob("*.yaml")), PLUGINS / "lqr_plugin.yaml"]:
        load_scenario(path)
    monkeypatch.setattr(registry, "_entry_points", lambda: [])
    with pytest.raises(ScenarioError, match="unknown type 'pid'"):
        load_scenario(scenario(Path(os.environ.get("TMPDIR", "/tmp")) / "h1_registry", {"type": "pid"}))


def test_builtins_are_registered_like_a_plugin():
    """Every ``type:`` a scenario can name is one registry entry: config and builder."""
    groups = {g: set(registry.kinds(g)) for g in registry.GROUPS}
    assert groups == {
        "controller": {"hsmc", "single_layer", "lqr", "python"},
        "actuator": {"saturation", "slew_rate", "lag", "delay", "dead_zone"},
        "disturbance": {"paper_eq39", "constant", "step", "sine", "uniform"},
        "event": {"push", "parameter"},
    }
    for g in registry.GROUPS:
        for name, k in registry.kinds(g).items():
            assert k.config.model_fields["type"].annotation.__args__ == (name,)
            assert callable(k.builder)


def test_every_type_is_built_by_its_registered_builder(monkeypatch, tmp_path):
    """Building a run calls, for each ``type:`` of the scenario, the builder registered for it
    (whatever is registered: replace an entry and the replacement builds), and its result is
    what the run uses: no dispatch on ``type`` outside the registry."""
    import dataclasses

    calls = []
    made = {}

    def spy(k):
        def builder(cfg, *args):
            calls.append((k.group, k.name, args[1:] if len(args) > 1 else ()))
            made[(k.group, k.name)] = k.builder(cfg, *args)
            return made[(k.group, k.name)]
        return builder

    for g in registry.GROUPS:
        for name, k in registry.kinds(g).items():
            monkeypatch.setitem(registry._KINDS[g], name, dataclasses.replace(k, builder=spy(k)))
    path = scenario(tmp_path, {"type": "lqr", "Q": [100, 1, 100, 1, 10, 1], "R": 0.01},
                    actuator=[{"type": "saturation", "u_max": 50}, {"type": "lag", "tau": 0.01}],
                    disturbance={"terms": [{"type": "constant", "value": [0, 0, 0.1]}, {"type": "paper_eq39"}]},
                    events=[{"type": "push", "time": 0.1, "body": "upper_rod", "force": [1, 0, 0], "duration": 0.01}])
    setup, _ = prepare(path)
    assert sorted((g, n) for g, n, _ in calls) == sorted([
        ("controller", "lqr"), ("actuator", "saturation"), ("actuator", "lag"),
        ("disturbance", "constant"), ("disturbance", "paper_eq39"), ("event", "push")])
    assert ("actuator", "lag", ("actuator.1",)) in calls  # each told its scenario key
    assert setup.simulation.controller is made[("controller", "lqr")]


# ---------------------------------------------------------------------------------------------
# recordings carry the plug-in's named signals


def test_recordings_hold_the_plugins_named_signals(tmp_path):
    from hsmc_mj.recorders.readback import load

    path = scenario(tmp_path, {"type": "python", "target": "lqr_plugin.py:PluginLQR",
                               "params": {"Q": [100, 1, 100, 1, 10, 1], "R": 0.01}})
    out = run_cli("run", path, "--out", tmp_path / "rec", "-q", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    files = sorted((tmp_path / "rec").iterdir())
    assert {p.suffix for p in files} == {".rrd", ".mcap"}
    recs = {p.suffix: load(p) for p in files}
    for fmt, rec in recs.items():
        assert rec.meta["layer_names"] == ["lyapunov", "u_linear"], fmt
        assert rec.layers.shape[1] == 2
        live = np.isfinite(rec.u) & np.isfinite(rec.layers[:, 1])
        assert live.sum() >= 200
        tol = 1e-6 if fmt == ".rrd" else 0.0  # Rerun's scalars may be stored at lower precision
        np.testing.assert_allclose(rec.layers[live, 1], rec.u[live], rtol=tol, atol=tol)  # u_linear is u
        assert np.all(rec.layers[live, 0] > 0)  # x'Px
    mcap = next(p for p in files if p.suffix == ".mcap")
    assert b"layer_lyapunov" in mcap.read_bytes() and b"layer_u_linear" in mcap.read_bytes()


def _study(tmp_path: Path, settings: dict | None = None, **fields) -> Path:
    base = scenario(tmp_path / "scen", {"type": "python", "target": "lqr_plugin.py:PluginLQR",
                                        "params": {"Q": [100, 1, 100, 1, 10, 1], "R": 0.01}}, name="base")
    study = {"name": "plug", "base": str(base), "seed": 5,
             "set": {"timing.duration": 0.3, "expect": {}, **(settings or {})}, **fields}
    path = tmp_path / "study.yaml"
    path.write_text(yaml.safe_dump(study, sort_keys=False))
    return path


def test_a_roa_study_with_a_plugin_panel_beside_a_builtin(tmp_path):
    import csv

    # no disturbance: every run of a start is the same whatever its seed
    path = _study(tmp_path, {"disturbance.enabled": False}, type="roa", success={"status": "completed"},
                  axes=[{"name": "controller", "variants": {
                      "plugin_lqr": {},
                      "lqr": {"controller": {"type": "lqr", "Q": [100, 1, 100, 1, 10, 1], "R": 0.01}}}},
                        {"key": "initial_state.0", "grid": {"start": -0.2, "stop": 0.2, "num": 2}},
                        {"key": "initial_state.2", "grid": {"start": -0.1, "stop": 0.1, "num": 2}}],
                  roa={"x": "initial_state.0", "y": "initial_state.2", "panels": "controller",
                       "settle": ["settle_time.x1"]})
    out = run_cli("sweep", path, "--out", tmp_path / "res", "-j", "2", "--format", "csv", "--no-progress",
                  cwd=tmp_path / "scen")
    assert out.returncode == 0, out.stdout + out.stderr
    assert (tmp_path / "res" / "roa.png").exists()
    # the study says what its plug-in costs per run, on which engine, and how to compile it
    said = " ".join(out.stdout.split())
    assert ("plug-in controller lqr_plugin.py:PluginLQR (controller = plugin_lqr) ran on the python engine "
            "(plug-in controller lqr_plugin.py:PluginLQR has no compiled law): ") in said
    assert "ms per run (median wall time of 4 runs); to run it compiled, give the class a compiled_law()" in said
    assert "the study's other controllers: controller = lqr: " in said
    rows = [r for part in sorted((tmp_path / "res").rglob("*.csv")) for r in csv.DictReader(part.open())
            if "controller" in r and "initial_state.0" in r]
    assert len(rows) == 8
    by = {}
    for r in rows:
        by.setdefault((r["initial_state.0"], r["initial_state.2"]), {})[r["controller"]] = r
    assert len(by) == 4 and all(len(pair) == 2 for pair in by.values())
    for pair in by.values():  # the plug-in panel's run of a start is the built-in's
        assert pair["plugin_lqr"]["status"] == pair["lqr"]["status"] == "completed"
        assert pair["plugin_lqr"]["final.x1"] == pair["lqr"]["final.x1"]
        assert pair["plugin_lqr"]["max_abs_u"] == pair["lqr"]["max_abs_u"]


def test_tune_searches_a_plugins_params(tmp_path):
    path = _study(tmp_path, type="tune",
                  tune={"parameters": {"controller.params.R": [0.005, 0.5]},
                        "cost": {"terms": {"ise.angles": 1.0, "max_abs_u": 1e-3}, "force_bound": 1000},
                        "optimizer": {"method": "differential_evolution", "maxiter": 1, "popsize": 2}})
    out = run_cli("tune", path, "--out", tmp_path / "res", "--jobs", "2", cwd=tmp_path)
    assert out.returncode == 0, out.stdout + out.stderr
    result = json.loads((tmp_path / "res" / "tune.json").read_text())
    assert 0.005 <= result["best"]["controller.params.R"] <= 0.5 and result["feasible"]


def test_resuming_a_study_after_the_plugin_was_edited_is_refused(tmp_path):
    path = _study(tmp_path, axes=[{"key": "controller.params.R", "values": [0.01, 0.1]}])
    first = run_cli("sweep", path, "--out", tmp_path / "res", "-j", "1", "--format", "csv", "--no-progress", cwd=tmp_path)
    assert first.returncode == 0, first.stdout + first.stderr
    again = run_cli("sweep", path, "--out", tmp_path / "res", "-j", "1", "--format", "csv", "--no-progress",
                    "--resume", cwd=tmp_path)
    assert again.returncode == 0, again.stdout + again.stderr  # nothing changed: resumable
    law = tmp_path / "scen" / "lqr_plugin.py"
    law.write_text(law.read_text().replace("self.layers[1] = u", "self.layers[1] = 2 * u"))
    edited = run_cli("sweep", path, "--out", tmp_path / "res", "-j", "1", "--format", "csv", "--no-progress",
                     "--resume", cwd=tmp_path)
    assert edited.returncode == 2
    assert f"the plug-in controller's source {law} changed" in edited.stderr.replace("\n", " ")


PLUGIN_LQR = {"type": "python", "target": "lqr_plugin.py:PluginLQR", "params": {"Q": [100, 1, 100, 1, 10, 1], "R": 0.01}}
BUILTIN_LQR = {"type": "lqr", "Q": [100, 1, 100, 1, 10, 1], "R": 0.01}


@pytest.mark.parametrize("where", ["variant", "axis", "tune case"])
def test_a_plugin_only_some_runs_use_is_part_of_the_studys_identity(tmp_path, where):
    """A plug-in that only a variant, a value of an axis over ``controller`` or a tune case runs
    (the first run's law is a built-in): editing it refuses ``--resume`` too; it did not, and the
    rows of the edited law were summarized with those of the old one under one name."""
    base = scenario(tmp_path / "scen", BUILTIN_LQR, name="base")
    study = {"name": "some", "base": str(base), "seed": 5, "set": {"timing.duration": 0.3, "expect": {}}}
    command = "sweep"
    if where == "variant":
        study["axes"] = [{"name": "law", "variants": {"builtin": {}, "plugin": {"controller": PLUGIN_LQR}}}]
    elif where == "axis":
        study["axes"] = [{"key": "controller", "values": [BUILTIN_LQR, PLUGIN_LQR]}]
    else:
        command = "tune"
        study.update(type="tune", tune={"parameters": {"initial_state.0": [0.0, 0.1]},
                                        "cases": {"builtin": {}, "plugin": {"controller": PLUGIN_LQR}},
                                        "cost": {"terms": {"ise.angles": 1.0}},
                                        "optimizer": {"method": "differential_evolution", "maxiter": 1, "popsize": 2}})
    path = tmp_path / "study.yaml"
    path.write_text(yaml.safe_dump(study, sort_keys=False))
    args = [command, path, "--out", tmp_path / "res", "-j", "1"] + (["--no-progress"] if command == "sweep" else [])
    first = run_cli(*args, cwd=tmp_path)
    assert first.returncode == 0, first.stdout + first.stderr
    again = run_cli(*args, "--resume", cwd=tmp_path)
    assert again.returncode == 0, again.stdout + again.stderr  # nothing changed: resumable
    law = tmp_path / "scen" / "lqr_plugin.py"
    law.write_text(law.read_text().replace("self.layers[1] = u", "self.layers[1] = 2 * u"))
    edited = run_cli(*args, "--resume", cwd=tmp_path)
    assert edited.returncode == 2, edited.stdout + edited.stderr
    assert f"the plug-in controller's source {law} changed" in edited.stderr.replace("\n", " ")


def test_check_and_linearize_take_a_plugin_scenario(tmp_path):
    out = run_cli("check", PLUGINS / "lqr_plugin.yaml", cwd=tmp_path)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "lqr_plugin" in out.stdout
    # the context's A, B are what `hsmc-mj linearize` prints for the scenario
    path = scenario(tmp_path, {"type": "python", "target": "probes.py:Probe"})
    lin = run_cli("linearize", path, "--json", cwd=tmp_path)
    assert lin.returncode == 0, lin.stderr
    printed = json.loads(lin.stdout)
    ctx = prepare(path)[0].simulation.controller.obj.context
    np.testing.assert_allclose(ctx.A, printed["A"], rtol=1e-15, atol=0)
    np.testing.assert_allclose(ctx.B, printed["B"], rtol=1e-15, atol=0)


def test_controller_gains_of_a_plug_in_are_the_params_it_was_built_with(tmp_path):
    """What --json's controller_gains says of a plug-in: its params as the constructor got them,
    after its Config's validation (the int 2 a float) and with its defaults."""
    given, _ = prepare(scenario(tmp_path, {"type": "python", "target": "probes.py:Validated", "params": {"gain": 2}}))
    default, _ = prepare(scenario(tmp_path, {"type": "python", "target": "probes.py:Validated"}, "plug2"))
    gains = given.simulation.controller.gains()
    assert gains == {"params": {"gain": 2.0}} and type(gains["params"]["gain"]) is float
    assert default.simulation.controller.gains() == {"params": {"gain": 1.0}}
    assert given.simulation.controller.obj.gain == 2.0  # what the object was built with


def test_an_installed_kinds_factory_is_named_at_controller_type(tmp_path, monkeypatch):
    """An installed kind has no controller.target: a fault of its class is named at controller.type."""
    from hsmc_mj.kinds.plugins import register_installed

    class NotAModel:
        Config = 42

        def __init__(self, context):
            pass

        def compute(self, x, f, b):
            return 0.0

    monkeypatch.setattr(registry, "_KINDS", {g: dict(k) for g, k in registry._KINDS.items()})  # undone after
    register_installed("config_is_42", NotAModel, "a test")
    with pytest.raises(ScenarioError) as err:
        prepare(scenario(tmp_path, {"type": "config_is_42"}))
    assert err.value.key == "controller.type" and "its Config is the int 42" in str(err.value)
