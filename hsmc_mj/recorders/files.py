"""Recording files: a temporary file in the output folder while the run goes on, linked to its
final name only once complete and on the disk, so neither a crash nor a second run leaves or
clobbers a file."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from ..errors import ScenarioError
from ..base.fileio import PublishError, public_mode, publish

__all__ = ["PendingFile", "check_out_dir"]


def check_out_dir(out: Path, source: str, option: str = "--out", what: str = "recordings") -> Path:
    """Create ``out`` if needed and prove it writable now, before anything runs (ScenarioError
    naming ``option``, the command's option that gave the folder for ``what``)."""
    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=out, prefix=".hsmc-probe-")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise ScenarioError(source, option, f"cannot write {what} to {out}: {exc.strerror or exc}") from None
    return out


class PendingFile:
    """A hidden ``.<final name>.<random>.tmp`` in the final folder, published by :meth:`commit`
    once complete (synced, then linked under a free name: see :func:`hsmc_mj.base.fileio.publish`)."""

    def __init__(self, final: Path, source: str):
        self.final = Path(final)
        self.kept = False  # publishing found no free name: the data stays in the temporary file
        try:
            fd, tmp = tempfile.mkstemp(dir=self.final.parent, prefix=f".{self.final.name}.", suffix=".tmp")
        except OSError as exc:
            raise ScenarioError(source, "--out", f"cannot write {self.final}: {exc.strerror or exc}") from None
        os.close(fd)
        self.tmp = Path(tmp)
        os.chmod(self.tmp, public_mode())  # mkstemp makes it private; a recording is not

    def commit(self) -> Path:
        """Give the finished file its final name (or the next free variant; never an existing
        file's) and return it. If no name is free, the data stays in :attr:`tmp` (PublishError)."""
        try:
            self.final = publish(self.tmp, self.final)
        except PublishError:
            self.kept = True
            raise
        return self.final

    def discard(self) -> None:
        if not self.kept:
            self.tmp.unlink(missing_ok=True)
