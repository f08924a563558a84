"""The recordings' body poses: the compiled loop against MuJoCo's kinematics called row by row."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from hsmc_mj.recorders import poses

from conftest import ROOT


@pytest.mark.parametrize("name", ["cart_double_pendulum", "furuta", "ball_beam", "tora"])
def test_poses_equal_mujocos_kinematics_row_by_row(name):
    """Both forms of the one loop (compiled, where numba is; CPython) give exactly what
    ``mj_kinematics`` gives at each row's qpos, for every moving body."""
    model = mujoco.MjModel.from_xml_path(str(ROOT / "models" / f"{name}.xml"))
    rows = np.random.default_rng(1).uniform(-1, 1, (50, model.nq))
    reference = mujoco.MjData(model)
    want_pos, want_quat = np.empty((50, model.nbody - 1, 3)), np.empty((50, model.nbody - 1, 4))
    for r, q in enumerate(rows):
        reference.qpos[:] = q
        mujoco.mj_kinematics(model, reference)
        want_pos[r], want_quat[r] = reference.xpos[1:], reference.xquat[1:]
    from hsmc_mj.compilable import load_native

    load_native()  # numba loaded: poses_at takes the compiled loop where it can
    got = poses.poses_at(model, mujoco.MjData(model), rows)
    data = mujoco.MjData(model)
    plain = np.empty((50, model.nbody, 3)), np.empty((50, model.nbody, 4))
    poses.body_poses(model, data, rows, data.qpos, data.xpos, data.xquat, *plain)
    plain = plain[0][:, 1:], plain[1][:, 1:]
    for a, b, c in zip(got, plain, (want_pos, want_quat)):
        np.testing.assert_array_equal(a, c)
        np.testing.assert_array_equal(b, c)
    assert np.ptp(want_pos[:, -1], axis=0).max() > 0.01  # the rows move the last body


def test_the_compiled_loop_is_used_where_numba_is_loaded_already():
    from hsmc_mj.compilable import load_native

    if load_native() is not None:
        pytest.skip(load_native())
    assert poses.compiled_poses() is not None
