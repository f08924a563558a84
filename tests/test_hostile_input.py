"""Hostile input: every bad file, value or environment is a clear error in bounded time and memory.

Each case is one of the classes of issue 11 section 5: unreadable files (binary, non-UTF-8,
devices, folders, FIFOs) as the scenario, its ``extends:`` base or its model; YAML alias bombs
and nesting; numbers that overflow or make no sense; runs and studies too large for memory;
invalid ``expect:`` values; ``--set`` typos; and the terminal (ASCII encoding, a closed pipe,
MuJoCo's log file). The contract, asserted for each: exit code 2 (ScenarioError in process), a
one-paragraph message naming the file (or ``--set``) and the key, no traceback, no "internal
error". The CLI cases run under an address-space limit (RLIMIT_AS, 4 GiB) and a timeout, so a
case that regresses to unbounded memory or time fails instead of taking the machine down.

Every hostile file is generated in tmp_path.
"""

from __future__ import annotations

import json
import os
import re
import resource
import subprocess
from pathlib import Path

import pytest

from hsmc_mj.errors import ScenarioError
from hsmc_mj.scenario.runner import prepare

from conftest import MODEL, SCENARIOS, hsmc_mj_command

FIG3 = SCENARIOS / "paper_fig3.yaml"
MEMORY_LIMIT = 4 << 30  # bytes of address space a CLI case may reserve
TIMEOUT = 120  # seconds a CLI case may take on a busy 2-core machine (each takes 2-5 s)

#: the 358-byte "billion laughs": 9 levels of 9 aliases, 9^9 = 387 million strings expanded
BILLION_LAUGHS = (
    'a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]\n'
    + "".join(
        f"{b}: &{b} [{','.join(['*' + a] * 9)}]\n" for a, b in zip("abcdefgh", "bcdefghi")
    )
    + "initial_state: *i\n"
)


def _limit_memory() -> None:  # runs in the child before exec
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))


def bounded_cli(*args, cwd: Path | None = None, env: dict | None = None, timeout: float = TIMEOUT,
                stdout=subprocess.PIPE) -> subprocess.CompletedProcess:
    """The real ``hsmc-mj`` under a 4 GiB address-space limit and a timeout."""
    full_env = {**os.environ, "COLUMNS": "200", "NO_COLOR": "1", "CI": "1", **(env or {})}
    return subprocess.run(
        [*hsmc_mj_command(), *map(str, args)], cwd=cwd, env=full_env, stdout=stdout,
        stderr=subprocess.PIPE, text=True, timeout=timeout, preexec_fn=_limit_memory,
    )


def assert_clear_error(proc: subprocess.CompletedProcess, *fragments: str) -> str:
    """Exit 2, one paragraph on stderr holding every fragment, no traceback, no internal error."""
    out = (proc.stdout or "") + proc.stderr
    assert proc.returncode == 2, (proc.returncode, out[-3000:])
    assert "Traceback" not in out and "internal error" not in out, out[-3000:]
    err = " ".join(proc.stderr.split())
    assert err.count("error:") == 1, err[:500]
    err = err[err.index("error:"):]  # after any warning line (MuJoCo's)
    assert len(err) < 2600, f"{len(err)} characters: {err[:300]}"
    for fragment in fragments:
        assert fragment in err, (fragment, err)
    return err


def invalid(path, overrides=(), *fragments: str) -> str:
    """In process: prepare() raises a ScenarioError (exit 2) whose one-line message holds every
    fragment and stays bounded."""
    with pytest.raises(ScenarioError) as info:
        prepare(path, list(overrides))
    exc = info.value
    text = str(exc)
    assert exc.exit_code == 2
    assert "\n" not in text and len(text) < 2600, text[:300]
    for fragment in fragments:
        assert fragment in text, (fragment, text)
    return text


def write(tmp_path: Path, text: str | bytes, name: str = "s.yaml") -> Path:
    path = tmp_path / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text)
    return path


def mjcf(tmp_path: Path, replace: tuple[str, str] | None = None, name: str = "model.xml", extra: str = "") -> Path:
    """A copy of the paper's model, with one attribute rewritten and/or elements added."""
    xml = MODEL.read_text()
    if replace is not None:
        assert replace[0] in xml
        xml = xml.replace(replace[0], replace[1])
    if extra:
        xml = xml.replace("</mujoco>", extra + "\n</mujoco>")
    path = tmp_path / name
    path.write_text(xml)
    return path


# ---------------------------------------------------------------------------------------------
# 1. files that are not scenario text: the scenario itself, its extends: base, its model


def _fifo(tmp_path: Path, name: str = "pipe") -> Path:
    path = tmp_path / name
    os.mkfifo(path)
    return path


SCENARIO_FILES = {  # name -> (make(tmp_path) -> path, fragments of the message)
    "latin-1 text": (lambda t: write(t, "description: caf\xe9\n".encode("latin-1")), ["not UTF-8 text", "0xe9"]),
    "binary with NUL bytes": (lambda t: write(t, bytes(range(256)) * 4), ["binary file"]),
    "UTF-16 text": (lambda t: write(t, "seed: 1\n".encode("utf-16")), ["UTF-16", "save it as UTF-8"]),
    "random bytes": (lambda t: write(t, bytes((i * 131 + 7) % 251 + 1 for i in range(4096))), ["not UTF-8"]),
    "/dev/zero": (lambda t: Path("/dev/zero"), ["character device"]),
    "a folder": (lambda t: t, ["is a folder"]),
    "a FIFO": (lambda t: _fifo(t), ["FIFO"]),
    "larger than 1 MiB": (lambda t: write(t, "# padding\n" * 120_000), ["bytes; at most"]),
    "empty file": (lambda t: write(t, ""), ["empty scenario"]),
    "comments only": (lambda t: write(t, "# nothing here\n"), ["empty scenario"]),
    "a list": (lambda t: write(t, "- 1\n- 2\n"), ["expected a mapping", "list"]),
    "a scalar": (lambda t: write(t, "hello\n"), ["expected a mapping", "str"]),
    "two documents": (lambda t: write(t, "seed: 1\n---\nseed: 2\n"), ["not valid YAML", "single document"]),
    "a non-text key": (lambda t: write(t, "1: 2\n"), ["a scenario key must be a name"]),
    "a tab-broken YAML": (lambda t: write(t, "timing:\n\tduration: 1\n"), ["not valid YAML at line 2"]),
}


@pytest.mark.parametrize("case", sorted(SCENARIO_FILES))
def test_a_scenario_file_that_is_not_scenario_text(tmp_path, case):
    make, fragments = SCENARIO_FILES[case]
    path = make(tmp_path)
    invalid(path, (), str(path), *fragments)


def _chain(t: Path, length: int) -> Path:
    for i in range(length):
        write(t, f"extends: s{i + 1}.yaml\n" if i + 1 < length else "seed: 1\n", f"s{i}.yaml")
    return t / "s0.yaml"


EXTENDS = {  # name -> (the extends: value, made in tmp_path, fragments)
    "/dev/zero": (lambda t: "/dev/zero", ["character device"]),
    "a folder": (lambda t: str(t), ["is a folder"]),
    "a FIFO": (lambda t: str(_fifo(t)), ["FIFO"]),
    "a binary file": (lambda t: str(write(t, b"\x00\x01\x02\xff", "base.bin")), ["binary file"]),
    "a latin-1 file": (lambda t: str(write(t, "name: \xe9\n".encode("latin-1"), "base.yaml")), ["not UTF-8"]),
    "a missing file": (lambda t: "nowhere.yaml", ["does not exist"]),
    "itself": (lambda t: "s.yaml", ["circular extends"]),
    "a list": (lambda t: ["a.yaml"], ["expected the path of a base scenario file"]),
    "an empty path": (lambda t: "", ["expected the path of a base scenario file"]),
}


@pytest.mark.parametrize("case", sorted(EXTENDS))
def test_extends_a_file_that_cannot_be_a_base(tmp_path, case):
    make, fragments = EXTENDS[case]
    target = make(tmp_path)
    path = write(tmp_path, json.dumps({"extends": target}) + "\n")
    invalid(path, (), str(path), "extends", *fragments)


def test_a_circle_of_two_bases_and_a_long_chain_are_refused(tmp_path):
    write(tmp_path, "extends: b.yaml\n", "a.yaml")
    write(tmp_path, "extends: a.yaml\n", "b.yaml")
    invalid(tmp_path / "a.yaml", (), "extends", "circular extends", "a.yaml -> ", "b.yaml")
    invalid(_chain(tmp_path, 40), (), "extends", "longer than 16 files")
    ok = tmp_path / "ok"
    ok.mkdir()
    setup, _ = prepare(_chain(ok, 5))  # a chain of 5 is fine
    assert setup.scenario.seed == 1


MODELS = {  # name -> (plant.model value, made in tmp_path, key, fragments)
    "/dev/zero": (lambda t: "/dev/zero", ["not a regular file"]),
    "a folder": (lambda t: str(t), ["is a folder"]),
    "a FIFO": (lambda t: str(_fifo(t)), ["not a regular file"]),
    "includes /dev/zero": (lambda t: str(mjcf(t, extra='<include file="/dev/zero"/>')), ["/dev/zero", "character device"]),
    "a mesh that is a FIFO": (lambda t: str(mjcf(t, extra=f'<asset><mesh name="m" file="{_fifo(t, "m.stl")}"/></asset>')),
                              ["m.stl", "not a regular file"]),
    "gear=nan": (lambda t: str(mjcf(t, ('gear="1"', 'gear="nan"'))), ["<motor name='cart_force'>", 'gear="nan"']),
    "an infinite mass": (lambda t: str(mjcf(t, ('mass="1"', 'mass="inf"'))), ["<inertial> in <body name='cart'>", 'mass="inf"']),
    "a latin-1 model": (lambda t: str(write(t, MODEL.read_text().replace("-->", "caf\xe9 -->", 1).encode("latin-1"), "m.xml")), []),
    # custom data hsmc-mj would not read: it was ignored, the run on the identity map
    "a misspelt hsmc:kinds": (lambda t: str(mjcf(t, ("<custom>", '<custom><text name="hsmc:kind" data="angle angle position"/>'))),
                              ["'hsmc:kind'", "a misspelling?"]),
    "hsmc:map as text": (lambda t: str(mjcf(t, ("<custom>", '<custom><text name="hsmc:map" data="1 0 0 0 1 0 0 0 1"/>'))),
                         ["<text name='hsmc:map'> must be a <numeric> element"]),
}


@pytest.mark.parametrize("case", sorted(MODELS))
def test_a_model_that_cannot_be_loaded(tmp_path, case):
    make, fragments = MODELS[case]
    model = make(tmp_path)
    path = write(tmp_path, json.dumps({"plant": {"model": model}}) + "\n")
    try:
        invalid(path, (), str(path), "plant.model", *fragments)
    except pytest.fail.Exception:
        if case != "a latin-1 model":
            raise
        # MuJoCo may accept a comment it cannot decode: then the model must simply work
        prepare(path)


# ---------------------------------------------------------------------------------------------
# 2. YAML bombs and nesting


BOMBS = {
    "billion laughs (sequences)": BILLION_LAUGHS,
    "billion laughs (mappings)": "a: &a {x: 1, y: 1, z: 1, w: 1}\n" + "".join(
        f"{b}: &{b} {{p: *{a}, q: *{a}, r: *{a}, s: *{a}, t: *{a}, u: *{a}, v: *{a}, w: *{a}}}\n"
        for a, b in zip("abcdefgh", "bcdefghi")) + "expect: *i\n",
    "merge keys": "a: &a {x1: 1, x2: 2, x3: 3, x4: 4}\n" + "".join(
        f"{b}: &{b} [{', '.join(['*' + a] * 10)}]\n" for a, b in zip("abcdefg", "bcdefgh")) + "limits: {<<: *a}\nz: *h\n",
    "a recursive sequence": "initial_state: &a [1, *a]\n",
    "a recursive mapping": "expect: &a {status: *a}\n",
    "10000 nested sequences": "initial_state: " + "[" * 10000 + "]" * 10000 + "\n",
    "10000 nested mappings": "expect: " + "{a: " * 10000 + "1" + "}" * 10000 + "\n",
    "300 nested block mappings": "".join("  " * i + f"k{i}:\n" for i in range(300)) + "  " * 300 + "v\n",
    "an integer of 5000 digits": "seed: " + "9" * 5000 + "\n",
    "an anchor name of 100 kB": "a: &" + "x" * 100_000 + " 1\nb: *" + "y" * 100_000 + "\n",
}


@pytest.mark.parametrize("case", sorted(BOMBS))
def test_a_yaml_bomb_is_refused_while_it_is_read(tmp_path, case):
    path = write(tmp_path, BOMBS[case])
    invalid(path, (), str(path), "not valid YAML")


def test_an_integer_of_5000_digits_is_placed_in_the_file_not_explained_in_pythons_terms(tmp_path):
    path = write(tmp_path, BOMBS["an integer of 5000 digits"])
    text = invalid(path, (), str(path), "line 1, column 7", "an integer of 5000 characters")
    assert "set_int_max_str_digits" not in text


def test_the_billion_laughs_through_the_cli_in_bounded_memory(tmp_path):
    """358 bytes that expand to 387 million strings (over 5 GiB as an error message, once)."""
    path = write(tmp_path, BILLION_LAUGHS)
    assert len(BILLION_LAUGHS.encode()) < 400
    assert_clear_error(bounded_cli("validate", path), str(path), "expands to more than")
    assert_clear_error(bounded_cli("run", path, "--out", tmp_path), str(path), "expands to more than")
    proc = bounded_cli("check", path)
    assert proc.returncode == 2 and "INVALID" in proc.stdout and "expands to more than" in " ".join(proc.stdout.split())
    assert "Traceback" not in proc.stdout + proc.stderr


def test_a_bomb_or_deep_nesting_through_set(tmp_path):
    flat = "[" + ",".join(["1"] * 10) + "]"
    bomb = "{a: &a " + flat + ", b: &b [" + ",".join(["*a"] * 1000) + "], c: [" + ",".join(["*b"] * 1000) + "]}"
    invalid(FIG3, [f"expect={bomb}"], "--set", "expect", "expands to more than")
    invalid(FIG3, ["initial_state=" + "[" * 5000 + "]" * 5000], "--set", "nested deeper than")
    invalid(FIG3, [".".join(["a"] * 5000) + "=1"], "--set", "at most 32 dotted names")


def test_error_messages_quote_bounded_excerpts(tmp_path):
    """A value of a million characters or a 100k-entry list is quoted by a short excerpt."""
    big = "x" * 1_000_000
    text = invalid(FIG3, [f"timing.duration={big}"], "timing.duration")
    assert len(text) < 1000
    path = write(tmp_path, "initial_state: [" + ",".join(["[1]"] * 10_000) + "]\n")
    text = invalid(path, (), "initial_state")
    assert len(text) < 2600


# ---------------------------------------------------------------------------------------------
# 3. numbers


NUMBERS = {  # --set assignment -> (key, fragments)
    "timing.duration=1e308": ("timing.duration", ["physics steps", "at most"]),
    "timing.duration=.inf": ("timing.duration", ["not finite"]),
    "timing.duration=1e400": ("timing.duration", ["not finite"]),
    "timing.timestep=1e-300": ("timing.duration", ["physics steps"]),  # the duration's check
    "timing.control_period=1e308": ("timing", ["longer than the run"]),
    "initial_state.0=(-1)**0.5": ("initial_state.0", ["not a real number"]),
    "initial_state.0=(-8)**(1/3)": ("initial_state.0", ["not a real number"]),
    "initial_state.0=1e308*10": ("initial_state.0", ["overflow"]),
    "initial_state.0=" + "9" * 400: ("initial_state.0", ["beyond the range of a float"]),
    "controller={type: lqr, Q: [[1, 2], [3]]}": ("controller.Q", ["rows of a matrix must have one length"]),
    "controller={type: lqr, Q: [1, [2]]}": ("controller.Q", []),
    "plant.coordinate_map=[[0, 1, 0], [0, 1], [1, 0, 0]]": ("plant.coordinate_map", ["one length"]),
    "controller={type: single_layer, poles: [nanj, -1, -2, -3, -4]}": ("controller.poles", ["not finite"]),
    "controller={type: single_layer, poles: [1e400j, -1, -2, -3, -4]}": ("controller.poles", ["not finite"]),
    "actuator=[{type: delay, steps: 100000000000}]": ("actuator.0.steps", ["longer than the run"]),
    "actuator=[{type: delay, time: 1e300}]": ("actuator.0.time", ["longer than the run"]),
    "plant.perturb.mass={cart: .inf}": ("plant.perturb.mass.cart", ["not finite"]),
    # accepted silently before: True as seed 1, a step that is never on, a push on the world
    "seed=True": ("seed", ["valid integer"]),
    "disturbance.terms=[{type: step, value: [1, 1, 1], time: 2, until: 1}]": ("disturbance.terms.0",
                                                                             ["must come after time"]),
    "events=[{type: push, time: 1, body: world, force: [1, 0, 0]}]": ("events.0.body", ["world body does not move"]),
}


@pytest.mark.parametrize("assignment", sorted(NUMBERS))
def test_a_number_that_makes_no_sense(assignment):
    key, fragments = NUMBERS[assignment]
    text = invalid(FIG3, [assignment], str(FIG3), key, *fragments)
    if key.startswith(assignment.split("=")[0]):  # the error is at the key the --set gives
        assert text.startswith(f"--set {assignment.split('=')[0]}="), text


def test_events_past_the_end_of_the_run_are_bounded():
    """A push at t = 1e308 or one lasting 1e308 s is scheduled (not an OverflowError) and the
    run's rows are those of a run without it (neither ever changes the plant within the run)."""
    from hsmc_mj.scenario.runner import run_setup

    base = ["timing.duration=0.05", "disturbance.enabled=false"]
    plain = run_setup(*prepare(FIG3, base)).result.trajectory.x
    for event in ("{type: push, time: 1e308, body: cart, force: [1, 0, 0]}",
                  "{type: push, time: 0.04, body: cart, force: [1, 0, 0], duration: 1e308}"):
        setup, resolved = prepare(FIG3, base + [f"events=[{event}]"])
        x = run_setup(setup, resolved).result.trajectory.x
        assert x.shape == plain.shape
        if "time: 1e308" in event:
            assert (x == plain).all()
        else:  # the push acts from 0.04 s to the end
            assert (x[:40] == plain[:40]).all() and not (x[-1] == plain[-1]).all()


def test_linearize_at_a_meaningless_state_is_refused():
    proc = bounded_cli("linearize", FIG3, "--at", "1e308,0,0,0,0,0")
    assert_clear_error(proc, "--at", "x1", "beyond")
    ok = bounded_cli("linearize", FIG3, "--at", "pi/36,0,0,0,0,0", "--json")
    assert ok.returncode == 0 and json.loads(ok.stdout)["A"]


# ---------------------------------------------------------------------------------------------
# 4. size: runs and studies that would not fit in memory are refused up front


def test_a_run_too_large_for_memory_is_refused_with_its_size_and_the_remedy():
    text = invalid(FIG3, ["timing.duration=1e6", "timing.timestep=1e-6"], "timing.duration", "146 TiB", "timing.keep_rows")
    assert "1000000000000 rows" in text
    invalid(FIG3, ["timing.duration=1e5"], "timing.duration", "14.9 GiB", "timing.keep_rows")
    invalid(FIG3, ["timing.duration=1e7", "timing.keep_rows=1000000000"], "timing.keep_rows", "keep at most")
    setup, _ = prepare(FIG3, ["timing.duration=1e5", "timing.keep_rows=1000"])  # the remedy works
    assert setup.simulation.trajectory.block.shape[0] == 1000


def test_a_run_too_large_for_memory_through_the_cli(tmp_path):
    proc = bounded_cli("run", FIG3, "--set", "timing.duration=1e5", "--out", tmp_path)
    assert_clear_error(proc, "timing.duration", "GiB", "timing.keep_rows")
    assert not list(tmp_path.iterdir())


STUDIES = {
    "a grid of 1e12 points": "axes: [{key: initial_state.0, grid: {start: 0, stop: 1, num: 1000000000000}}]",
    "a range of 1e30 seeds": "axes: [{key: seed, range: {stop: 1000000000000000000000000000000}}]",
    "1e12 samples": "samples: 1000000000000\naxes: [{key: initial_state.0, random: {low: 0, high: 1}}]",
    "two axes of 1e6": "axes: [{key: initial_state.0, grid: {start: 0, stop: 1, num: 1000000}},"
                       " {key: initial_state.2, grid: {start: 0, stop: 1, num: 1000000}}]",
}


@pytest.mark.parametrize("case", sorted(STUDIES))
def test_a_study_too_large_is_refused_before_anything_is_enumerated(tmp_path, case):
    from hsmc_mj.studies.plan import Plan
    from hsmc_mj.studies.schema import load_study

    path = write(tmp_path, f"base: {FIG3}\n{STUDIES[case]}\n", "study.yaml")
    study, _ = load_study(path)
    with pytest.raises(ScenarioError) as info:
        Plan(study, str(path))
    assert "at most 10000000" in str(info.value) and str(path) in str(info.value)


def test_a_study_file_bomb_is_refused(tmp_path):
    from hsmc_mj.studies.schema import load_study

    path = write(tmp_path, f"base: {FIG3}\n" + BILLION_LAUGHS.replace("initial_state", "set"), "study.yaml")
    with pytest.raises(ScenarioError, match="expands to more than"):
        load_study(path)
    with pytest.raises(ScenarioError, match="character device"):
        load_study("/dev/zero")


# ---------------------------------------------------------------------------------------------
# 5. expectations, --set and plant.coordinates


EXPECT = {
    "status: exploded": ("expect.status", ["completed, diverged, failed, interrupted", "exploded"]),
    "status: {lt: 3}": ("expect.status", ["with eq or ne"]),
    "diverged: maybe": ("expect.diverged", ["true or false"]),
    "max_abs_u: big": ("expect.max_abs_u", ["expected a number"]),
    "max_abs_u: {approx: big, tol: 1}": ("expect.max_abs_u", ["both numbers"]),
    "max_abs_u: {approx: 1, tol: -1}": ("expect.max_abs_u", ["tolerance >= 0"]),
    "max_abs_u: {lt: [1, 2]}": ("expect.max_abs_u", ["needs a number"]),
    "max_abs_u: {lt: .nan}": ("expect.max_abs_u", ["needs a number"]),
}


@pytest.mark.parametrize("line", sorted(EXPECT))
def test_an_expectation_the_run_can_never_meet_is_invalid(tmp_path, line):
    key, fragments = EXPECT[line]
    path = write(tmp_path, f"expect:\n  {line}\n")
    invalid(path, (), str(path), key, *fragments)


def test_expect_status_exploded_through_the_cli(tmp_path):
    path = write(tmp_path, "timing: {duration: 0.01}\nexpect: {status: exploded}\n")
    assert_clear_error(bounded_cli("run", path, "--out", tmp_path, "--record", "none"), str(path), "expect.status", "exploded")


def test_a_typo_in_set_names_set_not_the_file():
    text = invalid(FIG3, ["timing.durration=1"], "--set timing.durration=1", "unknown key")
    assert text.startswith("--set")
    invalid(FIG3, ["controller.c=[1, 2]"], "--set controller.c=[1, 2]", "controller.c", "expected 3 values")
    invalid(FIG3, ["timing"], "--set timing", "expected key.path=value")
    invalid(FIG3, ["timing..duration=1"], "--set", "none empty")
    proc = bounded_cli("validate", FIG3, "--set", "timing.durration=1")
    assert_clear_error(proc, "--set timing.durration=1", "unknown key")


def test_plant_coordinates_errors_name_that_key(tmp_path):
    invalid(FIG3, ["plant.coordinates=[a, b]"], "--set", "plant.coordinates", "3 distinct coordinate names")
    path = write(tmp_path, "plant: {coordinates: [a, a, b]}\n")
    invalid(path, (), str(path), "plant.coordinates", "distinct")


def test_an_empty_mapping_is_all_defaults(tmp_path):
    setup, _ = prepare(write(tmp_path, "{}\n"))
    assert setup.scenario.controller.type == "hsmc" and setup.simulation.steps == 10_000


# ---------------------------------------------------------------------------------------------
# 6. the terminal: encodings, closed pipes, MuJoCo's log file


def test_an_ascii_terminal(tmp_path):
    """PYTHONIOENCODING=ascii: the summary's '—' and box lines cannot be encoded; they become
    ASCII (rich's ASCII boxes, '?'), and the run passes (exit 0) instead of an internal error."""
    scenario = write(tmp_path, f"extends: {FIG3}\ntiming: {{duration: 0.05}}\nexpect: {{status: completed}}\n")
    proc = bounded_cli("run", scenario, "--record", "none", env={"PYTHONIOENCODING": "ascii", "LANG": "C", "LC_ALL": "C"})
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stdout + proc.stderr and "s: PASSED" in proc.stdout
    assert proc.stdout.isascii()
    bad = write(tmp_path, "controller: {kk: 1}\n", "bad.yaml")
    assert_clear_error(bounded_cli("validate", bad, env={"PYTHONIOENCODING": "ascii"}), "controller.kk")


def _closed_pipe(*args) -> tuple[int, bytes]:
    """Run the CLI with its stdout a pipe whose reader has gone (``| head -1`` once head has its
    line): the reader closes before the command prints anything, so every write meets EPIPE."""
    env = {**os.environ, "COLUMNS": "200", "NO_COLOR": "1", "CI": "1"}
    proc = subprocess.Popen([*hsmc_mj_command(), *map(str, args)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env=env, preexec_fn=_limit_memory)
    proc.stdout.close()
    _, err = proc.communicate(timeout=TIMEOUT)
    return proc.returncode, err


def test_a_closed_pipe_ends_quietly_and_the_run_still_writes_its_files(tmp_path):
    """``hsmc-mj run ... | head -1``: the run still writes its JSON and recordings and exits with
    its own code (0: it passed), without a BrokenPipeError (rich would exit 1 mid-way, before
    --json; ``linearize --json`` was an internal error)."""
    scenario = write(tmp_path, f"extends: {FIG3}\ntiming: {{duration: 0.05}}\nexpect: {{status: completed}}\n")
    out = tmp_path / "r.json"
    code, err = _closed_pipe("run", scenario, "--json", out, "--out", tmp_path)
    assert code == 0, err
    assert b"Traceback" not in err and b"BrokenPipe" not in err and b"internal error" not in err, err
    assert json.loads(out.read_text())["passed"] is True
    assert len(list(tmp_path.glob("*.rrd"))) == 1 and len(list(tmp_path.glob("*.mcap"))) == 1
    code, err = _closed_pipe("linearize", scenario, "--json")
    assert code == 0 and not err, err


def test_mujoco_warnings_leave_no_log_file_in_the_working_folder(tmp_path):
    """A diverging run and a model with a NaN make MuJoCo warn; it would append them to
    MUJOCO_LOG.TXT in the working folder. They go to stderr once instead."""
    work = tmp_path / "work"
    work.mkdir()
    # a state MuJoCo itself finds huge within a step (its mjWARN_BADQVEL), limits set past it
    diverging = write(tmp_path, f"extends: {FIG3}\ntiming: {{duration: 0.2}}\ninitial_state: [0, 1e9, 0, 0, 0, 0]\n"
                      "limits: {rate: 1e300, angle: 1e300}\n")
    for engine in ("python", "compiled"):
        proc = bounded_cli("run", diverging, "--record", "none", cwd=work, env={"HSMC_MJ_ENGINE": engine})
        assert proc.returncode == 1 and "diverged" in proc.stdout, proc.stdout + proc.stderr
        assert "WARNING" not in proc.stdout  # MuJoCo's own printf went to stdout
        assert list(work.iterdir()) == [], engine
    model = mjcf(tmp_path, ('gear="1"', 'gear="nan"'))
    scenario = write(tmp_path, json.dumps({"plant": {"model": str(model)}}) + "\n", "nan.yaml")
    proc = bounded_cli("validate", scenario, cwd=work)
    assert_clear_error(proc, "plant.model", "gear=")
    assert "MuJoCo" not in proc.stderr  # refused before MuJoCo reads it (test_a_nan_or_inf_in_the_mjcf_...)
    assert list(work.iterdir()) == []


# ---------------------------------------------------------------------------------------------
# 7. hsmc-mj check guards every file; tables are never cut


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_check_marks_each_invalid_file_and_runs_the_others(tmp_path, jobs):
    write(tmp_path, f"extends: {FIG3}\ntiming: {{duration: 0.05}}\nexpect: {{status: completed}}\n", "good.yaml")
    write(tmp_path, BILLION_LAUGHS, "bomb.yaml")
    write(tmp_path, b"\x00\xff binary", "binary.yaml")
    write(tmp_path, "", "empty.yaml")
    write(tmp_path, "extends: /dev/zero\n", "zero.yaml")
    write(tmp_path, "timing: {duration: 1e5}\n", "huge.yaml")
    write(tmp_path, "expect: {status: exploded}\n", "exploded.yaml")
    proc = bounded_cli("check", tmp_path, "--jobs", jobs)
    out = " ".join(proc.stdout.split())
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stdout + proc.stderr and "internal error" not in out
    assert "1 passed, 0 failed, 6 invalid" in out
    assert out.count("INVALID") == 6
    for reason in ("expands to more than", "binary file", "empty scenario", "character device", "timing.keep_rows", "exploded"):
        assert reason in out, reason
    assert "checks passed" in out and "1 of 1" in out


def test_check_counts_passed_checks_truthfully(tmp_path):
    path = write(tmp_path, f"extends: {FIG3}\ntiming: {{duration: 0.05}}\nexpect: {{status: completed, max_abs_u: {{lt: 1}}}}\n")
    proc = bounded_cli("check", path)
    out = " ".join(proc.stdout.split())
    assert proc.returncode == 1 and "1 of 2; failed: max_abs_u < 1" in out, out


def _numbers(text: str) -> set[str]:
    return set(re.findall(r"-?\d+(?:\.\d+)?(?:e[-+]\d+)?", text))


def test_the_summary_never_cuts_a_number_in_an_80_column_log(tmp_path):
    from hsmc_mj.cli.output import _fmt

    for scenario in (FIG3, SCENARIOS / "cart_triple_pendulum_hsmc.yaml"):
        out = tmp_path / f"{scenario.stem}.json"
        proc = bounded_cli("run", scenario, "--set", "timing.duration=0.3", "--record", "none", "--json", out,
                           env={"COLUMNS": "80"})
        assert proc.returncode == 1, proc.stderr
        assert "…" not in proc.stdout
        report = json.loads(out.read_text())
        printed = _numbers(proc.stdout)
        for name in report["state_names"]:
            for metric in ("final", "max_abs"):
                value = report["metrics"][f"{metric}.{name}"]
                assert _fmt(value) in printed, (metric, name, _fmt(value), proc.stdout)
        assert max(len(line) for line in proc.stdout.splitlines()) <= 80  # the state table turned


def test_runs_prints_whole_paths_at_80_and_120_columns(tmp_path):
    folder = tmp_path / "a-rather-long-folder-name-for-recordings"
    proc = bounded_cli("run", FIG3, "--set", "timing.duration=0.02", "--out", folder)
    assert proc.returncode == 1, proc.stderr
    files = sorted(folder.iterdir())
    assert len(files) == 2
    for columns in ("80", "120"):
        proc = bounded_cli("runs", folder, env={"COLUMNS": columns})
        assert proc.returncode == 0 and "…" not in proc.stdout
        for f in files:
            assert str(f) in proc.stdout, (columns, str(f), proc.stdout)
        # nothing past the terminal but a path on a line of its own (the table ran to 155 columns)
        lines = proc.stdout.splitlines()
        whole = {f"recordings in {folder}", *map(str, files)}
        assert all(len(line) <= int(columns) or line in whole for line in lines), proc.stdout
        assert sum(line.strip().startswith("paper_fig3,") or "paper_fig3 " in line for line in lines) == 2


# ---------------------------------------------------------------------------------------------
# 8. one case of each class through the real command line (exit 2, one paragraph naming the
#    file and the key, no traceback), under the memory limit


NAN_GEAR = ('gear="1"', 'gear="nan"')


def _png_header(tmp_path: Path, width: int, height: int) -> Path:
    """A PNG's signature and header declaring width x height pixels (no image data: the header
    is what says how much MuJoCo would decode)."""
    import struct
    import zlib

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    chunk = struct.pack(">I", len(ihdr)) + b"IHDR" + ihdr + struct.pack(">I", zlib.crc32(b"IHDR" + ihdr))
    path = tmp_path / "huge.png"
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk)
    return path


def _with_bodies(tmp_path: Path, bodies: str) -> Path:
    return write(tmp_path, json.dumps({"plant": {"model": str(mjcf(tmp_path, ("<worldbody>", f"<worldbody>{bodies}")))}}))


def _with_asset(tmp_path: Path, asset: str) -> Path:
    return write(tmp_path, json.dumps({"plant": {"model": str(mjcf(tmp_path, ("<compiler ", f"<asset>{asset}</asset><compiler ")))}}))


CLI_CASES = {  # name -> (command, make(tmp_path) -> (scenario path, extra args), fragments)
    "latin-1 scenario": ("validate", lambda t: (write(t, "name: caf\xe9\n".encode("latin-1")), []), ["not UTF-8"]),
    "scenario is /dev/zero": ("run", lambda t: (Path("/dev/zero"), []), ["/dev/zero", "character device"]),
    "extends a FIFO": ("validate", lambda t: (write(t, f"extends: {_fifo(t)}\n"), []), ["extends", "FIFO"]),
    "extends a folder": ("run", lambda t: (write(t, f"extends: {t}\n"), []), ["extends", "is a folder"]),
    "model with gear=nan": ("run", lambda t: (write(t, json.dumps({"plant": {"model": str(mjcf(t, NAN_GEAR))}})), []),
                            ["plant.model", "<motor name='cart_force'>", 'gear="nan"', "expected a finite number"]),
    "10000 nested lists": ("validate", lambda t: (write(t, "initial_state: " + "[" * 10000 + "]" * 10000 + "\n"), []),
                           ["nested deeper than"]),
    "duration=1e308": ("run", lambda t: (FIG3, ["--set", "timing.duration=1e308"]), ["--set", "timing.duration"]),
    "ragged Q": ("validate", lambda t: (write(t, "controller: {type: lqr, Q: [[1, 2], [3]]}\n"), []), ["controller.Q"]),
    "a delay of 1e11 steps": ("run", lambda t: (write(t, "actuator: [{type: delay, steps: 100000000000}]\n"), []),
                              ["actuator.0.steps"]),
    "empty scenario": ("run", lambda t: (write(t, ""), []), ["empty scenario"]),
    "plant.coordinates": ("validate", lambda t: (write(t, "plant: {coordinates: [a, b]}\n"), []), ["plant.coordinates"]),
    "a complex initial state": ("validate", lambda t: (write(t, "initial_state: ['(-1)**0.5', 0, 0, 0, 0, 0]\n"), []),
                                ["initial_state.0", "not a real number"]),
    # a control character: PyYAML's reader refuses it as the loader is made (it was exit 3)
    "a control character": ("run", lambda t: (write(t, f"extends: {FIG3}\nname: a\x01b\n"), []),
                            ["line 2, column 8", "control character #x0001"]),
    "a DEL": ("validate", lambda t: (write(t, "name: a\x7fb\n"), []), ["control character #x007f"]),
    # a few bytes that MuJoCo would compile into gigabytes (a 20000^2 height field took 6.7 GB)
    "a height field of 4e8 cells": ("validate", lambda t: (_with_asset(t, '<hfield name="h" nrow="20000" ncol="20000" '
                                                                        'size="1 1 1 1"/>'), []),
                                    ["plant.model", "<hfield nrow= ncol=>", "400000000 cells"]),
    "a skybox of 6 x 1e8 texels": ("validate", lambda t: (_with_asset(t, '<texture name="s" type="skybox" builtin="flat" '
                                                                       'width="10000" height="10000"/>'), []),
                                   ["plant.model", "<texture width= height=>"]),
    "a PNG of 1e10 pixels": ("validate", lambda t: (_with_asset(t, f'<texture name="p" type="2d" file="{_png_header(t, 100000, 100000)}"/>'), []),
                             ["plant.model", "100000 x 100000 pixels"]),
    # bodies that MuJoCo's XML load takes minutes for, deaf to a stop signal (100 000 siblings:
    # more than 12 minutes; 10 000 in 3 s), one by one or by nested replicates (100 x 100)
    "100 000 bodies": ("validate", lambda t: (_with_bodies(t, "".join(f'<body name="b{i}"><geom size="0.01"/></body>'
                                                                      for i in range(100_000))), []),
                       ["plant.model", "more than 5000 bodies"]),
    "replicated bodies": ("validate", lambda t: (_with_bodies(t, '<replicate count="100" offset="0.01 0 0"><replicate count="100" '
                                                                 'offset="0 0.01 0"><body name="r"><geom size="0.01"/></body>'
                                                                 '</replicate></replicate>'), []),
                          ["plant.model", "more than 5000 bodies"]),
    # a name is printed and names the files: ESC could drive the terminal (it was printed raw)
    "an escape in the name": ("run", lambda t: (FIG3, ["--set", "name=a\x1b[31mred"]), ["name", "control characters"]),
    "a sine of 1e308 Hz": ("run", lambda t: (write(t, "disturbance: {terms: [{type: sine, amplitude: [1, 1, 1], "
                                                      "frequency: 1.0e308}]}\n"), []),
                           ["disturbance.terms.0.frequency"]),
    # within its documented range, but refusing b(0) at the origin: the key is the tolerance
    "singular_tol 0.5": ("run", lambda t: (FIG3, ["--set", "controller.singular_tol=0.5"]),
                         ["controller.singular_tol", "0.5 makes the law undefined at the origin"]),
}


NON_FINITE_MJCF = {  # name -> (the rewrite of the paper's model, the line, the element, the attribute)
    "a body's inertial mass=nan": (('mass="1" diaginertia="8.3', 'mass="nan" diaginertia="8.3'), 51,
                                   "<inertial> in <body name='lower_rod'>", 'mass="nan"'),
    "a geom's mass=nan": (('<geom name="cart" type="box"', '<geom name="cart" mass="nan" type="box"'), 46,
                          "<geom name='cart'>", 'mass="nan"'),
    "size=inf": (('size="0.04 0.025 0.02"', 'size="0.04 inf 0.02"'), 46, "<geom name='cart'>", 'size="0.04 inf 0.02"'),
    "pos=nan 0 0": (('<body name="upper_rod" pos="0 0 0.1"', '<body name="upper_rod" pos="nan 0 0"'), 54,
                    "<body name='upper_rod'>", 'pos="nan 0 0"'),
}


@pytest.mark.parametrize("case", sorted(NON_FINITE_MJCF))
def test_a_nan_or_inf_in_the_mjcf_is_named_by_its_element_and_attribute(tmp_path, case):
    """A NaN or inf written in the model is one paragraph naming the file, the line, the element
    and the attribute. It printed MuJoCo's "XML contains a 'NaN'" warning (naming nothing), then
    either MuJoCo's compile error about what followed ("mass and inertia of moving bodies must be
    larger than mjMINVAL") or the compiled field (``body_mass``), not the attribute written."""
    rewrite, line, element, attribute = NON_FINITE_MJCF[case]
    model = mjcf(tmp_path, rewrite)
    scenario = write(tmp_path, json.dumps({"extends": str(FIG3), "plant": {"model": str(model)}}) + "\n")
    proc = bounded_cli("run", scenario, "--out", tmp_path / "rec", "--record", "none")
    assert_clear_error(proc, str(scenario), "plant.model: model.xml: ", f"line {line}: {element} has {attribute}",
                       "expected a finite number")
    assert "MuJoCo" not in proc.stderr and not (tmp_path / "rec").exists()


def test_a_nan_in_an_included_file_names_that_file_and_a_name_inf_is_no_number(tmp_path):
    """The file named is the one holding the NaN; an attribute holding a name may be ``inf``."""
    (tmp_path / "extra.xml").write_text('<mujoco>\n  <worldbody>\n    <site pos="0 0 NaN"/>\n  </worldbody>\n</mujoco>\n')
    model = mjcf(tmp_path, ('<body name="cart">', '<body name="inf">'), extra='<include file="extra.xml"/>')
    scenario = write(tmp_path, json.dumps({"plant": {"model": str(model)}}) + "\n")
    proc = bounded_cli("check", scenario)
    out = " ".join(proc.stdout.split())
    assert proc.returncode == 2 and "INVALID" in out, proc.stdout + proc.stderr
    assert f"the file {tmp_path / 'extra.xml'} included by the model, line 3: <site> has pos=\"0 0 NaN\"" in out, out
    assert "MuJoCo" not in proc.stderr
    (tmp_path / "extra.xml").write_text("<mujoco><worldbody/></mujoco>\n")
    assert prepare(scenario)[0].nominal_plant.model.nbody == 4  # <body name="inf"> loads


@pytest.mark.parametrize("case", sorted(CLI_CASES))
def test_each_class_through_the_cli(tmp_path, case):
    command, make, fragments = CLI_CASES[case]
    path, extra = make(tmp_path)
    args = [command, path, *extra] + (["--out", tmp_path / "rec", "--record", "none"] if command == "run" else [])
    proc = bounded_cli(*args)
    named = "--set" if extra else str(path)
    assert_clear_error(proc, named, *fragments)
    assert not (tmp_path / "rec").exists()


def test_runs_of_a_folder_that_is_not_there_is_an_error_not_an_empty_list(tmp_path):
    """A folder named on the command line that does not exist is a typo (it was "no recordings",
    exit 0); the default folder before any run is no error."""
    proc = bounded_cli("runs", tmp_path / "nothere")
    assert_clear_error(proc, str(tmp_path / "nothere"), "does not exist")
    empty = bounded_cli("runs", cwd=tmp_path)
    assert empty.returncode == 0 and "no recordings" in empty.stdout, empty.stdout + empty.stderr


@pytest.mark.parametrize("option", ["--out", "--recordings"])
def test_report_refuses_a_file_for_a_folder_before_it_runs_anything(tmp_path, option):
    """A file where report's figures or recordings folder should be: exit 2 naming that option,
    and no run (it ran all four scenarios, then failed; a bad --recordings was blamed on --out)."""
    blocked = tmp_path / "afile"
    blocked.write_text("")
    folders = {"--out": tmp_path / "figures", "--recordings": tmp_path / "recs", option: blocked}
    proc = bounded_cli("report", "--scenarios", SCENARIOS, *(str(a) for kv in folders.items() for a in kv))
    assert_clear_error(proc, option, "afile")
    assert "paper_fig3" not in proc.stdout  # nothing ran
    assert not any(p.is_file() for p in tmp_path.rglob("*") if p != blocked)
