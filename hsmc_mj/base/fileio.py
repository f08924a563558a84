"""Writing files that are complete or absent: durable, published without replacing anything
by surprise, with the permissions the user's umask gives.

* :func:`write_atomic` writes a report, table or figure through a temporary file in the
  target's folder, flushes it to the disk (fsync) and then renames it over the target, so a
  reader sees the old file or the whole new one, never a part. A target that exists and is not
  a regular file (``/dev/stdout``, a FIFO) is written directly: there is nothing to replace.
* :func:`publish` gives a finished temporary recording its final name with a hard link, which
  never replaces an existing file; if the name is taken it takes the next free variant.
* :func:`check_output_file` refuses, before anything runs, an output path that cannot be
  written (a folder, a folder that cannot be created or written).
"""

from __future__ import annotations

import errno
import os
import secrets
import stat
import tempfile
from pathlib import Path

from ..errors import ScenarioError

__all__ = ["public_mode", "sync_file", "sync_dir", "write_atomic", "publish", "check_output_file", "check_distinct_outputs",
           "PublishError", "NAME_VARIANTS"]

#: variants of a taken final name tried before random ones: name-1 ... name-9
NAME_VARIANTS = 9
#: random variants tried after those (32 random bits each: a collision needs a planted file)
RANDOM_VARIANTS = 16


class PublishError(OSError):
    """No free name for a finished file; the data stays in the temporary file named here."""


def public_mode() -> int:
    """0o666 less the process's umask: the mode ``open()`` gives a new file (``mkstemp`` gives 0o600)."""
    umask = os.umask(0o022)
    os.umask(umask)
    return 0o666 & ~umask


def sync_file(path: str | Path) -> None:
    """Flush a closed file's data to the disk (what is linked into place must be on it)."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def sync_dir(path: str | Path) -> None:
    """Make a new name in ``path`` durable; file systems that cannot sync a folder are let be."""
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:  # EINVAL/EBADF on some file systems: the rename itself is still atomic
        pass
    finally:
        os.close(fd)


def _is_special(path: Path) -> bool:
    """An existing path that is not a regular file nor a folder (a device, a FIFO, a socket)."""
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return False
    return not stat.S_ISREG(mode) and not stat.S_ISDIR(mode)


def check_output_file(path: Path, option: str) -> None:
    """Refuse now, before a run, an output file that cannot be written: ``path`` is a folder,
    or its folder cannot be created or holds no new file (ScenarioError naming ``option``)."""
    path = Path(path)
    try:
        info = os.stat(path)
    except FileNotFoundError:
        info = None
    except OSError as exc:  # a name too long (ENAMETOOLONG), a loop of symlinks, a part that is a file
        raise ScenarioError(option, None, f"cannot write {_shown(path)}: {exc.strerror or exc}") from None
    if info is not None and stat.S_ISDIR(info.st_mode):
        raise ScenarioError(option, None, f"{path} is a folder; expected the name of a file to write")
    if info is not None and not stat.S_ISREG(info.st_mode):
        _check_special_output(path, info.st_mode, option)
        return  # written directly (e.g. /dev/stdout)
    parent = path.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=parent, prefix=f".{path.name}.", suffix=".tmp")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise ScenarioError(option, None, f"cannot write {_shown(path)}: {exc.strerror or exc}") from None


def _shown(path: Path, limit: int = 200) -> str:
    """A path for a message, cut in the middle when long (a 300-byte name stays one line)."""
    text = str(path)
    return text if len(text) <= limit else f"{text[:limit // 2]}…{text[-limit // 2:]} ({len(text)} characters)"


def check_distinct_outputs(outputs: dict[str, Path | None], inputs: dict[str, Path] | None = None) -> None:
    """Refuse two output options naming one file (``--json X --trajectory X``: the second
    written would replace the first), or an output naming an input (``--json s.yaml`` would
    replace the scenario). Paths are compared as the OS resolves them (symlinks, ``..``);
    special files such as /dev/stdout may be shared."""
    seen: dict[str, str] = {}
    for what, path in (inputs or {}).items():
        try:
            seen[os.path.realpath(path)] = what
        except (OSError, ValueError):
            continue
    for option, path in outputs.items():
        if path is None or _is_special(Path(path)):
            continue
        try:
            key = os.path.realpath(path)
        except (OSError, ValueError):
            continue
        if key in seen:
            raise ScenarioError(option, None, f"{path} is also the file of {seen[key]}; give each output its own file "
                                "(writing it would replace that)")
        seen[key] = option


def _check_special_output(path: Path, mode: int, option: str) -> None:
    """A device or FIFO as an output, checked without blocking: a character device (/dev/null,
    /dev/stdout on a terminal, /dev/full) is written directly; a FIFO only if a process reads
    it now (a FIFO nobody reads would block the command forever, deaf to Ctrl-C); a block
    device or a socket never (a disk is not an output file)."""
    if stat.S_ISCHR(mode):
        return
    if stat.S_ISFIFO(mode):
        try:  # held open until written: closing it now would end the reader's input (EOF)
            _held_fifos.setdefault(os.path.realpath(path), _open_fifo(path))
        except OSError as exc:
            if exc.errno == errno.ENXIO:
                raise ScenarioError(option, None, f"{path} is a FIFO (named pipe) that no process is reading: writing "
                                    "it would wait forever; start its reader first, or give a file") from None
            raise ScenarioError(option, None, f"cannot write {_shown(path)}: {exc.strerror or exc}") from None
        return
    kind = "a block device" if stat.S_ISBLK(mode) else "a socket" if stat.S_ISSOCK(mode) else "not a regular file"
    raise ScenarioError(option, None, f"{path} is {kind}; expected the name of a file to write")


#: FIFOs checked as outputs, by real path: their write end, opened by the check (see above)
_held_fifos: dict[str, int] = {}


def _open_fifo(path: Path) -> int:
    """A FIFO opened for writing without waiting for a reader (ENXIO if there is none), then
    made blocking again so that a slow reader is waited for, not lost."""
    import fcntl

    fd = os.open(path, os.O_WRONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    fcntl.fcntl(fd, fcntl.F_SETFL, fcntl.fcntl(fd, fcntl.F_GETFL) & ~os.O_NONBLOCK)
    return fd


def write_atomic(path: str | Path, write, *, binary: bool = False) -> Path:
    """Call ``write(fh)`` on a temporary file next to ``path``, sync it and rename it to ``path``
    (mode by the umask). On any error the temporary file is removed and the error raised: the
    target is the old file or the complete new one."""
    path = Path(path)
    if _is_special(path):
        fifo = stat.S_ISFIFO(os.stat(path).st_mode)
        # the end the check opened, else a new one (a reader gone: ENXIO, never a hang)
        target = (_held_fifos.pop(os.path.realpath(path), None) or _open_fifo(path)) if fifo else path
        with open(target, "wb" if binary else "w", **({} if binary else {"newline": ""})) as fh:
            write(fh)
        return path
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb" if binary else "w", **({} if binary else {"newline": ""})) as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, public_mode())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    sync_dir(path.parent)
    return path


def _candidates(final: Path):
    yield final
    for i in range(1, NAME_VARIANTS + 1):
        yield final.with_name(f"{final.stem}-{i}{final.suffix}")
    for _ in range(RANDOM_VARIANTS):
        yield final.with_name(f"{final.stem}-{secrets.token_hex(4)}{final.suffix}")


def publish(tmp: Path, final: Path) -> Path:
    """Sync the finished file ``tmp`` and give it ``final`` as its name, or the first free of
    ``final-1`` ... ``final-9`` and then random variants: a hard link never replaces an existing
    file, so another file is never clobbered, nor returned as this one. Where the file system
    has no hard links, a rename to a name that is free. If no name is free (only planted files
    can do that: the final name holds the run id) the data stays in ``tmp`` and PublishError
    says so."""
    tmp, final = Path(tmp), Path(final)
    sync_file(tmp)
    for target in _candidates(final):
        try:
            os.link(tmp, target)
        except FileExistsError:
            continue
        except OSError as exc:
            if exc.errno not in (errno.EPERM, errno.ENOTSUP, errno.EOPNOTSUPP, errno.EMLINK, errno.ENOSYS):
                raise
            if os.path.lexists(target):  # no hard links here: rename, if the name is free
                continue
            os.rename(tmp, target)
        else:
            tmp.unlink()
        sync_dir(target.parent)
        return target
    raise PublishError(errno.EEXIST, f"every name for {final.name} is taken ({final.stem}-1..-{NAME_VARIANTS} and "
                                     f"{RANDOM_VARIANTS} random variants); the recording is kept as {tmp}")
