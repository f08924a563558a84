"""The ``hsmc-mj`` console script's entry point.

Loading the command line (typer, rich, numpy) takes a few hundred milliseconds before
:func:`hsmc_mj.cli.app.main` can install its handlers; a Ctrl-C in that time ends the command
like any other stop before a run: one line and exit 130, never a traceback (nothing has been
recorded yet).
"""

from __future__ import annotations

import sys

__all__ = ["main"]


def main() -> None:
    try:
        from .app import main as cli_main
    except KeyboardInterrupt:
        sys.stderr.write("interrupted\n")
        sys.exit(130)
    cli_main()
