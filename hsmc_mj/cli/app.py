"""The ``hsmc-mj`` command line: the typer app, its commands in the order ``--help`` lists them
(each group in a module of its own: :mod:`.run`, :mod:`.check`, :mod:`.tools`,
:mod:`.recordings`, :mod:`.studies`), and :func:`main`, the console script's body.

Exit codes: 0 success; 1 a run whose expectations failed (or that diverged unexpectedly);
2 invalid input (the message names the file, the key and what was expected) or a failed write;
130, 143, 129: a run stopped by SIGINT, SIGTERM, SIGHUP (its files finished: hsmc_mj.loop.stops).
"""

from __future__ import annotations

import os
import re
import sys

import typer
from rich.markup import escape

from ..errors import HsmcError
from . import guard
from .guard import err_console, say_interrupted
from . import check as check_cmds, recordings as recordings_cmds, run as run_cmds, tools as tools_cmds
from .streams import _safe_streams
from .studies import register as _register_studies

app = typer.Typer(
    add_completion=False,
    pretty_exceptions_enable=False,
    no_args_is_help=True,
    help="MuJoCo physics-in-the-loop testbed for hierarchical sliding-mode control (Qian, Liu & Yi 2009).",
)

app.command()(run_cmds.run)
app.command()(run_cmds.view)
app.command()(check_cmds.check)
app.command()(tools_cmds.linearize)
app.command()(tools_cmds.validate)
app.command()(recordings_cmds.replay)
app.command()(recordings_cmds.runs)
app.command()(recordings_cmds.plot)
app.command()(recordings_cmds.report)
# bench's options are its argparse parser's (hsmc_mj/cli/bench.py, shared with bench/closed_loop.py):
# typer passes them through, --help included, so that -h and --help print that one help
app.command(context_settings={"allow_extra_args": True, "ignore_unknown_options": True,
                              "help_option_names": []})(tools_cmds.bench)
_register_studies(app)  # sweep and tune (hsmc_mj/cli/studies.py)


def _listed(doc: str | None) -> str:
    """A command's line in ``hsmc-mj --help``: its docstring's first sentence, as one line
    (typer's rich mode keeps a docstring's line breaks there, so the list wrapped raggedly);
    the whole docstring is ``hsmc-mj COMMAND --help``."""
    text = " ".join((doc or "").strip().split("\n\n")[0].split())
    return re.split(r"(?<=\.)\s+(?=[A-Z])", text)[0]


for _info in app.registered_commands:
    _info.short_help = _info.short_help or _listed(_info.callback.__doc__)


def _working_folder_exists() -> None:
    """Exit 2 at once if the working folder was deleted (every relative path, the default
    recordings/ and study-results/ folders included, would fail later as an internal error)."""
    try:
        os.getcwd()
    except OSError as exc:
        err_console.print(f"error: the working folder cannot be used ({exc.strerror or exc}: it was deleted or "
                          "moved while the shell was in it); cd to an existing folder and run the command again",
                          highlight=False, soft_wrap=True, markup=False)
        sys.exit(2)


def _exit_code(code) -> int:
    """The command's exit code, made 2 if its standard output could not be written (a failed
    write, as for --json): a verdict that nobody could read is not a success. Stops (130...)
    keep their code."""
    code = 0 if code is None else (code if isinstance(code, int) else 1)
    failed = getattr(sys.stdout, "error", None)
    if failed is None:
        return code
    try:
        sys.stdout.flush()
    except OSError:
        pass
    err_console.print(f"error: cannot write the command's output to standard output ({failed.strerror or failed}); "
                      "what it writes to files was still written", highlight=False, soft_wrap=True, markup=False)
    return code if code >= 128 else 2


def main() -> None:
    from ..plant.mujoco_log import install

    from ..loop import stops

    _safe_streams()
    guard._closed[0] = False  # a command starts without its closing line said
    stops.raise_on_stop()  # SIGTERM and SIGHUP stop every command as Ctrl-C does (exit 143, 129)
    _working_folder_exists()
    install()
    try:
        app()
    except HsmcError as exc:  # raised while the command line is parsed (options.path_parser)
        err_console.print(f"[bold red]error:[/bold red] {escape(str(exc))}", highlight=False, soft_wrap=True, emoji=False)
        sys.exit(_exit_code(exc.exit_code))
    except KeyboardInterrupt:
        say_interrupted()
        sys.exit(_exit_code(stops.command_exit_code()))
    except SystemExit as exc:
        code = exc.code
        if code == 130 and stops.stopped():  # typer turns a KeyboardInterrupt that left a command into 130
            code = stops.command_exit_code()  # the stop signal's own code (143 for SIGTERM, 129 for SIGHUP)
        if isinstance(code, int) and code > 128 and stops.stopped():
            # the same closing line for every signal, unless the command said its own
            say_interrupted(signum=code - 128)
        sys.exit(_exit_code(code))
    sys.exit(_exit_code(0))


if __name__ == "__main__":
    main()
