"""The compiled closed loop itself (numba, ``cache=True``): imported by :func:`hsmc_mj.loop.kernel._load`
only, once libmujoco's symbols are loadable, so that importing :mod:`hsmc_mj.loop.kernel` never
imports numba.

It is orchestration only: the arithmetic is the Python engine's own functions, compiled
(:func:`hsmc_mj.compilable.compiled`): the state map :func:`hsmc_mj.plant.model.paper_state`, the
nominal model's state :func:`hsmc_mj.plant.model.joint_state`, f and b
(:func:`hsmc_mj.plant.dynamics.nominal_rhs`, :func:`hsmc_mj.plant.dynamics.f_and_b`), the limits
(:mod:`hsmc_mj.loop.limits`), the disturbance map (:func:`hsmc_mj.plant.model.sparse_matvec`), the
actuator chain (:func:`hsmc_mj.loop.actuators.chain_apply`), the sensor
(:func:`hsmc_mj.loop.sensors.sensor_measure`) and the control law, which comes as an argument (a controller's ``compiled_law``, see
:mod:`hsmc_mj.controllers.base`).

MuJoCo's C functions are module-level ``ExternalFunction`` globals: numba keys a cached
closure by its pickled closure variables, which differ in every process (so a closure never
hits the on-disk cache), while globals are not part of the key.
"""

from __future__ import annotations

import mujoco
import numpy as np
from numba import types

from . import actuators as _actuators
from ..plant import dynamics as _dynamics
from . import limits as _limits
from ..plant import model as _plant
from . import sensors as _sensors
from ..compilable import compiled, specialized
from .kernel import _COMPLETED, _FORCE, _LIMIT, _NOT_FINITE, _UNDEFINED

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

paper_state = compiled(_plant.paper_state)
joint_state = compiled(_plant.joint_state)
nominal_rhs = compiled(_dynamics.nominal_rhs)
f_and_b = compiled(_dynamics.f_and_b)
first_beyond = compiled(_limits.first_beyond)
within_limits = compiled(_limits.within_limits)
sparse_matvec = compiled(_plant.sparse_matvec)
chain_apply = compiled(_actuators.chain_apply)
sensor_measure = compiled(_sensors.sensor_measure)
MAX_FORCE = _limits.MAX_FORCE
HUGE = _limits.HUGE


def kernel_for(law):
    """:func:`closed_loop` compiled with ``law`` (a numba dispatcher) as its control law, cached
    on disk per law (:func:`hsmc_mj.compilable.specialized`)."""
    return specialized(closed_loop, law=law)


def law(x, f, b, params, state, parts, layers, surfaces):  # pragma: no cover - bound by kernel_for
    raise NotImplementedError("closed_loop runs compiled, through kernel_for(law)")


def closed_loop(span, addr, flags, data, maps, work, cols, params, state, chain, sensor):
    """Physics steps ``span[0]..span[1]-1`` of the run; returns (code, row, step, index, value).

    span = (step_start, step_end, row_start, row_base, every); addr = the addresses of
    (model, data, nominal model, nominal data, qfrc_applied, rhs, sol, gvec); flags = (h, rk4,
    accel, disturbed, separate, needs_fb, has_passive); data = (qpos, qvel, ctrl, qfrc_applied,
    bias, passive, nominal qpos, nominal qvel); maps = (T, T_inv, G, lim, limited) (T, T_inv,
    G :class:`~hsmc_mj.plant.model.Sparse`); work = (rhs, sol, gvec, D, block, progress); cols = the
    first columns of (x, u, parts, layers, surfaces) and the number of layers
    (:class:`hsmc_mj.loop.columns.Layout`), then those of u_cmd and y (-1: none); params, state: the
    controller's compiled law's (the law itself is the global ``law`` of the :func:`kernel_for`
    copy); chain = (active, kinds, params, offsets, memory, switch_steps, hold): the actuator
    chain (:func:`hsmc_mj.loop.actuators.chain_apply` on :meth:`~hsmc_mj.loop.actuators.ActuatorChain.arrays`),
    its delayed switch after switch_steps physics steps and hold = [the step it happens at, the
    force], kept between calls; sensor = (active, (T, resolution, sigma, differenced, tau,
    period), (memory, qbuf), Z, z_base, y): the sensor (:func:`hsmc_mj.loop.sensors.sensor_measure`
    on :meth:`~hsmc_mj.loop.sensors.Sensor.arrays`), its draws for rows z_base.. and the measured y.
    """
    step_start, step_end, row_start, row_base, every = span
    mp, dp, nmp, ndp, applied_p, rhs_p, sol_p, gvec_p = addr
    h, rk4, accel, disturbed, separate, needs_fb, has_passive = flags
    qpos, qvel, ctrl, qfrc_applied, bias, passive, nqpos, nqvel = data
    T, T_inv, G, lim, limited = maps
    rhs, sol, gvec, D, block, progress = work
    o_x, o_u, o_parts, o_layers, o_surfaces, n_layers, o_ucmd, o_y = cols
    chained, kinds, cparams, offsets, cmemory, switch_steps, hold = chain
    sensed, sfixed, swork, Z, z_base, ym = sensor
    sT, s_res, s_sigma, s_diff, s_tau, s_period = sfixed
    s_memory, s_q = swork
    n = len(qpos)  # n = nv: one paper coordinate per joint (hsmc_mj.plant.model.Plant)
    xt = np.empty(2 * n)  # the true state (recorded)
    x = ym if sensed else xt  # what the controller sees
    f = np.zeros(n)
    b = np.zeros(n)
    row = row_start
    for step in range(step_start, step_end):
        if switch_steps > 0 and step == hold[0]:  # the delayed switch of the applied force
            ctrl[0] = hold[1]
        mj_step1(mp, dp)
        control = step % every == 0
        # the whole state at a control step; between them, only where a limited coordinate
        # left its limit (then worded as a control step would: non-finite first)
        if control or not within_limits(T, limited, lim, qpos, qvel):
            size = paper_state(T, qpos, qvel, xt)
            if not size < HUGE:
                return _NOT_FINITE, row, step, -1, size
            bad = first_beyond(xt, lim)
            if bad >= 0:
                return _LIMIT, row, step, bad, xt[bad]
        if control:
            # rows before this one are complete and stored (an external call came between)
            progress[0] = row
            if sensed:  # the controller sees the measured y
                sensor_measure(sT, s_res, s_sigma, s_diff, s_tau, s_period, qpos, qvel, Z[row - z_base], s_memory, s_q, ym)
            out = block[row - row_base]
            if needs_fb:
                if separate:  # the nominal model at the measured state, on its own data
                    joint_state(T_inv, x, nqpos, nqvel)
                    mj_fwdPosition(nmp, ndp)
                    mj_fwdVelocity(nmp, ndp)
                nominal_rhs(passive, bias, has_passive, rhs[0])
                mj_solveM(nmp, ndp, sol_p, rhs_p, 2)
                f_and_b(T, sol[0], sol[1], f, b)
            status, u = law(x, f, b, params, state, out[o_parts : o_parts + 3],
                            out[o_layers : o_layers + n_layers], out[o_surfaces : o_surfaces + n])
            if status != 0:
                return _UNDEFINED, row, step, status, u
            if not -MAX_FORCE < u < MAX_FORCE:
                return _FORCE, row, step, -1, u
            ua = chain_apply(kinds, cparams, offsets, cmemory, u) if chained else u  # the applied force
            if switch_steps > 0:
                hold[0] = step + switch_steps
                hold[1] = ua
            else:
                ctrl[0] = ua
            if disturbed:
                sparse_matvec(G, D[row - row_base], gvec)
                if not accel:
                    for i in range(len(gvec)):
                        qfrc_applied[i] = gvec[i]
            out[0] = step * h
            for i in range(2 * n):
                out[o_x + i] = xt[i]
            out[o_u] = ua
            if o_ucmd >= 0:
                out[o_ucmd] = u
            if o_y >= 0:
                for i in range(2 * n):
                    out[o_y + i] = ym[i]
            row += 1
        if disturbed and accel:
            mj_mulM(mp, dp, applied_p, gvec_p)
        if rk4:
            mj_forwardSkip(mp, dp, stage_vel, 0)
            mj_RungeKutta(mp, dp, 4)
        else:
            mj_step2(mp, dp)
    return _COMPLETED, row, step_end, -1, 0.0
