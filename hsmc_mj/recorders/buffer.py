"""Preallocated buffers of the logged rows: filled in the control loop, written at the end.

A row is logged every ``log_every`` control steps: the run's own trajectory row (the data the
metrics are computed from) and MuJoCo's body poses at that row's state (``mj_step1`` has just
run, so ``data.xpos``/``data.xquat`` are the kinematics of exactly that state). Nothing is
allocated per step.
"""

from __future__ import annotations

import numpy as np

from .geometry import body_names

__all__ = ["SampleBuffer"]


class SampleBuffer:
    """The logged rows: every ``log_every``-th trajectory row and the body poses at it.

    The signals are not copied per step: the run's :class:`~hsmc_mj.simulation.Trajectory` is
    already a preallocated table of them (the data the metrics are computed from), and
    :meth:`freeze` takes its logged rows at the end. Per step only the poses are copied:
    ``xpos`` (rows, bodies, 3) and ``xquat`` (rows, bodies, 4; w, x, y, z) of the moving bodies
    (MuJoCo body ids 1.., the world body excluded), in the world frame.
    """

    SIGNALS = ("t", "x", "u", "parts", "layers", "surfaces", "d")

    def __init__(self, sim, log_every: int = 1):
        if log_every < 1:
            raise ValueError("log_every must be >= 1")
        self.log_every = int(log_every)
        rows = sim.steps // sim.control_every // self.log_every + 1
        self.body_names = body_names(sim.model)[1:]
        nb = len(self.body_names)
        self.xpos = np.zeros((rows, nb, 3))
        self.xquat = np.zeros((rows, nb, 4))
        self.length = 0
        self._signals: dict[str, np.ndarray] = {}
        self.attach(sim)

    def attach(self, sim) -> None:
        """Keep views of MjData's pose arrays (they view MuJoCo's memory, which never moves),
        so that a step copies without creating arrays; call again if ``sim.data`` is replaced."""
        self._xpos = sim.data.xpos[1:]
        self._xquat = sim.data.xquat[1:]

    def capture(self, sim, row: int) -> None:
        """Copy the current body poses if trajectory row ``row`` is logged."""
        if row % self.log_every:
            return
        k = self.length
        if k >= self.xpos.shape[0]:  # cannot happen with the sizing above; never write out of bounds
            return
        self.xpos[k] = self._xpos
        self.xquat[k] = self._xquat
        self.length = k + 1

    def freeze(self, trajectory) -> None:
        """Take the logged rows of the (trimmed) trajectory: rows 0, N, 2N, ... of it."""
        k = self.length
        self._signals = {name: getattr(trajectory, name)[:: self.log_every][:k] for name in self.SIGNALS}
        self._signals["step"] = np.arange(0, k * self.log_every, self.log_every, dtype=np.int64)

    def column(self, name: str) -> np.ndarray:
        """The valid rows of a column (signals only after :meth:`freeze`)."""
        if name in ("xpos", "xquat"):
            return getattr(self, name)[: self.length]
        return self._signals[name]
