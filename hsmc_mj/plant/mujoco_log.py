"""MuJoCo's warnings, kept out of the working folder and out of stdout.

Without a user handler, MuJoCo's ``mju_warning`` prints the warning to stdout *and* appends it
to ``MUJOCO_LOG.TXT`` in the current working folder (``mju_writeLog``): a run that diverges, or
a model with a ``nan`` in it, would drop that file wherever the user stands and mix text into
``hsmc-mj linearize --json``. :func:`install` sets a handler (``mujoco.set_mju_user_warning``)
that writes each distinct warning once to stderr instead. Warnings about a non-finite or huge
state are not repeated: the run reports them itself as its ``diverged`` status and reason.
"""

from __future__ import annotations

import sys

import mujoco

__all__ = ["install", "handler"]

#: warnings the run reports itself (its status and reason): not echoed
_REPORTED = ("Nan, Inf or huge value",)
_seen: set[str] = set()


def handler(message: str) -> None:
    """Print a MuJoCo warning once per process to stderr (never raises: MuJoCo calls this from C)."""
    try:
        text = str(message).strip()
        if text in _seen or text.startswith(_REPORTED):
            return
        if len(_seen) < 100:
            _seen.add(text)
        sys.stderr.write(f"MuJoCo warning: {text}\n")
    except Exception:
        pass


def install() -> None:
    """Route MuJoCo's warnings through :func:`handler` unless a handler is already set (an
    application embedding hsmc_mj keeps its own)."""
    if mujoco.get_mju_user_warning() is None:
        mujoco.set_mju_user_warning(handler)
