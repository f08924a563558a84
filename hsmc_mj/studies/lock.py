"""One study at a time per results folder: an exclusive lock on ``OUT/study.lock``.

Two sweeps writing into one ``--out`` would both run the pending indices and both write them
(duplicate rows, or one's ``--overwrite`` deleting the other's parts). The lock is the
operating system's (``fcntl.flock``; ``msvcrt.locking`` on Windows), taken without waiting and
held for the whole study, so it goes away with the process however that ends (Ctrl-C, a crash,
``kill -9``): there is never a stale lock to delete by hand. The file itself stays (deleting a
lock file races with the next taker) and holds the holder's pid and command, for the message.
"""

from __future__ import annotations

import os
import sys
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from ..errors import ScenarioError

__all__ = ["hold_out", "LOCK_NAME"]

LOCK_NAME = "study.lock"

# locks this process holds, by folder: a nested hold (the CLI, then run_study) is the same lock
_held: dict[str, list] = {}


def _try_lock(fd: int) -> bool:
    try:
        import fcntl
    except ImportError:  # Windows
        import msvcrt

        try:
            msvcrt.locking(fd, msvcrt.LK_NBLCK, 1)
        except OSError:
            return False
        return True
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return False
    return True


def _lock(fd: int, out: Path) -> bool:
    """Take the lock without waiting: False if another process holds it; exit 2 if the
    folder's filesystem cannot lock (the study would not be protected)."""
    try:
        return _try_lock(fd)
    except OSError as exc:
        raise ScenarioError("--out", None, f"cannot lock {out} ({exc.strerror or exc}): its filesystem does not "
                            "support file locks, so another study could write into it at the same time; "
                            "use a results folder on a local disk") from None


def _holder(path: Path) -> str:
    try:
        text = path.read_text().strip()
    except OSError:
        text = ""
    return f" ({text})" if text else ""


@contextmanager
def hold_out(out: Path, what: str = "study") -> Iterator[Path]:
    """Hold ``out``'s lock for the block; exit 2 at once if another process holds it."""
    out = Path(out)
    key = str(out.resolve())
    if key in _held:
        _held[key][1] += 1
        try:
            yield _held[key][0]
        finally:
            _held[key][1] -= 1
        return
    path = out / LOCK_NAME
    try:
        out.mkdir(parents=True, exist_ok=True)
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as exc:
        raise ScenarioError("--out", None, f"cannot use {out} as the results folder: {exc.strerror or exc}") from None
    try:
        if not _lock(fd, out):
            raise ScenarioError("--out", None, f"{out} is in use by another {what} that is still running{_holder(path)}; "
                                "wait for it to end, or give this one another --out (two studies in one folder "
                                "would run and write the same runs twice)")
        _note_holder(fd)
        _held[key] = [path, 1]
        try:
            yield path
        finally:
            del _held[key]
    finally:
        os.close(fd)  # releases the lock


def _note_holder(fd: int) -> None:
    """Write who holds the lock into the file (best effort: a full disk must not stop the study
    here; the lock is what counts, not its text)."""
    command = " ".join([Path(sys.argv[0]).name, *sys.argv[1:3]]) if sys.argv else "python"
    note = f"pid {os.getpid()}, since {time.strftime('%Y-%m-%d %H:%M:%S')}: {command}\n"
    try:
        os.ftruncate(fd, 0)
        os.lseek(fd, 0, os.SEEK_SET)
        os.write(fd, note.encode())
    except OSError:
        pass
