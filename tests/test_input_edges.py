"""Input at the edges of what is valid, through the real CLI (the contract of
tests/test_hostile_input.py: exit 2, one paragraph naming the option or the key and what was
expected, no traceback, bounded time and memory):

* a real-time factor too small to ever finish a run (``--realtime 1e-300``);
* an empty path option (``--out ''``), which typer's Path type reads as the working folder;
* a plug-in controller's target that is not of the form file.py:Class or module:Class
  (``p.py:``, which YAML reads as a mapping, or ``p.py:Base:extra``);
* a mapping key that YAML 1.1 reads as a boolean (``timing: {yes: 1}``), a number or null;
* a plug-in class whose ``Config`` is not a pydantic model (``Config = 42``);
* a description with a control character (ESC) other than newline and tab.
"""

from __future__ import annotations

import pytest

from hsmc_mj.cli.live import realtime_factor
from hsmc_mj.errors import ScenarioError

from conftest import SCENARIOS
from test_hostile_input import assert_clear_error, bounded_cli

FIG3 = SCENARIOS / "paper_fig3.yaml"
SHORT = ["--set", "timing.duration=0.01", "--set", "expect={}"]

PLUGIN = """\
class Law:
    def __init__(self, context, **params):
        pass

    def compute(self, x, f, b):
        return 0.0


class NotAModel(Law):
    Config = 42


class PlainConfig(Law):
    class Config:
        gain: float = 1.0
"""


def _plugin_scenario(tmp_path, target: str = "p.py:Law", params: str = "{}"):
    (tmp_path / "p.py").write_text(PLUGIN)
    path = tmp_path / "plug.yaml"
    path.write_text(f"extends: {FIG3}\ncontroller: {{type: python, target: \"{target}\", params: {params}}}\n")
    return path


# ---------------------------------------------------------------------------------------------
# --realtime: at least 1e-6


@pytest.mark.parametrize("args, option, got", [
    (["--realtime", "1e-300"], "--realtime", "got 1e-300"),  # each 1 ms step would take 1e297 s
    (["--realtime-factor=9.9e-7"], "--realtime-factor", "got 9.9e-07"),
])
def test_a_realtime_factor_below_the_bound_is_refused_at_once(args, option, got):
    proc = bounded_cli("run", FIG3, "--record", "none", *args, timeout=60)
    assert_clear_error(proc, option, "at least 1e-06", got)


def test_view_refuses_a_realtime_factor_below_the_bound_before_it_needs_a_display():
    proc = bounded_cli("view", FIG3, "--record", "none", "--realtime-factor", "1e-300", timeout=60,
                       env={"DISPLAY": "", "WAYLAND_DISPLAY": ""})
    assert_clear_error(proc, "--realtime-factor", "at least 1e-06")


def test_the_realtime_bound_is_inclusive():
    """1e-6 itself paces (the stop tests run at it: tests/test_stops.py, test_command_stops.py)."""
    assert realtime_factor(True, 1e-6) == 1e-6
    with pytest.raises(ScenarioError, match="at least 1e-06"):
        realtime_factor(True, 0.99e-6)


# ---------------------------------------------------------------------------------------------
# an empty path option


@pytest.fixture
def tiny_study(tmp_path):
    path = tmp_path / "inputs" / "tiny.yaml"
    path.parent.mkdir()
    path.write_text(f"name: tiny\nbase: {FIG3}\nset:\n  expect: {{}}\n  timing.duration: 0.01\n"
                    "success:\n  status: completed\naxes:\n  - {key: seed, range: {start: 0, stop: 1}}\n")
    return path


@pytest.mark.parametrize("command, option", [
    (["sweep", "{study}", "--jobs", "1", "--no-progress", "--out", ""], "--out"),
    (["sweep", "{study}", "--jobs", "1", "--no-progress", "--out="], "--out"),
    (["sweep", "{study}", "--jobs", "1", "--no-progress", "--figure", ""], "--figure"),
    (["tune", "{study}", "--jobs", "1", "--out", ""], "--out"),
    (["run", str(FIG3), *SHORT, "--out", ""], "--out"),
    (["run", str(FIG3), *SHORT, "--record", "none", "--json", ""], "--json"),
    (["run", str(FIG3), *SHORT, "--record", "none", "--trajectory", ""], "--trajectory"),
    (["check", str(FIG3), "--json", ""], "--json"),
    (["plot", "none.rrd", "--out", ""], "--out"),
    (["report", "--scenarios", "none", "--recordings", ""], "--recordings"),
], ids=["sweep-out", "sweep-out=", "sweep-figure", "tune-out", "run-out", "run-json", "run-trajectory", "check-json",
        "plot-out", "report-recordings"])
def test_an_empty_path_option_is_refused_and_nothing_is_written(tmp_path, tiny_study, command, option):
    """``Path('')`` is ``Path('.')``: an empty --out would write the study (or the recordings)
    into the working folder. Refused while the command line is parsed, before anything runs."""
    work = tmp_path / "work"
    work.mkdir()
    args = [str(tiny_study) if a == "{study}" else a for a in command]
    proc = bounded_cli(*args, cwd=work, timeout=120)
    assert_clear_error(proc, f"{option}: an empty path; expected")
    assert list(work.iterdir()) == []


def test_an_empty_folder_argument_of_runs_is_refused(tmp_path):
    """The positional FOLDER of ``runs`` too: '' listed the working folder as '.'."""
    proc = bounded_cli("runs", "", cwd=tmp_path, timeout=120)
    assert_clear_error(proc, "FOLDER: an empty path; expected")
    listed = bounded_cli("runs", ".", cwd=tmp_path, timeout=120)
    assert listed.returncode == 0 and "no recordings in ." in listed.stdout, listed.stdout + listed.stderr


def test_an_explicit_dot_is_still_the_working_folder(tmp_path):
    proc = bounded_cli("run", FIG3, *SHORT, "--record", "rrd", "--out", ".", "-q", cwd=tmp_path, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert [p.suffix for p in tmp_path.iterdir()] == [".rrd"]


# ---------------------------------------------------------------------------------------------
# a plug-in's target and its Config


@pytest.mark.parametrize("target, said", [
    ("p.py:", "YAML read it as the mapping {'p.py': None}"),  # --set reads the value as YAML
    ("p.py:Law:extra", "one colon, before the class's name"),  # was: no module named 'p'
    ("pkg.mod:A:b", "got 'pkg.mod:A:b'"),  # quoted as written (rich printed ':A:' as an emoji)
])
def test_a_malformed_plugin_target_says_which_form_is_expected(tmp_path, target, said):
    path = _plugin_scenario(tmp_path)
    proc = bounded_cli("validate", path, "--set", f"controller.target={target}", timeout=60)
    assert_clear_error(proc, "controller.target:", "expected file.py:ClassName", "package.module:ClassName", said)


def test_a_target_ending_in_a_colon_in_the_file_says_so_too(tmp_path):
    path = tmp_path / "plug.yaml"
    path.write_text(f"extends: {FIG3}\ncontroller:\n  type: python\n  target: {{p.py: }}\n")
    proc = bounded_cli("validate", path, timeout=60)
    assert_clear_error(proc, "plug.yaml: controller.target:", "expected file.py:ClassName", "the class's name")


def test_a_target_with_a_colon_in_its_folder_still_names_the_file(tmp_path):
    """Only a colon after the file (or in a module's name) is refused: a folder may hold one."""
    folder = tmp_path / "run:1"
    folder.mkdir()
    (folder / "p.py").write_text(PLUGIN)
    path = _plugin_scenario(tmp_path, target="run:1/p.py:Law")
    proc = bounded_cli("validate", path, timeout=60)
    assert proc.returncode == 0, proc.stdout + proc.stderr


@pytest.mark.parametrize("target, what", [
    ("p.py:NotAModel", "its Config is the int 42"),
    ("p.py:PlainConfig", "its Config is the class Config"),
])
def test_a_plugin_config_that_is_not_a_pydantic_model_is_an_error(tmp_path, target, what):
    path = _plugin_scenario(tmp_path, target=target, params="{gain: 2}")
    proc = bounded_cli("validate", path, timeout=60)
    assert_clear_error(proc, "controller.target:", f"plug-in controller {target}", what,
                       "must be a subclass of pydantic.BaseModel")


# ---------------------------------------------------------------------------------------------
# keys that YAML does not read as text


@pytest.mark.parametrize("text, key, read", [
    ("timing: {yes: 1}\n", "timing:", "the boolean true"),
    ("timing:\n  off: 1\n", "timing:", "the boolean false"),
    ("timing: {3: 1}\n", "timing:", "the number 3"),
    ("timing: {~: 1}\n", "timing:", "null"),
    ("yes: 1\n", "top level", "the boolean true"),
])
def test_a_key_yaml_reads_as_a_boolean_or_number_is_named_as_such(tmp_path, text, key, read):
    path = tmp_path / "keys.yaml"
    path.write_text(f"extends: {FIG3}\n{text}")
    proc = bounded_cli("validate", path, timeout=60)
    err = assert_clear_error(proc, key, f"a key that YAML read as {read}", "not as a name")
    assert "timing.1" not in err and "timing.3" not in err and "True:" not in err
    if key == "timing:":
        assert "allowed keys here: timestep" in err


def test_a_boolean_key_from_set_is_named_as_such(tmp_path):
    path = _plugin_scenario(tmp_path)
    proc = bounded_cli("validate", path, "--set", "controller.params={on: 1}", timeout=60)
    err = assert_clear_error(proc, "--set controller.params={on: 1}", "controller.params:",
                             "a key that YAML read as the boolean true")
    assert "controller.params.1" not in err


# ---------------------------------------------------------------------------------------------
# a description's control characters


def test_a_description_with_a_control_character_is_refused_from_set_and_from_the_file(tmp_path):
    proc = bounded_cli("validate", FIG3, "--set", "description=\x1b[31mred", timeout=60)
    assert_clear_error(proc, "description:", "control characters", "#x001b")
    path = tmp_path / "described.yaml"
    path.write_text(f'extends: {FIG3}\ndescription: "red \\e[31m here"\n')
    assert_clear_error(bounded_cli("validate", path, timeout=60), "described.yaml: description:", "#x001b at character 5")


def test_a_description_may_hold_newlines_and_tabs(tmp_path):
    path = tmp_path / "described.yaml"
    path.write_text(f'extends: {FIG3}\ndescription: "two\\tcolumns\\nand a second line"\n')
    proc = bounded_cli("validate", path, timeout=60)
    assert proc.returncode == 0, proc.stdout + proc.stderr
