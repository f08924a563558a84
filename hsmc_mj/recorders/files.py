"""Recording files: a temporary file in the output folder while the run goes on, renamed to its
final name only once complete, so neither a crash nor a second run leaves or clobbers a file."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from ..errors import ScenarioError

__all__ = ["PendingFile", "check_out_dir"]


def check_out_dir(out: Path, source: str) -> Path:
    """Create ``out`` if needed and prove it writable now, before anything runs (ScenarioError)."""
    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=out, prefix=".hsmc-probe-")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise ScenarioError(source, "--out", f"cannot write recordings to {out}: {exc.strerror or exc}") from None
    return out


class PendingFile:
    """A hidden ``.<final name>.<random>.tmp`` in the final folder, published by :meth:`commit`."""

    def __init__(self, final: Path, source: str):
        self.final = Path(final)
        try:
            fd, tmp = tempfile.mkstemp(dir=self.final.parent, prefix=f".{self.final.name}.", suffix=".tmp")
        except OSError as exc:
            raise ScenarioError(source, "--out", f"cannot write {self.final}: {exc.strerror or exc}") from None
        os.close(fd)
        self.tmp = Path(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(self.tmp, 0o666 & ~umask)  # mkstemp makes it private; a recording is not

    def commit(self) -> Path:
        """Give the file its final name; never replaces an existing file (a hard link fails if
        the name is taken, and the rename would not), then drop the temporary name."""
        target = self.final
        for i in range(1, 1000):
            try:
                os.link(self.tmp, target)
                break
            except FileExistsError:
                target = self.final.with_name(f"{self.final.stem}-{i}{self.final.suffix}")
            except OSError:  # file systems without hard links: rename if the name is free
                if not target.exists():
                    os.replace(self.tmp, target)
                    self.final = target
                    return target
                target = self.final.with_name(f"{self.final.stem}-{i}{self.final.suffix}")
        self.tmp.unlink(missing_ok=True)
        self.final = target
        return target

    def discard(self) -> None:
        self.tmp.unlink(missing_ok=True)
