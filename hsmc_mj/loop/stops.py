"""Stopping a recorded run on a signal without losing what it recorded.

``hsmc-mj run`` wraps everything from the moment its recordings exist in :func:`guard`. While
guarded, SIGINT (Ctrl-C, to the process or to its whole process group), SIGTERM and SIGHUP
all take the same path, and none of them raises an exception anywhere: the handler only
records the first signal in :data:`flag` and says on stderr what happens next. The simulation
loops poll :data:`flag` (the Python loop once per control step, the compiled loop between its
chunks) and end the run as ``interrupted`` at that step, like any other stop; the recorder
then finishes and publishes the files, the run prints its summary and writes ``--json``, and
the command ends with the line ``interrupted (SIGTERM)`` (:func:`closing_line`, naming the
signal: the same line for all three, before the run and during it) and exits 128 + the
signal's number (130, 143, 129). A signal that comes after the loop has ended changes nothing
but the messages: the files are finished all the same, the closing line says so
(:data:`AFTER_THE_LOOP`) and the exit code is the run's own. Further signals are noted and never abort the finishing, so no
signal can discard rows already computed (SIGKILL still can; the writer then removes its
temporary files). The forked writer process ignores all three signals: it stops when its
run tells it to, or when its run has gone.

One exception: a plug-in controller's code (:mod:`hsmc_mj.kinds.plugins`) that does not return
(a ``compute`` stuck in a loop or a wait) would never let the loop poll. While a plug-in's code
runs, :data:`in_plugin` is set, and a second stop signal, or a SIGTERM or SIGHUP, raises
:class:`Stopped` in it (the handler runs in the main thread, between two bytecodes of the
plug-in's code, or ends its sleep); the loop ends the run ``interrupted`` there and keeps every
row so far, as for any other stop.

Outside :func:`guard`, every command of the ``hsmc-mj`` script (:func:`raise_on_stop`) has
SIGTERM and SIGHUP do what SIGINT does in Python, raise KeyboardInterrupt, so that ``check``,
``sweep``, ``tune``, ``replay`` and ``report`` stop the same way on all three (what finished
is kept, workers and servers are ended) and exit 128 + the signal's number
(:func:`command_exit_code`). In library use nothing changes: SIGINT raises KeyboardInterrupt,
which the loops also turn into ``interrupted``.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from contextlib import contextmanager

__all__ = ["SIGNALS", "flag", "guard", "guarded", "requested", "signal_number", "reason", "exit_code",
           "in_plugin", "Stopped", "raise_on_stop", "command_exit_code", "stopped", "note_stop", "held",
           "closing_line", "AFTER_THE_LOOP"]

#: the signals a guarded run turns into a stop (SIGHUP only where the platform has it)
SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name))

#: flag[0] is the number of the first stop signal of the guarded run, 0 if none came. A list,
#: so that the Python loop's per-step test is one index into a local (no attribute lookup).
flag = [0]
_seen = [0]  # how many stop signals came
_why = [None]  # a stop requested by the program itself (request): why
#: in_plugin[0] is true while a plug-in controller's own code runs (hsmc_mj.kinds.plugins)
in_plugin = [False]
#: loop_over[0] is true once the run's loop has ended (Simulation.run): a signal then stops nothing
loop_over = [False]


class Stopped(BaseException):
    """Raised in a plug-in's code that does not return when a stop must not wait for it (a
    BaseException: the plug-in's ``except Exception`` does not swallow it)."""


def _name(signum: int) -> str:
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


def _on_signal(signum: int, frame) -> None:
    """Record the stop and say what happens; never raise (the finishing must not be cut),
    except into a plug-in's code (see the module doc)."""
    _seen[0] += 1
    cut = in_plugin[0] and (_seen[0] > 1 or signum != signal.SIGINT)
    if cut:
        # in_plugin stays set: a plug-in that swallows Stopped is cut again by the next signal
        flag[0] = flag[0] or signum
        text = (f"hsmc-mj: {_name(signum)}: ending the plug-in controller's code now; the run keeps "
                "every row so far\n")
    elif not flag[0] or (_seen[0] == 1 and _why[0] is not None):
        flag[0] = signum
        if loop_over[0]:
            text = (f"hsmc-mj: {_name(signum)}: the run had ended already; its recordings are being "
                    "finished, with every row (the exit code is the run's own)\n")
        else:
            text = (f"hsmc-mj: {_name(signum)}: stopping the run; its recordings keep every row so far "
                    "and are finished first\n")
        if in_plugin[0]:
            text += "hsmc-mj: (the plug-in controller's code is running: a second Ctrl-C ends it now)\n"
    elif _seen[0] == 2:
        text = (f"hsmc-mj: {_name(signum)}: still finishing the recordings (kill -KILL {os.getpid()} "
                "abandons them)\n")
    else:
        return
    try:
        os.write(2, text.encode("ascii", "replace"))
    except OSError:  # no stderr to tell: the stop still happens
        pass
    if cut:
        raise Stopped(f"{_name(signum)} while the plug-in controller's code ran")


@contextmanager
def guard():
    """Turn SIGINT, SIGTERM and SIGHUP into a recorded stop request while the block runs (the
    previous handlers come back after it). Off the main thread, where Python cannot install
    handlers, it does nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    flag[0] = _seen[0] = 0
    _why[0] = None
    in_plugin[0] = loop_over[0] = False
    previous = {s: signal.signal(s, _on_signal) for s in SIGNALS}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


def guarded() -> bool:
    """Whether a :func:`guard` is active (SIGINT then never raises KeyboardInterrupt, so one
    raised by a plug-in is the plug-in's own, not the user's Ctrl-C)."""
    try:
        return signal.getsignal(signal.SIGINT) is _on_signal
    except (ValueError, OSError):
        return False


def requested() -> bool:
    """Whether a stop signal has come during the guarded block."""
    return flag[0] != 0


def signal_number() -> int:
    """The first stop signal's number (SIGINT when the stop came as a KeyboardInterrupt)."""
    return flag[0] or int(signal.SIGINT)


def request(why: str) -> None:
    """Stop the run at its next step as a signal would, for a reason of the program's own
    (the interactive viewer's window was closed); :func:`reason` then gives ``why``."""
    if not flag[0]:
        _why[0] = why
        flag[0] = int(signal.SIGINT)


def requested_by_program() -> bool:
    """Whether the stop came from :func:`request` rather than from a signal."""
    return _why[0] is not None


def reason(t: float) -> str:
    """The run's reason when it stops at time ``t`` on a signal (or a :func:`request`)."""
    if _why[0] is not None:
        return f"interrupted: {_why[0]} at t = {t:.6g} s"
    return f"interrupted ({_name(signal_number())}) at t = {t:.6g} s"


def exit_code() -> int:
    """The shell's code for a process stopped by the signal: 128 + its number."""
    return 128 + signal_number()


#: the first stop signal of the whole command (0: none), whether it came inside a guard or not
_command = [0]


#: _signals[0]: the stop signals of the command so far; _held[0]: the depth of :func:`held` blocks
_signals = [0]
_held = [0]


def _raise(signum: int, frame) -> None:
    """Outside a guard: the stop signal as KeyboardInterrupt, remembering which it was (inside
    a :func:`held` block, only remembered: the block raises it at its end)."""
    _command[0] = _command[0] or signum
    _signals[0] += 1
    if not _held[0]:
        raise KeyboardInterrupt


@contextmanager
def held():
    """A block where a stop signal's KeyboardInterrupt waits for the block's end (main thread,
    under :func:`raise_on_stop`; elsewhere the block runs as it is).

    For the calls into ``concurrent.futures`` (submit, result, a pool's end): they take locks
    in Python code (``threading.Condition.__enter__`` is a Python function), and a
    KeyboardInterrupt raised between a lock's acquire and the ``with`` that releases it leaves
    the lock taken for good; the pool's manager thread then waits on it forever and the
    process never exits (seen once in CI: a sweep that did not end after SIGHUP). Such a block
    must be short: a stop waits for it."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _held[0] += 1
    before = _signals[0]
    try:
        yield
    finally:
        _held[0] -= 1
    if not _held[0] and _signals[0] != before:  # only _raise counts: under raise_on_stop
        raise KeyboardInterrupt


def raise_if_stopped() -> None:
    """KeyboardInterrupt if a stop signal came outside a guard: where a command's loop takes its
    next result, so that a stop is not lost when its KeyboardInterrupt came while a finalizer
    ran (Python prints and ignores an exception raised in ``__del__``: seen with pyarrow's
    ParquetWriter in a sweep, which then ran on to its end)."""
    if _command[0]:
        raise KeyboardInterrupt


#: the handler :func:`raise_on_stop` installs (a plug-in's KeyboardInterrupt under it may be the user's)
raising_handler = _raise


def raise_on_stop() -> None:
    """For the whole command (the ``hsmc-mj`` script's main): SIGINT, SIGTERM and SIGHUP raise
    KeyboardInterrupt, so that every command stops the same way on each (main thread only);
    and such a KeyboardInterrupt raised while a finalizer ran is not printed (:func:`_unraisable`)."""
    if threading.current_thread() is threading.main_thread():
        _command[0] = 0  # a command starts unstopped
        for s in SIGNALS:
            signal.signal(s, _raise)
        if sys.unraisablehook is not _unraisable:
            _unraisable.previous = sys.unraisablehook
            sys.unraisablehook = _unraisable


def _unraisable(unraisable) -> None:
    """Python's hook for an exception it cannot raise (one from a ``__del__`` or a weakref
    callback), which it prints as a traceback: a stop signal's KeyboardInterrupt that came while
    a finalizer ran (pyarrow's ParquetWriter in a sweep) is the stop, not an error, and the
    command's next :func:`raise_if_stopped` stops it; anything else goes to the hook before."""
    if _command[0] and isinstance(unraisable.exc_value, KeyboardInterrupt):
        return
    _unraisable.previous(unraisable)


_unraisable.previous = sys.__unraisablehook__


def note_stop() -> None:
    """Remember the guarded run's stop signal for the command (a check's seeds each run guarded)."""
    if flag[0] and not _why[0]:
        _command[0] = _command[0] or flag[0]


def stopped() -> bool:
    """Whether a stop signal has come during the command (inside a guard or outside)."""
    return bool(_command[0] or (flag[0] and _why[0] is None))


#: the closing line's detail when the run's loop had ended before the signal came
AFTER_THE_LOOP = "it came after the run had ended; its recordings are complete and the exit code is the run's own"


def closing_line(signum: int | None = None, detail: str | None = None) -> str:
    """A stopped command's last line, the same for every signal and moment: ``interrupted
    (SIGTERM)``, then ``: detail`` if given; ``signum`` None: the command's first stop signal
    (:func:`command_exit_code`)."""
    text = f"interrupted ({_name(signum or command_exit_code() - 128)})"
    return f"{text}: {detail}" if detail else text


def command_exit_code() -> int:
    """128 + the command's first stop signal (130 for a KeyboardInterrupt of unknown origin)."""
    return 128 + (_command[0] or (flag[0] if _why[0] is None else 0) or int(signal.SIGINT))
