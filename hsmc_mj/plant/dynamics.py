"""f(X) and b(X) of eq. (1), in the paper's coordinates, from MuJoCo's own dynamics.

MuJoCo's equations of motion are  M(q) qacc + c(q, qvel) = tau_passive + g(q) u + tau_applied,
with M the joint-space inertia, c = ``qfrc_bias`` (Coriolis, centrifugal, gravity),
tau_passive = ``qfrc_passive`` (springs, dampers, gravity compensation, fluid) and g the
actuator's moment arm times its gain. With the paper's coordinates p = T q (see
:mod:`hsmc_mj.plant.model`), p'' = T qacc, so

    f = T M^-1 (tau_passive - c),     b = T M^-1 g.

Nothing here writes down equations of motion by hand: M is factorized by MuJoCo and the solves
use that factorization (``mj_solveM``).
"""

from __future__ import annotations

import mujoco
import numpy as np

from ..compilable import compilable
from .model import Plant, sparse_matvec

__all__ = ["Dynamics", "linearize", "nominal_rhs", "f_and_b", "moment_rhs", "nominal_stages", "lean_stages"]

# -- MuJoCo's stages as CPython calls them (the compiled engine rebinds these names:
# hsmc_mj.loop._compiled_loop.NOMINAL)
mj_fwdPosition, mj_fwdVelocity = mujoco.mj_fwdPosition, mujoco.mj_fwdVelocity
mj_kinematics, mj_comPos, mj_makeM, mj_factorM = mujoco.mj_kinematics, mujoco.mj_comPos, mujoco.mj_makeM, mujoco.mj_factorM
mj_transmission, mj_comVel, mj_passive, mj_rne = mujoco.mj_transmission, mujoco.mj_comVel, mujoco.mj_passive, mujoco.mj_rne


def lean_stages(model: mujoco.MjModel) -> bool:
    """Whether :func:`nominal_stages` may compute only the stages f and b read: a model
    without tendons, flexes or plug-ins (whose inertia, passive forces or moment arms would
    need the stages in between)."""
    return model.ntendon == 0 and model.nflex == 0 and model.nplugin == 0


def nominal_stages(m, d, lean, has_passive, transmission, bias_p, qpos, last_q) -> None:
    """The stages of eq. (1)'s f and b at the state written into ``d`` (its ``qpos``, qvel):
    M(q) and its factorization, c = ``qfrc_bias``, tau_passive (``has_passive``) and the moment
    arm (``transmission``: it depends on the state). ``lean`` (:func:`lean_stages`): exactly
    those, in the order and with the functions ``mj_fwdPosition`` + ``mj_fwdVelocity`` call
    them (kinematics, com positions, makeM, factorM, transmission; com velocities, passive, RNE
    without accelerations), so the same floating-point results without collision detection and
    the constraint stages, which f and b do not read; and the position stages only where q
    differs from ``last_q`` (the q they were last computed at, kept here; NaN before the first):
    an encoder's q is often the same count as one step before, and d's results of those stages,
    functions of q alone, are still there. Otherwise both whole stages. ``bias_p``:
    ``qfrc_bias`` (the array, or its address in the compiled engine)."""
    if lean:
        moved = False
        for j in range(len(qpos)):
            if qpos[j] != last_q[j]:
                moved = True
                last_q[j] = qpos[j]
        if moved:
            mj_kinematics(m, d)
            mj_comPos(m, d)
            mj_makeM(m, d)
            mj_factorM(m, d)
            if transmission:
                mj_transmission(m, d)
        mj_comVel(m, d)
        if has_passive:
            mj_passive(m, d)
        mj_rne(m, d, 0, bias_p)
    else:
        mj_fwdPosition(m, d)
        mj_fwdVelocity(m, d)


@compilable
def nominal_rhs(passive, bias, has_passive, out) -> None:
    """out = tau_passive - c (the first right-hand side of M^-1 (...), the second is g):
    ``-bias`` alone when the model has no passive forces."""
    if has_passive:
        for j in range(len(bias)):
            out[j] = passive[j] - bias[j]
    else:
        for j in range(len(bias)):
            out[j] = -bias[j]


@compilable
def f_and_b(T, sol_f, sol_b, f, b) -> None:
    """f = T M^-1 (tau_passive - c), b = T M^-1 g into f, b (n), from the solutions
    sol_f = M^-1 (tau_passive - c), sol_b = M^-1 g (nv) and T :class:`~hsmc_mj.plant.model.Sparse`."""
    sparse_matvec(T, sol_f, f)
    sparse_matvec(T, sol_b, b)


@compilable
def moment_rhs(moment, colind, rowadr, rownnz, gain, out) -> None:
    """out = g, the actuator's moment arm times its gain (sparse row 0 of ``actuator_moment``,
    MuJoCo's ``moment_rowadr``/``moment_rownnz``/``moment_colind``), for an actuator whose
    moment arm may depend on the state (refilled at every evaluation)."""
    for j in range(len(out)):
        out[j] = 0.0
    adr = rowadr[0]
    for k in range(adr, adr + rownnz[0]):
        out[colind[k]] = moment[k] * gain


def _has_passive_forces(model: mujoco.MjModel) -> bool:
    """Whether qfrc_passive can be non-zero (springs, dampers, gravcomp, fluid forces)."""
    return bool(
        np.any(model.jnt_stiffness) or np.any(model.dof_damping) or np.any(model.body_gravcomp)
        or np.any(model.tendon_stiffness) or np.any(model.tendon_damping)
        or model.opt.density > 0 or model.opt.viscosity > 0 or model.nplugin > 0
    )


class Dynamics:
    """Evaluates f, b of eq. (1) for a model, either at a given state or from computed MjData.

    The controller holds one of these built on its *nominal* plant. It owns its MjData, so it
    never touches the data of the plant MuJoCo is stepping. Results are fresh Python lists of
    floats (the controllers' scalar arithmetic is faster on them than on numpy scalars for
    small n).

    Public for the compiled engine: ``has_passive`` (qfrc_passive may be non-zero),
    ``joint_actuator`` (a constant moment arm), ``g`` (M^-1 g's right-hand side, length nv,
    for a joint actuator), ``T`` (:class:`~hsmc_mj.plant.model.Sparse`).
    """

    def __init__(self, plant: Plant):
        self.plant = plant
        self.model = model = plant.model
        self.data = mujoco.MjData(model)
        nv = model.nv
        self._gain = float(model.actuator_gainprm[0, 0])
        self.has_passive = _has_passive_forces(model)
        # a joint transmission has a constant moment arm (the gear): g is a constant vector
        self.joint_actuator = int(model.actuator_trntype[0]) == int(mujoco.mjtTrn.mjTRN_JOINT)
        self.g = np.zeros(nv)
        if self.joint_actuator:
            dof = model.jnt_dofadr[model.actuator_trnid[0, 0]]
            self.g[dof] = model.actuator_gear[0, 0] * self._gain
        self.T = plant.T_sparse  # f_i = sum_j T_ij (M^-1 rhs)_j
        self.lean = lean_stages(model)
        self.last_q = np.full(model.nq, np.nan)  # nominal_stages' q of its position stages

    def at_state(self, x) -> tuple[list[float], list[float]]:
        """f(x), b(x) at a paper state x (length 2n), on this object's own MjData."""
        self.plant.write_state(self.data, x)
        self.last_q[:] = np.nan  # compute them: the model may have changed since
        nominal_stages(self.model, self.data, self.lean, self.has_passive, not self.joint_actuator, self.data.qfrc_bias,
                       self.data.qpos, self.last_q)
        return self._own()

    def from_data(self, data: mujoco.MjData) -> tuple[list[float], list[float]]:
        """f, b from MjData whose position and velocity stages are computed (``mj_step1`` or
        ``mj_fwdPosition`` + ``mj_fwdVelocity``). For repeated calls on one MjData, use
        :meth:`bind`."""
        return self.bind(data)()

    def bind(self, data: mujoco.MjData):
        """A function of no arguments returning fresh (f, b) lists from ``data``'s current stage results.

        The views of ``data``'s arrays, the right-hand sides and the solution buffer are made
        once here, so a call is two small copies, one ``mj_solveM`` with two right-hand sides
        (the factorization ``mj_step1`` left in ``data``) and the map T in scalar arithmetic.
        """
        m, nv, n = self.model, self.model.nv, self.plant.n
        rhs = np.zeros((2, nv))  # rows: tau_passive - c, and g
        sol = np.zeros((2, nv))
        rhs[1] = self.g
        row_f, row_g = rhs[0], rhs[1]
        bias, passive = data.qfrc_bias, data.qfrc_passive
        moment, colind = data.actuator_moment, data.moment_colind
        rowadr, rownnz = data.moment_rowadr, data.moment_rownnz
        has_passive, joint_actuator, gain = self.has_passive, self.joint_actuator, self._gain
        solve = mujoco.mj_solveM
        T = self.T
        first = [0.0] * nv

        def evaluate() -> tuple[list[float], list[float]]:
            nominal_rhs(passive.tolist(), bias.tolist(), has_passive, first)  # on lists: faster in Python
            row_f[:] = first
            if not joint_actuator:  # the moment arm depends on the state: sparse row 0
                moment_rhs(moment, colind, rowadr, rownnz, gain, row_g)
            solve(m, data, sol, rhs)
            sf, sb = sol.tolist()
            f, b = [0.0] * n, [0.0] * n
            f_and_b(T, sf, sb, f, b)
            return f, b

        return evaluate

    def kernel_args(self, data: mujoco.MjData, separate: bool, needs_fb: bool, engine) -> tuple:
        """The stepper's ``nominal`` (:func:`hsmc_mj.loop.stepper.closed_loop`): (needs_fb,
        separate, lean, has_passive, joint_actuator, gain, T, T^-1, bias, bias_p, passive, qpos,
        qvel, last_q, moment, colind, rowadr, rownnz, rhs, rhs_p, sol, sol_p) (lean, last_q:
        :func:`nominal_stages`'s; last_q NaN at the start of each run). The stages are read from ``data`` (the
        stepped plant's, when the nominal model is the plant and the state exact) or, with
        ``separate``, from this object's own MjData at the measured state. rhs = (tau_passive - c,
        g) and sol = M^-1 rhs are fresh buffers; ``engine`` (:class:`hsmc_mj.loop.driver.Engine`)
        gives the form its stepper takes: ``pointer`` (addresses for the compiled one, the
        arrays themselves for CPython) and ``sparse`` (the maps)."""
        own = self.data if separate else data
        rhs = np.zeros((2, self.model.nv))
        rhs[1] = self.g
        sol = np.zeros((2, self.model.nv))
        pointer = engine.pointer
        return (needs_fb, separate, self.lean, self.has_passive, self.joint_actuator, self._gain, engine.sparse(self.T),
                engine.sparse(self.plant.T_inv_sparse), own.qfrc_bias, pointer(own.qfrc_bias), own.qfrc_passive,
                own.qpos, own.qvel, self._forget(),
                own.actuator_moment, own.moment_colind, own.moment_rowadr, own.moment_rownnz,
                rhs, pointer(rhs), sol, pointer(sol))

    def _forget(self) -> np.ndarray:
        """``last_q`` all NaN (the position stages of the next evaluation computed afresh)."""
        self.last_q[:] = np.nan
        return self.last_q

    @property
    def _own(self):
        if getattr(self, "_own_eval", None) is None:
            self._own_eval = self.bind(self.data)
        return self._own_eval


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
    B[1::2] = dynamics.at_state(x0)[1]
    for j in range(2 * n):
        dx = np.zeros(2 * n)
        dx[j] = eps
        f_plus = np.array(dynamics.at_state(x0 + dx)[0])
        f_minus = np.array(dynamics.at_state(x0 - dx)[0])
        A[1::2, j] = (f_plus - f_minus) / (2 * eps)
    return A, B
