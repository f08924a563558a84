"""The closed loop: MuJoCo steps the plant, the controller acts at the control rate.

One control step (every ``control_every`` physics steps; zero-order hold in between):

1. MuJoCo computes the position and velocity stages at the current state (``mj_step1``).
2. The controller measures x in the paper's coordinates and evaluates f, b of its nominal model.
   When the nominal model *is* the plant's model and the measurement is exact, f and b are read
   from the plant's own stage results (M, its factorization, bias and passive forces), so the
   nominal model costs nothing extra; otherwise the nominal model is evaluated on its own MjData
   at the measured state. With a :class:`~hsmc_mj.loop.sensors.Sensor` the controller sees the
   measured y (quantized, noisy) instead of x, and its nominal model is evaluated at y.
3. u_cmd and d are computed; the actuator chain (:mod:`hsmc_mj.loop.actuators`) maps u_cmd to the
   applied u, which goes to ``ctrl``; d goes to ``qfrc_applied``; the row is recorded.
4. The integrator finishes the step: ``mj_step2`` for Euler and the implicit integrators, or
   the remaining stages plus ``mj_RungeKutta`` for RK4 (the operations ``mj_step`` does).

Timed events (:mod:`hsmc_mj.loop.events`: pushes through ``xfrc_applied``, parameter changes) run
before the physics step they are scheduled at.

The sequence is written once (:mod:`hsmc_mj.loop.stepper`) and driven once
(:mod:`hsmc_mj.loop.driver`): CPython runs it for the Python engine, numba compiles it for the
compiled one (:mod:`hsmc_mj.loop.kernel`), so both give the same run bit for bit. Every realism
stage that is off costs one flag test per control step.

A run ends ``completed``, ``diverged`` (a non-finite state, or a state beyond the scenario's
limits), ``failed`` (the control law is undefined at the state, or its force is not finite) or
``interrupted`` (Ctrl-C; under ``hsmc-mj run`` also SIGTERM and SIGHUP, polled once per control
step: :mod:`hsmc_mj.loop.stops`), with the time and the reason; it never ends as an exception.
MuJoCo's automatic reset of a bad state is disabled so that a blow-up stays visible as one.
The state is checked against the limits at every physics step, the final one (t = duration)
included: between control steps only the limited coordinates are computed (a few scalar sums
over the nonzero entries of T), and a run that leaves its limits there ends ``diverged`` at
that physics step's time. The run's last row is its end state (see :class:`Trajectory`).
"""

from __future__ import annotations

import copy
import math
import os
from typing import Protocol

import mujoco
import numpy as np

from . import driver, kernel, outcomes, stops
from .actuators import ActuatorChain
from ..controllers.base import Controller, ControlUndefined
from .disturbances import Disturbance, UniformStream
from ..plant.dynamics import Dynamics
from .events import Event, ParameterChange
from .limits import MAX_FORCE
from ..plant.perturbation import copy_parameters
from ..plant.model import Plant
from .rows import RowSink
from .sensors import Sensor
from .trajectory import RunResult, Trajectory, run_size

__all__ = ["Simulation", "Trajectory", "RunResult", "Observer", "INTEGRATORS", "DEFAULT_LIMITS", "MAX_FORCE"]

#: |x| beyond which a run has diverged: an angle past horizontal, the cart 10 m away.
#: |x| beyond which a run has diverged, by coordinate kind (hsmc_mj.plant.model.KINDS): an
#: upright angle past horizontal, a slide 10 m out; a rotor turns freely (no limit)
DEFAULT_LIMITS = {"angle": math.pi / 2, "position": 10.0, "rotor": None}


INTEGRATORS = {
    "euler": mujoco.mjtIntegrator.mjINT_EULER,
    "rk4": mujoco.mjtIntegrator.mjINT_RK4,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
}

_BAD_STATE_WARNINGS = (
    (mujoco.mjtWarning.mjWARN_BADQPOS, "MuJoCo found qpos non-finite or huge"),
    (mujoco.mjtWarning.mjWARN_BADQVEL, "MuJoCo found qvel non-finite or huge"),
    (mujoco.mjtWarning.mjWARN_BADQACC, "MuJoCo found qacc non-finite or huge"),
    (mujoco.mjtWarning.mjWARN_BADCTRL, "MuJoCo rejected a non-finite or huge control force"),
)


class Observer(Protocol):
    """Attaches to a run (recorders). ``control_step`` is called after each control step's row
    is written, unless the observer sets ``per_step = False`` (it then reads the trajectory in
    ``finish``, and the run may use the compiled loop). An observer may also define
    ``window_full(sim, start, stop)``: in a run that keeps a window of rows, the run's rows
    ``start..stop-1`` fill the block and are about to be overwritten (take them now)."""

    def start(self, sim: "Simulation") -> None: ...
    def control_step(self, sim: "Simulation", row: int) -> None: ...
    def finish(self, sim: "Simulation", result: RunResult) -> None: ...


def _no_reset() -> None:
    pass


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
        actuator: the chain from the commanded to the applied force (None or empty: u = u_cmd).
        sensor: what the controller measures (None: the exact state).
        events: timed pushes and parameter changes.
        keep_rows: keep only this many rows of the trajectory in memory (None: every row). When
            the block is full its rows go to ``accumulator`` (the metrics) and to the observers'
            ``window_full``, then the block fills again from its top: memory stays flat
            however long the run, and the result's trajectory holds the last rows.
        accumulator: a :class:`hsmc_mj.analysis.metrics.MetricsAccumulator` fed with the rows that
            leave the block (with ``keep_rows``; the result carries it as ``extra["metrics"]``).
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
        engine: str | None = None,
        actuator: ActuatorChain | None = None,
        sensor: Sensor | None = None,
        events: list[Event] | None = None,
        keep_rows: int | None = None,
        accumulator=None,
    ):
        self.plant = plant
        self.model = plant.model
        self.model.opt.timestep = timestep
        self.model.opt.integrator = INTEGRATORS[integrator]
        self.model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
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
        self.steps, rows = run_size(duration, timestep, self.control_every)
        self.limits = dict(limits or {})
        self.seed = seed
        self.draws = UniformStream(np.random.default_rng(seed))
        self.observers = list(observers or [])
        # auto | python | compiled (hsmc_mj.loop.kernel); HSMC_MJ_ENGINE sets the default
        self.engine = engine or os.environ.get("HSMC_MJ_ENGINE", "auto")
        self.actuator = actuator if actuator else None
        self.sensor = sensor
        self.events = list(events or [])
        changes = any(isinstance(ev, ParameterChange) for ev in self.events)
        if changes and self.shared_dynamics:
            raise ValueError("a parameter change needs a nominal model apart from the stepped plant")
        # a parameter change rewrites the stepped model: keep its start so that every run starts alike
        self._pristine = copy.copy(self.model) if changes else None
        n = plant.n
        self.rows = rows  # control-step rows; a run has at most rows + 1 (its end row)
        if keep_rows is not None and keep_rows < 1:
            raise ValueError("keep_rows must be at least 1")
        if keep_rows is not None and keep_rows < self.total_rows and accumulator is None:
            raise ValueError("a run that keeps a window of its rows needs a metrics accumulator")
        self.keep_rows = keep_rows
        self.accumulator = accumulator
        self.sink = RowSink(self)  # the rows' bookkeeping, shared by both engines (hsmc_mj.loop.rows)
        self.failure = None  # the plug-in failure that ended the last run (Simulation.undefined)
        capacity = self.total_rows if keep_rows is None else max(1, min(self.total_rows, int(keep_rows)))
        extras = (("u_cmd",) if self.actuator else ()) + (("y",) if sensor is not None else ())
        self.trajectory = Trajectory(capacity, n, len(controller.layer_names), extras=extras)

    @property
    def limited(self) -> list[int]:
        """The paper coordinates that have a limit, ascending."""
        return sorted(self.limits)

    def limit_vector(self) -> np.ndarray:
        """|x_i|'s limit per paper coordinate (inf where none), for :mod:`hsmc_mj.loop.limits`."""
        lim = np.full(2 * self.plant.n, np.inf)
        for i, v in self.limits.items():
            lim[i] = v
        return lim

    @property
    def control_period(self) -> float:
        """The control period Tc = control_every * timestep [s]."""
        return self.control_every * self.timestep

    def row_times(self, rows):
        """The times of control-step rows ``rows`` (ints or an integer array): t = step * h with
        step = row * control_every, exactly as the loop writes them (not row * Tc)."""
        return rows * self.control_every * self.timestep

    @property
    def total_rows(self) -> int:
        """The rows of a completed run: one per control step and the end row (t = duration)."""
        return self.rows + 1

    # -- the run ----------------------------------------------------------------------------
    def run(self) -> RunResult:
        """Run from x0 to the duration (or the stop), on the engine :meth:`engine_choice` picks."""
        self.failure = None
        self._engine = self.engine_choice()
        self.sink.start()
        self._reset()
        for obs in self.observers:
            obs.start(self)
        # one driver and one stepper for both engines (hsmc_mj.loop.driver, hsmc_mj.loop.stepper)
        engine = driver.Engine(self._engine[0] == "compiled")
        stops.loop_over[0] = False
        with engine.stepping():
            status, reason, step = driver.run(self, engine)
        stops.loop_over[0] = True  # a stop signal from here on stops nothing (hsmc_mj.loop.stops)
        return self._result(status, reason, step)

    def _reset(self) -> None:
        """The plant at x0, t = 0, no force, the model's parameters and the stages as at the start."""
        m, data = self.model, self.data
        if self._pristine is not None:
            copy_parameters(m, self._pristine)
        self.plant.write_state(data, self.x0)
        data.time = 0.0
        data.xfrc_applied[:] = 0.0
        data.ctrl[:] = 0.0  # no force before the first command (held over a delayed switch)
        for stage in (self.actuator, self.sensor):
            if stage is not None:
                stage.reset()
        getattr(self.controller, "reset", _no_reset)()  # a controller with state starts afresh
        # the disturbance's stream from the seed: running the same Simulation again repeats it
        self.draws = UniformStream(np.random.default_rng(self.seed))

    def undefined(self, exc: ControlUndefined) -> str:
        """The reason of a run whose law is undefined (``exc``); a plug-in's failure is worded
        by the plug-in's wrapper, and its frames are kept for the result (``failure_frames``)."""
        if getattr(exc, "frames", None) is not None:  # hsmc_mj.kinds.plugins.PluginFailure
            self.failure = exc
            return str(exc)
        return outcomes.undefined(exc)

    def _result(self, status: str, reason: str | None, step: int) -> RunResult:
        """The outcome after the loop stopped at ``step``: final state (checked against the
        limits like every other), MuJoCo's own warnings, and the end row."""
        final = self.plant.read_state(self.data, np.zeros(2 * self.plant.n))
        if status == "interrupted":  # the state may be a step past the loop's counter
            step = int(round(self.data.time / self.timestep))
        if status == "completed":
            problem = self._bad_state(self.data)
            if problem or not np.all(np.isfinite(final)):
                status, reason = "diverged", problem or outcomes.FINAL_NOT_FINITE_REASON
            else:
                for i, lim in sorted(self.limits.items()):
                    if not -lim <= final[i] <= lim:
                        status, reason = "diverged", outcomes.beyond(i, final[i], lim)
                        break
        self._end_row(step * self.timestep, final)
        result = RunResult(status, reason, step * self.timestep, final, self.trajectory.trimmed(), step)
        result.engine, result.engine_reason = getattr(self, "_engine", ("python", None))
        failure, self.failure = self.failure, None
        if failure is not None and status == "failed":
            result.traceback, result.debug_traceback = failure.frames, failure.full
        if self.sink.fed is not None and self.keep_rows is not None:
            result.extra["metrics"] = self.sink.fed  # the rows that left the block
        result.earlier = self.sink.previous
        for obs in self.observers:
            obs.finish(self, result)
        return result

    def _end_row(self, t: float, final: np.ndarray) -> None:
        """Append the end row (see :class:`Trajectory` and :meth:`hsmc_mj.loop.rows.RowSink.end_row`)."""
        self.sink.end_row(t, final)

    def engine_for_run(self) -> str:
        """``compiled`` when the numba loop (hsmc_mj.loop.kernel) can run this run and is wanted,
        else ``python``. Engine ``compiled`` uses it whenever it can, ``auto`` for long runs or
        once it is loaded in this process, ``python`` never. Both give the same trajectory."""
        return self.engine_choice()[0]

    def engine_choice(self) -> tuple[str, str | None]:
        """(engine, why not compiled): the engine :meth:`engine_for_run` picks, and when it
        is ``python``, the reason (``kernel.eligible``/``kernel.available``, or the setting)."""
        if self.engine == "python":
            return "python", "engine: python was asked for"
        why = kernel.eligible(self)
        if why is not None:
            return "python", why
        if not (self.engine == "compiled" or self.steps >= kernel.AUTO_MIN_STEPS or kernel.loaded()):
            return "python", (f"engine auto: a short run ({self.steps} < {kernel.AUTO_MIN_STEPS} steps) "
                              "with the compiled engine not loaded yet")
        why = kernel.available()
        return ("python", why) if why is not None else ("compiled", None)

    @staticmethod
    def _bad_state(data: mujoco.MjData) -> str | None:
        for warning, text in _BAD_STATE_WARNINGS:
            if data.warning[warning].number:
                return text
        return None
