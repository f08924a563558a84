"""Names are names (issue 23 part 3): a study's ``name:`` never leaves its results folder, two
outputs never share a file, a key given twice in any YAML is an error naming both lines, and
``--set`` of a key that cannot be overridden is refused. Each case is exit 2 with one paragraph,
and, where a file could have been written, the file system shows nothing was.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from hsmc_mj.errors import ScenarioError
from hsmc_mj.scenario.runner import prepare
from hsmc_mj.studies.schema import load_study

from conftest import SCENARIOS
from test_hostile_input import assert_clear_error, bounded_cli

FIG3 = SCENARIOS / "paper_fig3.yaml"


def _study(tmp_path: Path, name: str) -> Path:
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump({"name": name, "base": str(FIG3), "set": {"timing.duration": 0.01, "expect": {}},
                                    "axes": [{"key": "seed", "values": [1]}]}))
    return path


#: names that would write outside study-results/ (or into a hidden folder) if used as a path
ESCAPING_NAMES = ["/abs/victim", "../../x", "a/b", "..", ".", ".hidden", "a\\b", "", "x\x00y", "a" * 200, " lead"]


@pytest.mark.parametrize("name", ESCAPING_NAMES, ids=lambda n: repr(n)[:20])
def test_a_study_name_that_is_not_one_folder_name_is_refused(tmp_path, name):
    with pytest.raises(ScenarioError) as info:
        load_study(_study(tmp_path, name))
    assert info.value.key == "name" and "--out" in str(info.value)


def test_an_absolute_study_name_writes_nothing_there_through_the_cli(tmp_path):
    """The issue's case: ``name: /abs/victim`` overwrote that folder's summary.md."""
    victim = tmp_path / "victim"
    victim.mkdir()
    (victim / "summary.md").write_text("the user's own notes\n")
    work = tmp_path / "work"
    work.mkdir()
    study = _study(work, str(victim))
    assert_clear_error(bounded_cli("sweep", study, "--jobs", "1", "--no-progress", cwd=work), "name", str(victim))
    assert (victim / "summary.md").read_text() == "the user's own notes\n"
    assert sorted(p.name for p in victim.iterdir()) == ["summary.md"]
    assert not (work / "study-results").exists()


@pytest.mark.parametrize("name", ["sweep-1_a.b", "my study", "étude"])
def test_a_plain_name_still_names_the_folder(tmp_path, name):
    study, _ = load_study(_study(tmp_path, name))
    assert study.name == name


DUPLICATES = {  # name -> (YAML text, duplicated key, first line, second line)
    "a top-level section twice": ("name: d\ntiming:\n  duration: 1\nseed: 2\ntiming:\n  timestep: 0.002\n", "timing", 2, 5),
    "a key twice in a flow mapping": ("controller: {type: hsmc, k: 1.5, k: 50}\n", "k", 1, 1),
    "a key twice three levels down": ("disturbance:\n  terms:\n    - type: eq39\n      amplitude: 1\n"
                                      "      amplitude: 2\n", "amplitude", 4, 5),
}


@pytest.mark.parametrize("case", sorted(DUPLICATES))
def test_a_key_given_twice_in_a_scenario_names_both_lines(tmp_path, case):
    text, key, first, second = DUPLICATES[case]
    path = tmp_path / "dup.yaml"
    path.write_text(text)
    with pytest.raises(ScenarioError) as info:
        prepare(path, [])
    message = str(info.value)
    assert f"'{key}' is given twice" in message
    assert f"line {first}," in message and f"line {second}," in message


@pytest.mark.parametrize("keys, read", [("yes, on", "the boolean true"), ("1, 0x1", "the number 1"),
                                        ("null, ~", "null")])
def test_two_keys_yaml_reads_as_one_are_given_twice(tmp_path, keys, read):
    """``{yes: 1, on: 2}``: YAML reads both keys as true, and one value was lost silently."""
    a, b = keys.split(", ")
    path = tmp_path / "dup.yaml"
    path.write_text(f"name: d\ntiming: {{{a}: 1, {b}: 2}}\n")
    with pytest.raises(ScenarioError) as info:
        prepare(path, [])
    message = str(info.value)
    assert f"the keys '{a}' and '{b}' are one key to YAML (both read as {read})" in message, message
    assert "line 2, column 10" in message and "line 2," in message


def test_a_key_given_twice_in_an_extends_base_names_the_base(tmp_path):
    (tmp_path / "_base.yaml").write_text("seed: 1\nseed: 2\n")
    (tmp_path / "v.yaml").write_text("extends: _base.yaml\n")
    with pytest.raises(ScenarioError) as info:
        prepare(tmp_path / "v.yaml", [])
    assert "_base.yaml" in str(info.value) and "'seed' is given twice" in str(info.value)


def test_a_key_given_twice_in_a_study_through_the_cli(tmp_path):
    study = tmp_path / "s.yaml"
    study.write_text(f"name: s\nbase: {FIG3}\nset:\n  timing.duration: 0.01\n  timing.duration: 0.02\n")
    assert_clear_error(bounded_cli("sweep", study, "--no-progress", cwd=tmp_path),
                       "s.yaml", "'timing.duration' is given twice", "line 4,", "line 5,")
    assert not (tmp_path / "study-results").exists()


def test_a_key_given_twice_in_a_set_value(tmp_path):
    with pytest.raises(ScenarioError) as info:
        prepare(FIG3, ["controller={type: hsmc, type: lqr}"])
    assert str(info.value).startswith("--set") and "'type' is given twice" in str(info.value)


def test_yaml_merge_keys_are_not_duplicates(tmp_path):
    """``<<: *base`` then a key of its own is YAML's way to override: not a duplicate."""
    path = tmp_path / "m.yaml"
    path.write_text("timing:\n  <<: {duration: 1.0, timestep: 0.001}\n  duration: 0.5\n")
    scenario = prepare(path, [])[0].scenario
    assert scenario.timing.duration == 0.5 and scenario.timing.timestep == 0.001


def test_set_extends_is_refused_not_ignored(tmp_path):
    other = tmp_path / "other.yaml"
    other.write_text("seed: 99\n")
    proc = bounded_cli("validate", FIG3, "--set", f"extends={other}", cwd=tmp_path)
    assert_clear_error(proc, "--set extends=", "cannot be overridden")


def test_two_outputs_on_one_path_are_refused_before_the_run(tmp_path):
    out = tmp_path / "x"
    proc = bounded_cli("run", FIG3, "--set", "timing.duration=0.01", "--record", "none",
                       "--json", out, "--trajectory", tmp_path / "sub" / ".." / "x", cwd=tmp_path)
    assert_clear_error(proc, "--trajectory", "also the file of --json")
    assert not out.exists()


def test_two_outputs_through_a_symlink_are_refused(tmp_path):
    (tmp_path / "real.json").write_text("{}")
    (tmp_path / "link.csv").symlink_to(tmp_path / "real.json")
    proc = bounded_cli("run", FIG3, "--set", "timing.duration=0.01", "--record", "none",
                       "--json", tmp_path / "real.json", "--trajectory", tmp_path / "link.csv", cwd=tmp_path)
    assert_clear_error(proc, "also the file of --json")
    assert json.loads((tmp_path / "real.json").read_text()) == {}


@pytest.mark.parametrize("command", ["run", "check"])
def test_json_onto_the_scenario_file_itself_is_refused(tmp_path, command):
    scenario = tmp_path / "s.yaml"
    scenario.write_text(FIG3.read_text())
    before = scenario.read_bytes()
    args = (command, scenario, "--set", "timing.duration=0.01") + (("--record", "none") if command == "run" else ())
    assert_clear_error(bounded_cli(*args, "--json", tmp_path / "." / "s.yaml", cwd=tmp_path),
                       "--json", "also the file of the scenario file")
    assert scenario.read_bytes() == before
