"""What ``hsmc-mj --help`` shows in a terminal of 80 columns: each command's line is the first
sentence of its docstring, wrapped to the panel (typer's rich mode kept the docstring's own line
breaks there, so entries wrapped raggedly, a line of a few words after a full one, and ran on
for whole paragraphs); no reStructuredText backticks in any command's help (``run`` was shown
literally)."""

from __future__ import annotations

import os
import re
import subprocess

from conftest import hsmc_mj_command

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


def test_no_command_help_shows_rst_backticks():
    from hsmc_mj.cli.app import app

    for info in app.registered_commands:
        text = _help(info.callback.__name__)
        assert "``" not in text, (info.callback.__name__, text)
