"""Shared fixtures: the repository's paths and the real ``hsmc-mj`` command line."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
MODEL = ROOT / "models" / "cart_double_pendulum.xml"
DATA = Path(__file__).resolve().parent / "data"


# The fast loop: ``python -m pytest -q -m "not slow"`` leaves out what is marked slow here, by
# file or by test (a test's name without its parameters). ``browser`` and ``display`` tests
# (Chromium; Xvfb and MuJoCo's viewer) are slow as well. Markers only choose what runs: the
# full suite (no -m) is what CI runs.
SLOW_FILES = {"test_bench.py", "test_compensator.py", "test_notebook.py"}
SLOW_TESTS = {
    "test_engine_parity.py": {"test_every_shipped_scenario_runs_compiled_bit_for_bit"},
    "test_docs.py": {"test_doc_block_runs"},  # the commands of the docs, covered one by one elsewhere
    "test_class_study.py": {"test_every_member_records_runs_a_plug_in_and_steps_as_an_environment"},
}
MARKED_FILES = {"browser": {"test_web_viewer.py"}, "display": {"test_view.py"}}
# Under pytest-xdist (the README's command runs ``-n auto --dist loadgroup``), tests that share
# a machine-wide resource run in one worker, one after another: the viewers (Rerun's default
# port 9876, Chromium, Xvfb's displays) and Ray's local instance. Every other test is
# independent: its own tmp_path, its own subprocesses.
SHARED = {"viewers": {"test_web_viewer.py", "test_live.py", "test_view.py", "test_report_html.py"},
          "ray": {"test_bounded_resources.py", "test_studies.py"}}
#: single tests measured slow (their node ids: tests/slow_tests.txt says how they were chosen)
SLOW_IDS = {line.strip() for line in (Path(__file__).parent / "slow_tests.txt").read_text().splitlines()
            if line.strip() and not line.startswith("#")}


def pytest_collection_modifyitems(config, items):
    for item in items:
        file = item.path.name
        name = item.originalname if hasattr(item, "originalname") else item.name
        marks = {m for m, files in MARKED_FILES.items() if file in files}
        node = item.nodeid.split("tests/", 1)[-1]
        if marks or file in SLOW_FILES or name in SLOW_TESTS.get(file, ()) or node in SLOW_IDS:
            marks.add("slow")
        for mark in sorted(marks):
            item.add_marker(getattr(pytest.mark, mark))
        for group, files in SHARED.items():
            if file in files:
                item.add_marker(pytest.mark.xdist_group(group))


def wait_until(condition, what: str, timeout: float = 120.0, proc: subprocess.Popen | None = None, poll: float = 0.02):
    """Poll ``condition()`` until it is true (and return its value). Fails, saying ``what`` was
    awaited, after ``timeout`` seconds (generous: CI machines are busy) or as soon as ``proc``
    exits first. The only waits in the suite: on something observable, never a fixed time."""
    deadline = time.monotonic() + timeout
    while True:
        value = condition()
        if value:
            return value
        if proc is not None and proc.poll() is not None:
            try:  # what it said, where its output is a pipe
                said = proc.communicate(timeout=5)
            except (ValueError, subprocess.TimeoutExpired):
                said = None
            pytest.fail(f"the process exited ({proc.returncode}) before {what}: {said}")
        if time.monotonic() > deadline:
            pytest.fail(f"timed out after {timeout:.0f} s waiting for {what}")
        time.sleep(poll)


def recording_rows_written(folder: Path) -> bool:
    """Whether a run recording into ``folder`` has written rows: its temporary MCAP has grown
    past the header, schemas and static data that it holds at open (rows are appended in
    compressed chunks of many rows, each well over this)."""
    sizes = [p.stat().st_size for p in Path(folder).glob(".*.mcap.*.tmp") if p.is_file()]
    return any(size > 64 * 1024 for size in sizes)


#: a plug-in law: in a command started with ``HELD`` in its environment, a build of it while a
#: file (``watch``) exists waits for the test's go-ahead (``gate``; at most 10 min), in every
#: process of the command: so a study is still running when the test acts, however fast its
#: runs are (a quiet CI run saw 12 runs of 0.1 s all end between the first results part and
#: the test's next step). Waiting on files, polled every 10 ms.
GATED = """
import os, time

class Gated:
    needs_dynamics = False

    def __init__(self, context, watch, gate):
        deadline = time.monotonic() + 600  # never an orphan that waits for ever
        while (os.environ.get("HSMC_MJ_TEST_HELD") and os.path.exists(watch) and not os.path.exists(gate)
               and time.monotonic() < deadline):
            time.sleep(0.01)

    def compute(self, x, f, b):
        return 0.0
"""
#: the environment of the sweep whose runs :data:`GATED` holds
HELD = {"HSMC_MJ_TEST_HELD": "1"}


def gated_law(folder: Path, watch: Path, gate: Path) -> dict:
    """A scenario's controller: :data:`GATED` (written into ``folder``), whose runs wait while
    ``watch`` exists and ``gate`` does not."""
    (folder / "gated.py").write_text(GATED)
    return {"type": "python", "target": f"{folder / 'gated.py'}:Gated", "params": {"watch": str(watch), "gate": str(gate)}}


def hsmc_mj_command() -> list[str]:
    """The installed console script (what users run), next to this interpreter."""
    script = Path(sys.executable).with_name("hsmc-mj")
    if script.exists():
        return [str(script)]
    found = shutil.which("hsmc-mj")
    if found is None:
        pytest.fail("the hsmc-mj console script is not installed (pip install -e '.[test]')")
    return [found]


def run_cli(*args: str, cwd: Path = ROOT, timeout: float = 300) -> subprocess.CompletedProcess:
    # Rerun sends no usage analytics when CI is set (rerun-sdk 0.41 reads no other switch)
    env = dict(os.environ, COLUMNS="200", NO_COLOR="1", CI="1")
    return subprocess.run(
        [*hsmc_mj_command(), *map(str, args)], cwd=cwd, env=env, capture_output=True, text=True,
        timeout=timeout,
    )


def recorded_paper_run(out: Path, duration: float, env: dict | None = None) -> dict[str, Path]:
    """paper_fig3 for ``duration`` s recorded by the real CLI into ``out``: its files by format."""
    done = subprocess.run([*hsmc_mj_command(), "run", str(SCENARIOS / "paper_fig3.yaml"), "--set",
                           f"timing.duration={duration}", "--out", str(out), "-q"], env=env, capture_output=True,
                          text=True, timeout=300, cwd=ROOT)
    assert done.returncode in (0, 1), done.stderr
    return {p.suffix[1:]: p for p in out.iterdir()}


@pytest.fixture
def cli():
    return run_cli


def compiled_unavailable() -> str | None:
    """Why the compiled engine cannot run here (None if it can); asked when a test runs, not
    when it is collected, so collecting a file never loads the kernel."""
    from hsmc_mj.loop import kernel

    return kernel.available()


@pytest.fixture(autouse=True)
def _explicit_engine(request, monkeypatch):
    """Every test runs an explicit engine: ``python`` unless it takes the ``engine`` fixture.
    Engine ``auto`` switches to the compiled loop once the kernel is loaded in the process,
    so without this the engine of a test would depend on which other tests ran before it.
    The CLI subprocesses inherit the variable."""
    if "engine" not in request.fixturenames:
        monkeypatch.setenv("HSMC_MJ_ENGINE", "python")


@pytest.fixture(params=["python", "compiled"])
def engine(request, monkeypatch):
    """Parametrizes a test over both engines (``compiled`` skipped without numba); sets
    HSMC_MJ_ENGINE for the simulations and CLI runs the test makes."""
    if request.param == "compiled" and (why := compiled_unavailable()) is not None:
        pytest.skip(f"the compiled engine is not available: {why}")
    monkeypatch.setenv("HSMC_MJ_ENGINE", request.param)
    return request.param


@pytest.fixture
def compiled_engine(monkeypatch):
    """The test needs the compiled engine (skipped without numba); sets HSMC_MJ_ENGINE."""
    if (why := compiled_unavailable()) is not None:
        pytest.skip(f"the compiled engine is not available: {why}")
    monkeypatch.setenv("HSMC_MJ_ENGINE", "compiled")
    return "compiled"
