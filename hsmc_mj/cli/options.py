"""The options every command that reads a scenario shares, and the parser of every path option."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Callable, Optional

import typer

from ..errors import ScenarioError

__all__ = ["SetOption", "path_option", "path_parser"]

SetOption = Annotated[
    Optional[list[str]],
    typer.Option("--set", "-s", help="Override a scenario key: key.path=value (value read as YAML). Repeatable."),
]


def path_parser(option: str, what: str = "folder") -> Callable[[Any], Path]:
    """The parser of a path option (``typer.Option(..., parser=path_parser("--out"))``): the
    text as a Path, as typer's own Path type gives it, except that an empty text is refused
    (ScenarioError naming ``option``, exit 2): ``Path('')`` is ``Path('.')``, so ``--out ''``
    (an unset shell variable, ``--out "$DIR"``) would write into the working folder. An
    explicit ``.`` stays the working folder. ``what``: "folder" or "file", what the option
    names (the message says what was expected). (A ScenarioError raised while the command line
    is parsed is reported by :func:`hsmc_mj.cli.app.main` as the commands' own errors are.)"""

    def parse(value: Any) -> Path:
        if isinstance(value, Path):  # the default
            return value
        if str(value) == "":
            expected = ("a folder's name (write . for the working folder)" if what == "folder"
                        else "the name of a file to write")
            raise ScenarioError(option, None, f"an empty path; expected {expected}")
        return Path(value)

    return parse


def path_option(option: str, what: str = "folder", *, help: str) -> Any:
    """``typer.Option(option, help=help)`` for a path, parsed by :func:`path_parser` (an empty
    path refused) and shown as ``<path>`` in ``--help`` as typer's own Path type is."""
    return typer.Option(option, parser=path_parser(option, what), metavar="<path>", help=help)
