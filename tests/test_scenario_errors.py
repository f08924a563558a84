"""Bad input: a one-paragraph message naming the file, the key and what was expected; exit 2;
no traceback. A control law undefined at run time: exit 1 with the summary and JSON written."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from hsmc_mj.scenario.expr import ExpressionError, parse_number

from conftest import DATA, MODEL, SCENARIOS


def write(tmp_path: Path, text: str, name: str = "bad.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    shutil.copy(MODEL, tmp_path / "cart_double_pendulum.xml")
    return path


def assert_invalid(proc, path: Path, key: str, *fragments: str):
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    err = " ".join(proc.stderr.split())  # rich may wrap the paragraph
    assert "Traceback" not in proc.stderr + proc.stdout
    assert str(path) in err or path.name in err, err
    assert key in err, err
    for fragment in fragments:
        assert fragment in err, (fragment, err)
    return err


CASES = [
    ("typo in a key", "controller:\n  type: hsmc\n  kk: 2\n", "controller.kk", ["unknown key", "allowed keys here", "k,"]),
    ("typo at top level", "intial_state: [0, 0, 0, 0, 0, 0]\n", "intial_state", ["unknown key", "initial_state"]),
    ("wrong type", "timing:\n  duration: ten\n", "timing.duration", ["number"]),
    ("negative timestep", "timing:\n  timestep: -1e-3\n", "timing.timestep", ["greater than 0"]),
    ("an empty window", "timing:\n  keep_rows: 0\n", "timing.keep_rows", ["greater than or equal to 1"]),
    ("unknown rate source", "sensors:\n  rates: tacho\n", "sensors.rates", ["'true' or 'difference'"]),
    ("negative rate filter", "sensors:\n  rates: difference\n  rate_filter: -1e-3\n", "sensors.rate_filter", ["greater than or equal to 0"]),
    ("gain vector of the wrong length", "controller:\n  c: [184.26, 15.96]\n", "controller.c", ["expected 3 values", "got 2"]),
    ("lambdas of the wrong length", "controller:\n  lambdas: [0.45]\n", "controller.lambdas", ["expected 2 values"]),
    ("ordering misses a subsystem", "controller:\n  ordering: [lower, cart]\n", "controller.ordering", ["missing ['upper']"]),
    ("ordering names an unknown subsystem", "controller:\n  ordering: [lower, upper, trolley]\n", "controller.ordering", ["unknown ['trolley']"]),
    ("unparseable angle", "initial_state: [pi/6, 0, pie/18, 0, 0, 0]\n", "initial_state.2", ["unknown name 'pie'"]),
    ("an angle that is code", "initial_state: [__import__('os'), 0, 0, 0, 0, 0]\n", "initial_state.0", ["not allowed"]),
    ("initial state of the wrong length", "initial_state: [0.1, 0, 0]\n", "initial_state", ["expected 6 values"]),
    ("missing model file", "plant:\n  model: nowhere.xml\n", "plant.model", ["not found"]),
    ("unknown controller type", "controller:\n  type: pid\n", "controller", ["unknown type 'pid'"]),
    ("unknown metric in expect", "expect:\n  settle_time.x9: {lt: 5}\n", "expect.settle_time.x9", ["unknown metric"]),
    ("unknown comparison", "expect:\n  max_abs_u: {less: 5}\n", "expect.max_abs_u", ["unknown comparison"]),
    ("control period not a multiple", "timing:\n  control_period: 1.5e-3\n", "timing", ["whole multiple"]),
    ("single layer without a surface", "controller:\n  type: single_layer\n", "controller", ["exactly one of"]),
    ("wrong number of poles", "controller:\n  type: single_layer\n  poles: [-1, -2]\n", "controller.poles", ["expected 5"]),
    ("disturbance vector of the wrong length", "disturbance:\n  terms:\n    - {type: constant, value: [1, 2]}\n", "disturbance.terms.0.value", ["expected 3 values"]),
    ("not YAML", "controller: [unclosed\n", "line", ["not valid YAML"]),
    ("limits on an unknown state", "limits: {x8: 1}\n", "limits.x8", ["state name"]),
]


@pytest.mark.parametrize("text, key, fragments", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_scenario_is_exit_2_with_a_clear_message(tmp_path, cli, text, key, fragments):
    path = write(tmp_path, "plant:\n  model: cart_double_pendulum.xml\n" + text if "plant" not in text else text)
    assert_invalid(cli("run", path), path, key, *fragments)


def test_validate_reports_the_same_errors(tmp_path, cli):
    path = write(tmp_path, "plant:\n  model: cart_double_pendulum.xml\ncontroller:\n  c: [1, 2]\n")
    assert_invalid(cli("validate", path), path, "controller.c", "expected 3 values")
    ok = cli("validate", SCENARIOS / "paper_fig3.yaml")
    assert ok.returncode == 0 and "ok" in ok.stdout


def test_negative_mass_in_the_model_is_exit_2(tmp_path, cli):
    path = write(tmp_path, f"plant:\n  model: {DATA / 'negative_mass.xml'}\n")
    err = assert_invalid(cli("validate", path), path, "plant.model", "negative_mass.xml", "MuJoCo cannot load")
    assert "mass" in err


def test_a_model_with_two_actuators_is_exit_2(tmp_path, cli):
    path = write(tmp_path, f"plant:\n  model: {DATA / 'two_actuators.xml'}\n")
    assert_invalid(cli("validate", path), path, "plant.model", "2 actuators")


def test_bad_override_is_exit_2(cli):
    path = SCENARIOS / "paper_fig3.yaml"
    assert_invalid(cli("run", path, "--set", "controller.k=-1"), path, "controller.k", "greater than 0")
    assert_invalid(cli("run", path, "--set", "timing.durration=1"), path, "timing.durration", "unknown key")


def test_missing_scenario_file_is_exit_2(tmp_path, cli):
    proc = cli("run", tmp_path / "nope.yaml")
    assert proc.returncode == 2 and "does not exist" in proc.stderr and "Traceback" not in proc.stderr


def test_extends_a_missing_base_is_exit_2(tmp_path, cli):
    path = write(tmp_path, "extends: base_that_is_not_there.yaml\n")
    proc = cli("validate", path)
    assert proc.returncode == 2 and "base_that_is_not_there.yaml" in proc.stderr


def test_vanishing_b_ends_the_run_as_failed_with_exit_1(tmp_path, cli):
    out = tmp_path / "report.json"
    proc = cli("run", DATA / "horizontal.yaml", "--json", out, "--out", tmp_path)
    assert proc.returncode == 1, proc.stderr
    assert "Traceback" not in proc.stderr + proc.stdout
    assert "failed" in proc.stdout and "b_i" in " ".join(proc.stdout.split())
    report = json.loads(out.read_text())
    assert report["status"] == "failed" and report["passed"] is False
    assert report["end_time"] == 0.0 and "undefined" in report["reason"]
    assert len(report["final_state"]) == 4


def test_expression_parser():
    import math

    assert parse_number("pi/6") == pytest.approx(math.pi / 6)
    assert parse_number("-pi/36") == pytest.approx(-math.pi / 36)
    assert parse_number("2*(1+0.5)**2") == pytest.approx(4.5)
    assert parse_number("10*deg") == pytest.approx(math.pi / 18)
    assert parse_number(3) == 3.0
    for bad in ("pi/0", "pie", "__import__('os').system('true')", "(1).real", "[1]", "1e400*1e400", "9**9**9", ""):
        with pytest.raises(ExpressionError):
            parse_number(bad)
