"""The closed loop's step sequence, written once: CPython runs it for the Python engine, numba
compiles it for the compiled one, and :mod:`hsmc_mj.env` runs it for dm_control.

:func:`closed_loop` runs physics steps ``span[0]..span[1]-1``. Each physics step:

1. the delayed switch of the applied force (a delay shorter than a control period);
2. ``mj_step1`` (position and velocity stages at the current state);
3. at a control step (every ``every`` steps): a stop signal ends the span; the state
   x = T(q, v) and its divergence tests (not finite or beyond 1e10, then the limits); between
   control steps only the limited coordinates are computed, and the full test runs where one
   left its limit;
4. at a control step: the sensor's y (the controller sees y, or x without a sensor); f and b
   of the nominal model at it (from the plant's own stages, or on the nominal's own data);
   the law's u; the force bound; the actuator chain's applied force; the disturbance's
   generalized force; the row (t, x, u, parts, layers, surfaces, and u_cmd, y, and, in a
   recorded run on the compiled engine, the body poses ``mj_step1`` computed);
5. tau = M(q) T^-1 d for the acceleration injection, then ``mj_step2``, or the remaining
   stages plus ``mj_RungeKutta`` for RK4 (the operations ``mj_step`` does).

What differs between the engines is only what the function's *globals* are bound to
(:func:`python_stepper` here, :func:`hsmc_mj.loop._compiled_loop.kernel_for`): the MuJoCo
calls (here the ``mujoco`` module's own functions, there ``ExternalFunction`` symbols taking
addresses), ``view`` (here ``tolist``: CPython's scalar arithmetic is faster on floats than
on numpy scalars; there the identity), ``buffer`` (a list here, an array there) and ``law``
(here :func:`compute_law`, which calls the controller's ``compute``; there its compiled
law). The arithmetic is the @compilable functions both engines share, so both give the same
floating-point operations in the same order, bit for bit. The codes the span returns are
:mod:`hsmc_mj.loop.outcomes`'s.
"""

from __future__ import annotations

import types

import mujoco

from ..controllers.base import ControlUndefined
from ..compilable import compilable
from ..plant.dynamics import f_and_b, moment_rhs, nominal_rhs, nominal_stages
from ..plant.model import joint_state, paper_state, sparse_matvec
from .actuators import chain_apply
from .columns import POSE
from .limits import HUGE, MAX_FORCE, first_beyond, within_limits
from .outcomes import COMPLETED, FORCE, LIMIT, NOT_FINITE, STOPPED, UNDEFINED
from .sensors import sensor_measure

__all__ = ["closed_loop", "python_stepper", "compute_law"]

stage_vel = int(mujoco.mjtStage.mjSTAGE_VEL)

# -- the Python engine's bindings (the compiled engine rebinds these names) ----------------
mj_step1 = mujoco.mj_step1
mj_step2 = mujoco.mj_step2
mj_mulM = mujoco.mj_mulM
mj_forwardSkip = mujoco.mj_forwardSkip
mj_RungeKutta = mujoco.mj_RungeKutta


def mj_solveM(m, d, x, y, n):
    """The C signature (n right-hand sides) on the bindings' (x, y of n rows)."""
    mujoco.mj_solveM(m, d, x, y)


def view(a):
    """An array's values as CPython floats (the compiled engine's ``view`` is the identity)."""
    return a.tolist()


def buffer(n):
    """n zeros to write into (a list here, an array in the compiled engine)."""
    return [0.0] * n


def compute_law(x, f, b, params, state, parts, layers, surfaces):
    """The Python engine's law: ``params = (controller, failure, needs_dynamics)``; u =
    ``controller.compute(x, f, b)`` (f, b None for a controller without ``needs_dynamics``),
    its parts, layers and surfaces copied into the row. A :class:`ControlUndefined` (a law
    undefined at x, a plug-in's failure) is kept in ``failure[0]`` for the driver to word,
    and the status is 1."""
    controller, failure, needs_fb = params
    try:
        u = controller.compute(x, f, b) if needs_fb else controller.compute(x, None, None)
    except ControlUndefined as exc:
        failure[0] = exc
        return 1, 0.0
    parts[:] = controller.parts
    layers[:] = controller.layers
    surfaces[:] = controller.surfaces
    return 0, u


law = compute_law


@compilable
def disturbance_force(G, d, gvec, accel, applied) -> None:
    """gvec = G d (G = T^-1: the acceleration injection's T^-1 d, to which M(q) is applied at
    every physics step; G = T^T: the force injection's generalized force, into ``applied``)."""
    sparse_matvec(G, d, gvec)
    if not accel:
        for i in range(len(gvec)):
            applied[i] = gvec[i]


@compilable
def write_row(out, t, x, o_x, ua, o_u, u, o_ucmd, y, o_y) -> None:
    """The row's t, x (the true state), u (the applied force) and, where the run has them
    (their first column >= 0), u_cmd (the law's) and y (the measured state); the law wrote
    the parts, layers and surfaces, the driver the d."""
    out[0] = t
    for i in range(len(x)):
        out[o_x + i] = x[i]
    out[o_u] = ua
    if o_ucmd >= 0:
        out[o_ucmd] = u
    if o_y >= 0:
        for i in range(len(y)):
            out[o_y + i] = y[i]


@compilable
def write_poses(out, o_poses, xpos, xquat) -> None:
    """The moving bodies' poses (bodies 1.., :data:`hsmc_mj.loop.columns.POSE` columns each:
    xpos, then xquat) into the row from ``o_poses`` on: MuJoCo's, which ``mj_step1`` has just
    computed at the row's state."""
    for body in range(1, xpos.shape[0]):
        k = o_poses + POSE * (body - 1)
        out[k : k + 3] = xpos[body]
        out[k + 3 : k + POSE] = xquat[body]


def closed_loop(span, mj, plant, nominal, disturbance, rows, law_params, law_state, chain, sensor, stop):
    """Physics steps ``span[0]..span[1]-1``; returns (code, row, step, index, value), the code
    one of :mod:`hsmc_mj.loop.outcomes` and ``row`` the rows written so far.

    span = (step_start, step_end, row_start, row_base, every) (row r is written at step
    r * every into ``block[r - row_base]``); mj = (model, data, nominal model, nominal data);
    plant = (qpos, qvel, ctrl, T, lim, limited, h, rk4); nominal =
    :meth:`hsmc_mj.plant.dynamics.Dynamics.kernel_args`; disturbance = (disturbed, accel, G,
    D, gvec, gvec_p, applied, applied_p) (D: the rows' d from row_base on, G: T^-1 or T^T,
    gvec = G d, applied: qfrc_applied); rows = (block, progress, and the first columns of x,
    u, parts, layers, surfaces, the number of layers, u_cmd, y and the poses (-1: none) of
    :class:`hsmc_mj.loop.columns.Layout`, then the stepped data's xpos and xquat);
    law_params, law_state: the law's; chain =
    :meth:`hsmc_mj.loop.actuators.ActuatorChain.kernel_args` (its hold = [the step of the
    delayed switch, the force]); sensor = :meth:`hsmc_mj.loop.sensors.Sensor.kernel_args`
    plus (Z, z_base, y): its draws for rows z_base.. and the measured y; stop: stop[0] != 0
    ends the span at the next control step. ``progress[0]`` is the rows written, stored after
    each row.
    """
    step_start, step_end, row_start, row_base, every = span
    mp, dp, nmp, ndp = mj
    qpos, qvel, ctrl, T, lim, limited, h, rk4 = plant
    (needs_fb, separate, lean, has_passive, joint_actuator, gain, Tn, T_inv, bias, bias_p, passive, nqpos,
     nqvel, last_q, moment, colind, rowadr, rownnz, rhs, rhs_p, sol, sol_p) = nominal
    disturbed, accel, G, D, gvec, gvec_p, applied, applied_p = disturbance
    block, progress, o_x, o_u, o_parts, o_layers, o_surfaces, n_layers, o_ucmd, o_y, o_poses, xpos, xquat = rows
    chained, kinds, cparams, offsets, cmemory, switch_steps, hold = chain
    sensed, sT, s_res, s_sigma, s_diff, s_tau, s_period, s_memory, s_q, Z, z_base, ym = sensor
    n = len(qpos)  # n = nv: one paper coordinate per joint (hsmc_mj.plant.model.Plant)
    xt = buffer(2 * n)  # the true state (recorded)
    x = ym if sensed else xt  # what the controller sees
    f = buffer(n)
    b = buffer(n)
    row = row_start
    for step in range(step_start, step_end):
        if switch_steps > 0 and step == hold[0]:  # the delayed switch of the applied force
            ctrl[0] = hold[1]
        mj_step1(mp, dp)
        control = step % every == 0
        if control and stop[0] != 0:
            return STOPPED, row, step, -1, 0.0
        # the whole state at a control step; between them, only where a limited coordinate
        # left its limit (then worded as a control step would: non-finite first)
        if control or not within_limits(T, limited, lim, qpos, qvel):
            q = view(qpos)
            v = view(qvel)
            size = paper_state(T, q, v, xt)
            if not size < HUGE:
                return NOT_FINITE, row, step, -1, size
            bad = first_beyond(xt, lim)
            if bad >= 0:
                return LIMIT, row, step, bad, xt[bad]
        if control:
            if sensed:  # the controller sees the measured y
                sensor_measure(sT, s_res, s_sigma, s_diff, s_tau, s_period, q, v, view(Z[row - z_base]),
                               s_memory, s_q, ym)
            out = block[row - row_base]
            if needs_fb:
                if separate:  # the nominal model at the measured state, on its own data
                    joint_state(T_inv, x, nqpos, nqvel)
                    nominal_stages(nmp, ndp, lean, has_passive, not joint_actuator, bias_p, nqpos, last_q)
                nominal_rhs(view(passive), view(bias), has_passive, rhs[0])
                if not joint_actuator:  # the moment arm depends on the state
                    moment_rhs(moment, colind, rowadr, rownnz, gain, rhs[1])
                mj_solveM(nmp, ndp, sol_p, rhs_p, 2)
                f_and_b(Tn, view(sol[0]), view(sol[1]), f, b)
            status, u = law(x, f, b, law_params, law_state, out[o_parts : o_parts + 3],
                            out[o_layers : o_layers + n_layers], out[o_surfaces : o_surfaces + n])
            if status != 0:
                return UNDEFINED, row, step, status, u
            if not -MAX_FORCE < u < MAX_FORCE:
                return FORCE, row, step, -1, u
            ua = chain_apply(kinds, cparams, offsets, cmemory, u) if chained else u  # the applied force
            if switch_steps > 0:
                hold[0] = step + switch_steps
                hold[1] = ua
            else:
                ctrl[0] = ua
            if disturbed:
                disturbance_force(G, view(D[row - row_base]), gvec, accel, applied)
            write_row(out, step * h, xt, o_x, ua, o_u, u, o_ucmd, ym, o_y)
            if o_poses >= 0:  # a recorded run: its writers read the poses here
                write_poses(out, o_poses, xpos, xquat)
            row += 1
            progress[0] = row  # rows before this one are complete
        if disturbed and accel:
            mj_mulM(mp, dp, applied_p, gvec_p)
        if rk4:
            mj_forwardSkip(mp, dp, stage_vel, 0)
            mj_RungeKutta(mp, dp, 4)
        else:
            mj_step2(mp, dp)
    return COMPLETED, row, step_end, -1, 0.0


_PYTHON: dict = {}


def python_stepper(law_fn=compute_law):
    """:func:`closed_loop` for CPython with ``law_fn`` as its law (a copy of the function whose
    global ``law`` is ``law_fn``; the other globals are this module's Python bindings)."""
    done = _PYTHON.get(law_fn)
    if done is None:
        namespace = dict(closed_loop.__globals__, law=law_fn)
        done = _PYTHON[law_fn] = types.FunctionType(closed_loop.__code__, namespace, closed_loop.__name__)
    return done
