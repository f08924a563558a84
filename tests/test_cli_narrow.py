"""What the CLI shows in a terminal (or a log), at 80 columns most of all. ``hsmc-mj --help``: each
command's line is the first sentence of its docstring, wrapped to the panel (typer's rich mode
kept the docstring's own line breaks there, so entries wrapped raggedly and ran on for whole
paragraphs); no reStructuredText backticks in any command's help (``run`` was shown
literally). A run's summary: each threshold's source beside its check."""

from __future__ import annotations

import os
import re
import subprocess

from conftest import SCENARIOS as SCENARIOS_DIR, hsmc_mj_command

WIDTH = 80


def _help(*args: str) -> str:
    env = dict(os.environ, COLUMNS=str(WIDTH), NO_COLOR="1", CI="1", TERM="dumb")
    done = subprocess.run([*hsmc_mj_command(), *args, "--help"], env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    return done.stdout


def _commands_panel(text: str) -> dict[str, list[str]]:
    """The Commands panel's entries: name -> its lines of text (the box's borders removed)."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if "Commands" in line and line.startswith("╭"))
    entries: dict[str, list[str]] = {}
    for line in lines[start + 1:]:
        if line.startswith("╰"):
            break
        body = line[2:-1].rstrip()  # "│ " ... "│"
        name, rest = body[:11].strip(), body[11:].strip()
        if name:
            entries[name] = [rest]
        else:
            entries[list(entries)[-1]].append(rest)
    return entries


def _first_paragraph(doc: str) -> str:
    return " ".join(doc.strip().split("\n\n")[0].split())


def test_each_commands_line_is_its_first_sentence_filled_to_the_panel():
    from hsmc_mj.cli.app import app

    docs = {info.callback.__name__: info.callback.__doc__ for info in app.registered_commands}
    entries = _commands_panel(_help())
    assert set(entries) == set(docs) and len(entries) >= 12
    column = WIDTH - 4 - 11  # the panel's borders and padding, and the names' column
    for name, lines in entries.items():
        text = " ".join(lines)
        paragraph = _first_paragraph(docs[name])
        assert paragraph.startswith(text) and text.endswith("."), (name, text)
        # a sentence of its own: the docstring's next sentence is not listed
        assert re.match(r"\s+[A-Z]", paragraph[len(text):]) or len(text) == len(paragraph), (name, text)
        for line, following in zip(lines, lines[1:]):  # filled: the next word would not have fitted
            assert len(line) + 1 + len(following.split()[0]) > column, (name, lines)


def test_no_command_help_shows_rst_backticks_or_cuts_a_word():
    """Nor cuts a word of an option's help at 80 columns (--trajectory's 'y1…', --connect's
    URL 'rerun+http://127.0.0.1:…': a newcomer's audit)."""
    from hsmc_mj.cli.app import app

    for info in app.registered_commands:
        text = _help(info.callback.__name__)
        assert "``" not in text and "…" not in text, (info.callback.__name__, text)


def test_a_runs_sources_are_each_beside_its_check_at_80_columns():
    """Where the expectations table with its source column does not fit, each check's source
    is in a column of its own beside the check, wrapped under itself (before: 'source of ...'
    lines whose continuation ran back to the margin, under the checks)."""
    import yaml

    from conftest import SCENARIOS

    scenario = SCENARIOS / "paper_fig3.yaml"
    expect = yaml.safe_load(scenario.read_text())["expect"]
    sources = {key: spec["source"] for key, spec in expect.items() if isinstance(spec, dict) and "source" in spec}
    env = dict(os.environ, COLUMNS=str(WIDTH), NO_COLOR="1", CI="1")
    done = subprocess.run([*hsmc_mj_command(), "run", str(scenario), "--record", "none", "--set", "timing.duration=0.5"],
                          env=env, capture_output=True, text=True, timeout=300)
    lines = done.stdout.splitlines()
    start = lines.index("sources of the thresholds:") + 1
    rows: list[list[str]] = []
    for line in lines[start:]:
        if not line.startswith("  "):
            break
        assert len(line) <= WIDTH
        rows.append([line]) if line[2] != " " else rows[-1].append(line)
    assert len(rows) == len(sources) >= 8
    for first, *more in rows:
        key = first.split()[0]
        column = re.search(r"\S\s{2,}(\S)", first).start(1)  # where the source starts
        assert all(len(m) - len(m.lstrip()) == column for m in more), (first, more)  # hanging under the source
        text = " ".join([first[column:].strip()] + [m.strip() for m in more])
        assert text == sources[key], (key, text)


def test_a_settling_time_past_a_shortened_runs_end_is_marked_so():
    """A run shortened with --set timing.duration=2 cannot show a settling time bounded at
    2.3 s: it failed like a real miss (found by an audit). It still fails, marked, with why;
    a check whose bound lies inside the run is not marked."""
    from hsmc_mj.analysis.expectations import Check, evaluate

    metrics = {"end_time": 2.0, "settle_time.x3": None, "settle_time.x1": None}
    records = evaluate([Check("settle_time.x3", "lt", 2.3), Check("settle_time.x1", "lt", 1.5)], metrics)
    assert [(r["passed"], r["past_the_end"]) for r in records] == [(False, True), (False, False)]
    env = dict(os.environ, COLUMNS="120", NO_COLOR="1", CI="1")
    done = subprocess.run([*hsmc_mj_command(), "run", str(SCENARIOS_DIR / "class" / "ball_beam_hsmc.yaml"), "--record", "none",
                           "--set", "timing.duration=2"], env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 1
    [row] = [line for line in done.stdout.splitlines() if line.strip().startswith("settle_time.x3 < 2.3") and "│" in line]
    assert row.rstrip().endswith("FAIL*")
    assert "* not settled by the run's end, t = 2 s, before the check's bound" in done.stdout


def test_check_in_80_columns_names_each_scenario_and_failed_check_whole():
    """`check`'s table cut names in an 80-column log ('paper_fig6_h…', 'late_max_abs.…', so
    the failing metric was never named; found by an audit): where it does not fit, a scenario a
    line and each failed check whole on its own; the claims tables fit the 80 columns."""
    env = dict(os.environ, COLUMNS=str(WIDTH), NO_COLOR="1", CI="1")
    scenarios = [SCENARIOS_DIR / "class" / "tora_hsmc.yaml", SCENARIOS_DIR / "paper_fig6_hsmc.yaml"]
    done = subprocess.run([*hsmc_mj_command(), "check", *map(str, scenarios), "--set", "timing.duration=2"], env=env,
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 1, done.stderr  # a 2 s TORA cannot settle its cart to 13 mm late
    lines = done.stdout.splitlines()
    assert "…" not in done.stdout and max(map(len, lines)) <= WIDTH, done.stdout
    assert any(line.startswith("tora_hsmc: completed 20/20, t end 2 s, 4 of 5 checks passed") for line in lines)
    assert "  failed: late_max_abs.x1 < 0.013: 0/20 seeds [0%, 16%], needs every seed" in lines
    assert any(line.startswith("paper_fig6_hsmc: completed 20/20") for line in lines)


def test_linearize_in_80_columns_prints_every_entry_whole():
    """n = 4 away from the origin: the [A | B] table cut its entries in an 80-column log
    ('664.…', '-0.00…'; found by an audit). It is split into blocks of columns, each entry the
    --json value to six figures."""
    import json

    import numpy as np

    scenario, at = str(SCENARIOS_DIR / "cart_triple_pendulum_hsmc.yaml"), "0.1,0.5,0.1,-0.5,0.1,0.5,0,0.2"
    env = dict(os.environ, COLUMNS=str(WIDTH), NO_COLOR="1", CI="1")
    shown = subprocess.run([*hsmc_mj_command(), "linearize", scenario, "--at", at], env=env, capture_output=True,
                           text=True, timeout=300)
    exact = subprocess.run([*hsmc_mj_command(), "linearize", scenario, "--at", at, "--json"], env=env, capture_output=True,
                           text=True, timeout=300)
    assert shown.returncode == exact.returncode == 0, shown.stderr + exact.stderr
    lines = shown.stdout.splitlines()
    assert "…" not in shown.stdout and max(map(len, lines)) <= WIDTH, shown.stdout
    out = json.loads(exact.stdout)
    values = np.column_stack([np.array(out["A"]), np.array(out["B"])])
    cells = {}  # row name -> its entries, over the blocks
    for line in lines:
        parts = [p.strip() for p in line.split("│")]
        if len(parts) > 2 and parts[1].endswith("'"):
            cells.setdefault(parts[1][:-1], []).extend(parts[2:-1])
    assert list(cells) == out["state_names"]
    for i, name in enumerate(out["state_names"]):
        assert cells[name] == [f"{v:.6g}" for v in values[i]], name


def test_a_slow_start_on_the_compiled_engine_says_numba_is_compiling():
    """The first compiled run of a law spends ~10 s in numba before t moves: the slow-run line
    said only 'no simulated time yet', which read like a stuck controller (a newcomer's audit)."""
    import types

    from hsmc_mj.cli.slow import _line

    def sim(engine, t):
        return types.SimpleNamespace(data=types.SimpleNamespace(time=t), control_period=1e-3, steps=10_000, timestep=1e-3,
                                     controller=None, _engine=(engine, None))

    assert "numba is compiling the law" in _line(sim("compiled", 0.0), 3.2)
    assert "numba" not in _line(sim("python", 0.0), 3.2)
    assert "numba" not in _line(sim("compiled", 0.01), 3.2) and "slower than real time" in _line(sim("compiled", 0.01), 3.2)
