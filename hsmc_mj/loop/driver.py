"""The one driver of the closed loop, for both engines: spans of the stepper between events.

:func:`run` runs a :class:`~hsmc_mj.loop.simulation.Simulation` from its reset state to the
end, calling the stepper (:func:`hsmc_mj.loop.stepper.closed_loop`: as Python for the Python
engine, compiled for the compiled one) over spans of physics steps. A span ends

* at the next timed event (its Python action runs between two spans, before that step's
  physics);
* where the trajectory's block is full (a run that keeps a window of its rows: the block is
  handed over, :meth:`hsmc_mj.loop.rows.RowSink.window_full`, and the next rows' d drawn);
* where the sensor's block of normal draws ends (the next block is drawn);
* after one control step when an observer wants every control step (``per_step``: the live
  view, real-time pacing), so that it runs between two rows;
* after :data:`CHUNK_STEPS` steps, so that a stop signal is honoured by the compiled engine
  (the Python one also polls it at every control step, inside the stepper).

The disturbance depends on time only: its rows' d are drawn from the run's stream a block
of rows at a time (:meth:`hsmc_mj.loop.disturbances.Disturbance.sample_block` at the rows'
times), into the trajectory's d columns, which the stepper reads; the sensor's draws likewise
(:meth:`hsmc_mj.loop.sensors.Sensor.noise_block`). The draws are the same numbers in the same
order whatever the block size, so both engines draw the same. The span's outcome code is
worded by :mod:`hsmc_mj.loop.outcomes`.
"""

from __future__ import annotations

from contextlib import nullcontext
from typing import TYPE_CHECKING

import numpy as np

from . import outcomes, stops
from .actuators import ActuatorChain
from .events import schedule
from .sensors import Sensor
from .stepper import python_stepper
from ..plant.model import sparse_rows

if TYPE_CHECKING:  # pragma: no cover
    from .simulation import Simulation

__all__ = ["run", "Engine", "PYTHON", "DRAW_ROWS", "CHUNK_STEPS"]

#: rows of d (and of sensor draws) drawn at a time
DRAW_ROWS = 8192
#: physics steps per span at most (the compiled engine polls a stop signal between spans)
CHUNK_STEPS = 50_000


class Engine:
    """How one engine takes the stepper's arguments: ``compiled`` (numpy arrays and addresses)
    or not (CPython: lists where it reads scalars, the MuJoCo objects themselves)."""

    def __init__(self, compiled: bool):
        self.compiled = compiled

    def pointer(self, obj):
        """What the stepper's MuJoCo calls take for ``obj``: its address (compiled) or itself."""
        if not self.compiled:
            return obj
        return obj.ctypes.data if isinstance(obj, np.ndarray) else obj._address

    def sparse(self, M):
        """A :class:`~hsmc_mj.plant.model.Sparse` map as the stepper takes it: numba's typed
        tuple, or the list of triples itself."""
        return M.typed() if self.compiled else M

    def buffer(self, n: int):
        return np.zeros(n) if self.compiled else [0.0] * n

    def stepping(self):
        """The context the engine steps in: the compiled one with MuJoCo's profiling timers off
        (:mod:`hsmc_mj.loop.mujoco_timers`: a third of a small model's step), CPython as it is."""
        if not self.compiled:
            return nullcontext()
        from .mujoco_timers import timers_off

        return timers_off()

    def stop_flag(self):
        """The compiled loop cannot see a signal while it runs (Python's handlers run between
        spans): a flag that stays 0; CPython polls :data:`hsmc_mj.loop.stops.flag` itself."""
        return np.zeros(1, dtype=np.int64) if self.compiled else stops.flag

    def stepper(self, controller, failure: list):
        """(the stepper, law params, law state) for ``controller``."""
        if not self.compiled:
            return python_stepper(), (controller, failure, bool(controller.needs_dynamics)), None
        from . import kernel
        from ..compilable import compiled

        law, params, state = kernel.compiled_law(controller)
        return kernel.load()(compiled(law)), params, state


PYTHON = Engine(False)


def plant_args(sim, engine: Engine, model=None, data=None) -> tuple:
    """The stepper's ``mj`` and ``plant`` for ``sim`` (on ``model``, ``data``: default the run's own)."""
    model = sim.model if model is None else model
    data = sim.data if data is None else data
    dyn = sim.dynamics
    ndata, nmodel = (dyn.data, dyn.model) if _separate(sim) else (data, model)
    p = engine.pointer
    mj = (p(model), p(data), p(nmodel), p(ndata))
    lim = sim.limit_vector()
    plant = (data.qpos, data.qvel, data.ctrl, engine.sparse(sim.plant.T_sparse),
             lim if engine.compiled else lim.tolist(), np.asarray(sim.limited, dtype=np.int64),
             float(sim.timestep), sim.integrator == "rk4")
    return mj, plant


def _separate(sim) -> bool:
    """f and b from the nominal model's own data (a nominal model apart from the plant, or a
    measured state), else from the stepped plant's stages."""
    return not sim.shared_dynamics or sim.sensor is not None


def disturbance_args(sim, engine: Engine, D: np.ndarray, data=None) -> tuple:
    """The stepper's ``disturbance``: (disturbed, accel, G, D, gvec, gvec_p, applied, applied_p),
    applied = ``data`` 's qfrc_applied (default: the run's)."""
    plant, dist = sim.plant, sim.disturbance
    accel = dist.injection == "acceleration"
    G = engine.sparse(sparse_rows(plant.T_inv if accel else plant.T.T))
    gvec = np.zeros(sim.model.nv)
    applied = (sim.data if data is None else data).qfrc_applied
    return (bool(dist.active), accel, G, D, gvec, engine.pointer(gvec), applied, engine.pointer(applied))


def row_args(traj, data, poses: bool = True) -> tuple:
    """The stepper's ``rows``: the block, the progress counter, the columns it writes and
    ``data``'s (the stepped MjData's) body poses, which it copies into a trajectory with poses
    where ``poses`` (the compiled engine: a few ns a row; in Python they would cost a tenth
    of a step, and the writer processes compute them beside the run instead)."""
    layout = traj.layout
    cols = tuple(layout.start(name) for name in ("x", "u", "parts", "layers", "surfaces")) + (layout.n_layers,)
    cols += tuple(layout.start(name) if name in layout.extras else -1 for name in ("u_cmd", "y"))
    cols += (layout.poses.start if layout.bodies and poses else -1,)
    return (traj.block, traj.progress, *cols, data.xpos, data.xquat)


def stage_args(sim, engine: Engine, sensed: bool = True) -> tuple:
    """The stepper's ``chain`` and the fixed part of its ``sensor`` (none unless ``sensed``)."""
    chain = (sim.actuator or ActuatorChain([])).kernel_args(engine.compiled)
    sensor = sim.sensor if sensed else None
    fixed = (sensor.kernel_args(engine.compiled) if sensor is not None
             else Sensor.idle_args(sim.plant.T_sparse, sim.model.nv, engine.compiled))
    return chain, fixed


def run(sim: "Simulation", engine: Engine) -> tuple[str, str | None, int]:
    """Run ``sim`` (reset, its observers started) on ``engine``; returns (status, reason, the
    physics step it stopped at), with ``sim.trajectory`` filled through ``sim.sink``."""
    traj, sink, every, h = sim.trajectory, sim.sink, sim.control_every, sim.timestep
    capacity = traj.block.shape[0]
    failure: list = [None]
    stepper, law_params, law_state = engine.stepper(sim.controller, failure)
    mj, plant = plant_args(sim, engine)
    nominal = sim.dynamics.kernel_args(sim.data, _separate(sim), bool(sim.controller.needs_dynamics), engine)
    disturbance = disturbance_args(sim, engine, traj.d)
    rows = row_args(traj, sim.data, engine.compiled)
    chain, fixed = stage_args(sim, engine)
    sensor = sim.sensor
    ym = engine.buffer(2 * sim.plant.n)
    Z, z_base = np.zeros((0, 2 * sim.plant.n)), 0
    stop_flag = engine.stop_flag()
    plan = [(s, fn) for s, fn in schedule(sim.events, sim.model, sim.data, h) if s < sim.steps]
    observers = [o for o in sim.observers if getattr(o, "per_step", True)]  # control_step wanted
    event_i, base = 0, traj.base
    _draw(sim, base, capacity)
    status, reason, row, step = "completed", None, 0, 0
    stop = stops.flag  # a stop signal's number once one came (hsmc_mj.loop.stops; the CLI's run)
    try:
        while step < sim.steps:
            if stop[0]:  # a stop signal: end here, between spans
                status, reason = "interrupted", stops.reason(step * h)
                break
            while event_i < len(plan) and plan[event_i][0] == step:  # before this step's physics
                plan[event_i][1]()
                event_i += 1
            if row - base == capacity:  # the block is full and more rows come: hand it over
                base = sink.window_full(base, row)
                _draw(sim, base, capacity)
            if sensor is not None and row - z_base >= Z.shape[0] and row < sim.rows:  # the next rows' draws
                z_base = row
                Z = np.ascontiguousarray(sensor.noise_block(min(DRAW_ROWS, sim.rows - row)))
            end = _span_end(sim, step, row, base, capacity, plan[event_i][0] if event_i < len(plan) else None,
                            z_base + Z.shape[0] if sensor is not None else None, bool(observers))
            first = row
            code, row, step, index, value = stepper(
                (step, end, row, base, every), mj, plant, nominal, disturbance, rows, law_params, law_state,
                chain, (*fixed, Z, z_base, ym), stop_flag)
            sink.publish(row)
            for r in range(first, row) if observers else ():
                for obs in observers:
                    obs.control_step(sim, r)
            if code != outcomes.COMPLETED:
                status, reason = word(sim, code, index, value, failure[0], ym if sensor is not None else None, step)
                break
    except Exception as exc:  # noqa: BLE001 - only a plug-in's law that numba cannot compile is kept
        failure = _compile_failure(sim, engine, exc)
        if failure is None:
            raise
        status, reason = "failed", str(failure)
    except (KeyboardInterrupt, stops.Stopped):
        # Ctrl-C ends the run like any other stop: what ran so far is kept and recorded
        # (Stopped: a stop signal that ended a plug-in's code which did not return); the rows
        # written are those the stepper counted (progress), a row it was writing is dropped
        row = int(traj.progress[0])
        status, reason = "interrupted", stops.reason(int(round(sim.data.time / h)) * h)
    sink.publish(row)
    return status, reason, step


def _compile_failure(sim, engine: Engine, exc: Exception):
    """The plug-in's failure when ``exc`` is numba's refusal to compile the kernel with its law
    (a run that fails: the plug-in's fault, not hsmc-mj's), else None."""
    words = getattr(sim.controller, "compile_failure", None)
    if not engine.compiled or words is None:
        return None
    from numba.core.errors import NumbaError  # loaded already: the compiled engine ran

    return words(exc) if isinstance(exc, NumbaError) else None


def _span_end(sim, step: int, row: int, base: int, capacity: int, event: int | None, drawn: int | None,
              per_step: bool) -> int:
    """Where the span from ``step`` ends (exclusive): see the module's docstring. Row r is
    written at step r * every."""
    every = sim.control_every
    end = min(sim.steps, step + CHUNK_STEPS, (base + capacity) * every)  # before the row that would not fit
    if event is not None:
        end = min(end, event)
    if drawn is not None:  # before the first row without its draws
        end = min(end, drawn * every)
    if per_step:  # just after the next control step (row ``row``, at step row * every)
        end = min(end, row * every + 1)
    return end


def _draw(sim, base: int, capacity: int) -> None:
    """d of the run's rows base.. that fit in the block, into its d columns, drawn as the
    rows' times come (a part of the block at a time so that the temporaries stay small)."""
    traj = sim.trajectory
    if not sim.disturbance.active:
        traj.d[:] = 0.0
        return
    stop = min(base + capacity, sim.rows)
    for a in range(base, stop, DRAW_ROWS):
        rows = np.arange(a, min(a + DRAW_ROWS, stop))
        traj.d[a - base : a - base + rows.size] = sim.disturbance.sample_block(sim.row_times(rows), sim.draws)


def word(sim, code: int, index: int, value: float, failure, measured, step: int) -> tuple[str, str]:
    """(status, reason) of a span that ended with ``code`` (:mod:`hsmc_mj.loop.outcomes`)."""
    if code == outcomes.STOPPED:
        return "interrupted", stops.reason(step * sim.timestep)
    if code == outcomes.NOT_FINITE:
        return "diverged", outcomes.NOT_FINITE_REASON
    if code == outcomes.LIMIT:
        return "diverged", outcomes.beyond(index, value, sim.limits[index])
    if code == outcomes.FORCE:
        return "failed", outcomes.force(value)
    if failure is not None:  # the Python engine kept the law's exception
        return "failed", sim.undefined(failure)
    return "failed", _undefined_again(sim, index, value, measured)


def _undefined_again(sim, index: int, value: float, measured) -> str:
    """A compiled law undefined at the state: the Python controller words it, at the very
    same state (the measured one the law saw, with a sensor)."""
    from ..controllers.base import ControlUndefined
    from ..plant.model import paper_state

    x = [0.0] * (2 * sim.plant.n)
    paper_state(sim.plant.T_sparse, sim.data.qpos.tolist(), sim.data.qvel.tolist(), x)
    if measured is not None:
        x = measured.tolist()
    fb = (None, None)
    if sim.controller.needs_dynamics:
        shared = sim.shared_dynamics and measured is None
        fb = sim.dynamics.bind(sim.data)() if shared else sim.dynamics.at_state(x)
    try:
        sim.controller.compute(x, *fb)
    except ControlUndefined as exc:
        return sim.undefined(exc)
    return f"control law undefined (status {index}, value {value:.3g})"
