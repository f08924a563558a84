"""``run`` and ``view``: one scenario run, recorded, its summary printed (``view``: inside
MuJoCo's interactive viewer). Exit codes: see :mod:`hsmc_mj.cli.app`."""

from __future__ import annotations

import os
from contextlib import nullcontext
from pathlib import Path
from typing import Annotated, Optional

import typer

from ..errors import ScenarioError
from .guard import _guard, console, err_console, say_interrupted
from . import live as live_cli
from .options import SetOption, path_option


@_guard
def run(
    scenario: Annotated[Path, typer.Argument(help="Scenario YAML file.")],
    set_: SetOption = None,
    json_out: Annotated[Optional[Path], path_option("--json", "file", help="Write the report as JSON here.")] = None,
    trajectory: Annotated[Optional[Path], path_option("--trajectory", "file", help="Write the trajectory as CSV here: columns t, x1..x2n, u (and u_cmd, y1..y2n where the run has them), every control step and the end row.")] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="Print only the verdict line.")] = False,
    record: Annotated[str, typer.Option("--record", help="Recordings to write: rrd,mcap | rrd | mcap | none.")] = "rrd,mcap",
    out_dir: Annotated[Path, path_option("--out", help="Folder for the recordings (one file per run and format).")] = Path("recordings"),
    log_every: Annotated[Optional[int], typer.Option("--log-every", min=1, help="Record every N-th control step (default: the scenario's recording.log_every, 1).")] = None,
    spawn: Annotated[bool, typer.Option("--spawn", help="Start Rerun's native viewer and stream the run into it as it happens.")] = False,
    connect: Annotated[Optional[str], typer.Option("--connect", help="Stream the run to a running Rerun viewer or server at this URL: the gRPC URL the viewer prints (docs/viewing.md).")] = None,
    serve_web: Annotated[bool, typer.Option("--serve-web", help="Serve Rerun's web viewer on 127.0.0.1, stream the run into it and print the URL that opens it; serves on after the run until Ctrl-C.")] = False,
    web_port: Annotated[Optional[int], typer.Option("--web-port", min=0, max=65535, help="With --serve-web: the web viewer's HTTP port (default: any free port).")] = None,
    grpc_port: Annotated[Optional[int], typer.Option("--grpc-port", min=0, max=65535, help="With --serve-web: the gRPC port the stream goes through (default: any free port); with --spawn: the viewer's port (default 9876).")] = None,
    realtime: Annotated[bool, typer.Option("--realtime", help="Pace the run to wall-clock time; `--realtime F` (or --realtime-factor F) paces it to F x wall-clock time (0.1: ten times slower; F at least 1e-6, where each 1 ms step takes 1000 s).")] = False,
    realtime_factor: Annotated[Optional[float], typer.Option("--realtime-factor", help="Pace the run to FACTOR x wall-clock time (0.1: ten times slower; at least 1e-6); implies --realtime.")] = None,
    debug: Annotated[bool, typer.Option("--debug", help="When a plug-in controller fails, print its whole traceback (stderr); an internal error prints its traceback too.")] = False,
) -> None:
    """Run one scenario, print its summary and record it; exit 0 if every expectation holds, else 1
    (2: invalid input or a failed write; 130, 143, 129: stopped by SIGINT, SIGTERM, SIGHUP).
    With --spawn, --connect or --serve-web the .rrd recording is streamed live as well (with
    --record none, only streamed); a viewer that goes away costs only the stream."""
    from ..recorders import parse_kinds

    if debug:  # hsmc-mj's own errors too: cli.guard reads it
        os.environ["HSMC_MJ_DEBUG"] = "1"
    kinds = parse_kinds(record)
    _prestart_writers(kinds, streamed=spawn or connect is not None or serve_web)
    from ..loop import stops
    from ..scenario.runner import prepare

    setup, resolved = prepare(scenario, set_)
    _names_are_text(kinds, {"the scenario file": scenario, "--out": out_dir})
    _check_outputs(scenario, setup, json_out, trajectory)
    if log_every is None:
        log_every = setup.scenario.recording.log_every
    factor = live_cli.realtime_factor(realtime, realtime_factor)
    target, server = live_cli.start_live(spawn, connect, serve_web, web_port, grpc_port, console)
    try:
        report = _run_recorded(setup, resolved, out_dir, kinds, log_every, target, factor, json_out, trajectory, quiet)
        if debug and report.result.debug_traceback:
            err_console.print(report.result.debug_traceback, markup=False, highlight=False, soft_wrap=True)
        if server is not None and report.result.status != "interrupted":
            console.print(f"the run is over; still serving it at {server.url} (Ctrl-C stops)", highlight=False, soft_wrap=True)
            console.file.flush()
            try:
                server.wait()
            except KeyboardInterrupt:
                pass
    finally:
        if server is not None:
            server.stop()
    _say_stopped(report)
    if report.result.status == "interrupted":
        raise typer.Exit(stops.exit_code())
    raise typer.Exit(0 if report.passed else 1)


def _say_stopped(report) -> None:
    """The closing line of a run that a stop signal came to, after its summary: ``interrupted
    (SIGTERM)``, or, if its loop had ended first, that the signal cut nothing (a stop the
    program asked for, the viewer's window closed, says nothing)."""
    from ..loop import stops

    if stops.requested() and not stops.requested_by_program():
        late = report.result.status != "interrupted"
        say_interrupted(stops.AFTER_THE_LOOP if late else None, stops.signal_number())


def _check_outputs(scenario: Path, setup, json_out: Path | None, trajectory: Path | None) -> None:
    """Before the run: --json and --trajectory are distinct writable files, and a trajectory
    CSV (every row) is not asked of a run that keeps only a window of rows."""
    from ..base.fileio import check_distinct_outputs, check_output_file

    keep = setup.scenario.timing.keep_rows
    if trajectory is not None and keep is not None and keep < setup.simulation.total_rows:
        raise ScenarioError(str(scenario), "timing.keep_rows", f"--trajectory writes every row of the run, but the "
                            f"run keeps only the last {keep} of its {setup.simulation.total_rows} rows; unset timing.keep_rows "
                            f"(the recordings hold every row)")
    check_distinct_outputs({"--json": json_out, "--trajectory": trajectory}, {"the scenario file": scenario})
    for option, out in (("--json", json_out), ("--trajectory", trajectory)):
        if out is not None:
            check_output_file(out, option)


def _names_are_text(kinds: tuple[str, ...], paths: dict[str, Path]) -> None:
    """Refuse, before the run, a path that recordings must store as text but whose name is not
    UTF-8 (a file named with byte 0xff): the run would be computed and then lost at the write."""
    if not kinds:
        return
    for what, path in paths.items():
        try:
            str(path).encode("utf-8")
        except UnicodeEncodeError as exc:
            byte = os.fsencode(str(path))[len(str(path)[: exc.start].encode("utf-8", "surrogateescape"))]
            raise ScenarioError(str(path).encode("utf-8", "replace").decode(), None,
                                f"{what}'s path is not UTF-8 text (byte 0x{byte:02x}); the recordings store it as "
                                "text: rename it, or run with --record none") from None


def _prestart_writers(kinds: tuple[str, ...], streamed: bool = False) -> None:
    """Fork the recordings' writers first thing: each imports Rerun, mcap and protobuf while
    this process builds and runs the simulation (a live stream is written by the .rrd's)."""
    from ..recorders import writer

    wanted = kinds + (("rrd",) if streamed and "rrd" not in kinds else ())
    if wanted:
        writer.prestart(wanted, streamed=streamed)


def _run_recorded(setup, resolved, out_dir, kinds, log_every, target, factor, json_out, trajectory, quiet,
                  session=None):
    """Run ``setup`` recorded (and streamed to ``target``, paced by ``factor``), write --json and
    --trajectory, print the summary; the report. ``session``: MuJoCo's viewer (``view``)."""
    from ..loop import stops
    from ..recorders import make_recorder
    from ..scenario.runner import run_setup
    from .slow import slow_run_notice

    # from here on a stop signal ends the run at its next step and nothing is lost: the
    # recordings, the summary and --json are all finished (hsmc_mj.loop.stops)
    with stops.guard():
        recorder = None
        if factor is not None:  # first: the recorder then knows the run is on the Python engine
            on_step = on_finish = None
            if session is not None:
                on_step = session.on_step

                def on_finish(sim, result):  # before the recorder's finish (the pacer goes first)
                    session.finish()
                    if recorder is not None:
                        recorder.extra_events.extend(session.events())
                        recorder.info.push_series = session.series()

            live_cli.attach_pacer(setup.simulation, factor, on_step, on_finish)
        # opens the recordings' temporary files now: an unwritable --out fails before the run
        recorder = make_recorder(setup, resolved, out_dir, kinds, log_every, target)
        if recorder is not None and session is not None:  # before the writers get their job
            recorder.info.interactive = True
        try:
            if session is not None:
                session.launch()
                console.print("MuJoCo's viewer is open: Ctrl+double-click selects a body, Ctrl+right-drag pushes it; "
                              "closing the window ends the run", highlight=False, soft_wrap=True)
                console.file.flush()
            with slow_run_notice(setup.simulation) if factor is None else nullcontext():
                report = run_setup(setup, resolved)
        except BaseException:
            if recorder is not None:
                recorder.discard()
            if session is not None:
                session.close()
            raise
        try:
            _report_run(report, recorder, json_out, trajectory, quiet)
            if session is not None:  # the last frame stays, with how the run ended, until the window closes
                if not session.closed and not session.close_at_end:
                    console.print("the run is over; its last frame stays in MuJoCo's viewer until the window is closed",
                                  highlight=False, soft_wrap=True)
                    console.file.flush()
                session.hold(report.result.status, report.result.reason, "PASSED" if report.passed else "FAILED")
        finally:
            if session is not None:
                session.close()
    return report


def _report_run(report, recorder, json_out, trajectory, quiet) -> None:
    """--json, --trajectory, then the summary and the recordings' paths."""
    from .output import print_summary, write_json, write_trajectory_csv

    # the files first: a failed write is an error (exit 2), never printed over a PASSED
    if json_out is not None:
        write_json(report, json_out)
    if trajectory is not None:
        write_trajectory_csv(report, trajectory)
    if quiet:
        console.print(f"{report.name}: {'PASSED' if report.passed else 'FAILED'} ({report.result.status})")
    else:
        print_summary(report, console)
        for path in recorder.paths if recorder is not None else []:
            console.print(f"recorded {path}", highlight=False, soft_wrap=True)


@_guard
def view(
    scenario: Annotated[Path, typer.Argument(help="Scenario YAML file.")],
    set_: SetOption = None,
    json_out: Annotated[Optional[Path], path_option("--json", "file", help="Write the report as JSON here.")] = None,
    record: Annotated[str, typer.Option("--record", help="Recordings to write: rrd,mcap | rrd | mcap | none.")] = "rrd,mcap",
    out_dir: Annotated[Path, path_option("--out", help="Folder for the recordings (one file per run and format).")] = Path("recordings"),
    realtime_factor: Annotated[float, typer.Option("--realtime-factor", help="Pace the run to FACTOR x wall-clock time (0.5: half speed; at least 1e-6).")] = 1.0,
    close_at_end: Annotated[bool, typer.Option("--close-at-end", help="Close the window as soon as the run ends (scripts); by default its last frame stays, with how the run ended, until the window is closed.")] = False,
) -> None:
    """Run one scenario inside MuJoCo's interactive viewer at real time, with an overlay of t,
    the paper's state x1, x3, ..., the control input u (applied and commanded) and the run's status.
    Ctrl+double-click selects a body, Ctrl+right-drag pushes it: the push acts on the plant and
    is recorded (its times and forces: /events and signals/disturbances/push). Closing the
    window ends the run (status interrupted); at the scenario's duration or a divergence the
    last frame stays with the reason until the window is closed (--close-at-end: at once).
    Exit codes as for 'hsmc-mj run'."""
    from ..recorders import parse_kinds

    kinds = parse_kinds(record)
    _prestart_writers(kinds)
    from ..loop import stops
    from ..loop.interactive import ViewerSession
    from ..viewing.commands import display_available
    from ..base.fileio import check_distinct_outputs, check_output_file
    from ..scenario.runner import prepare

    setup, resolved = prepare(scenario, set_)
    _names_are_text(kinds, {"the scenario file": scenario, "--out": out_dir})
    if json_out is not None:
        check_distinct_outputs({"--json": json_out}, {"the scenario file": scenario})
        check_output_file(json_out, "--json")
    factor = live_cli.realtime_factor(True, realtime_factor, "--realtime-factor")
    if not display_available():
        raise ScenarioError("view", None, "MuJoCo's viewer needs a display (DISPLAY or WAYLAND_DISPLAY is not set); "
                            "run it under a desktop session, or headless with `xvfb-run -a -s '-screen 0 1280x1024x24' hsmc-mj view ...`")
    def said(push):  # each push as it ends, while the run goes on
        console.print(push.summary(), highlight=False, soft_wrap=True)
        console.file.flush()

    session = ViewerSession(setup.simulation, on_push=said, close_at_end=close_at_end)
    report = _run_recorded(setup, resolved, out_dir, kinds, setup.scenario.recording.log_every, None, factor,
                           json_out, None, False, session)
    _say_stopped(report)
    if report.result.status == "interrupted" and not stops.requested_by_program():
        raise typer.Exit(stops.exit_code())
    raise typer.Exit(0 if report.passed else 1)
