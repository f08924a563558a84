"""The recorders' compiled pose loop (numba, ``cache=True``): imported by
:func:`hsmc_mj.recorders.compiled._load` only, once libmujoco's symbols are loadable.

A module-level function reaching ``mj_kinematics`` through a module-level ``ExternalFunction``
global: a function defined inside another one would be a closure over it, and numba keys a
cached closure by its pickled closure variables, which differ in every process: it would
compile again and add a cache file in every process.
"""

from __future__ import annotations

from numba import njit, types

P, V = types.uintp, types.void
mj_kinematics = types.ExternalFunction("mj_kinematics", V(P, P))


@njit(cache=True, nogil=True)
def poses(mp, dp, qpos, qpos_rows, xpos, xquat, out_pos, out_quat):
    """Bodies 1.. of ``mj_kinematics`` at each row of ``qpos_rows`` into out_pos, out_quat."""
    nb = out_pos.shape[1]
    for r in range(qpos_rows.shape[0]):
        for j in range(qpos.shape[0]):
            qpos[j] = qpos_rows[r, j]
        mj_kinematics(mp, dp)
        for b in range(nb):
            for c in range(3):
                out_pos[r, b, c] = xpos[b + 1, c]
            for c in range(4):
                out_quat[r, b, c] = xquat[b + 1, c]
