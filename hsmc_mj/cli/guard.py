"""What every hsmc-mj command shares: its consoles, and the guard that turns errors into
one-paragraph messages and exit codes (never a traceback)."""

from __future__ import annotations

import os

import typer
from rich.console import Console
from rich.markup import escape

from ..errors import HsmcError

console = Console()
#: the exit code of a bug in hsmc-mj, apart from a verdict's 1 and bad input's 2: a CI job
#: must not read a crash as a failed claim
INTERNAL_ERROR_EXIT = 3
err_console = Console(stderr=True)


def _fail(exc: HsmcError) -> None:
    # emoji=False: a message quoting "pkg.mod:A:b" must not print an emoji for ":A:"
    err_console.print(f"[bold red]error:[/bold red] {escape(str(exc))}", highlight=False, soft_wrap=True, emoji=False)
    raise typer.Exit(exc.exit_code)


def _guard(fn):
    """Turn known errors into one-paragraph messages and exit codes, never a traceback."""
    import functools

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except HsmcError as exc:
            _fail(exc)
        except (typer.Exit, typer.Abort, KeyboardInterrupt):
            raise
        except Exception as exc:  # a bug, not bad input: say so in one line, keep the trace on demand
            if os.environ.get("HSMC_MJ_DEBUG"):
                raise
            err_console.print(
                f"[bold red]internal error:[/bold red] {type(exc).__name__}: {escape(str(exc))} "
                "(set HSMC_MJ_DEBUG=1 for the traceback; please report it)", highlight=False, soft_wrap=True,
            )
            raise typer.Exit(INTERNAL_ERROR_EXIT)

    return wrapper


#: _closed[0]: whether the command has printed its closing line (:func:`say_interrupted`)
_closed = [False]


def say_interrupted(detail: str | None = None, signum: int | None = None) -> None:
    """Print a stopped command's closing line on stderr (``interrupted (SIGTERM)[: detail]``,
    :func:`hsmc_mj.loop.stops.closing_line`), once: a command that said how it stopped is not
    told again by :func:`hsmc_mj.cli.app.main`."""
    from ..loop import stops

    if not _closed[0]:
        _closed[0] = True
        err_console.print(stops.closing_line(signum, detail), highlight=False, soft_wrap=True, markup=False)


def closed() -> bool:
    """Whether the command has printed its closing line."""
    return _closed[0]
