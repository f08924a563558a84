"""The options every command that reads a scenario shares."""

from __future__ import annotations

from typing import Annotated, Optional

import typer

SetOption = Annotated[
    Optional[list[str]],
    typer.Option("--set", "-s", help="Override a scenario key: key.path=value (value read as YAML). Repeatable."),
]
