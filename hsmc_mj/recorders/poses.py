"""MuJoCo's body poses at logged states, for both recordings' 3D views.

:func:`body_poses` is the one loop: per row, qpos from the row, ``mj_kinematics``, the moving
bodies' positions and orientations. CPython runs it with the ``mujoco`` module's function on
the bindings' objects; where numba and libmujoco's symbols are loadable
(:func:`hsmc_mj.compilable.load_native`), the writers run the same function compiled
(:func:`hsmc_mj.compilable.specialized`, cached on disk) on the very MjModel/MjData's
addresses: a row then costs MuJoCo's kinematics alone, not a Python call and four array copies
(~3 us a row, both writers, before).
"""

from __future__ import annotations

import mujoco
import numpy as np

__all__ = ["body_poses", "poses_at"]

mj_kinematics = mujoco.mj_kinematics  # the compiled copy's is libmujoco's symbol

_compiled: list = []  # [the compiled body_poses] or [None] once tried


def body_poses(m, d, qpos_rows, qpos, xpos, xquat, out_pos, out_quat) -> None:
    """For each row r: qpos = ``qpos_rows[r]``, forward kinematics, ``out_pos[r]`` = xpos and
    ``out_quat[r]`` = xquat (MuJoCo's, w x y z), every body's (the world's too). ``m``, ``d``:
    the model and data (their addresses in the compiled copy); qpos, xpos, xquat: ``d``'s arrays."""
    for r in range(qpos_rows.shape[0]):
        qpos[:] = qpos_rows[r]
        mj_kinematics(m, d)
        out_pos[r] = xpos
        out_quat[r] = xquat


def compiled_poses():
    """The compiled :func:`body_poses` (loaded from numba's cache after the first time) where
    this process has loaded numba already (:func:`hsmc_mj.compilable.native_loaded`), else None."""
    from ..compilable import load_native, native_loaded

    if not _compiled:
        if not native_loaded():
            return None
        if load_native() is not None:
            _compiled.append(None)
        else:
            from numba import types

            from ..compilable import specialized

            P = types.uintp
            kinematics = types.ExternalFunction("mj_kinematics", types.void(P, P))
            _compiled.append(specialized(body_poses, mj_kinematics=kinematics))
    return _compiled[0]


def poses_at(model: mujoco.MjModel, data: mujoco.MjData, qpos_rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The moving bodies' (xpos (rows, bodies, 3), xquat (rows, bodies, 4)) at each row of
    ``qpos_rows`` (rows, nq), computed on ``data`` (a scratch MjData of ``model``)."""
    k, nb = qpos_rows.shape[0], model.nbody
    out_pos, out_quat = np.empty((k, nb, 3)), np.empty((k, nb, 4))
    rows = np.ascontiguousarray(qpos_rows, dtype=np.float64)
    fast = compiled_poses() if k > 1 else None
    if fast is not None:
        fast(model._address, data._address, rows, data.qpos, data.xpos, data.xquat, out_pos, out_quat)
    else:
        body_poses(model, data, rows, data.qpos, data.xpos, data.xquat, out_pos, out_quat)
    return out_pos[:, 1:], out_quat[:, 1:]  # the moving bodies
