"""Standard streams that survive what a shell does to them: any encoding, a closed pipe
(``hsmc-mj run ... | head -1``), a failing file (stdout on a full disk)."""

from __future__ import annotations

import os
import sys


class _PipeSafe:
    """A text stream whose reader may go away or whose file may fail: on the first
    BrokenPipeError (``hsmc-mj run ... | head -1``) or other write error (stdout on a full
    disk, /dev/full: ENOSPC) the file descriptor is pointed at /dev/null and output is dropped
    from then on, so the command still finishes its work (recordings, --json) instead of dying
    with a traceback. A write error other than a closed pipe is kept in :attr:`error`: the
    command then ends with exit 2 saying so (:func:`main`), as for any failed write."""

    def __init__(self, stream, name: str):
        self._stream = stream
        self._broken = False
        self.name = name
        self.error: OSError | None = None

    def write(self, text: str) -> int:
        if not self._broken:
            try:
                return self._stream.write(text)
            except OSError as exc:
                self._silence(exc)
        return len(text)

    def flush(self) -> None:
        if not self._broken:
            try:
                self._stream.flush()
            except OSError as exc:
                self._silence(exc)

    def _silence(self, exc: OSError) -> None:
        self._broken = True
        if not isinstance(exc, BrokenPipeError):
            self.error = exc
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, self._stream.fileno())
            os.close(devnull)
        except (OSError, ValueError, AttributeError):
            pass

    def __getattr__(self, name):
        return getattr(self._stream, name)


def _safe_streams() -> None:
    """stdout/stderr that survive any encoding (PYTHONIOENCODING=ascii: unencodable characters
    become '?'), a closed pipe and a failing file."""
    for name in ("stdout", "stderr"):
        stream = getattr(sys, name)
        if stream is None or isinstance(stream, _PipeSafe):
            continue
        try:
            stream.reconfigure(errors="replace")
        except (AttributeError, ValueError, OSError):
            pass
        setattr(sys, name, _PipeSafe(stream, name))
