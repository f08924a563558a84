"""The joints' and tendons' ranges a run reached: MuJoCo's joint limits (an end stop, such as
the rail ends of dm_control's cart-pole) and tendon limits (a cable's length range) act there
with a constraint force that f and b of eq. (1) do not include, so the controller's model no
longer holds. The physics is MuJoCo's and stays as it is
(real end stops are part of the plant); the run's report says when and where it happened.
"""

from __future__ import annotations

import mujoco
import numpy as np

from ..plant.objects import angular, object_name

__all__ = ["end_stops"]


def end_stops(plant, trajectory) -> list[dict]:
    """One entry per limited joint, then per limited tendon, whose range the rows reached:
    ``{"joint" (or "tendon"), "range", "unit", "t", "extreme"}`` (``unit``: of the range and the
    extreme, m or rad), the first row's time at which its
    position (q_j, or the tendon's length) was at or beyond its range (within its margin, where
    MuJoCo's limit constraint becomes active) and the farthest value. q = T^-1 x over the rows'
    positions (``trajectory.x[:, 0::2]``, control-step rows and the end row)."""
    model = plant.model
    x = np.asarray(trajectory.x)
    joints = [j for j in range(model.njnt) if model.jnt_limited[j]]
    tendons = [k for k in range(model.ntendon) if model.tendon_limited[k]]
    if not (joints or tendons) or x.size == 0:
        return []
    q = x[:, 0::2] @ np.asarray(plant.T_inv).T  # rows x nq, MuJoCo's qpos order
    out = []
    for j in joints:
        out += _reached(model, mujoco.mjtObj.mjOBJ_JOINT, "joint", j, model.jnt_range[j], model.jnt_margin[j],
                        q[:, int(model.jnt_qposadr[j])], trajectory.t)
    if tendons:
        lengths = _tendon_lengths(model, q)
        for k in tendons:
            out += _reached(model, mujoco.mjtObj.mjOBJ_TENDON, "tendon", k, model.tendon_range[k],
                            model.tendon_margin[k], lengths[:, k], trajectory.t)
    return out


def _reached(model, obj, what: str, i: int, bounds, margin, values: np.ndarray, t) -> list[dict]:
    """[the entry] of one limited joint or tendon whose ``values`` (one per row) reached its
    range within ``margin``, or []."""
    lo, hi = (float(v) for v in bounds)
    hit = np.flatnonzero((values <= lo + float(margin)) | (values >= hi - float(margin)))
    if not hit.size:
        return []
    name = object_name(model, obj, i)
    far = values[np.argmax(np.abs(values))]
    return [{what: name, "range": [lo, hi], "unit": _unit(model, what, i), "t": float(t[hit[0]]), "extreme": float(far)}]


def _unit(model, what: str, i: int) -> str:
    """The unit of a joint's position or a tendon's length, of its range: rad where it is an
    angle (:func:`hsmc_mj.plant.objects.angular`), else m."""
    return "rad" if angular(model, what, i) else "m"


def _tendon_lengths(model, q: np.ndarray) -> np.ndarray:
    """The tendons' lengths (rows x ntendon) at each row's q: MuJoCo's own (``mj_kinematics``,
    ``mj_comPos``, ``mj_tendon``, on a scratch MjData: a spatial tendon's length is a function of
    the bodies' poses)."""
    data = mujoco.MjData(model)
    out = np.empty((len(q), model.ntendon))
    for r, qr in enumerate(q):
        data.qpos[:] = qr
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        mujoco.mj_tendon(model, data)
        out[r] = data.ten_length
    return out
