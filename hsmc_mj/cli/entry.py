"""The ``hsmc-mj`` console script's entry point.

Loading the command line (typer, rich, numpy) takes a few hundred milliseconds before
:func:`hsmc_mj.cli.app.main` can install its handlers; a Ctrl-C in that time ends the command
like any other stop before a run: one line and exit 130, never a traceback (nothing has been
recorded yet).

``hsmc-mj run`` that records forks its writer processes first of all, once numpy and MuJoCo
are loaded (both sides need them), so that the writers' own imports (Rerun ~0.3 s, mcap and
protobuf) overlap this process's (:func:`hsmc_mj.recorders.writer.prestart`).

The console script (:func:`script`) ends the process the way Python's exit does (its threads
joined, its ``atexit`` handlers run, stdout and stderr flushed, the same exit status) but
without the interpreter's teardown of every module and object afterwards, which costs a
quarter of a second after each command here (bench/RESULTS.md, 2026-12-24).
"""

from __future__ import annotations

import signal
import sys

__all__ = ["main", "script", "exit_now"]


#: the options of ``run`` that stream it live (through the .rrd's writer)
STREAM_OPTIONS = ("--spawn", "--connect", "--serve-web")


def _streamed(argv: list[str]) -> bool:
    """Whether a ``run`` command line streams the run live (a guess, as :func:`_records`)."""
    return any(a == o or a.startswith(o + "=") for a in argv for o in STREAM_OPTIONS)


def _records(argv: list[str]) -> tuple[str, ...]:
    """The formats a ``run`` command line records (a guess that may err: a writer forked for
    nothing ends when this process does; the command parses its options for real later)."""
    if not argv or argv[0] != "run":
        return ()
    spec = "rrd,mcap"
    for i, arg in enumerate(argv):
        if arg == "--record" and i + 1 < len(argv):
            spec = argv[i + 1]
        elif arg.startswith("--record="):
            spec = arg.split("=", 1)[1]
    return tuple(k for k in ("rrd", "mcap") if k in spec.lower())


def _realtime_value(argv: list[str]) -> list[str]:
    """``--realtime FACTOR`` and ``--realtime=FACTOR`` as ``--realtime-factor FACTOR`` (click's
    options take a value always or never; ``--realtime`` alone stays the flag)."""
    out: list[str] = []
    i = 0
    while i < len(argv):
        arg = argv[i]
        if arg.startswith("--realtime="):
            out += ["--realtime-factor", arg.split("=", 1)[1]]
        elif arg == "--realtime" and i + 1 < len(argv) and _is_number(argv[i + 1]):
            out += ["--realtime-factor", argv[i + 1]]
            i += 1
        else:
            out.append(arg)
        i += 1
    return out


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _one_blas_thread() -> None:
    """One OpenBLAS thread unless the user chose: hsmc-mj's linear algebra is on matrices of a
    few rows, where OpenBLAS's worker threads only spin after each call, on the core the
    recordings' writers need (~0.1 s of CPU in the paper's run); studies run in parallel
    processes instead. (Before numpy loads OpenBLAS, which reads it once.)"""
    import os

    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def _stop_signals_raise() -> None:
    """SIGTERM and SIGHUP, while the command line loads, end it as Ctrl-C does (no traceback,
    the closing line naming the signal)."""
    from ..loop.stops import closing_line  # (signal and os only: loads in no time)

    def stop(signum, frame):
        sys.stderr.write(closing_line(signum) + "\n")
        sys.exit(128 + signum)

    for name in ("SIGTERM", "SIGHUP"):
        if hasattr(signal, name):
            signal.signal(getattr(signal, name), stop)


def _crashes_say_where() -> None:
    """A crash in native code (a plug-in's C or numba code, a library) ends the process with
    its signal (SIGSEGV: exit 139), which said nothing but the shell's "Segmentation fault".
    Python's fault handler writes, before the process ends, which fault it was and the stack
    of the thread it hit: the plug-in's file, line and function. (No handler of ours can do
    more: after a fault, no Python code may run.)"""
    import faulthandler

    if not faulthandler.is_enabled():  # pytest's or -X faulthandler's, kept as they are
        faulthandler.enable(all_threads=False)


def main() -> None:
    _crashes_say_where()
    _stop_signals_raise()
    _one_blas_thread()
    sys.argv[1:] = _realtime_value(sys.argv[1:])
    try:
        kinds = _records(sys.argv[1:])
        if kinds:
            # numpy, MuJoCo and the trajectory first: both processes need them, so the writers
            # inherit them instead of importing them again (~0.2 s of CPU each)
            from ..loop import simulation  # noqa: F401
            from ..recorders.writer import prestart

            prestart(kinds, streamed=_streamed(sys.argv[1:]))
        from .app import main as cli_main
    except KeyboardInterrupt:
        from ..loop.stops import closing_line

        sys.stderr.write(closing_line(signal.SIGINT) + "\n")
        sys.exit(130)
    cli_main()


def script() -> None:
    """The ``hsmc-mj`` console script: :func:`main`, then :func:`exit_now` with its status."""
    try:
        main()
        code = 0
    except SystemExit as stop:
        code = stop.code
    exit_now(code)


def exit_now(code=0) -> None:
    """End the process with ``code`` (as ``sys.exit(code)``: None is 0, a non-integer is
    printed to stderr and is 1) after what Python's own exit does first: wait for the
    threads (``threading._shutdown``), run the ``atexit`` handlers, flush stdout and stderr;
    then ``os._exit``, skipping the teardown of the interpreter's objects (nothing of
    hsmc-mj's is left to it: files are closed where they are written). Where that first
    part is not there (another Python), Python's own exit."""
    import atexit
    import os
    import threading

    shutdown, run_exitfuncs = getattr(threading, "_shutdown", None), getattr(atexit, "_run_exitfuncs", None)
    if shutdown is None or run_exitfuncs is None:
        sys.exit(code)
    if code is None:
        status = 0
    elif isinstance(code, int):
        status = code
    else:
        sys.stderr.write(f"{code}\n")
        status = 1
    shutdown()
    run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a reader that went away (| head), a closed stream
            pass
    os._exit(status & 0xFF)
