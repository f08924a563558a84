"""The run's trajectory in shared memory: the block of rows and its progress counter in one
memory file (``memfd``) that the run writes and its writer processes map
(:mod:`hsmc_mj.recorders.writer`). The counter (rows stored so far) comes first, padded to a
cache line; the rows follow it. The rows hold the moving bodies' poses too (the loop copies
them from its MjData), so that each writer need not run MuJoCo's kinematics per row again."""

from __future__ import annotations

import mmap
import os
import tempfile

import numpy as np

__all__ = ["HEADER", "shared_trajectory", "mapped_trajectory", "release"]

#: the progress counter before the block, padded to a cache line [bytes]
HEADER = 64

def mapped_trajectory(cls, mem: mmap.mmap, rows: int, width: int, n: int, n_layers: int, extras, bodies: int = 0):
    """The Trajectory ``cls`` whose block and progress are views of ``mem``."""
    progress = np.frombuffer(mem, dtype=np.int64, count=1, offset=0)
    block = np.frombuffer(mem, dtype=np.float64, count=rows * width, offset=HEADER).reshape(rows, width)
    traj = cls(rows, n, n_layers, block=block, extras=extras, progress=progress, bodies=bodies)
    traj._memory = mem  # keeps the mapping alive with the views
    return traj


def shared_trajectory(traj, bodies: int = 0):
    """A copy of ``traj`` (empty, the same rows) whose block and progress live in a shared
    memory file (its descriptor ``_fd`` goes to the writer), its rows with the poses of
    ``bodies`` moving bodies (NaN until the loop writes a row)."""
    from ..loop.columns import Layout
    from ..loop.trajectory import Trajectory

    rows = traj.block.shape[0]
    width = Layout(traj.n, traj.n_layers, traj.extras, bodies).width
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
    shared = mapped_trajectory(Trajectory, mmap.mmap(fd, size), rows, width, traj.n, traj.n_layers, traj.extras, bodies)
    if bodies:
        shared.poses[:] = np.nan
    shared._fd = fd
    return shared


def release(traj) -> None:
    """Close the descriptor of a :func:`shared_trajectory` (the mapping stays while it is used)."""
    fd = getattr(traj, "_fd", None)
    if fd is not None:
        traj._fd = None
        os.close(fd)
