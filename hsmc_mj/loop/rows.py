"""The row sink both engines write through: the trajectory block, its window and its end row.

A run's rows (one per control step, columns :class:`hsmc_mj.loop.columns.Layout`) go into the
trajectory's preallocated block. :class:`RowSink` keeps the bookkeeping both engines share:

* ``store(pending, row)``: the Python engine's pending rows (tuples, one numpy write per
  chunk) into the block;
* ``window_full(start, stop)``: a run that keeps a window of its rows (``keep_rows``) hands a
  full block to the metrics accumulator and the observers' ``window_full``, then fills the
  block again from its top (the compiled engine calls it between chunks);
* ``publish(row)``: the rows before ``row`` are stored (``trajectory.length``, and
  ``trajectory.progress[0]``, which a process sharing the block reads);
* ``end_row(t, final)``: the run's end row (see :class:`hsmc_mj.loop.trajectory.Trajectory`).
"""

from __future__ import annotations

import numpy as np

from .trajectory import Trajectory

__all__ = ["RowSink"]


class RowSink:
    """The rows of one run of ``sim`` (its ``trajectory``, ``accumulator`` and ``observers``)."""

    def __init__(self, sim):
        self.sim = sim
        self.fed = None  # this run's accumulator (a copy of sim.accumulator), from start()
        # the window a full block handed over last: its first row's number and a copy of its
        # rows (the block refills over them), so that the result can still give the last rows
        self.previous: tuple[int, np.ndarray] | None = None

    @property
    def trajectory(self):
        return self.sim.trajectory  # looked up each time: a recorder may share the block

    def start(self) -> None:
        """Before a run: an empty block at the run's row 0, a fresh accumulator."""
        traj = self.trajectory
        traj.closed = False
        traj.base = 0
        traj.length = 0
        traj.progress[0] = 0
        self.previous = None
        acc = self.sim.accumulator
        self.fed = None if acc is None else acc.copy()

    @property
    def handed(self) -> np.ndarray | None:
        """The last row a full window handed over (None: none yet)."""
        return None if self.previous is None else self.previous[1][-1]

    def publish(self, row: int) -> None:
        """The run's rows before ``row`` are in the block."""
        traj = self.trajectory
        traj.length = row - traj.base
        traj.progress[0] = row

    def store(self, pending: list[tuple], row: int) -> None:
        """Write the pending rows (the run's rows up to ``row``) into the block; where it is
        full, hand it over first (a run that keeps a window)."""
        traj = self.trajectory
        block, base = traj.block, traj.base
        capacity = block.shape[0]
        first = row - len(pending)
        if row - base <= capacity:  # every run that keeps all rows, and most chunks
            block[first - base : row - base] = pending
            return
        i = 0
        while i < len(pending):
            if first + i - base == capacity:
                base = self.window_full(base, first + i)
            k = min(len(pending) - i, base + capacity - (first + i))
            block[first + i - base : first + i - base + k] = pending[i : i + k]
            i += k

    def window_full(self, start: int, stop: int) -> int:
        """The block holds the run's rows start..stop-1 and more must come: feed them to the
        metrics and the observers, then start the block again at row ``stop`` (returned)."""
        traj = self.trajectory
        k = stop - start
        if k > 0:  # its last row's force and disturbance are held into the end row
            self.previous = (start, traj.block[:k].copy())
        if self.fed is not None:
            self.fed.update(traj.t[:k], traj.x[:k], traj.u[:k])
        for obs in self.sim.observers:
            hook = getattr(obs, "window_full", None)
            if hook is not None:
                hook(self.sim, start, stop)
        traj.base = stop
        traj.length = 0
        return stop

    def end_row(self, t: float, final: np.ndarray) -> None:
        """Append the end row: the state ``final`` at time ``t``, the force and disturbance
        held from the last row, NaN for what was not computed (none when ``final`` is not
        finite, or when the last row is this state already: an interrupted run)."""
        traj = self.trajectory
        traj.closed = False
        length, base = traj.length, traj.base
        last = traj.block[length - 1] if length else self.handed
        if not np.all(np.isfinite(final)) or (last is not None and not last[0] < t):
            return
        row = np.full(traj.width, np.nan)
        end = Trajectory(1, traj.n, traj.n_layers, row[None, :], extras=traj.extras, bodies=traj.bodies)
        end.t[0] = t
        end.x[0] = final
        if last is None:  # no control step ran: no force, no disturbance yet
            end.u[0] = end.u_cmd[0] = 0.0
            end.d[0] = 0.0
        else:
            held = Trajectory(1, traj.n, traj.n_layers, last[None, :], extras=traj.extras, bodies=traj.bodies)
            end.u[0], end.u_cmd[0], end.d[0] = held.u[0], held.u_cmd[0], held.d[0]
        stop = base + length + 1
        self.store([tuple(row)], stop)
        self.publish_end(stop)

    def publish_end(self, stop: int) -> None:
        traj = self.trajectory
        traj.length = stop - traj.base
        traj.closed = True
