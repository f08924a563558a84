"""Compiled helpers of the recorders (numba), used when the compiled engine is loaded.

A run on the compiled loop makes rows about three times as fast as the Python loop, faster
than the Python encoders take them. This helper does the poses' per-row work without
Python, with the same results as the Python path it replaces (a test compares both):
:func:`poses`, MuJoCo's ``mj_kinematics`` at every logged state, called by name on the
bindings' own ``mjModel``/``mjData`` like :mod:`hsmc_mj.loop.kernel` does.

Only used where numba is already loaded (:func:`hsmc_mj.loop.kernel.loaded`): a run on the
Python loop never pays numba's import, and a writer process only uses helpers that its
parent loaded.
"""

from __future__ import annotations

import numpy as np

__all__ = ["ready", "prepare", "poses"]

_funcs: dict | None = None


def ready() -> bool:
    """Whether the helpers are loaded (by :func:`prepare`) and can be used."""
    return _funcs is not None


def prepare() -> bool:
    """Load the helpers if the compiled engine is loaded in this process (a recorder does this
    before its writer is forked, so that the writer never pays numba's loading)."""
    from ..compilable import native_loaded

    return native_loaded() and _load() is not None


def _load() -> dict | None:
    global _funcs
    if _funcs is not None:
        return _funcs
    from ..compilable import load_native

    if load_native() is not None:  # numba or libmujoco missing
        return None
    from . import _compiled_poses  # compiled at its first call, or loaded from numba's cache

    _funcs = {"poses": _compiled_poses.poses}
    warm_up()
    return _funcs


def warm_up() -> None:
    """Compile (or load from numba's cache) the helpers now, on empty inputs of the real
    types, so that a forked writer finds them ready."""
    import mujoco

    model = mujoco.MjModel.from_xml_string("<mujoco><worldbody><body><joint/><geom size='.1'/></body></worldbody></mujoco>")
    scratch = mujoco.MjData(model)
    poses(model, scratch, np.zeros((0, model.nq)), np.zeros((0, 1, 3)), np.zeros((0, 1, 4)))


def poses(model, scratch, qpos_rows: np.ndarray, out_pos: np.ndarray, out_quat: np.ndarray) -> None:
    """``out_pos[r], out_quat[r]`` = bodies 1.. of ``mj_kinematics`` at ``qpos = qpos_rows[r]``."""
    _load()["poses"](model._address, scratch._address, scratch.qpos, np.ascontiguousarray(qpos_rows),
                     scratch.xpos, scratch.xquat, out_pos, out_quat)
