"""The closed loop: MuJoCo steps the plant, the controller acts at the control rate.

One control step (every ``control_every`` physics steps; zero-order hold in between):

1. MuJoCo computes the position and velocity stages at the current state (``mj_step1``).
2. The controller measures x in the paper's coordinates and evaluates f, b of its nominal model.
   When the nominal model *is* the plant's model, f and b are read from the plant's own stage
   results (M, its factorization, bias and passive forces), so the nominal model costs nothing
   extra; otherwise the nominal model is evaluated on its own MjData at the measured state.
3. u and d are computed; u goes to ``ctrl``, d to ``qfrc_applied``; the row is recorded.
4. The integrator finishes the step: ``mj_step2`` for Euler and the implicit integrators, or
   the remaining stages plus ``mj_RungeKutta`` for RK4 (the same operations ``mj_step`` does).

A run ends ``completed``, ``diverged`` (a non-finite state, MuJoCo's bad-state warnings, or a
state beyond the scenario's limits) or ``failed`` (the control law is undefined at the state),
with the time and the reason; it never ends as an exception.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import mujoco
import numpy as np

from .controllers.base import Controller, ControlUndefined
from .disturbances import Disturbance
from .dynamics import Dynamics
from .plant import Plant

__all__ = ["Simulation", "Trajectory", "RunResult", "Observer", "INTEGRATORS", "DEFAULT_LIMITS"]

#: |x| beyond which a run has diverged: an angle past horizontal, the cart 10 m away.
DEFAULT_LIMITS = {"angle": math.pi / 2, "position": 10.0}

INTEGRATORS = {
    "euler": mujoco.mjtIntegrator.mjINT_EULER,
    "rk4": mujoco.mjtIntegrator.mjINT_RK4,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
}

_BAD_STATE_WARNINGS = (
    (mujoco.mjtWarning.mjWARN_BADQPOS, "MuJoCo found qpos non-finite or huge and reset the state"),
    (mujoco.mjtWarning.mjWARN_BADQVEL, "MuJoCo found qvel non-finite or huge and reset the state"),
    (mujoco.mjtWarning.mjWARN_BADQACC, "MuJoCo found qacc non-finite or huge and reset the state"),
    (mujoco.mjtWarning.mjWARN_BADCTRL, "MuJoCo rejected a non-finite or huge control force"),
)


@dataclass
class Trajectory:
    """Preallocated columns, one row per control step (the state *before* the step's control).

    ``t`` (s), ``x`` (2n, paper coordinates), ``u``, ``parts`` (equivalent, switching,
    compensator), ``layers`` (S_1..S_n, or S_s), ``surfaces`` (s_1..s_n, paper order),
    ``d`` (the disturbance applied over the step, paper order). ``length`` rows are valid.
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    parts: np.ndarray
    layers: np.ndarray
    surfaces: np.ndarray
    d: np.ndarray
    length: int = 0

    @classmethod
    def allocate(cls, rows: int, n: int, n_layers: int) -> "Trajectory":
        return cls(
            t=np.zeros(rows),
            x=np.zeros((rows, 2 * n)),
            u=np.zeros(rows),
            parts=np.zeros((rows, 3)),
            layers=np.zeros((rows, n_layers)),
            surfaces=np.zeros((rows, n)),
            d=np.zeros((rows, n)),
        )

    def trimmed(self) -> "Trajectory":
        """Views of the valid rows."""
        k = self.length
        return Trajectory(
            self.t[:k], self.x[:k], self.u[:k], self.parts[:k], self.layers[:k],
            self.surfaces[:k], self.d[:k], k,
        )


@dataclass
class RunResult:
    """How a run ended, its final state and its trajectory."""

    status: str  # completed | diverged | failed | interrupted
    reason: str | None
    end_time: float
    final_state: np.ndarray
    trajectory: Trajectory
    steps: int
    extra: dict = field(default_factory=dict)

    @property
    def diverged(self) -> bool:
        return self.status == "diverged"


class Observer(Protocol):
    """Attaches to a run (recorders). Called after each control step's row is written."""

    def start(self, sim: "Simulation") -> None: ...
    def control_step(self, sim: "Simulation", row: int) -> None: ...
    def finish(self, sim: "Simulation", result: RunResult) -> None: ...


class Simulation:
    """A closed-loop run of a plant, a controller on a nominal model and a disturbance.

    Args:
        plant: the model MuJoCo steps.
        controller: the feedback law.
        disturbance: d(t) and its injection mode.
        x0: initial state, paper coordinates (length 2n).
        duration, timestep: seconds; ``control_every`` physics steps per control step.
        integrator: ``euler``, ``rk4``, ``implicit`` or ``implicitfast``.
        nominal: the plant the controller believes in (default: ``plant`` itself).
        limits: per paper state index, the |x| beyond which the run has diverged.
        seed: seeds the generator of the random disturbance profiles.
    """

    def __init__(
        self,
        plant: Plant,
        controller: Controller,
        disturbance: Disturbance,
        x0: np.ndarray,
        duration: float,
        timestep: float,
        control_every: int = 1,
        integrator: str = "rk4",
        nominal: Plant | None = None,
        limits: dict[int, float] | None = None,
        seed: int = 0,
        observers: list[Observer] | None = None,
    ):
        self.plant = plant
        self.model = plant.model
        self.model.opt.timestep = timestep
        self.model.opt.integrator = INTEGRATORS[integrator]
        self.integrator = integrator
        self.data = mujoco.MjData(self.model)
        self.nominal = nominal if nominal is not None else plant
        self.shared_dynamics = self.nominal is plant
        self.dynamics = Dynamics(self.nominal)
        self.controller = controller
        self.disturbance = disturbance
        self.x0 = np.asarray(x0, dtype=float)
        self.timestep = timestep
        self.control_every = int(control_every)
        self.steps = int(round(duration / timestep))
        self.limits = dict(limits or {})
        self.seed = seed
        self.rng = np.random.default_rng(seed)
        self.observers = list(observers or [])
        n = plant.n
        rows = (self.steps + self.control_every - 1) // self.control_every
        self.trajectory = Trajectory.allocate(rows, n, len(controller.layer_names))
        # tau = G d maps d to qfrc_applied; acceleration mode recomputes M(q) T^-1 d each step
        self._accel_injection = disturbance.injection == "acceleration"
        self._d = np.zeros(n)
        self._qacc_d = plant.T_inv @ self._d  # T^-1 d, held between control steps
        self._tau = np.zeros(self.model.nv)
        self._x = np.zeros(2 * n)

    # -- the run ----------------------------------------------------------------------------
    def run(self) -> RunResult:
        m, data, plant = self.model, self.data, self.plant
        plant.write_state(data, self.x0)
        data.time = 0.0
        traj = self.trajectory
        x, d = self._x, self._d
        controller, dyn = self.controller, self.dynamics
        disturbance_on = self.disturbance.active
        limits = [(i, lim) for i, lim in self.limits.items()]
        rk4 = self.integrator == "rk4"
        every = self.control_every
        status, reason = "completed", None
        row = 0
        for obs in self.observers:
            obs.start(self)
        step = 0
        try:
            for step in range(self.steps):
                mujoco.mj_step1(m, data)
                problem = self._bad_state(data)
                if problem:
                    status, reason = "diverged", problem
                    break
                if step % every == 0:
                    t = step * self.timestep  # exact, unlike the accumulated data.time
                    plant.read_state(data, x)
                    problem = self._beyond_limits(x, limits)
                    if problem:
                        status, reason = "diverged", problem
                        break
                    if controller.needs_dynamics:
                        f, b = dyn.from_data(data) if self.shared_dynamics else dyn.at_state(x)
                    else:
                        f = b = None
                    try:
                        u = controller.compute(x, f, b)
                    except ControlUndefined as exc:
                        status, reason = "failed", f"control law undefined: {exc}"
                        break
                    if not math.isfinite(u):
                        status, reason = "failed", f"the control law returned u = {u}"
                        break
                    data.ctrl[0] = u
                    if disturbance_on:
                        self.disturbance.sample(t, self.rng, d)
                        if self._accel_injection:
                            np.dot(plant.T_inv, d, out=self._qacc_d)
                        else:
                            np.dot(plant.T.T, d, out=self._tau)
                    traj.t[row] = t
                    traj.x[row] = x
                    traj.u[row] = u
                    traj.parts[row] = controller.parts
                    traj.layers[row] = controller.layers
                    traj.surfaces[row] = controller.surfaces
                    traj.d[row] = d
                    row += 1
                    traj.length = row
                    for obs in self.observers:
                        obs.control_step(self, row - 1)
                if disturbance_on:
                    if self._accel_injection:
                        mujoco.mj_mulM(m, data, self._tau, self._qacc_d)
                    data.qfrc_applied[:] = self._tau
                if rk4:
                    mujoco.mj_forwardSkip(m, data, mujoco.mjtStage.mjSTAGE_VEL, 0)
                    mujoco.mj_checkAcc(m, data)
                    mujoco.mj_RungeKutta(m, data, 4)
                else:
                    mujoco.mj_step2(m, data)
            else:
                step = self.steps
                problem = self._bad_state(data)
                if problem:
                    status, reason = "diverged", problem
        except KeyboardInterrupt:
            # Ctrl-C ends the run like any other stop: what ran so far is kept and recorded
            status, reason = "interrupted", f"interrupted (SIGINT) at t = {step * self.timestep:.6g} s"
        finally:
            traj.length = row
        final = plant.read_state(data, np.zeros(2 * plant.n))
        if status == "completed" and not np.all(np.isfinite(final)):
            status, reason = "diverged", "the final state is not finite"
        result = RunResult(status, reason, float(data.time), final, traj.trimmed(), step)
        for obs in self.observers:
            obs.finish(self, result)
        return result

    @staticmethod
    def _bad_state(data: mujoco.MjData) -> str | None:
        for warning, text in _BAD_STATE_WARNINGS:
            if data.warning[warning].number:
                return text
        return None

    @staticmethod
    def _beyond_limits(x: np.ndarray, limits: list[tuple[int, float]]) -> str | None:
        for i, lim in limits:
            v = x[i]
            if not abs(v) <= lim:  # also catches NaN
                return f"|x{i + 1}| = {abs(v):.4g} exceeds the limit {lim:.4g}"
        return None
