"""The closed loop compiled with numba: the same run as :meth:`Simulation.run`, without Python.

Optional (``pip install 'hsmc-mj[fast]'``): when numba is importable, MuJoCo's C functions
(``mj_step1``, ``mj_solveM``, ``mj_mulM``, ``mj_step2`` or ``mj_forwardSkip`` +
``mj_RungeKutta``) are called by name from compiled code on the very ``mjModel``/``mjData``
the Python bindings own, and the state map, f and b, the control law, the disturbance injection
and the trajectory rows are computed in the same order of floating-point operations as the
Python loop. The two paths give the same trajectory (tests/test_kernel.py checks it bit for
bit); only the cost per step differs (bench/closed_loop.py).

The compiled path covers the paper's loop: the hierarchical controller (any compensator and
switching function), the single-layer SMC or the LQR, any integrator, any
time-only disturbance (precomputed from the run's seeded stream, as the Python loop draws it),
the nominal model (the plant's own, or a separate one evaluated at the state on its own
MjData, as for a perturbed plant), the limits checked at every physics step (between control
steps the limited coordinates only, as the Python loop computes them) and a joint-transmission
actuator; and the realism stages: the actuator chain and its sub-period switch
(:func:`hsmc_mj.actuators.chain_apply`, compiled from the very function the Python loop calls),
the sensor (:func:`hsmc_mj.sensors.sensor_measure`, likewise, with the sensor's normal draws
taken from its stream in blocks of rows, as the Python loop takes them) and timed events (the
kernel's chunks end at each event's physics step and the event's Python action runs between
two chunks, before that step's physics, as in the Python loop). Per-step observers are not
covered (the recorders are not per-step: their writer reads the shared trajectory as the kernel
publishes its progress, row by row).
Anything else runs in Python. The first use in a process costs
about a second (loading numba and its on-disk cache), so ``engine: auto`` uses the compiled
path only for long runs or once it is loaded.
"""

from __future__ import annotations

import glob
import math
import os
from typing import TYPE_CHECKING

import numpy as np

from . import stops

if TYPE_CHECKING:  # pragma: no cover
    from .simulation import Simulation

__all__ = ["available", "eligible", "loaded", "run_compiled", "ENGINES", "AUTO_MIN_STEPS"]

ENGINES = ("auto", "python", "compiled")
#: engine "auto" compiles a run of at least this many physics steps (the load cost amortizes)
AUTO_MIN_STEPS = 200_000

# result codes of the kernel
_COMPLETED, _NOT_FINITE, _LIMIT, _UNDEFINED, _FORCE = 0, 1, 2, 3, 4
_SIGN, _SAT, _TANH = 0, 1, 2
_HSMC, _LINEAR, _LQR = 0, 1, 2

_kernel = None
_unavailable: str | None = None


def _load():
    """Compile (or load from numba's cache) the kernel; None if numba or libmujoco is missing."""
    global _kernel, _unavailable
    if _kernel is not None or _unavailable is not None:
        return _kernel
    try:
        import llvmlite.binding as llvm
        import mujoco
        import numba  # noqa: F401 - the compiled loop needs it (hsmc_mj._compiled_loop)
    except ImportError as exc:
        _unavailable = f"numba is not installed ({exc.name}); pip install 'hsmc-mj[fast]'"
        return None
    libs = sorted(glob.glob(os.path.join(os.path.dirname(mujoco.__file__), "libmujoco*.so*")))
    if not libs:
        _unavailable = "libmujoco was not found beside the mujoco package"
        return None
    llvm.load_library_permanently(libs[0])  # the library the bindings already loaded
    from . import _compiled_loop  # compiled at its first call, or loaded from numba's cache

    _kernel = _compiled_loop.closed_loop
    return _kernel


def loaded() -> bool:
    """Whether the kernel is compiled (or loaded from cache) in this process already."""
    return _kernel is not None


def available() -> str | None:
    """None if the compiled engine can run here, else why not."""
    _load()
    return _unavailable


def eligible(sim: "Simulation") -> str | None:
    """None if this run can use the compiled loop, else the reason it cannot."""
    from .controllers.hsmc import HierarchicalSMC
    from .controllers.lqr import LQR
    from .controllers.single_layer import SingleLayerSMC

    if not isinstance(sim.controller, (HierarchicalSMC, SingleLayerSMC, LQR)):
        return f"the controller {type(sim.controller).__name__} has no compiled form"
    if isinstance(sim.controller, HierarchicalSMC) and not sim.dynamics._joint_actuator:
        return "the actuator's moment arm depends on the state"
    if any(getattr(obs, "per_step", True) for obs in sim.observers):
        return "a per-step observer is attached"
    if sim.disturbance.injection not in ("acceleration", "force"):
        return f"the injection {sim.disturbance.injection!r} has no compiled form"
    return None


def _controller_args(ctrl, n: int):
    """The kernel's controller arguments: kind, the hierarchical law's arrays and gains, the
    linear laws' vectors (C and CA, or -K), and P (LQR's Lyapunov matrix)."""
    from .controllers.hsmc import HierarchicalSMC
    from .controllers.lqr import LQR

    empty, no_P = np.zeros(0), np.zeros((0, 0))
    no_order = np.zeros(0, dtype=np.int64)
    if isinstance(ctrl, LQR):
        return (_LQR, no_order, empty, empty, empty, 0.0, 0.0, 0.0, 0.0, _SIGN, 0.0, 0.0,
                np.asarray(ctrl._negK, float), empty, 1.0, 1, np.ascontiguousarray(ctrl.P, float))
    sw = {"sign": _SIGN, "sat": _SAT, "tanh": _TANH}[ctrl.switching]
    if isinstance(ctrl, HierarchicalSMC):
        return (
            _HSMC, np.asarray(ctrl.order, dtype=np.int64), np.asarray(ctrl.c, float),
            np.asarray(ctrl.w, float), np.asarray([0.0] + ctrl.lambdas, float), ctrl.k, ctrl.eta,
            ctrl._comp_gain, ctrl._comp_const, sw, ctrl.phi_inv, ctrl.tol, empty, empty, 1.0, n, no_P,
        )
    return (
        _LINEAR, no_order, empty, empty, empty, ctrl.k, ctrl.eta, ctrl._comp, 0.0, sw, ctrl.phi_inv,
        0.0, np.asarray(ctrl.C, float), np.asarray(ctrl.CA, float), ctrl.CB, 1, no_P,
    )


#: rows of d drawn per Disturbance.sample_block call
DRAW_ROWS = 8192


def _extra_columns(traj) -> tuple[int, int]:
    """The block columns of ``u_cmd`` and ``y`` (-1 where the trajectory has none)."""
    n = traj.n
    at = 1 + 2 * n + 1 + 3 + traj.n_layers + n + n  # t, x, u, parts, layers, surfaces, d
    cols = {}
    for name, width in (("u_cmd", 1), ("y", 2 * n)):
        if name in traj.extras:
            cols[name] = at
            at += width
    return cols.get("u_cmd", -1), cols.get("y", -1)


def run_compiled(sim: "Simulation", chunk_steps: int = 50_000):
    """Run ``sim`` in the compiled loop; returns (status, reason, row, step) like the Python
    loop's outcome, with ``sim.trajectory`` filled. Runs in chunks so Ctrl-C is honoured; a
    chunk also ends at the next timed event (its Python action runs between two chunks, before
    that step's physics, as in the Python loop) and where the sensor's block of draws ends.
    The run's start (state, stage memories, a parameter change undone) is :meth:`Simulation.run`'s."""
    from .events import schedule

    kernel = _load()
    if kernel is None:
        raise RuntimeError(_unavailable)
    m, data, plant, traj = sim.model, sim.data, sim.plant, sim.trajectory
    n, nv = plant.n, m.nv
    every, h = sim.control_every, sim.timestep
    capacity = traj.block.shape[0]
    # the disturbance depends on time only: draw it as the Python loop does, row by row (a
    # block's worth at a time: a run that keeps a window refills the block)
    disturbed = sim.disturbance.active

    def draw(base: int) -> None:
        # the rows' times as the Python loop takes them (step * h, step = row * every), a part
        # of the block at a time so that the temporaries stay small
        stop = min(base + capacity, sim.rows)
        for a in range(base, stop, DRAW_ROWS) if disturbed else ():
            rows = np.arange(a, min(a + DRAW_ROWS, stop))
            traj.d[a - base : a - base + rows.size] = sim.disturbance.sample_block(rows * every * h, sim.draws)

    sim._fed = None if sim.accumulator is None else sim.accumulator.copy()
    traj.base = base = 0
    draw(base)
    accel = sim.disturbance.injection == "acceleration"
    G = np.ascontiguousarray(plant.T_inv if accel else plant.T.T)
    T_inv = np.ascontiguousarray(sim.nominal.T_inv)
    lim = np.full(2 * n, np.inf)
    for i, v in sim.limits.items():
        lim[i] = v
    # the coordinates checked between control steps too (in index order, as the Python loop)
    limited = np.array(sorted(sim.limits), dtype=np.int64)
    dyn = sim.dynamics  # built on the nominal plant
    sensor, chain = sim.sensor, sim.actuator
    # with a sensor, f and b are the nominal model's at the measured state, on its own data
    separate = not sim.shared_dynamics or sensor is not None
    ndata = dyn.data if separate else data  # the nominal's own MjData, or the plant's stages
    nmodel = dyn.model if separate else m
    rhs = np.zeros((2, nv))
    rhs[1] = dyn._g[0]
    sol = np.zeros((2, nv))
    gvec = np.zeros(nv)
    ctrl_args = _controller_args(sim.controller, n)
    # the actuator chain (actuators.chain_apply on the chain's own arrays) and its delayed switch
    col_ucmd, col_y = _extra_columns(traj)
    if chain is not None:
        chain_args = (bool(chain.stages), chain.kinds, chain.params, chain.offsets, chain.memory, chain.switch_steps)
    else:
        chain_args = (False, np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros(0, dtype=np.int64), np.zeros(1), 0)
    hold = np.array([-1.0, 0.0])  # the step at which the applied force switches, and to what
    # the sensor (sensors.sensor_measure) and its draws, a block of rows at a time
    if sensor is not None:
        sensor_args = (True, sensor.T, sensor.resolution_array, sensor.sigma_array, sensor.differenced, sensor.tau,
                       sensor.period, sensor.memory)
    else:
        sensor_args = (False, np.zeros((n, nv)), np.zeros(nv), np.zeros(2 * n), False, 0.0, 1.0, np.zeros(1 + 2 * n))
    Z, z_base = np.zeros((1, 2 * n)), 0
    ym = sensor.y if sensor is not None else np.zeros(2 * n)  # the measured state (the last one)
    plan = schedule(sim.events, m, data, h)
    plan = [(s, fn) for s, fn in plan if s < sim.steps]
    event_i = 0
    status, reason, row, step = "completed", None, 0, 0
    stop = stops.flag  # a stop signal's number once one came (hsmc_mj.stops; the CLI's run)
    try:
        while step < sim.steps:
            if stop[0]:  # a stop signal: end here, between chunks (the kernel ran to its row)
                status, reason = "interrupted", stops.reason(step * h)
                break
            while event_i < len(plan) and plan[event_i][0] == step:  # before this step's physics
                plan[event_i][1]()
                event_i += 1
            if row - base == capacity:  # the block is full and more rows come: hand it over
                base = sim._window_full(base, row)
                draw(base)
            if sensor is not None and (row - z_base >= Z.shape[0] or step == 0):  # the next rows' draws
                z_base = row
                Z = np.ascontiguousarray(sensor.noise_block(min(DRAW_ROWS, sim.rows - row)))
            # stop before the row that would not fit (row r is written at step r * every), at
            # the next event, and before the first row without its draws
            end = min(sim.steps, step + chunk_steps, (base + capacity) * every)
            if event_i < len(plan):
                end = min(end, plan[event_i][0])
            if sensor is not None:
                end = min(end, (z_base + Z.shape[0]) * every)
            code, row, step, index, value = kernel(
                m._address, data._address, step, end, row, every, h, sim.integrator == "rk4",
                data.qpos, data.qvel, data.ctrl, data.qfrc_applied, data.qfrc_applied.ctypes.data,
                ndata.qfrc_bias, ndata.qfrc_passive, dyn._passive, rhs, rhs.ctypes.data, sol,
                sol.ctypes.data, np.ascontiguousarray(plant.T), G, accel, disturbed, traj.d, gvec,
                gvec.ctypes.data, lim, limited, traj.block, traj.progress, base, *ctrl_args,
                separate, nmodel._address, ndata._address, ndata.qpos, ndata.qvel, T_inv,
                *chain_args, hold, col_ucmd, *sensor_args, Z, z_base, col_y, ym,
            )
            traj.length = row - base
            traj.progress[0] = row
            if code != _COMPLETED:
                status, reason = _outcome(sim, code, index, value, row)
                break
    except KeyboardInterrupt:
        status, reason = "interrupted", stops.reason(step * h)
    traj.length = row - base
    traj.progress[0] = row
    return status, reason, row, step


def _outcome(sim, code: int, index: int, value: float, row: int) -> tuple[str, str]:
    if code == _NOT_FINITE:
        return "diverged", "the state is not finite or beyond 1e10"
    if code == _LIMIT:
        return "diverged", f"|x{index + 1}| = {abs(value):.4g} exceeds the limit {sim.limits[index]:.4g}"
    if code == _FORCE:
        return "failed", f"the control law returned u = {value}"
    # undefined control law: let the Python controller word it, at the very same state
    from .controllers.base import ControlUndefined

    if sim.sensor is not None:  # the measured state the law saw
        x = sim.sensor.y.tolist()
    else:
        x = sim.plant.read_state(sim.data, np.zeros(2 * sim.plant.n)).tolist()
    shared = sim.shared_dynamics and sim.sensor is None
    fb = sim.dynamics.bind(sim.data)() if shared else sim.dynamics.at_state(x)
    try:
        sim.controller.compute(x, *fb)
    except ControlUndefined as exc:
        return "failed", f"control law undefined: {exc}"
    return "failed", f"control law undefined: sum_r w_r b_r = {value:.3g}"
