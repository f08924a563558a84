"""Preallocated buffers of the logged rows: filled in the control loop, written at the end.

A row is logged every ``log_every`` control steps. The values are copied from the run's own
trajectory row (the data the metrics are computed from) and from MuJoCo's body poses at that
row's state: ``mj_step1`` has just run, so ``data.xpos``/``data.xquat`` are the kinematics of
exactly that state. Nothing is allocated per step.
"""

from __future__ import annotations

import numpy as np

from .geometry import body_names

__all__ = ["SampleBuffer"]


class SampleBuffer:
    """Columns of the logged rows (``length`` of them are valid).

    ``step`` is the control-step index (the trajectory row), ``t`` its time; ``x``, ``u``,
    ``parts``, ``layers``, ``surfaces``, ``d`` as in :class:`hsmc_mj.simulation.Trajectory`;
    ``xpos`` (rows, bodies, 3) and ``xquat`` (rows, bodies, 4; w, x, y, z) the poses of the
    moving bodies ``bodies`` (MuJoCo body ids, the world body excluded) in the world frame.
    """

    def __init__(self, sim, log_every: int = 1):
        if log_every < 1:
            raise ValueError("log_every must be >= 1")
        self.log_every = int(log_every)
        rows = sim.steps // sim.control_every // self.log_every + 1
        traj = sim.trajectory
        n = traj.x.shape[1] // 2
        self.bodies = np.arange(1, sim.model.nbody)
        self.body_names = body_names(sim.model)[1:]
        nb = self.bodies.size
        self.step = np.zeros(rows, dtype=np.int64)
        self.t = np.zeros(rows)
        self.x = np.zeros((rows, 2 * n))
        self.u = np.zeros(rows)
        self.parts = np.zeros((rows, traj.parts.shape[1]))
        self.layers = np.zeros((rows, traj.layers.shape[1]))
        self.surfaces = np.zeros((rows, n))
        self.d = np.zeros((rows, n))
        self.xpos = np.zeros((rows, nb, 3))
        self.xquat = np.zeros((rows, nb, 4))
        self.length = 0

    def capture(self, sim, row: int) -> None:
        """Copy trajectory row ``row`` and the current body poses, if ``row`` is logged."""
        if row % self.log_every:
            return
        k = self.length
        if k >= self.t.size:  # cannot happen with the sizing above; never write out of bounds
            return
        tr = sim.trajectory
        self.step[k] = row
        self.t[k] = tr.t[row]
        self.x[k] = tr.x[row]
        self.u[k] = tr.u[row]
        self.parts[k] = tr.parts[row]
        self.layers[k] = tr.layers[row]
        self.surfaces[k] = tr.surfaces[row]
        self.d[k] = tr.d[row]
        self.xpos[k] = sim.data.xpos[1:]
        self.xquat[k] = sim.data.xquat[1:]
        self.length = k + 1

    def column(self, name: str) -> np.ndarray:
        """The valid rows of a column."""
        return getattr(self, name)[: self.length]
