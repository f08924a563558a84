"""The compiled closed loop itself (numba, ``cache=True``): imported by :func:`hsmc_mj.kernel._load`
only, once libmujoco's symbols are loadable, so that importing :mod:`hsmc_mj.kernel` never
imports numba.

Every compiled function is a module-level function and reaches MuJoCo's C functions through
module-level ``ExternalFunction`` globals: numba keys a cached closure by its pickled closure
variables, which differ in every process (so a closure never hits the on-disk cache and adds a
new cache file each time), while globals are not part of the key.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from numba import njit, types

from . import actuators, sensors
from .kernel import _COMPLETED, _FORCE, _LIMIT, _NOT_FINITE, _UNDEFINED  # noqa: F401 - used in the loop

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

# the actuator and sensor stages: the very functions the Python engine calls, compiled here
chain_apply = njit(cache=True, nogil=True)(actuators.chain_apply)
sensor_measure = njit(cache=True, nogil=True)(sensors.sensor_measure)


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
    has_chain, kinds, params, offsets, memory, switch_steps, hold, col_ucmd,
    has_sensor, sT, s_res, s_sigma, s_diff, s_tau, s_period, s_memory, Z, z_base, col_y, ym,
):
    n = T.shape[0]
    nv = qpos.shape[0]
    xt = np.empty(2 * n)  # the true state (recorded)
    x = ym if has_sensor else xt  # what the controller sees (ym: the measured state, a sensor's)
    f = np.empty(n)
    b = np.empty(n)
    row = row_start
    for step in range(step_start, step_end):
        if switch_steps > 0 and step == hold[0]:  # a delayed switch of the applied force
            ctrl[0] = hold[1]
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
            size, bad = paper_state(T, qpos, qvel, lim, xt)
            if not size < 1e10:
                return _NOT_FINITE, row, step, -1, size
            if bad >= 0:
                return _LIMIT, row, step, bad, xt[bad]
        if control:
            # rows before this one are complete and stored (an external call came between)
            progress[0] = row
            t = step * h
            size, bad = paper_state(T, qpos, qvel, lim, xt)
            if not size < 1e10:
                return _NOT_FINITE, row, step, -1, size
            if bad >= 0:
                return _LIMIT, row, step, bad, xt[bad]
            if has_sensor:
                sensor_measure(sT, s_res, s_sigma, s_diff, s_tau, s_period, qpos, qvel, Z[row - z_base], s_memory, ym)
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
            ua = chain_apply(kinds, params, offsets, memory, u) if has_chain else u
            if switch_steps > 0:
                hold[0] = step + switch_steps
                hold[1] = ua
            else:
                ctrl[0] = ua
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
                out[1 + i] = xt[i]
            out[1 + 2 * n] = ua
            if col_ucmd >= 0:
                out[col_ucmd] = u
            if col_y >= 0:
                for i in range(2 * n):
                    out[col_y + i] = ym[i]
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

