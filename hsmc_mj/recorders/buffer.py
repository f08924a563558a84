"""The logged rows of a run, taken from its trajectory when it ends.

A row is logged every ``log_every`` control steps: the run's own trajectory row (the data the
metrics are computed from) and MuJoCo's body poses at that row's state. The poses are
computed after the run by MuJoCo's own ``mj_kinematics`` on the stepped model at each logged
state (qpos = T^-1 x), so recording adds nothing to the simulation's hot path and a run that
is recorded can still use the compiled loop.
"""

from __future__ import annotations

import mujoco
import numpy as np

from .geometry import body_names

__all__ = ["SampleBuffer"]


class SampleBuffer:
    """The logged rows: every ``log_every``-th trajectory row and the body poses at it:
    ``xpos`` (rows, bodies, 3) and ``xquat`` (rows, bodies, 4; w, x, y, z) of the moving bodies
    (MuJoCo body ids 1.., the world body excluded), in the world frame."""

    SIGNALS = ("t", "x", "u", "parts", "layers", "surfaces", "d")

    def __init__(self, sim, log_every: int = 1):
        if log_every < 1:
            raise ValueError("log_every must be >= 1")
        self.log_every = int(log_every)
        self.body_names = body_names(sim.model)[1:]
        self.xpos = np.zeros((0, len(self.body_names), 3))
        self.xquat = np.zeros((0, len(self.body_names), 4))
        self.length = 0
        self._signals: dict[str, np.ndarray] = {}

    def freeze(self, sim, trajectory) -> None:
        """Take the logged rows of the (trimmed) trajectory, rows 0, N, 2N, ..., and the body
        poses MuJoCo's kinematics gives at each of them."""
        self._signals = {name: getattr(trajectory, name)[:: self.log_every] for name in self.SIGNALS}
        k = self.length = self._signals["t"].shape[0]
        self._signals["step"] = np.arange(0, k * self.log_every, self.log_every, dtype=np.int64)
        model, plant = sim.model, sim.plant
        scratch = mujoco.MjData(model)
        nb = len(self.body_names)
        self.xpos = np.zeros((k, nb, 3))
        self.xquat = np.zeros((k, nb, 4))
        xpos, xquat, qpos = scratch.xpos[1:], scratch.xquat[1:], scratch.qpos
        T_inv = getattr(plant, "T_inv", None)
        if T_inv is None:  # a plant without the linear map: its own write_state, row by row
            for row, x in enumerate(self._signals["x"]):
                plant.write_state(scratch, x)
                mujoco.mj_kinematics(model, scratch)
                self.xpos[row] = xpos
                self.xquat[row] = xquat
            return
        # qpos = T^-1 x[0::2] for every row at once (what plant.write_state does per row);
        # the kinematics only read qpos
        qpos_rows = np.ascontiguousarray(self._signals["x"][:, 0::2] @ np.asarray(T_inv).T)
        kinematics = mujoco.mj_kinematics
        out_pos, out_quat = self.xpos, self.xquat
        for row in range(k):
            qpos[:] = qpos_rows[row]
            kinematics(model, scratch)
            out_pos[row] = xpos
            out_quat[row] = xquat

    def column(self, name: str) -> np.ndarray:
        """The valid rows of a column (after :meth:`freeze`)."""
        if name in ("xpos", "xquat"):
            return getattr(self, name)[: self.length]
        return self._signals[name]
