"""Episodes of the dm_env environment (:mod:`hsmc_mj.env`) recorded as runs: the environment
writes each control step's row, and the run's recorder writes the same .rrd and .mcap as
``hsmc-mj run`` when the episode ends."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..loop.trajectory import RunResult

__all__ = ["EpisodeRecorder"]


class EpisodeRecorder:
    """Records episodes as runs: a fresh, unrun Simulation of the scenario holds the rows
    (its trajectory columns) and gives the recorders the model, plant and metadata they need."""

    def __init__(self, prepare: Callable[[list[str]], tuple], kinds: tuple[str, ...], out: Path, log_every: int):
        """``prepare(extra_overrides)``: the environment's scenario prepared with its overrides
        and ``extra_overrides`` after them, ``(setup, resolved)`` (:func:`hsmc_mj.api.prepare_any`)."""
        self.prepare, self.kinds, self.out, self.log_every = prepare, kinds, out, log_every
        self.active = False
        self.last_data = None
        self.paths: list[Path] = []

    def begin(self, seed: int) -> None:
        """Start recording an episode whose episode seed is ``seed`` (the recording's scenario
        seed: its resolved scenario, run by ``hsmc-mj run``, draws the same disturbances)."""
        from .run_recorder import make_recorder

        # an episode's rows are written into the block by the environment: keep them all
        self.setup, resolved = self.prepare(["timing.keep_rows=null", f"seed={seed}"])
        self.sim = self.setup.simulation
        self.rec = make_recorder(self.setup, resolved, self.out, self.kinds, self.log_every)
        self.row = 0
        self.active = True

    @property
    def full(self) -> bool:
        """Every control step of the episode has its row (the end row comes with :meth:`end`)."""
        return self.row >= self.sim.rows

    def add(self, step: int, x: np.ndarray, u: float, u_cmd: float, d, data, y: np.ndarray | None = None) -> None:
        """Control step ``step``'s row: the true state ``x`` before its action, the applied and
        commanded forces, the disturbance ``d`` held over it and, with a sensor, ``y``: the
        measured state the agent observed for this step (as a run records its controller's y)."""
        tr, row = self.sim.trajectory, self.row
        if row >= self.sim.rows:
            return
        tr.block[row] = np.nan  # parts, layers and surfaces of an outside controller are unknown
        tr.t[row] = self.sim.row_times(step)
        tr.x[row] = x
        tr.u[row] = u
        tr.d[row] = d if d is not None else 0.0
        if "u_cmd" in tr.extras:
            tr.u_cmd[row] = u_cmd
        if "y" in tr.extras:
            tr.y[row] = y if y is not None else np.nan
        self.row = row + 1
        self.last_data = data

    def end(self, status: str, reason: str | None, final_state: np.ndarray, steps: int,
            end_row: bool = True) -> list[Path]:
        """Write the episode's recordings; it stopped after ``steps`` physics steps (its end
        time ``steps * timestep``, as a run's: the physics step that left the limits, or the
        run's last one, t = duration, also when the last control step is a shorter one). With
        ``end_row`` (the state after the last step is ``final_state``), the last row is the
        episode's end row, as in a run of the closed loop
        (:class:`hsmc_mj.loop.simulation.Trajectory`)."""
        tr = self.sim.trajectory
        tr.length, tr.base = self.row, 0
        final, end_time = np.asarray(final_state, dtype=float), steps * self.sim.timestep
        if end_row:
            self.sim._end_row(end_time, final)
        result = RunResult(status, reason, end_time, final, tr.trimmed(), steps)
        self.rec.finish(self.sim, result)
        self.active = False
        self.paths.extend(self.rec.paths)
        return list(self.rec.paths)
