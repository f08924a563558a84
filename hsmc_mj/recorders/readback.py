"""Load a recording (.rrd or .mcap) back into numpy arrays, for tests, figures and users.

    rec = load("recordings/paper_fig3-....rrd")
    rec.t, rec.x[:, 0], rec.u, rec.layers, rec.body_pos   # one row per logged step
    rec.u_cmd, rec.y                                       # commanded force, measured state (or None)
    rec.meta["passed"], rec.resolved()                     # the run's metadata and scenario

The last row is the run's end row (the state where it stopped: t = duration for a completed
run) whatever ``log_every``; its parts, surfaces and y are NaN (see
:class:`hsmc_mj.loop.simulation.Trajectory`).

This module is the door: :func:`check_file` (what needs no decoding), then the format's reader,
:mod:`.read_rrd` or :mod:`.read_mcap`, over the format-neutral :mod:`.recording`.
.rrd files are read with ``rerun.chunk.RrdReader`` (rerun-sdk 0.41 has no ``rerun.dataframe``),
.mcap files with the ``mcap`` reader: ``/signals`` decoded by the type in the file's own schema
(mcap-protobuf-support; the JSON rows of earlier recordings too), Foxglove's messages as protobuf.

Nothing damaged loads: a file that is missing, not a regular file, empty, truncated, foreign
(not a recording of hsmc-mj) or misnamed (.rrd content named .mcap or the reverse) is a
:class:`~hsmc_mj.errors.RecordingError` naming it. An MCAP's CRCs are checked (its data
section, summary and every chunk) before anything is decoded; the outcome record of either
format holds digests of the rows and of the metadata (``recorders/meta.py``), recomputed from
what was loaded (:func:`_verify`), so a flipped bit is an error, never altered values.
Recordings from before the digests have none and load as they did.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path
from typing import Any

from ..errors import RecordingError
from .read_mcap import load_mcap, read_mcap_meta
from .read_rrd import blueprint_views, load_rrd, read_rrd_meta
from .recording import _MAGIC, _RRD_END, Recording, parse_meta

__all__ = ["Recording", "load", "read_meta", "parse_meta", "list_recordings", "check_file", "blueprint_views"]


def load(path: str | Path) -> Recording:
    """The recording at ``path``, verified (RecordingError if it cannot be trusted or read)."""
    path = Path(path)
    kind = check_file(path)
    return load_rrd(path) if kind == "rrd" else load_mcap(path)


def read_meta(path: str | Path) -> dict[str, Any]:
    """Only the run's metadata (fast: no signal is decoded), verified against its digest where
    the recording has one (RecordingError if it cannot be trusted or read)."""
    path = Path(path)
    kind = check_file(path)
    return read_rrd_meta(path) if kind == "rrd" else read_mcap_meta(path)


def list_recordings(folder: str | Path, errors: dict[Path, RecordingError] | None = None,
                    ) -> list[tuple[Path, dict[str, Any] | None]]:
    """Every .rrd and .mcap in ``folder`` (temporary files, and what is not a regular file such
    as a FIFO, skipped) with its metadata (None if unreadable; why, in ``errors`` if given),
    oldest first."""
    out = []
    for p in sorted(Path(folder).glob("*")):
        if p.suffix in (".rrd", ".mcap") and not p.name.startswith(".") and _is_regular(p):
            try:
                out.append((p, read_meta(p)))
            except RecordingError as exc:  # a foreign or damaged file is listed as such
                out.append((p, None))
                if errors is not None:
                    errors[p] = exc
    return sorted(out, key=lambda e: (e[1] or {}).get("created", ""))


# -- checks before and after reading -------------------------------------------------------------
def _is_regular(path: Path) -> bool:
    try:
        return stat.S_ISREG(path.stat().st_mode)
    except OSError:
        return False


def check_file(path: str | Path) -> str:
    """The format of the recording at ``path`` ("rrd" or "mcap"), after the checks that need no
    decoding: a regular file (opened without blocking, so a FIFO cannot hang it), not empty,
    beginning as its name says. RecordingError naming the file if not."""
    path = Path(path)
    kind = path.suffix.lstrip(".")
    if kind not in _MAGIC:
        raise RecordingError(path, "not a recording: expected a .rrd or .mcap file")
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except FileNotFoundError:
        raise RecordingError(path, "no such recording file") from None
    except OSError as exc:
        raise RecordingError(path, f"cannot be opened: {exc.strerror or exc}") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise RecordingError(path, "not a regular file (a folder, FIFO, socket or device): not a recording")
        head = os.read(fd, 8)
        tail = os.pread(fd, len(_RRD_END) + 4, max(0, st.st_size - len(_RRD_END) - 4)) if kind == "rrd" else b""
    finally:
        os.close(fd)
    if not head:
        raise RecordingError(path, "empty file (0 bytes): not a recording (a run that never finished?)")
    actual = next((k for k, magic in _MAGIC.items() if head.startswith(magic)), None)
    if actual is None:
        expected = "Rerun's 'RRF2'" if kind == "rrd" else "MCAP's magic"
        raise RecordingError(path, f"not a .{kind} recording: the file does not begin with {expected} "
                                   "(a foreign or damaged file)")
    if actual != kind:
        raise RecordingError(path, f"named .{kind} but it is a .{actual} file: rename it "
                                   f"{path.with_suffix('.' + actual).name}")
    if kind == "rrd" and not tail.startswith(_RRD_END):
        # the data ends before the file does (a zero-filled tail: a preallocated or extended
        # file) or was cut short: Rerun's reader would decode up to the gap and call it whole
        raise RecordingError(path, f"truncated or damaged: the file ({st.st_size} bytes) does not end with Rerun's "
                                   "stream footer (RRF2FOOT): its data ends before the file does, or its writing "
                                   "was cut short")
    return kind
