"""The recordings' body poses where the writers compute them, against MuJoCo's kinematics called
row by row."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from hsmc_mj.recorders import poses

from conftest import ROOT


@pytest.mark.parametrize("name", ["cart_double_pendulum", "furuta", "ball_beam", "tora"])
def test_poses_equal_mujocos_kinematics_row_by_row(name):
    """The loop gives exactly what ``mj_kinematics`` gives at each row's qpos, for every moving
    body."""
    model = mujoco.MjModel.from_xml_path(str(ROOT / "models" / f"{name}.xml"))
    rows = np.random.default_rng(1).uniform(-1, 1, (50, model.nq))
    reference = mujoco.MjData(model)
    want_pos, want_quat = np.empty((50, model.nbody - 1, 3)), np.empty((50, model.nbody - 1, 4))
    for r, q in enumerate(rows):
        reference.qpos[:] = q
        mujoco.mj_kinematics(model, reference)
        want_pos[r], want_quat[r] = reference.xpos[1:], reference.xquat[1:]
    got = poses.poses_at(model, mujoco.MjData(model), rows)
    for a, c in zip(got, (want_pos, want_quat)):
        np.testing.assert_array_equal(a, c)
    assert np.ptp(want_pos[:, -1], axis=0).max() > 0.01  # the rows move the last body
