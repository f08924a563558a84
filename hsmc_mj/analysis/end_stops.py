"""The joints' ranges a run reached: MuJoCo's joint limits (an end stop, such as the rail ends
of dm_control's cart-pole) act there with a constraint force that f and b of eq. (1) do not
include, so the controller's model no longer holds. The physics is MuJoCo's and stays as it is
(real end stops are part of the plant); the run's report says when and where it happened.
"""

from __future__ import annotations

import mujoco
import numpy as np

__all__ = ["end_stops"]


def end_stops(plant, trajectory) -> list[dict]:
    """One entry per limited joint whose range the rows reached: ``{"joint", "range", "t",
    "extreme"}``, the first row's time at which q_j was at or beyond its range (within the
    joint's margin, where MuJoCo's limit constraint becomes active) and the farthest q_j.
    q = T^-1 x over the rows' positions (``trajectory.x[:, 0::2]``, control-step rows and the
    end row)."""
    model = plant.model
    limited = [j for j in range(model.njnt) if model.jnt_limited[j]]
    x = np.asarray(trajectory.x)
    if not limited or x.size == 0:
        return []
    q = x[:, 0::2] @ np.asarray(plant.T_inv).T  # rows x nq, MuJoCo's qpos order
    out = []
    for j in limited:
        lo, hi = (float(v) for v in model.jnt_range[j])
        margin = float(model.jnt_margin[j])
        qj = q[:, int(model.jnt_qposadr[j])]
        hit = np.flatnonzero((qj <= lo + margin) | (qj >= hi - margin))
        if hit.size:
            far = qj[np.argmax(np.abs(qj))]
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) or f"#{j}"
            out.append({"joint": name, "range": [lo, hi], "t": float(trajectory.t[hit[0]]), "extreme": float(far)})
    return out
