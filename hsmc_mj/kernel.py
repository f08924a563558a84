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
steps the limited coordinates only, as the Python loop computes them) and a joint-transmission actuator, with no actuator or sensor stages,
events or per-step observers (the recorders are not: their writer reads the shared trajectory as
the kernel publishes its progress, row by row).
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
        from numba import njit, types
    except ImportError as exc:
        _unavailable = f"numba is not installed ({exc.name}); pip install 'hsmc-mj[fast]'"
        return None
    libs = sorted(glob.glob(os.path.join(os.path.dirname(mujoco.__file__), "libmujoco*.so*")))
    if not libs:
        _unavailable = "libmujoco was not found beside the mujoco package"
        return None
    llvm.load_library_permanently(libs[0])  # the library the bindings already loaded
    P, I, V = types.uintp, types.intc, types.void
    mj_step1 = types.ExternalFunction("mj_step1", V(P, P))
    mj_step2 = types.ExternalFunction("mj_step2", V(P, P))
    mj_solveM = types.ExternalFunction("mj_solveM", V(P, P, P, P, I))
    mj_mulM = types.ExternalFunction("mj_mulM", V(P, P, P, P))
    mj_forwardSkip = types.ExternalFunction("mj_forwardSkip", V(P, P, I, I))
    mj_RungeKutta = types.ExternalFunction("mj_RungeKutta", V(P, P, I))
    mj_fwdPosition = types.ExternalFunction("mj_fwdPosition", V(P, P))
    mj_fwdVelocity = types.ExternalFunction("mj_fwdVelocity", V(P, P))
    stage_vel = int(mujoco.mjtStage.mjSTAGE_VEL)

    @njit(cache=True, nogil=True)
    def switch(kind, s, phi_inv):
        if kind == 0:
            return 1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)
        if kind == 1:
            return max(-1.0, min(1.0, s * phi_inv))
        return math.tanh(s * phi_inv)

    @njit(cache=True, nogil=True)
    def paper_state(T, qpos, qvel, lim, x):
        """x = (T q, T v) interleaved (as the Python loop's sums, same order); returns the sum of
        |x| (non-finite or huge: diverged) and the first index beyond its limit, or -1."""
        n, nv = T.shape
        size = 0.0
        for i in range(n):
            p = 0.0
            v = 0.0
            for j in range(nv):
                cij = T[i, j]
                if cij != 0.0:
                    p += cij * qpos[j]
                    v += cij * qvel[j]
            x[2 * i] = p
            x[2 * i + 1] = v
            size += abs(p) + abs(v)
        for i in range(2 * n):
            if not -lim[i] <= x[i] <= lim[i]:
                return size, i
        return size, -1

    @njit(cache=True, nogil=True)
    def closed_loop(
        mp, dp, step_start, step_end, row_start, every, h, rk4,
        qpos, qvel, ctrl, qfrc_applied, qfrc_applied_p, bias, passive, has_passive,
        rhs, rhs_p, sol, sol_p, T, G, accel, disturbed, D, gvec, gvec_p, lim, limited, block, progress, row_base,
        kind, order, c, w, lam, k, eta, comp_gain, comp_const, sw_kind, phi_inv, tol,
        C, CA, CB, n_layers, Pmat,
        separate, nmp, ndp, nqpos, nqvel, Tinv,
    ):
        n = T.shape[0]
        nv = qpos.shape[0]
        x = np.empty(2 * n)
        f = np.empty(n)
        b = np.empty(n)
        row = row_start
        for step in range(step_start, step_end):
            mj_step1(mp, dp)
            control = step % every == 0
            outside = False
            if not control:  # between control steps: the limited coordinates only
                for i in limited:
                    li = lim[i]
                    r = i // 2
                    acc = 0.0
                    for j in range(nv):
                        cij = T[r, j]
                        if cij != 0.0:
                            acc += cij * (qpos[j] if i % 2 == 0 else qvel[j])
                    if not -li <= acc <= li:
                        outside = True
            if outside:  # word it as a control step would (non-finite first)
                size, bad = paper_state(T, qpos, qvel, lim, x)
                if not size < 1e10:
                    return _NOT_FINITE, row, step, -1, size
                if bad >= 0:
                    return _LIMIT, row, step, bad, x[bad]
            if control:
                # rows before this one are complete and stored (an external call came between)
                progress[0] = row
                t = step * h
                size, bad = paper_state(T, qpos, qvel, lim, x)
                if not size < 1e10:
                    return _NOT_FINITE, row, step, -1, size
                if bad >= 0:
                    return _LIMIT, row, step, bad, x[bad]
                out = block[row - row_base]
                if kind == 0:
                    if separate:  # the nominal model at the measured state, on its own data
                        for i in range(nv):
                            p = 0.0
                            v = 0.0
                            for j in range(n):
                                cij = Tinv[i, j]
                                if cij != 0.0:
                                    p += cij * x[2 * j]
                                    v += cij * x[2 * j + 1]
                            nqpos[i] = p
                            nqvel[i] = v
                        mj_fwdPosition(nmp, ndp)
                        mj_fwdVelocity(nmp, ndp)
                    for j in range(nv):
                        rhs[0, j] = passive[j] - bias[j] if has_passive else -bias[j]
                    mj_solveM(nmp, ndp, sol_p, rhs_p, 2)
                    for i in range(n):
                        fi = 0.0
                        bi = 0.0
                        for j in range(nv):
                            cij = T[i, j]
                            if cij != 0.0:
                                fi += cij * sol[0, j]
                                bi += cij * sol[1, j]
                        f[i] = fi
                        b[i] = bi
                    S = 0.0
                    num = 0.0
                    den = 0.0
                    den_abs = 0.0
                    b_max = 0.0
                    b_min = np.inf
                    for r in range(n):
                        i = order[r]
                        b_r = b[i]
                        vel = x[2 * i + 1]
                        s_r = c[r] * x[2 * i] + vel
                        S = lam[r] * S + s_r
                        out[1 + 2 * n + 1 + 3 + n_layers + i] = s_r
                        out[1 + 2 * n + 1 + 3 + r] = S
                        num -= w[r] * (c[r] * vel + f[i])
                        wb = w[r] * b_r
                        den += wb
                        den_abs += wb if wb > 0.0 else -wb
                        ab = b_r if b_r > 0.0 else -b_r
                        if ab > b_max:
                            b_max = ab
                        if ab < b_min:
                            b_min = ab
                    if b_min <= tol * b_max or (den if den > 0.0 else -den) <= tol * den_abs:
                        return _UNDEFINED, row, step, -1, den
                    sw = switch(sw_kind, S, phi_inv)
                    inv = 1.0 / den
                    p0 = num * inv
                    p1 = -(k * S + eta * sw) * inv
                    p2 = comp_gain * sw * inv + comp_const * inv
                elif kind == 2:  # LQR: u = -K x (C holds -K), V = x^T P x
                    p0 = 0.0
                    V = 0.0
                    for i in range(2 * n):
                        p0 += C[i] * x[i]
                        acc = 0.0
                        for j in range(2 * n):
                            acc += Pmat[i, j] * x[j]
                        V += x[i] * acc
                    out[1 + 2 * n + 1 + 3] = V
                    for i in range(n):
                        out[1 + 2 * n + 1 + 3 + n_layers + i] = np.nan
                    p1 = 0.0
                    p2 = 0.0
                else:
                    S = 0.0
                    CAx = 0.0
                    for i in range(2 * n):
                        S += C[i] * x[i]
                        CAx += CA[i] * x[i]
                    out[1 + 2 * n + 1 + 3] = S
                    for i in range(n):
                        out[1 + 2 * n + 1 + 3 + n_layers + i] = np.nan
                    sw = switch(sw_kind, S, phi_inv)
                    p0 = -CAx / CB
                    p1 = -(k * S + eta * sw) / CB
                    p2 = -comp_gain * sw / CB
                u = p0 + p1 + p2
                if not -1e10 < u < 1e10:
                    return _FORCE, row, step, -1, u
                ctrl[0] = u
                if disturbed:
                    for i in range(nv):
                        acc = 0.0
                        for j in range(n):
                            gij = G[i, j]
                            if gij != 0.0:
                                acc += gij * D[row - row_base, j]
                        gvec[i] = acc
                    if not accel:
                        for i in range(nv):
                            qfrc_applied[i] = gvec[i]
                out[0] = t
                for i in range(2 * n):
                    out[1 + i] = x[i]
                out[1 + 2 * n] = u
                out[2 + 2 * n] = p0
                out[3 + 2 * n] = p1
                out[4 + 2 * n] = p2
                row += 1
            if disturbed and accel:
                mj_mulM(mp, dp, qfrc_applied_p, gvec_p)
            if rk4:
                mj_forwardSkip(mp, dp, stage_vel, 0)
                mj_RungeKutta(mp, dp, 4)
            else:
                mj_step2(mp, dp)
        return _COMPLETED, row, step_end, -1, 0.0

    _kernel = closed_loop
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
    for stage in ("actuator", "sensor"):
        if getattr(sim, stage, None):
            return f"an {stage} stage is active"
    if getattr(sim, "events", None):
        return "timed events are active"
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


def run_compiled(sim: "Simulation", chunk_steps: int = 50_000):
    """Run ``sim`` in the compiled loop; returns (status, reason, row, step) like the Python
    loop's outcome, with ``sim.trajectory`` filled. Runs in chunks so Ctrl-C is honoured."""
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
    separate = not sim.shared_dynamics
    ndata = dyn.data if separate else data  # the nominal's own MjData, or the plant's stages
    nmodel = dyn.model if separate else m
    rhs = np.zeros((2, nv))
    rhs[1] = dyn._g[0]
    sol = np.zeros((2, nv))
    gvec = np.zeros(nv)
    ctrl_args = _controller_args(sim.controller, n)
    plant.write_state(data, sim.x0)
    data.time = 0.0
    status, reason, row, step = "completed", None, 0, 0
    stop = stops.flag  # a stop signal's number once one came (hsmc_mj.stops; the CLI's run)
    try:
        while step < sim.steps:
            if stop[0]:  # a stop signal: end here, between chunks (the kernel ran to its row)
                status, reason = "interrupted", stops.reason(step * h)
                break
            if row - base == capacity:  # the block is full and more rows come: hand it over
                base = sim._window_full(base, row)
                draw(base)
            # stop before the row that would not fit (row r is written at step r * every)
            end = min(sim.steps, step + chunk_steps, (base + capacity) * every)
            code, row, step, index, value = kernel(
                m._address, data._address, step, end, row, every, h, sim.integrator == "rk4",
                data.qpos, data.qvel, data.ctrl, data.qfrc_applied, data.qfrc_applied.ctypes.data,
                ndata.qfrc_bias, ndata.qfrc_passive, dyn._passive, rhs, rhs.ctypes.data, sol,
                sol.ctypes.data, np.ascontiguousarray(plant.T), G, accel, disturbed, traj.d, gvec,
                gvec.ctypes.data, lim, limited, traj.block, traj.progress, base, *ctrl_args,
                separate, nmodel._address, ndata._address, ndata.qpos, ndata.qvel, T_inv,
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

    x = sim.plant.read_state(sim.data, np.zeros(2 * sim.plant.n)).tolist()
    fb = sim.dynamics.bind(sim.data)() if sim.shared_dynamics else sim.dynamics.at_state(x)
    try:
        sim.controller.compute(x, *fb)
    except ControlUndefined as exc:
        return "failed", f"control law undefined: {exc}"
    return "failed", f"control law undefined: sum_r w_r b_r = {value:.3g}"
