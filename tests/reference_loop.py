"""A straightforward reference implementation of the closed loop, kept for tests.

Everything the optimized loop in hsmc_mj.loop.simulation shares or skips is done the plain way
here: a second MjData and a full evaluation of the nominal model at the measured state,
numpy arrays formed per step, and MuJoCo's own ``mj_step`` for the integration.
"""

from __future__ import annotations

import mujoco
import numpy as np

from hsmc_mj.plant.dynamics import Dynamics
from hsmc_mj.plant.model import Plant


def reference_run(plant: Plant, controller, disturbance, x0, steps, timestep, integrator, seed, control_every=1,
                  final: bool = False):
    """The rows (x, u, d) of each control step; with ``final`` also the state after the last step."""
    from hsmc_mj.loop.simulation import INTEGRATORS

    model = plant.model
    model.opt.timestep = timestep
    model.opt.integrator = INTEGRATORS[integrator]
    data = mujoco.MjData(model)
    nominal = Dynamics(plant)
    from hsmc_mj.loop.disturbances import UniformStream

    draws = UniformStream(np.random.default_rng(seed), block=1)  # one generator call per draw
    plant.write_state(data, np.asarray(x0, dtype=float))
    xs, us, ds = [], [], []
    d = np.zeros(plant.n)
    for step in range(steps):
        mujoco.mj_forward(model, data)
        if step % control_every == 0:
            x = np.concatenate([plant.T @ data.qpos, plant.T @ data.qvel])
            x = np.column_stack([x[: plant.n], x[plant.n :]]).reshape(-1)  # interleave (pos, rate)
            f, b = (np.array(v) for v in nominal.at_state(x))
            u = controller.compute(x, f, b)
            d = np.array(disturbance.sample(step * timestep, draws, [0.0] * plant.n)) if disturbance.active else np.zeros(plant.n)
            xs.append(x)
            us.append(u)
            ds.append(d.copy())
            data.ctrl[0] = u
        if disturbance.injection == "acceleration":
            M = np.zeros((model.nv, model.nv))
            mujoco.mj_fullM(model, data, M)
            data.qfrc_applied[:] = M @ np.linalg.solve(plant.T, d)
        else:
            data.qfrc_applied[:] = plant.T.T @ d
        mujoco.mj_step(model, data)
    if final:
        x = np.concatenate([plant.T @ data.qpos, plant.T @ data.qvel])
        return np.array(xs), np.array(us), np.array(ds), np.column_stack([x[: plant.n], x[plant.n :]]).reshape(-1)
    return np.array(xs), np.array(us), np.array(ds)
