"""A file that a library writes through a pipe, so that its write errors are ours to see.

Rerun's file sink (``RecordingStream.save``, rerun-sdk 0.41) writes on a thread of its own and
only *logs* a failed write: on a full disk it leaves a truncated .rrd that nothing reports.
Its other byte outputs do not help: ``binary_stream().read()`` and the callback sink hand out
each piece as a separate RRD stream (a header and footer each), so their concatenation is not
one valid file. Here the file sink writes Rerun's one continuous stream into a pipe
(``/dev/fd/N``); a thread of ours copies the pipe into the real file and keeps the first
write error (a full disk, a file-size limit, an I/O error), which :meth:`PipeFile.finish`
raises. After an error the thread keeps draining the pipe, so Rerun never blocks.
"""

from __future__ import annotations

import os
import threading
from pathlib import Path

__all__ = ["PipeFile", "available"]

#: bytes per read, and the pipe's capacity where it can be set (Linux: F_SETPIPE_SZ)
CHUNK = 1 << 20


def _fd_folder() -> str | None:
    for folder in ("/proc/self/fd", "/dev/fd"):
        if os.path.isdir(folder):
            return folder
    return None


def available() -> bool:
    """Whether a pipe can be opened by name here (Linux, macOS: /dev/fd)."""
    return _fd_folder() is not None


class PipeFile:
    """Copies what is written to :attr:`path` (a pipe's name) into ``target`` on a thread."""

    def __init__(self, target: Path):
        self._fh = open(target, "wb")
        self._read, self._write = os.pipe()
        try:
            import fcntl

            fcntl.fcntl(self._write, fcntl.F_SETPIPE_SZ, CHUNK)
        except (ImportError, AttributeError, OSError):  # the default capacity works too
            pass
        self.path = f"{_fd_folder()}/{self._write}"
        self.error: OSError | None = None
        self.bytes = 0
        self._thread = threading.Thread(target=self._pump, name="hsmc-mj rrd file", daemon=True)
        self._thread.start()

    def opened(self) -> None:
        """The writer holds its own descriptor now: drop ours, so that its close ends the copy."""
        if self._write is not None:
            os.close(self._write)
            self._write = None

    def _pump(self) -> None:
        try:
            while True:
                data = os.read(self._read, CHUNK)
                if not data:
                    return
                if self.error is None:
                    try:
                        self._fh.write(data)
                        self.bytes += len(data)
                    except OSError as exc:
                        self.error = exc
        except OSError as exc:  # reading our own pipe failed: the copy is incomplete
            self.error = self.error or exc
        finally:
            os.close(self._read)

    def finish(self, timeout: float) -> None:
        """After the writer closed the pipe: wait for the copy, close the file; raise the first
        write error (or OSError if the copy did not end within ``timeout`` seconds)."""
        self.opened()
        self._thread.join(timeout)
        if self._thread.is_alive():
            raise OSError(f"the copy of the recording did not end within {timeout:.0f} s")
        try:
            self._fh.close()
        except OSError as exc:
            self.error = self.error or exc
        if self.error is not None:
            raise self.error

    def abort(self) -> None:
        """Give up (the writer is gone or closed): close our ends, never raise."""
        try:
            self.opened()
        except OSError:
            pass
        self._thread.join(5.0)
        try:
            self._fh.close()
        except OSError:
            pass
