"""MuJoCo's body poses at logged states, for both recordings' 3D views, where the loop did not
copy them into the rows (:mod:`hsmc_mj.recorders.buffer`): per row, qpos from the row,
``mj_kinematics``, the moving bodies' positions and orientations.
"""

from __future__ import annotations

import mujoco
import numpy as np

__all__ = ["body_poses", "poses_at"]


def body_poses(m, d, qpos_rows, qpos, xpos, xquat, out_pos, out_quat) -> None:
    """For each row r: qpos = ``qpos_rows[r]``, forward kinematics, ``out_pos[r]`` = xpos and
    ``out_quat[r]`` = xquat (MuJoCo's, w x y z), every body's (the world's too). ``m``, ``d``:
    the model and data; qpos, xpos, xquat: ``d``'s arrays."""
    for r in range(qpos_rows.shape[0]):
        qpos[:] = qpos_rows[r]
        mujoco.mj_kinematics(m, d)
        out_pos[r] = xpos
        out_quat[r] = xquat


def poses_at(model: mujoco.MjModel, data: mujoco.MjData, qpos_rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The moving bodies' (xpos (rows, bodies, 3), xquat (rows, bodies, 4)) at each row of
    ``qpos_rows`` (rows, nq), computed on ``data`` (a scratch MjData of ``model``)."""
    k, nb = qpos_rows.shape[0], model.nbody
    out_pos, out_quat = np.empty((k, nb, 3)), np.empty((k, nb, 4))
    rows = np.ascontiguousarray(qpos_rows, dtype=np.float64)
    body_poses(model, data, rows, data.qpos, data.xpos, data.xquat, out_pos, out_quat)
    return out_pos[:, 1:], out_quat[:, 1:]  # the moving bodies
