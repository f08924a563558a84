"""The logged rows of a run, taken from its trajectory in batches while it runs or when it ends.

A row is logged every ``log_every`` control steps: the run's own trajectory row (the data the
metrics are computed from) and MuJoCo's body poses at that row's state. A trajectory with
poses (a recorded run's, :mod:`.shared_rows`) holds them already where the compiled loop
copied MuJoCo's xpos and xquat after ``mj_step1`` at the row's state. For any other row (the
run's end row, a Python-engine run's rows, a trajectory without poses) they are computed by MuJoCo's own
``mj_kinematics`` on the stepped model at the logged state (qpos = T^-1 x). Either way the
poses are MuJoCo's kinematics at the state the row holds.
"""

from __future__ import annotations

import mujoco
import numpy as np

from ..loop.columns import COLUMNS
from .geometry import body_names
from .poses import poses_at

__all__ = ["SampleBuffer", "LoggedRows", "MAX_BATCH_ROWS"]

#: rows taken at most at once: a writer that fell behind catches up in batches whose arrays
#: stay in the caches (measured: the MCAP writer's encoding costs ~2x per row in one batch of
#: 100 000 rows what it costs in batches of 4096)
MAX_BATCH_ROWS = 4096


class LoggedRows:
    """One batch of logged rows: ``column(name)`` for the trajectory's signals, ``step`` (the
    trajectory row) and the body poses ``xpos`` (rows, bodies, 3) and ``xquat`` (rows, bodies,
    4; w, x, y, z) of the moving bodies (MuJoCo body ids 1.., the world excluded)."""

    def __init__(self, body_names: list[str], columns: dict[str, np.ndarray]):
        self.body_names = body_names
        self._columns = columns
        self.length = int(columns["step"].shape[0])

    def column(self, name: str) -> np.ndarray:
        return self._columns[name]

    def has(self, name: str) -> bool:
        """Whether the batch has the column (``u_cmd`` and ``y`` only for runs with them)."""
        return name in self._columns

    @classmethod
    def concatenate(cls, batches: list["LoggedRows"]) -> "LoggedRows":
        """The rows of consecutive batches as one batch."""
        if len(batches) == 1:
            return batches[0]
        names = batches[0]._columns.keys()
        return cls(batches[0].body_names, {n: np.concatenate([b._columns[n] for b in batches]) for n in names})


class SampleBuffer:
    """Takes the logged rows (trajectory rows 0, N, 2N, ... and the run's end row) of a range
    of trajectory rows. The signals are :attr:`SIGNALS` (the trajectory layout's columns,
    :data:`hsmc_mj.loop.columns.COLUMNS`) and the trajectory's extras (``u_cmd`` with an actuator
    chain, ``y`` with sensors), in the layout's order."""

    SIGNALS = COLUMNS

    def __init__(self, model, plant, signals: tuple[str, ...], log_every: int = 1):
        """``model``: the stepped MjModel; ``plant``: its :class:`~hsmc_mj.plant.model.Plant`;
        ``signals``: the trajectory layout's names (``sim.trajectory.layout.names``). All three
        pickle, so a writer process gets its own copy."""
        if log_every < 1:
            raise ValueError("log_every must be >= 1")
        self.log_every = int(log_every)
        self.signals = tuple(signals)
        self.model, self.plant = model, plant
        self.body_names = body_names(model)[1:]
        self._scratch: mujoco.MjData | None = None

    @classmethod
    def of(cls, sim, log_every: int = 1) -> "SampleBuffer":
        """The buffer of a :class:`~hsmc_mj.loop.simulation.Simulation`'s rows."""
        return cls(sim.model, sim.plant, sim.trajectory.layout.names, log_every)

    def __getstate__(self):  # the scratch MjData stays behind (a new one where it is used)
        return {**self.__dict__, "_scratch": None}

    def first_logged(self, row: int) -> int:
        """The first logged trajectory row at or after ``row``."""
        return -(-row // self.log_every) * self.log_every

    def take(self, trajectory, start: int, stop: int, base: int = 0, end_time: float | None = None) -> LoggedRows:
        """The logged rows among the run's rows ``start <= row < stop`` and the body poses that
        MuJoCo's kinematics gives at each of them; block row 0 holds the run's row ``base``.
        With ``end_time`` (the run's, when it has ended), row ``stop - 1`` is logged whatever
        ``log_every`` if it is the state at that time (the run's end row), so that a recording
        always holds the state where the run stopped."""
        first, every = self.first_logged(start), self.log_every
        last = stop - 1
        extra = (end_time is not None and start <= last and (last - first) % every != 0
                 and float(trajectory.t[last - base]) == end_time)
        # copies: a sink may keep a batch for later, and a run that keeps a window reuses its block
        if extra:
            rows = np.append(np.arange(first, stop, every, dtype=np.int64), last)
            columns = {name: getattr(trajectory, name)[rows - base] for name in self.signals}
        else:
            columns = {name: getattr(trajectory, name)[first - base : stop - base : every].copy() for name in self.signals}
            rows = np.arange(first, first + columns["t"].shape[0] * every, every, dtype=np.int64)
        columns["step"] = rows
        columns["xpos"], columns["xquat"] = self._logged_poses(trajectory, rows - base, columns["x"])
        return LoggedRows(self.body_names, columns)

    def batches(self, trajectory, start: int, stop: int, base: int = 0, end_time: float | None = None,
                size: int = MAX_BATCH_ROWS):
        """:meth:`take`'s rows of ``start..stop-1`` in batches of at most ``size`` rows
        (``end_time`` with the last batch, whose last row may be the end row)."""
        for first in range(start, stop, size):
            last = min(stop, first + size)
            yield self.take(trajectory, first, last, base, end_time if last == stop else None)

    def _logged_poses(self, trajectory, index: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The poses at block rows ``index`` (whose states are ``x``): the loop's where it wrote
        them, MuJoCo's kinematics at the state for the rest."""
        if not getattr(trajectory, "bodies", 0):
            return self._poses(x)
        poses = trajectory.poses[index]  # a copy (fancy indexing)
        missing = np.isnan(poses[:, 0, 0])  # rows the loop did not write: the end row
        if missing.any():
            xpos, xquat = self._poses(x[missing])
            poses[missing, :, :3], poses[missing, :, 3:] = xpos, xquat
        return poses[:, :, :3], poses[:, :, 3:]

    def _poses(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        model, plant = self.model, self.plant
        if self._scratch is None:
            self._scratch = mujoco.MjData(model)
        scratch = self._scratch
        T_inv = getattr(plant, "T_inv", None)
        if T_inv is None:  # a plant without the linear map: its own write_state, row by row
            qpos_rows = np.empty((x.shape[0], model.nq))
            for row in range(x.shape[0]):
                plant.write_state(scratch, x[row])
                qpos_rows[row] = scratch.qpos
        else:
            # qpos = T^-1 x[0::2] for every row at once (what plant.write_state does per row);
            # the kinematics only read qpos
            qpos_rows = x[:, 0::2] @ np.asarray(T_inv).T
        return poses_at(model, scratch, qpos_rows)
