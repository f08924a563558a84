"""A run's rows and its outcome: :class:`Trajectory` (the preallocated block of rows, whose
columns are :class:`hsmc_mj.loop.columns.Layout`'s) and :class:`RunResult`. Below every driver
of the loop (re-exported by :mod:`hsmc_mj.loop.simulation`)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .columns import POSE, Layout
from .steps import nearest_step

__all__ = ["Trajectory", "RunResult", "run_size"]


def run_size(duration: float, timestep: float, control_every: int) -> tuple[int, int]:
    """(physics steps, control-step rows) of a run: steps = duration / h to the nearest whole
    number, a half up (:func:`hsmc_mj.loop.steps.nearest_step`), one row per
    control step, ceil(steps / control_every) (and the end row beside them). The one place
    both are computed: the loop allocates by them, the scenario's memory check counts them."""
    steps = nearest_step(duration, timestep)
    return steps, (steps + control_every - 1) // control_every


class Trajectory:
    """One row per control step (the state *before* the step's control), in one preallocated
    block whose named columns are views (their columns: :class:`hsmc_mj.loop.columns.Layout`,
    ``layout``): ``t`` (s), ``x`` (2n, paper coordinates), ``u``,
    ``parts`` (equivalent, switching, compensator), ``layers`` (S_1..S_n, or S_s),
    ``surfaces`` (s_1..s_n, paper order), ``d`` (the disturbance held over the step).
    ``u`` is the force applied to the plant. Optional ``extras``: ``u_cmd`` (the controller's
    force before the actuator chain) and ``y`` (the measured state the controller saw); when
    a run has no actuator chain or no sensor these names are views of ``u`` and ``x``.

    When ``closed`` is true, the last valid row is the run's *end row*: the state where the run
    stopped (t = duration for a completed run; the time of the physics step at which it left
    its limits, failed or was interrupted otherwise), so that max |x| over the rows covers the
    final state. No control step follows it: its ``u``, ``u_cmd`` and ``d`` are the values
    held from the last control step (0 before the first one), and what was not computed at
    that instant (``parts``, ``layers``, ``surfaces``, ``y``) is NaN. It has no weight in the
    integrals of the metrics (an endpoint). A run whose state at the stop is not finite, or an
    interrupted run whose state had not moved past its last row, has no end row.

    ``length`` rows are valid; they are the run's rows ``base`` to ``base + length - 1``
    (``base`` is 0 unless the run keeps only a window of its rows, ``keep_rows``).
    ``progress[0]`` is the number of the run's control-step rows written so far, stored by the
    loop after the rows themselves (every chunk of rows in the Python loop, every control
    step in the compiled one), so that another process sharing the block (the background
    recorder) can read the rows while the run goes on. The end row is not counted there: it is
    handed over with the run's outcome (whose ``end_time`` is its ``t``).

    With ``bodies`` (a recorded run's trajectory, :mod:`hsmc_mj.recorders.shared_rows`), each
    control-step row also holds the moving bodies' poses, ``poses`` (rows, bodies, 7: x y z,
    w x y z), MuJoCo's at the row's state; a row the loop did not write them into (the end row,
    every row of a Python-engine run) has NaN there."""

    def __init__(self, rows: int, n: int, n_layers: int, block: np.ndarray | None = None, length: int = 0,
                 extras: tuple[str, ...] = (), progress: np.ndarray | None = None, closed: bool = False,
                 bodies: int = 0):
        layout = self.layout = Layout(n, n_layers, extras, bodies)
        self.bodies = layout.bodies
        self.width = layout.width
        self.block = np.zeros((rows, self.width)) if block is None else block
        self.n, self.n_layers, self.length, self.extras = n, n_layers, length, layout.extras
        self.closed = closed
        self.progress = np.zeros(1, dtype=np.int64) if progress is None else progress
        self.base = 0  # the run's row number of block row 0 (a run that keeps a window moves it)
        for name in layout.names:
            setattr(self, name, layout.view(self.block, name))
        if self.bodies:
            self.poses = self.block[:, layout.poses].reshape(self.block.shape[0], self.bodies, POSE)
        if "u_cmd" not in extras:
            self.u_cmd = self.u
        if "y" not in extras:
            self.y = self.x

    def with_poses(self, bodies: int) -> "Trajectory":
        """An empty trajectory of the same rows whose rows also hold the poses of ``bodies``
        moving bodies (NaN until the loop writes a row)."""
        out = Trajectory(self.block.shape[0], self.n, self.n_layers, extras=self.extras, bodies=bodies)
        out.poses[:] = np.nan
        return out

    def trimmed(self) -> "Trajectory":
        """The valid rows (views, no copy)."""
        k = self.length
        out = Trajectory(k, self.n, self.n_layers, self.block[:k], k, self.extras, self.progress, self.closed,
                         self.bodies)
        out.base = self.base
        return out


@dataclass
class RunResult:
    """How a run ended, its final state and its trajectory.

    A run that kept a window of its rows (``keep_rows``) has in ``trajectory`` the rows since
    its block last refilled (the rows the metrics and the recorders had not yet taken: between
    one and ``keep_rows``); :meth:`last_rows` gives its last ``keep_rows`` rows."""

    status: str  # completed | diverged | failed | interrupted
    reason: str | None
    end_time: float
    final_state: np.ndarray
    trajectory: Trajectory
    steps: int
    extra: dict = field(default_factory=dict)
    engine: str = "python"  # the engine that ran: python | compiled
    engine_reason: str | None = None  # why not the compiled one (None when it ran)
    #: a plug-in's failure: the frames of the user's files (file, line, function, code) and
    #: the whole traceback as text (``hsmc-mj run --debug``); None otherwise
    traceback: list | None = None
    debug_traceback: str | None = None
    #: with ``keep_rows``: the window the block handed over last (its first row's number, a
    #: copy of its rows), from which :meth:`last_rows` completes the rows before ``trajectory``
    earlier: tuple[int, np.ndarray] | None = None

    def last_rows(self) -> Trajectory:
        """The run's last rows: ``trajectory``, and where the run kept a window of rows whose
        block refilled, before it the end of the window handed over last, up to the window's
        size (``keep_rows``, the end row included) or the run's every row if it had fewer.
        Its own block (a copy) where rows were added, else ``trajectory`` itself."""
        tr = self.trajectory
        if self.earlier is None:
            return tr
        rows = self.earlier[1]  # a whole window: keep_rows rows, the last of them row tr.base - 1
        take = rows[tr.length:]  # its last keep_rows - tr.length rows
        block = np.concatenate([take, tr.block[: tr.length]])
        out = Trajectory(block.shape[0], tr.n, tr.n_layers, block, block.shape[0], tr.extras, closed=tr.closed,
                         bodies=tr.bodies)
        out.base = tr.base - take.shape[0]
        return out

    @property
    def diverged(self) -> bool:
        return self.status == "diverged"
