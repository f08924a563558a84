"""``replay``, ``runs``, ``plot`` and ``report``: recordings opened, listed, drawn, and the
paper's figures with their page (the work is :mod:`hsmc_mj.viewing.commands`')."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from ..errors import ScenarioError
from .guard import _guard, console, err_console
from .options import path_option, path_parser


@_guard
def replay(
    recording: Annotated[Path, typer.Argument(help="A .rrd or .mcap recording.")],
    web: Annotated[bool, typer.Option("--web", help="Serve Rerun's web viewer instead of opening a window.")] = False,
    web_port: Annotated[int, typer.Option("--web-port", min=0, max=65535, help="The web viewer's HTTP port (with --web; 0: any free port).")] = 9090,
    grpc_port: Annotated[int, typer.Option("--grpc-port", min=0, max=65535, help="The port of Rerun's gRPC server that holds the recording (with --web; default 0: any free port).")] = 0,
    bind: Annotated[str, typer.Option("--bind", help="The IP address both servers listen on (with --web; 0.0.0.0 or :: for every interface).")] = "127.0.0.1",
) -> None:
    """Open a recording in the Rerun viewer shipped with rerun-sdk (an MCAP through a temporary
    .rrd: the same view). With --web, serve Rerun's web viewer until Ctrl-C and print the URL that
    opens the recording. Without a display, says so and prints the command to use elsewhere."""
    from ..viewing.commands import replay as do_replay

    raise typer.Exit(do_replay(recording, web, console, err_console, web_port=web_port, grpc_port=grpc_port, bind=bind))


@_guard
def runs(
    folder: Annotated[Optional[Path], typer.Argument(help="Folder of recordings (default: recordings).",
                                                     parser=path_parser("FOLDER"), metavar="FOLDER")] = None,
) -> None:
    """List the recordings in a folder: scenario, date, duration, status and pass/fail."""
    from ..viewing.commands import list_runs

    if folder is not None and not folder.exists() and folder.suffix not in (".rrd", ".mcap"):
        # a folder named on the command line that is not there is a typo, not "no recordings yet"
        raise ScenarioError(str(folder), None, "does not exist: give a folder of recordings (hsmc-mj run writes "
                            "them to recordings/ unless --out says otherwise) or a .rrd/.mcap file")
    raise typer.Exit(list_runs(folder if folder is not None else Path("recordings"), console))


@_guard
def plot(
    recording: Annotated[Path, typer.Argument(help="A .rrd or .mcap recording.")],
    out: Annotated[Optional[Path], path_option("--out", help="Folder for the PNG (default: the recording's), or the PNG's own path (a name ending .png).")] = None,
    html: Annotated[bool, typer.Option("--html", help="Also write RECORDING.html beside the PNG: one self-contained page with the run's summary, checks, figure, events and its recordings' replay commands.")] = False,
) -> None:
    """Draw a recording's state (angles, rotors and positions, each on their axes), its control
    input, pushes, surfaces and disturbances as a PNG (with --html, also a self-contained HTML
    page of the run)."""
    from ..viewing.commands import plot as do_plot

    raise typer.Exit(do_plot(recording, out, console, page=html))


@_guard
def report(
    out: Annotated[Path, path_option("--out", help="Folder for the figures.")] = Path("docs/figures"),
    recordings: Annotated[Path, path_option("--recordings", help="Folder for the runs' recordings.")] = Path("recordings"),
    scenarios: Annotated[Path, path_option("--scenarios", help="Folder holding the paper's scenarios.")] = Path("scenarios"),
    record: Annotated[str, typer.Option("--record", help="Format the figures are drawn from: rrd or mcap.")] = "rrd",
) -> None:
    """Run the paper's scenarios with recording, draw Figs 3-6 from the recordings and write
    OUT/report.html: one self-contained page with each run's summary, checks, events, the
    figures and the commands that replay the recordings."""
    from ..viewing.commands import report as do_report

    fmt = record.strip().lower()
    if fmt not in ("rrd", "mcap"):  # one format: not run's rrd,mcap or none (nor its message)
        raise ScenarioError("--record", None, f"expected rrd or mcap, got {record!r}")
    raise typer.Exit(do_report(scenarios, recordings, out, fmt, console))
