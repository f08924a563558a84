"""hsmc_mj.make_env: a dm_env.Environment over a scenario's plant, checked with dm_env's own
EnvironmentTestMixin, plus: the action reaches the cart through the actuator chain, and the
HSMC driving the environment from its observations keeps the pendulums up."""

from __future__ import annotations

import numpy as np
from absl.testing import absltest
from dm_env import test_utils

import hsmc_mj
from hsmc_mj.controllers.hsmc import HierarchicalSMC
from hsmc_mj.dynamics import Dynamics
from hsmc_mj.plant import Plant

from conftest import MODEL, SCENARIOS


class ScenarioEnvTest(test_utils.EnvironmentTestMixin, absltest.TestCase):
    def make_object_under_test(self):
        return hsmc_mj.make_env(SCENARIOS / "realism" / "saturation_100N.yaml", ["timing.duration=0.2"])


class NoisyEnvTest(test_utils.EnvironmentTestMixin, absltest.TestCase):
    def make_object_under_test(self):
        return hsmc_mj.make_env(SCENARIOS / "realism" / "sensor_noise.yaml", ["timing.duration=0.2"])


def test_saturation_shapes_the_action_spec_and_the_applied_force():
    env = hsmc_mj.make_env(SCENARIOS / "realism" / "saturation_100N.yaml", ["timing.duration=0.1"])
    spec = env.action_spec()
    assert spec.shape == (1,) and float(spec.maximum) == 100.0 and float(spec.minimum) == -100.0
    env.reset()
    env.step(np.array([500.0]))
    assert env.physics.data.ctrl[0] == 100.0


def test_hsmc_through_the_env_stabilizes_and_the_episode_ends_at_the_duration():
    env = hsmc_mj.make_env(SCENARIOS / "paper_fig6_hsmc.yaml", ["timing.duration=3", "disturbance.enabled=false"])
    nominal = Dynamics(Plant.from_file(MODEL))
    ctl = HierarchicalSMC([0, 1, 2], [184.26, 15.96, 0.72], [-0.06, 0.45], 1.5, 0.02, np.zeros(3))
    ts = env.reset()
    np.testing.assert_allclose(ts.observation["state"], [np.pi / 18, 0, np.pi / 36, 0, 0, 0], atol=1e-15)
    steps = 0
    while not ts.last():
        x = ts.observation["state"]
        f, b = nominal.at_state(x)
        ts = env.step(np.array([ctl.compute(list(x), f, b)]))
        steps += 1
    assert steps == 3000 and ts.discount == 1.0
    assert np.max(np.abs(ts.observation["state"][[0, 2]])) < 0.01


def test_leaving_the_limits_terminates_with_discount_zero():
    env = hsmc_mj.make_env(SCENARIOS / "paper_fig3.yaml", ["timing.duration=5"])
    ts = env.reset()
    while not ts.last():
        ts = env.step(np.array([0.0]))
    assert ts.discount == 0.0 and abs(ts.observation["state"][0]) > np.pi / 2 - 0.1


def test_an_episode_ends_at_the_physics_step_that_leaves_the_limits():
    """Control every 0.5 s, no force: the rod falls past horizontal within the first control
    step. The episode ends at that physics step (as a run does), not at the control step's end
    with the rod far beyond: the angle is past pi/2 by at most one physics step's motion."""
    env = hsmc_mj.make_env(SCENARIOS / "paper_fig3.yaml", ["timing.duration=1", "timing.control_period=0.5",
                                                          "disturbance.enabled=false"])
    env.reset()
    ts = env.step(np.array([0.0]))
    x = ts.observation["state"]
    h = env.physics.model.opt.timestep
    assert ts.last() and ts.discount == 0.0
    assert 0 < env.physics.data.time < 0.5
    assert np.pi / 2 < abs(x[0]) <= np.pi / 2 + abs(x[1]) * h * 1.01


def test_timed_events_play_in_the_env():
    """A push of F for tau seconds adds exactly F tau of horizontal momentum (u = 0, no other
    horizontal external force: gravity is vertical and the rail leaves x free)."""
    import mujoco

    push = "events=[{type: push, time: 0.01, body: upper_rod, force: [20, 0, 0], duration: 0.01}]"
    for extra, expected in (([push], 20 * 0.01), ([], 0.0)):
        env = hsmc_mj.make_env(SCENARIOS / "paper_fig3.yaml", ["disturbance.enabled=false", "timing.duration=0.05", *extra])
        env.reset()
        for _ in range(40):
            env.step(np.zeros(1))
        model, data = env.physics.model.ptr, env.physics.data.ptr
        mujoco.mj_forward(model, data)
        mujoco.mj_subtreeVel(model, data)
        momentum = data.subtree_linvel[0, 0] * model.body_subtreemass[0]
        assert abs(momentum - expected) < 1e-9, (extra, momentum)
    # a second episode starts alike: the push is replayed, not left on
    env.reset()
    assert np.all(env.physics.data.ptr.xfrc_applied == 0)


def test_a_parameter_change_is_undone_between_episodes():
    change = "events=[{type: parameter, time: 0.01, perturb: {mass: {cart: 2.0}}}]"
    env = hsmc_mj.make_env(SCENARIOS / "paper_fig3.yaml", ["timing.duration=0.05", change])
    env.reset()
    mass0 = float(env.physics.model.ptr.body_mass[1])
    for _ in range(20):
        env.step(np.zeros(1))
    assert float(env.physics.model.ptr.body_mass[1]) == 2.0 * mass0
    env.reset()
    assert float(env.physics.model.ptr.body_mass[1]) == mass0


def test_episodes_are_recorded_like_runs(tmp_path):
    """An outside controller's episodes land in .rrd and .mcap files that the readers open,
    holding exactly the states and forces the environment went through: a short episode that
    ends at its time limit, and a long one in which the unforced pendulums fall."""
    from hsmc_mj.readback import load

    for duration, status in ((0.05, "completed"), (3.0, "diverged")):
        out = tmp_path / status
        env = hsmc_mj.make_env(SCENARIOS / "paper_fig6_hsmc.yaml", [f"timing.duration={duration}"], record="rrd,mcap", out=out)
        ts = env.reset()
        states, forces = [], []
        while not ts.last():
            u = 0.5 * np.sin(len(forces) / 7.0)  # a small outside force; it cannot hold them up
            states.append(env.task._true_state(env.physics).copy())
            forces.append(u)
            ts = env.step(np.array([u]))
        assert (len(states) == round(duration / 1e-3)) == (status == "completed")
        paths = env.task.recorder.paths
        assert sorted(p.suffix for p in paths) == [".mcap", ".rrd"]
        final = env.task._true_state(env.physics).copy()  # where the episode stopped
        for path in paths:
            rec = load(path)
            assert rec.meta["status"] == status
            # a row per step (the state before its action), then the end row: the state at the stop
            assert rec.x.shape[0] == len(states) + 1
            np.testing.assert_allclose(rec.x[:-1], np.array(states), rtol=0, atol=1e-12)
            np.testing.assert_array_equal(rec.x[-1], final)
            np.testing.assert_allclose(rec.u, [*forces, forces[-1]], rtol=0, atol=1e-12)  # the force held
            np.testing.assert_allclose(rec.t, np.arange(len(states) + 1) * 1e-3, atol=1e-9)
            assert rec.meta["end_time"] == pytest.approx(rec.t[-1])
            if status == "diverged":
                assert abs(final[0]) > np.pi / 2 or abs(final[2]) > np.pi / 2


import pytest


@pytest.mark.parametrize("delay", [[], ["actuator=[{type: delay, time: 2e-3}]"]], ids=["no delay", "half a period"])
def test_the_env_steps_what_the_closed_loop_steps_between_control_updates(delay):
    """With control every 4 physics steps, the paper's disturbances (M(q) T^-1 d refreshed at
    every physics step) and a push that starts between two control updates, the HSMC driving
    the environment sees the states of the closed loop of hsmc-mj run: to a few ulps (the two
    map qpos to x in another order of operations; holding M(q) over the control step instead
    was off by 2e-5 after one step and 1e-3 at the end)."""
    from hsmc_mj.runner import prepare, run_setup

    push = "events=[{type: push, time: 0.0105, body: upper_rod, force: [20, 0, 0], duration: 0.0113}]"
    overrides = ["timing.duration=0.3", "timing.control_period=0.004", push, *delay]
    setup, resolved = prepare(SCENARIOS / "paper_fig3.yaml", overrides)
    setup.simulation.engine = "python"
    reference = run_setup(setup, resolved).result.trajectory
    env = hsmc_mj.make_env(SCENARIOS / "paper_fig3.yaml", overrides)
    ctl, dyn = setup.simulation.controller, setup.simulation.dynamics
    if delay:
        assert setup.simulation.actuator.switch_steps == 2  # 2 of the period's 4 physics steps
    ts, states = env.reset(), []
    while not ts.last():
        x = ts.observation["state"]
        states.append(x.copy())
        ts = env.step(np.array([ctl.compute(list(x), *dyn.at_state(list(x)))]))
    states.append(ts.observation["state"])  # the state at the end: the closed loop's end row
    assert len(states) == reference.length == 75 + 1 and reference.closed
    np.testing.assert_allclose(np.array(states), reference.x, rtol=0, atol=1e-12)


def test_an_episode_stopped_early_ends_on_its_state_and_keeps_the_commanded_force(tmp_path):
    from hsmc_mj.readback import load

    env = hsmc_mj.make_env(SCENARIOS / "realism" / "saturation_100N.yaml", ["timing.duration=0.05"], record="mcap",
                           out=tmp_path)
    env.reset()
    env.reset()  # the first episode had no step: its recording has no row, but says it had u_cmd
    empty = load(env.task.recorder.paths[0])
    assert empty.meta["status"] == "interrupted" and empty.t.shape == (0,) and empty.u_cmd.shape == (0,)
    env.step(np.array([300.0]))
    (path,) = env.task.finish_recording()
    rec = load(path)
    np.testing.assert_allclose(rec.t, [0.0, 1e-3], atol=1e-12)  # the step's row and the end row
    np.testing.assert_array_equal(rec.u, [100.0, 100.0])  # applied: saturated, then held
    np.testing.assert_array_equal(rec.u_cmd, [300.0, 300.0])  # commanded
    np.testing.assert_array_equal(rec.x[-1], env.task._true_state(env.physics))
