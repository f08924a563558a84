"""The run's trajectory in shared memory: the block of rows and its progress counter in one
memory file (``memfd``) that the run writes and its writer processes map
(:mod:`hsmc_mj.recorders.writer`). The counter (rows stored so far) comes first, padded to a
cache line; the rows follow it."""

from __future__ import annotations

import mmap
import os
import tempfile

__all__ = ["HEADER", "shared_trajectory", "mapped_trajectory", "release"]

#: the progress counter before the block, padded to a cache line [bytes]
HEADER = 64

def mapped_trajectory(cls, mem: mmap.mmap, rows: int, width: int, n: int, n_layers: int, extras):
    """The Trajectory ``cls`` whose block and progress are views of ``mem``."""
    import numpy as np

    progress = np.frombuffer(mem, dtype=np.int64, count=1, offset=0)
    block = np.frombuffer(mem, dtype=np.float64, count=rows * width, offset=HEADER).reshape(rows, width)
    traj = cls(rows, n, n_layers, block=block, extras=extras, progress=progress)
    traj._memory = mem  # keeps the mapping alive with the views
    return traj


def shared_trajectory(traj):
    """A copy of ``traj`` (empty, same shape) whose block and progress live in a shared memory
    file (its descriptor ``_fd`` goes to the writer)."""
    from ..loop.trajectory import Trajectory

    rows, width = traj.block.shape
    size = HEADER + max(rows * width, 1) * 8
    if hasattr(os, "memfd_create"):
        fd = os.memfd_create("hsmc-mj trajectory", getattr(os, "MFD_CLOEXEC", 0))
    else:
        with tempfile.TemporaryFile() as fh:
            fd = os.dup(fh.fileno())
    try:
        os.ftruncate(fd, size)
    except OSError:
        os.close(fd)
        raise
    shared = mapped_trajectory(Trajectory, mmap.mmap(fd, size), rows, width, traj.n, traj.n_layers, traj.extras)
    shared._fd = fd
    return shared


def release(traj) -> None:
    """Close the descriptor of a :func:`shared_trajectory` (the mapping stays while it is used)."""
    fd = getattr(traj, "_fd", None)
    if fd is not None:
        traj._fd = None
        os.close(fd)
