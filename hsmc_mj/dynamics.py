"""f(X) and b(X) of eq. (1), in the paper's coordinates, from MuJoCo's own dynamics.

MuJoCo's equations of motion are  M(q) qacc + c(q, qvel) = tau_passive + g(q) u + tau_applied,
with M the joint-space inertia, c = ``qfrc_bias`` (Coriolis, centrifugal, gravity),
tau_passive = ``qfrc_passive`` (springs, dampers) and g the actuator's moment arm times its gain.
With the paper's coordinates p = T q (see :mod:`hsmc_mj.plant`), p'' = T qacc, so

    f = T M^-1 (tau_passive - c),     b = T M^-1 g.

Nothing here writes down equations of motion by hand: M is factorized by MuJoCo and the solves
use that factorization (``mj_solveM``).
"""

from __future__ import annotations

import mujoco
import numpy as np

from .plant import Plant

__all__ = ["Dynamics", "linearize"]


class Dynamics:
    """Evaluates f, b of eq. (1) for a model, either at a given state or from computed MjData.

    The controller holds one of these built on its *nominal* plant. It owns its MjData, so it
    never touches the data of the plant MuJoCo is stepping.
    """

    def __init__(self, plant: Plant):
        self.plant = plant
        self.model = plant.model
        self.data = mujoco.MjData(self.model)
        nv = self.model.nv
        self._gain = float(self.model.actuator_gainprm[0, 0])
        self._rhs = np.zeros((2, nv))
        self._sol = np.zeros((2, nv))
        self.f = np.zeros(nv)
        self.b = np.zeros(nv)

    def at_state(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """f(x), b(x) at a paper state x (length 2n). Returns views of internal buffers."""
        self.plant.write_state(self.data, x)
        mujoco.mj_fwdPosition(self.model, self.data)
        mujoco.mj_fwdVelocity(self.model, self.data)
        return self.from_data(self.data)

    def from_data(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """f, b from MjData whose position and velocity stages are computed (``mj_step1`` or
        ``mj_fwdPosition`` + ``mj_fwdVelocity``). Returns views of internal buffers."""
        rhs = self._rhs
        np.subtract(data.qfrc_passive, data.qfrc_bias, out=rhs[0])
        rhs[1] = 0.0
        # the actuator's moment arm (sparse row 0) times its gain: dqfrc_actuator / du
        adr, nnz = data.moment_rowadr[0], data.moment_rownnz[0]
        for k in range(adr, adr + nnz):
            rhs[1, data.moment_colind[k]] = data.actuator_moment[k] * self._gain
        mujoco.mj_solveM(self.model, data, self._sol, rhs)
        np.dot(self.plant.T, self._sol[0], out=self.f)
        np.dot(self.plant.T, self._sol[1], out=self.b)
        return self.f, self.b


def linearize(
    dynamics: Dynamics, x0: np.ndarray | None = None, eps: float = 1e-6
) -> tuple[np.ndarray, np.ndarray]:
    """A, B of x' = A x + B u at x0 (default: the origin) in the paper's coordinates.

    Central finite differences of MuJoCo's f(x) (eq. 1 with d = 0); B is b(x0). The rows for
    x_{2i-1}' = x_{2i} are exact.
    """
    n = dynamics.plant.n
    x0 = np.zeros(2 * n) if x0 is None else np.asarray(x0, dtype=float)
    A = np.zeros((2 * n, 2 * n))
    B = np.zeros(2 * n)
    for i in range(n):
        A[2 * i, 2 * i + 1] = 1.0
    f0, b0 = dynamics.at_state(x0)
    B[1::2] = b0
    for j in range(2 * n):
        dx = np.zeros(2 * n)
        dx[j] = eps
        f_plus = dynamics.at_state(x0 + dx)[0].copy()
        f_minus = dynamics.at_state(x0 - dx)[0].copy()
        A[1::2, j] = (f_plus - f_minus) / (2 * eps)
    return A, B
