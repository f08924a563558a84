"""The Python API (hsmc_mj.run, load, load_study) against the real command line: the same
trajectory bit for bit as ``hsmc-mj run --trajectory``, the same errors as exit 2, recordings
and study results that read back as DataFrames equal to what was run and written."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
import yaml

import hsmc_mj
from conftest import ROOT, SCENARIOS, run_cli

FIG3 = SCENARIOS / "paper_fig3.yaml"
# an actuator chain and sensors, so the trajectory has u_cmd and y as well
REALISTIC = ["timing.duration=0.4", "actuator=[{type: saturation, u_max: 250}, {type: lag, tau: 0.002}]",
             "sensors.noise={angle: 1e-3, rate: 1e-2}"]


def csv_frame(path) -> pd.DataFrame:
    # pandas' default parser reads %.17g back to the very double written (pandas 3)
    return pd.read_csv(path)


def test_trajectory_equals_the_cli_csv_bit_for_bit(tmp_path):
    out = tmp_path / "t.csv"
    done = run_cli("run", FIG3, *sum((["--set", s] for s in REALISTIC), []), "--record", "none",
                   "--trajectory", out, "--json", tmp_path / "r.json", "-q")
    assert done.returncode in (0, 1), done.stderr
    csv = csv_frame(out)
    report = hsmc_mj.run(FIG3, REALISTIC)
    frame = report.trajectory
    assert list(csv.columns) == ["t", "x1", "x2", "x3", "x4", "x5", "x6", "u", "u_cmd", *(f"y{k}" for k in range(1, 7))]
    assert list(frame.columns[: len(csv.columns)]) == list(csv.columns)  # the CSV's columns first, in order
    assert len(frame) == len(csv) == 401  # every control step and the end row
    got, want = frame[csv.columns].to_numpy(), csv.to_numpy()
    assert np.array_equal(got, want, equal_nan=True)  # bit for bit (the end row's y is NaN in both)
    assert (frame["u_cmd"] != frame["u"]).any()  # the chain acted: u is not the command
    # the report's judgement is the command's
    cli = json.loads((tmp_path / "r.json").read_text())
    assert report.status == cli["status"] and report.passed == cli["passed"]
    assert report.metrics["max_abs_u"] == cli["metrics"]["max_abs_u"]
    assert [e["check"] for e in report.expectations] == [e["check"] for e in cli["expectations"]]
    assert report.to_json()["final_state"] == cli["final_state"]


def test_signals_are_the_controllers(tmp_path):
    report = hsmc_mj.run(FIG3, ["timing.duration=0.2"])
    tr = report.trajectory
    assert {"u_equivalent", "u_switching", "u_compensator", "S1", "S2", "S3", "s1", "s2", "s3", "d1", "d2", "d3"} <= set(tr.columns)
    # eq. (3): s_i = c_i x_{2i-1} + x_{2i} with the paper's c, lower rod first (ordering lower, upper, cart)
    c = [184.26, 15.96, 0.72]
    live = tr.iloc[:-1]  # the end row has no control step: its surfaces are NaN
    np.testing.assert_allclose(live["s1"], c[0] * live["x1"] + live["x2"], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(live["s3"], c[2] * live["x5"] + live["x6"], rtol=1e-12, atol=1e-12)
    # eq. (7): S1 = s1 (the first layer is the first subsystem's surface)
    np.testing.assert_array_equal(live["S1"], live["s1"])
    assert tr.iloc[-1][["s1", "S3", "u_equivalent"]].isna().all()
    # the parts add up to the force (no actuator chain: u is the commanded force)
    parts = live[["u_equivalent", "u_switching", "u_compensator"]].sum(axis=1)
    np.testing.assert_allclose(parts, live["u"], rtol=1e-12, atol=1e-9)


def cli_error(*args) -> str:
    done = run_cli(*args)
    assert done.returncode == 2, (done.stdout, done.stderr)
    return " ".join(done.stderr.removeprefix("error:").split())


@pytest.mark.parametrize("overrides", [["controller.kk=1"], ["timing.timestep=-1"], ["controller.c=[1,2]"]])
def test_errors_are_the_commands_exit_2(overrides):
    want = cli_error("run", FIG3, "--set", overrides[0], "--record", "none")
    with pytest.raises(hsmc_mj.ScenarioError) as info:
        hsmc_mj.run(FIG3, overrides)
    assert " ".join(str(info.value).split()) == want
    assert info.value.exit_code == 2 and isinstance(info.value, hsmc_mj.HsmcError)


def test_a_missing_file_and_a_bad_record_option_raise(tmp_path):
    with pytest.raises(hsmc_mj.ScenarioError, match="does not exist"):
        hsmc_mj.run(tmp_path / "nothing.yaml")
    with pytest.raises(hsmc_mj.ScenarioError, match="expected rrd,mcap, rrd, mcap or none"):
        hsmc_mj.run(FIG3, ["timing.duration=0.01"], record="png")
    assert not list(tmp_path.iterdir())


def test_a_mapping_runs_like_its_file(tmp_path, monkeypatch):
    monkeypatch.chdir(ROOT)  # a mapping's relative extends resolves from the working folder
    mapping = {"extends": "scenarios/paper_fig3.yaml", "timing": {"duration": 0.2}}
    path = tmp_path / "mine.yaml"
    path.write_text(yaml.safe_dump({**mapping, "extends": str(FIG3)}))
    from_map = hsmc_mj.run(mapping)
    from_file = hsmc_mj.run(path)
    assert from_map.trajectory.equals(from_file.trajectory)
    with pytest.raises(hsmc_mj.ScenarioError, match=r"^<scenario mapping>: timing.dt: unknown key"):
        hsmc_mj.run({"timing": {"dt": 1}})


def test_a_recording_loads_back_as_the_trajectory(tmp_path):
    report = hsmc_mj.run(FIG3, REALISTIC, record="rrd,mcap", out=tmp_path)
    assert sorted(p.suffix for p in report.recordings) == [".mcap", ".rrd"]
    assert all(p.parent == tmp_path for p in report.recordings)
    want = report.trajectory
    for path in report.recordings:
        rec = hsmc_mj.load(path)
        got = rec.to_pandas()
        assert list(got.columns) == list(want.columns), path
        assert got.index.name == "step" and got.index[0] == 0 and got.index[-2] == len(want) - 2
        # the signals bit for bit; t within a nanosecond (the .rrd's timeline is integer ns)
        signals = [c for c in want.columns if c != "t"]
        assert np.array_equal(got[signals].to_numpy(), want[signals].to_numpy(), equal_nan=True), path
        np.testing.assert_allclose(got["t"], want["t"], rtol=0, atol=1e-9)
        assert rec.meta["passed"] == report.passed
    with pytest.raises(hsmc_mj.RecordingError, match="empty"):
        (tmp_path / "empty.rrd").write_bytes(b"")
        hsmc_mj.load(tmp_path / "empty.rrd")


def test_a_study_loads_as_its_rows(tmp_path):
    import pyarrow.parquet as pq

    study = {"name": "small", "base": str(FIG3), "seed": 3, "set": {"timing.duration": 0.3, "expect": {}},
             "axes": [{"key": "controller.compensator", "values": ["robust", "none"]},
                      {"key": "controller.k", "values": [1.5, 3.0]}]}
    path = tmp_path / "small.yaml"
    path.write_text(yaml.safe_dump(study))
    done = run_cli("sweep", path, "--out", tmp_path / "out", "--jobs", "1")
    assert done.returncode in (0, 1), done.stderr
    frame = hsmc_mj.load_study(tmp_path / "out")
    table = pq.read_table(tmp_path / "out" / "runs").to_pandas().sort_values("index").reset_index(drop=True)
    assert len(frame) == 4 and list(frame["index"]) == [0, 1, 2, 3]
    assert list(frame.columns) == list(table.columns)
    def records(df):  # missing values (NA, NaN, None) alike, every other value exactly
        return df.astype(object).where(df.notna(), None).to_dict("records")

    assert records(frame) == records(table)
    assert frame["status"].tolist() == ["completed"] * 4 and frame["seed"].nunique() == 4
    with pytest.raises(hsmc_mj.ScenarioError, match="holds no study"):
        hsmc_mj.load_study(tmp_path)


# -- the arguments, checked where they come in (a clear error naming the argument) -------------

SHORT = "timing.duration=0.01"


def test_one_override_string_is_one_assignment_and_a_bad_item_is_named():
    one = hsmc_mj.run(FIG3, SHORT)
    assert one.trajectory.equals(hsmc_mj.run(FIG3, [SHORT]).trajectory)
    assert one.trajectory["t"].iloc[-1] == pytest.approx(0.01)
    assert hsmc_mj.run(FIG3, (SHORT, "seed=7")).raw.setup.scenario.seed == 7  # any sequence of strings
    with pytest.raises(TypeError, match=r"^hsmc_mj.run: overrides\[1\]: expected a 'key.path=value' string, got int 5"):
        hsmc_mj.run(FIG3, [SHORT, 5])
    with pytest.raises(TypeError, match=r"^hsmc_mj.run: overrides: expected a list of 'key.path=value' strings"):
        hsmc_mj.run(FIG3, {"timing.duration": 0.01})
    with pytest.raises(TypeError, match=r"^hsmc_mj.run: scenario: expected a scenario file's path"):
        hsmc_mj.run(42)


def test_record_takes_none_a_string_or_a_list_of_formats(tmp_path):
    assert hsmc_mj.run(FIG3, [SHORT], record=None, out=tmp_path / "none").recordings == []
    assert hsmc_mj.run(FIG3, [SHORT], record=[], out=tmp_path / "none").recordings == []
    assert not (tmp_path / "none").exists()
    listed = hsmc_mj.run(FIG3, [SHORT], record=["mcap", "rrd"], out=tmp_path / "list").recordings
    assert sorted(p.suffix for p in listed) == [".mcap", ".rrd"]
    assert [p.suffix for p in hsmc_mj.run(FIG3, [SHORT], record=("mcap",), out=tmp_path / "t").recordings] == [".mcap"]
    with pytest.raises(hsmc_mj.ScenarioError, match=r"^hsmc_mj.run: record: expected rrd,mcap, rrd, mcap or none") as info:
        hsmc_mj.run(FIG3, [SHORT], record=["rrd", "png"], out=tmp_path / "bad")
    assert info.value.key == "record"
    for bad, where in ((5, "record"), (["rrd", 1], r"record\[1\]")):
        with pytest.raises(TypeError, match=rf"^hsmc_mj.run: {where}: expected"):
            hsmc_mj.run(FIG3, [SHORT], record=bad, out=tmp_path / "bad")
    with pytest.raises(TypeError, match=r"^hsmc_mj.run: out: expected a path"):
        hsmc_mj.run(FIG3, [SHORT], record="mcap", out=3)
    assert not (tmp_path / "bad").exists()


def test_log_every_is_a_whole_number_of_at_least_one(tmp_path):
    rec = hsmc_mj.run(FIG3, [SHORT], record="mcap", out=tmp_path, log_every=np.int64(2)).recordings[0]
    assert hsmc_mj.load(rec).meta["log_every"] == 2
    for bad in ("2", 2.9, 2.0, True, [2]):
        with pytest.raises(TypeError, match=r"^hsmc_mj.run: log_every: expected a whole number >= 1"):
            hsmc_mj.run(FIG3, [SHORT], record="mcap", out=tmp_path / "bad", log_every=bad)
    with pytest.raises(hsmc_mj.ScenarioError, match=r"^hsmc_mj.run: log_every: expected a whole number >= 1, got 0"):
        hsmc_mj.run(FIG3, [SHORT], record="mcap", out=tmp_path / "bad", log_every=0)
    assert not (tmp_path / "bad").exists()


# -- a scenario mapping: named <scenario mapping>, its relative paths from the working folder ---

def test_a_mappings_source_is_named_as_the_mapping_everywhere(tmp_path, monkeypatch):
    monkeypatch.chdir(ROOT)
    report = hsmc_mj.run({"extends": "scenarios/paper_fig3.yaml", "timing": {"duration": 0.02}},
                         record="rrd,mcap", out=tmp_path)
    assert report.to_json()["source"] == "<scenario mapping>"
    assert sorted(p.suffix for p in report.recordings) == [".mcap", ".rrd"]
    for path in report.recordings:
        assert hsmc_mj.load(path).meta["source"] == "<scenario mapping>", path


def test_a_mappings_relative_paths_resolve_from_the_working_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "mymodels").mkdir()
    model = ROOT / "models" / "cart_double_pendulum.xml"
    (tmp_path / "mymodels" / "mine.xml").write_bytes(model.read_bytes())
    mine = hsmc_mj.run({"extends": str(FIG3), "timing": {"duration": 0.02}, "plant": {"model": "mymodels/mine.xml"}})
    assert mine.status == "completed"
    assert mine.raw.setup.scenario.plant.model == str(tmp_path / "mymodels" / "mine.xml")  # absolute: replayable
    with pytest.raises(hsmc_mj.ScenarioError) as info:
        hsmc_mj.run({"extends": str(FIG3), "plant": {"model": "mymodels/nope.xml"}})
    message = str(info.value)
    assert message.startswith("<scenario mapping>: plant.model: model file 'mymodels/nope.xml' not found")
    assert f"looked relative to {tmp_path}" in message and "hsmc-mj-" not in message


def test_numpy_values_in_a_mapping_are_their_plain_numbers_and_other_objects_are_named(monkeypatch):
    monkeypatch.chdir(ROOT)
    plain = {"extends": "scenarios/paper_fig3.yaml", "timing": {"duration": 0.02}, "controller": {"k": 3.0},
             "initial_state": [0.5, 0.0, 0.2, 0.0, 0.0, 0.0]}
    numpy = {**plain, "timing": {"duration": np.float32(0.02).item()}, "controller": {"k": np.float64(3.0)},
             "initial_state": np.array(plain["initial_state"]), "seed": np.int64(0)}
    assert hsmc_mj.run(numpy).trajectory.equals(hsmc_mj.run({**plain, "seed": 0}).trajectory)
    with pytest.raises(hsmc_mj.ScenarioError, match=r"^<scenario mapping>: controller.c\[1\]: expected plain data"):
        hsmc_mj.run({**plain, "controller": {"c": [1.0, object(), 2.0]}})


def test_dir_lists_the_lazily_imported_names():
    names = dir(hsmc_mj)
    for name in ("run", "load", "load_study", "Report", "make_env", "scenario_policy", "ScenarioError",
                 "HsmcError", "RecordingError", "ControllerContext", "CompiledLaw", "LAW_OK", "register",
                 "ackermann_surface", "gains_from_surface"):
        assert name in names, name
        assert getattr(hsmc_mj, name) is not None


# -- load_study: a study that is not whole says so ---------------------------------------------

def test_a_short_or_damaged_study_is_said_to_be_so(tmp_path):
    import shutil
    import warnings

    import pyarrow.parquet as pq

    study = {"name": "pair", "base": str(FIG3), "seed": 3, "set": {"timing.duration": 0.05, "expect": {}},
             "axes": [{"key": "controller.k", "values": [1.5, 3.0]}]}
    (tmp_path / "pair.yaml").write_text(yaml.safe_dump(study))
    out = tmp_path / "out"
    done = run_cli("sweep", tmp_path / "pair.yaml", "--out", out, "--jobs", "1", "--format", "parquet")
    assert done.returncode in (0, 1), done.stderr
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a whole study: no warning
        whole = hsmc_mj.load_study(out)
    assert len(whole) == 2 and whole.attrs == {"planned": 2, "complete": True}
    # an interrupted study: one of its two runs on disk
    short = tmp_path / "short"
    shutil.copytree(out, short)
    (part,) = (short / "runs").glob("part-*")
    table = pq.read_table(part)
    part.unlink()
    pq.write_table(table.slice(0, 1), part)
    with pytest.warns(UserWarning, match=r"the study is not complete: 1 of its 2 planned runs are on disk"):
        frame = hsmc_mj.load_study(short)
    assert len(frame) == 1 and frame.attrs == {"planned": 2, "complete": False}
    # its results folder gone: an error, not an empty frame
    shutil.rmtree(short / "runs")
    with pytest.raises(hsmc_mj.ScenarioError, match=r"runs: the study's results folder is missing \(study.json plans 2 runs\)"):
        hsmc_mj.load_study(short)
    with pytest.raises(hsmc_mj.ScenarioError, match=r"study.json: is a file, not a study's folder .*pass the folder that holds it"):
        hsmc_mj.load_study(out / "study.json")
    with pytest.raises(hsmc_mj.ScenarioError, match=r"nowhere: does not exist"):
        hsmc_mj.load_study(tmp_path / "nowhere")
