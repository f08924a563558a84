"""What the ``replay``, ``runs``, ``plot`` and ``report`` commands do (``cli.py`` only parses)."""

from __future__ import annotations

import os
import shlex
import subprocess
import sys
from pathlib import Path

from rich.console import Console
from rich.markup import escape
from rich.table import Table

from ..errors import ScenarioError

__all__ = ["display_available", "rerun_command", "rerun_executable", "replay", "list_runs", "plot", "report"]


def display_available() -> bool:
    """A native window can open: macOS and Windows always; elsewhere X11 or Wayland is set."""
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def rerun_command() -> list[str]:
    """The Rerun CLI/viewer shipped in the rerun-sdk wheel, run by this interpreter."""
    return [sys.executable, "-m", "rerun_cli"]


def rerun_executable() -> list[str]:
    """Rerun's binary itself, where ``rerun_cli`` finds it (``$RERUN_CLI_PATH``, else the one in
    the wheel): a server started this way is the process signalled and watched, not a Python
    wrapper whose child would outlive it. Else :func:`rerun_command`."""
    override = os.environ.get("RERUN_CLI_PATH")
    if override:
        return [override]
    try:
        import rerun_cli
    except ImportError:
        return rerun_command()
    binary = Path(rerun_cli.__file__).with_name("rerun" + (".exe" if sys.platform == "win32" else ""))
    return [str(binary)] if sys.platform != "darwin" and binary.is_file() else rerun_command()


def _existing(path: Path) -> Path:
    """``path`` if it can be a recording: a regular, non-empty .rrd or .mcap file whose content
    is that format (RecordingError naming it, exit 2, if not)."""
    from ..recorders.readback import check_file

    check_file(path)
    return path


def replay(path: Path, web: bool, console: Console, err: Console, web_port: int = 9090, grpc_port: int = 0,
           bind: str = "127.0.0.1") -> int:
    """Open the recording in the Rerun viewer: a native window, or with ``web`` Rerun's web
    viewer served on ``bind`` (``web_port``, ``grpc_port``; 0: any free port) until Ctrl-C,
    printing the URL that opens the recording. An MCAP is shown through a temporary .rrd of the
    same rows, entities and blueprint (:mod:`.to_rrd`), removed at the end."""
    import tempfile
    from contextlib import nullcontext

    from ..recorders.readback import load

    rec = load(path)  # the file first: a damaged or foreign one is an error wherever it is opened
    quoted = shlex.quote(str(path))
    if web:
        from .web_viewer import check_bind, check_port

        bind = check_bind(bind)  # bad options before any work
        check_port(bind, web_port, "--web-port")
        check_port(bind, grpc_port, "--grpc-port")
    elif not display_available():
        # Rerun itself shows an .rrd as hsmc-mj does; an MCAP only as raw topics (not the run's view)
        alone = f" (or `rerun {quoted}`)" if path.suffix == ".rrd" else ""
        err.print(f"no display here (DISPLAY and WAYLAND_DISPLAY are unset): on a machine with one run "
                  f"`hsmc-mj replay {quoted}`{alone}, or here `hsmc-mj replay {quoted} --web`",
                  highlight=False, soft_wrap=True)
        return 1
    # a folder for an MCAP's .rrd only: a replay of an .rrd killed by SIGKILL (no cleanup runs)
    # left an empty temporary folder behind
    with tempfile.TemporaryDirectory(prefix="hsmc-mj-replay-") if path.suffix == ".mcap" else nullcontext() as tmp:
        rrd = path
        if path.suffix == ".mcap":
            from .to_rrd import rrd_from, stepped_model

            model, why = stepped_model(rec)
            if model is None:
                err.print(f"the 3D view shows the bodies' frames only: {why}", highlight=False, soft_wrap=True)
            rrd = rrd_from(rec, Path(tmp) / f"{path.stem}.rrd", model)
            console.print(f"Rerun shows {path.name} through a temporary .rrd of its rows (the same view as the "
                          "run's .rrd); Foxglove opens the MCAP itself (see the README).", highlight=False, soft_wrap=True)
        if web:
            from .web_viewer import serve_web

            return serve_web(rerun_executable(), rrd, bind, web_port, grpc_port, console, err, shown=path)
        return subprocess.call(rerun_command() + [str(rrd)])


def _stacked_runs(console: Console, folder: Path, found) -> None:
    """The recordings one by one: the path (whole, to copy), then its scenario, date, duration,
    status and result on an indented line."""
    console.print(f"recordings in {folder}", highlight=False, markup=False, soft_wrap=True)
    for path, meta in found:
        console.print(str(path), highlight=False, markup=False, soft_wrap=True)
        if meta is None:
            console.print("  unreadable", highlight=False)
            continue
        result = "[green]pass[/green]" if meta.get("passed") else "[red]FAIL[/red]"
        when = meta.get("created", "?").replace("T", " ").replace("+00:00", "")
        console.print(f"  {escape(str(meta['scenario']))}, {when} UTC, {meta['end_time']:.4g} of {meta['duration']:.4g} s, "
                      f"{escape(str(meta['status']))}, {result}", highlight=False)


def list_runs(folder: Path, console: Console) -> int:
    """The table of the recordings in ``folder`` (or of the one recording ``folder`` names);
    what is not a regular file is skipped, an unreadable recording is a row saying so and,
    below the table, why."""
    from ..recorders.readback import list_recordings, read_meta

    if folder.suffix in (".rrd", ".mcap") or (folder.exists() and not folder.is_dir()):
        found = [(folder, read_meta(folder))]  # one recording: a bad one is an error (exit 2)
        errors = {}
    elif not folder.is_dir():
        console.print(f"no recordings: {folder} does not exist")
        return 0
    else:
        errors: dict = {}
        found = list_recordings(folder, errors)
    if not found:
        console.print(f"no recordings in {folder}")
        return 0
    from ..base.console import fits, print_table

    table = Table(title=f"recordings in {escape(str(folder))}")
    # the file column holds the path a user can copy, whole: never wrapped nor cut (the table is
    # printed at its natural width when that is wider than the console)
    table.add_column("file", no_wrap=True, overflow="ignore")
    for col in ("scenario", "date (UTC)", "duration \\[s]", "status", "result"):
        table.add_column(col, no_wrap=True)
    for path, meta in found:
        shown = escape(str(path))
        if meta is None:
            table.add_row(shown, "?", "?", "?", "unreadable", "—")
            continue
        result = "[green]pass[/green]" if meta.get("passed") else "[red]FAIL[/red]"
        table.add_row(shown, escape(str(meta["scenario"])), meta.get("created", "?").replace("T", " ").replace("+00:00", ""),
                      f"{meta['end_time']:.4g} / {meta['duration']:.4g}", escape(str(meta["status"])), result)
    if fits(console, table):
        print_table(console, table)
    else:  # narrower than the table (it ran past an 80-column terminal): each path whole on its line, its row below
        _stacked_runs(console, folder, found)
    for exc in errors.values():
        console.print(f"unreadable: {exc}", highlight=False, soft_wrap=True, markup=False)
    return 0


def plot(path: Path, out: Path | None, console: Console, page: bool = False) -> int:
    """The run's PNG (and with ``page``, its HTML page beside it: :mod:`hsmc_mj.viewing.html_report`)."""
    from ..viewing.figures import plot_run
    from ..recorders.readback import load

    path = _existing(path)
    rec = load(path)
    png = plot_run(rec, out if out is not None else path.parent)
    console.print(f"wrote {png}", highlight=False, soft_wrap=True)  # a path whole on its line, to copy
    if page:
        from ..viewing.html_report import run_page, write_page

        target = png.with_suffix(".html")
        write_page(run_page(rec, target.parent, png), target)
        console.print(f"wrote {target}", highlight=False, soft_wrap=True)
    return 0


def report(scenarios: Path, recordings: Path, out: Path, fmt: str, console: Console) -> int:
    """Run the paper's scenarios with recording, then draw Figs 3-6 from the recordings."""
    from ..viewing.figures import PAPER_SCENARIOS, paper_figures
    from ..recorders.readback import load
    from ..scenario.runner import prepare, run_setup
    from ..recorders import make_recorder

    files = {role: scenarios / f"{name}.yaml" for role, name in PAPER_SCENARIOS.items()}
    missing = [str(f) for f in files.values() if not f.is_file()]
    if missing:
        where = "" if scenarios.is_absolute() else f" ({scenarios} is relative to the working folder {Path.cwd()})"
        raise ScenarioError("--scenarios", None, f"missing paper scenario(s): {', '.join(missing)}{where}; expected "
                            "the folder holding them: run from the repository's root (the default is scenarios) "
                            "or give --scenarios FOLDER")
    from ..loop import stops

    from ..recorders.files import check_out_dir

    # both folders proven writable before the first run (a file in the way failed after all four)
    folders = ((recordings, "--recordings", "the recordings"), (out, "--out", "the figures"))
    for folder, option, what in folders:  # a file where a folder is expected: said so, before either is made
        above = next((p for p in (folder, *folder.parents) if p.exists()), folder)
        if above.exists() and not above.is_dir():
            raise ScenarioError(option, None, f"{above} is a file, not a folder: give a folder for {what} "
                                "(made if missing)")
    for folder, option, what in folders:
        check_out_dir(folder, "hsmc-mj report", option, what)
    recs, prepared, ran = {}, {}, set()
    table = Table(title="paper scenarios")
    for col in ("scenario", "status", "result", "recording"):
        table.add_column(col)
    try:
        for role, f in files.items():  # build (and prove the folders writable) before any run
            setup, resolved = prepare(f)
            prepared[role] = (setup, resolved, make_recorder(setup, resolved, recordings, (fmt,)))
        for role, (setup, resolved, recorder) in prepared.items():
            with stops.guard():  # a stop ends the run at its next step; its recording is finished whole
                rep = run_setup(setup, resolved)
            stops.note_stop()
            ran.add(role)
            if stops.stopped():  # a stop signal ended this run (its recording is kept): no more runs
                table.add_row(rep.name, rep.result.status, "[yellow]STOPPED[/yellow]", str(recorder.paths[0]))
                break
            recs[role] = load(recorder.paths[0])  # the figures come from the file, not from memory
            table.add_row(rep.name, rep.result.status, "[green]pass[/green]" if rep.passed else "[red]FAIL[/red]",
                          str(recorder.paths[0]))
    finally:  # the recordings of the runs that never started (a stop, a failure): nothing to keep
        for role, (_, _, recorder) in prepared.items():
            if role not in ran:
                recorder.discard()
    console.print(table)
    if stops.stopped():
        import signal

        console.print(f"interrupted ({signal.Signals(stops.command_exit_code() - 128).name}): {len(ran)} of "
                      f"{len(prepared)} runs recorded above; no figures drawn", highlight=False, soft_wrap=True)
        return stops.command_exit_code()
    pngs = paper_figures(recs, out)
    for png in pngs:
        console.print(f"wrote {png}", highlight=False)
    page = _study_page(recs, pngs, out, scenarios, recordings, fmt)
    console.print(f"wrote {page}", highlight=False)
    return 0


#: the paper figures' captions, in paper_figures' order
_CAPTIONS = ("Fig. 3: pendulum angles and cart position, with and without the compensator",
             "Fig. 4: the control force u (HSMC with compensator)",
             "Fig. 5: the layer and subsystem surfaces, with their RMS and total variation after settling",
             "Fig. 6: single-layer vs hierarchical SMC from the small initial state")


def _study_page(recs, pngs, out: Path, scenarios: Path, recordings: Path, fmt: str) -> Path:
    """``<out>/report.html``: the paper's runs and figures on one page."""
    import shlex

    from ..viewing.html_report import study_page, write_page

    command = " ".join(["hsmc-mj", "report", "--out", shlex.quote(str(out)), "--recordings", shlex.quote(str(recordings)),
                        "--scenarios", shlex.quote(str(scenarios)), "--record", fmt])
    target = Path(out) / "report.html"
    text = study_page("hsmc-mj report: the paper's scenarios (Qian, Liu & Yi 2009)", recs,
                      list(zip(_CAPTIONS, pngs)), target.parent, command)
    return write_page(text, target)
