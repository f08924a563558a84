"""The documentation: the site builds with ``mkdocs build --strict``, its generated references
name every scenario key (with a meaning) and every command, and every shell and Python block of
its pages (and of the README) runs as written, the blocks of a page in order in one folder. A block that must not run says why in an HTML
comment on the line before it (``<!-- not run: 2-minute study -->``); one that must fail says
its exit code (``<!-- exit: 2 -->``). An unmarked block that fails fails its test, and so does one
whose line promises an output (``# prints "engine: compiled (numba)"``, the text in double
quotes) that its stdout does not hold."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import ROOT, hsmc_mj_command

PAGES = sorted((ROOT / "docs").glob("*.md")) + [ROOT / "README.md"]
RUN = {"bash": "bash", "sh": "bash", "shell": "bash", "python": "python", "py": "python"}
FENCE = re.compile(r"^```([\w-]*)[^\n]*\n(.*?)^```[ \t]*$", re.S | re.M)
MARK = re.compile(r"<!--\s*(not run|exit):\s*(.*?)\s*-->\s*$")
#: a line's promise of what the block prints: ``# prints "TEXT"``
PRINTS = re.compile(r'#\s*prints\s+"([^"]+)"')
#: what a block's working folder holds of the repository (read-only use: links)
LINKED = ("scenarios", "models", "studies", "examples", "bench", "docs", "tests")


def blocks(path: Path, languages=tuple(RUN)):
    """(line, language, code, mark, mark value) of each fenced block of one of ``languages``
    (default: a runnable one)."""
    text = path.read_text()
    for m in FENCE.finditer(text):
        lang = m.group(1).lower()
        if lang not in languages:
            continue
        line = text.count("\n", 0, m.start()) + 1
        before = text[: m.start()].rstrip("\n").rsplit("\n", 1)[-1]
        mark = MARK.search(before)
        yield line, RUN.get(lang, lang), m.group(2), mark.group(1) if mark else None, mark.group(2) if mark else None


CASES = [pytest.param(path, *b, id=f"{path.relative_to(ROOT)}:{b[0]}") for path in PAGES for b in blocks(path)]


_FOLDERS: dict[Path, Path] = {}


@pytest.fixture
def workdir(request, tmp_path_factory):
    """A page's working folder, shared by its blocks (which run in order, as a reader would run
    them: a later block may use a file an earlier one wrote), where the repository's inputs are
    at hand and outputs land apart from it."""
    page = request.node.callspec.params["path"]
    if page not in _FOLDERS:
        folder = _FOLDERS[page] = tmp_path_factory.mktemp(page.stem)
        for name in LINKED:
            (folder / name).symlink_to(ROOT / name)
    return _FOLDERS[page]


@pytest.mark.parametrize("path, line, lang, code, mark, value", CASES)
def test_doc_block_runs(path, line, lang, code, mark, value, workdir):
    if mark == "not run":
        assert value, f"{path}:{line}: a block that is not run says why"
        pytest.skip(f"not run: {value}")
    expected = int(value) if mark == "exit" else 0
    env = dict(os.environ, CI="1", MPLBACKEND="Agg", NO_COLOR="1", COLUMNS="120",
               PATH=os.pathsep.join([str(Path(sys.executable).parent), os.environ.get("PATH", "")]))
    argv = ["bash", "-e", "-o", "pipefail", "-c", code] if lang == "bash" else [sys.executable, "-c", code]
    done = subprocess.run(argv, cwd=workdir, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == expected, (f"{path.relative_to(ROOT)}:{line}: exit {done.returncode}, expected {expected}\n"
                                         f"{done.stdout[-3000:]}\n{done.stderr[-3000:]}")
    for text in PRINTS.findall(code):
        assert text in done.stdout, (f"{path.relative_to(ROOT)}:{line}: the block says it prints {text!r}; "
                                     f"it printed:\n{done.stdout[-3000:]}")


def test_every_block_is_found():
    """The runner sees the blocks it should (a fence it cannot parse would pass silently)."""
    for path in PAGES:
        text = path.read_text()
        fences = [m for m in re.finditer(r"^```(\w*)", text, re.M)]
        assert len(fences) % 2 == 0, f"{path}: an unclosed code fence"
    langs = {lang for p in PAGES for _, lang, *_ in blocks(p)}
    assert langs == {"bash", "python"}


def test_the_site_builds_strictly_with_every_key_and_command(tmp_path):
    site = tmp_path / "site"
    done = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-d", str(site)], cwd=ROOT,
                          capture_output=True, text=True, timeout=600, env=dict(os.environ, CI="1"))
    assert done.returncode == 0, done.stderr[-5000:]
    from hsmc_mj.kinds import registry
    from hsmc_mj.reference import scenario_keys

    page = (site / "scenario-reference" / "index.html").read_text()
    keys = scenario_keys()
    for key in ("seed", "timing.duration", "controller.k", "actuator[i].u_max", "disturbance.terms[i].amplitude",
                "events[i].body", "plant.perturb.mass", "sensors.rate_filter", "metrics.tolerance"):
        assert key in keys
    for key in keys:
        assert f"<code>{key}</code>" in page, key
    for group in registry.GROUPS:
        for name in registry.kinds(group):
            assert f"<code>type: {name}</code>" in page, (group, name)
    cli = (site / "cli" / "index.html").read_text()
    for command in ("run", "view", "check", "linearize", "validate", "replay", "runs", "plot", "report", "bench",
                    "sweep", "tune"):
        assert f"<code>hsmc-mj {command}</code>" in cli, command
    assert "<code>--trajectory</code>" in cli and "<code>--jobs</code>" in cli


def test_every_scenario_key_has_a_type_default_and_meaning():
    from hsmc_mj.reference import scenario_reference

    rows = [[c.strip() for c in re.split(r"(?<!\\)\|", line)[1:-1]]
            for line in scenario_reference().splitlines() if line.startswith("| `")]
    assert len(rows) > 90
    for key, kind, default, meaning in rows:
        assert kind and default and len(meaning) > 3, f"{key}: type {kind!r}, default {default!r}, meaning {meaning!r}"


@pytest.mark.parametrize("line, code", [(b[0], b[2]) for b in blocks(ROOT / "docs" / "scenarios.md", ("yaml",))],
                         ids=lambda v: str(v) if isinstance(v, int) else None)
def test_the_scenario_references_yaml_blocks_validate_as_written(line, code, tmp_path):
    """A YAML block of docs/scenarios.md is a scenario (or a part of one, put on the paper's):
    ``hsmc-mj validate`` takes it as written. The Realism block's ``rates: true`` was YAML's
    boolean and refused ("Input should be 'true' or 'difference' (got True)"; found by an audit)."""
    path = tmp_path / "block.yaml"
    whole = re.search(r"^(extends|name):", code, re.M) is not None  # a whole scenario, else a part
    path.write_text(code if whole else f"extends: {ROOT / 'scenarios' / 'paper_fig3.yaml'}\n{code}")
    done = subprocess.run([*hsmc_mj_command(), "validate", str(path)], cwd=ROOT / "scenarios",
                          capture_output=True, text=True, timeout=300, env=dict(os.environ, NO_COLOR="1"))
    assert done.returncode == 0, f"docs/scenarios.md:{line}:\n{done.stderr}"
