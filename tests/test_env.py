"""hsmc_mj.make_env: a dm_env.Environment over a scenario's run, checked with dm_env's own
EnvironmentTestMixin and (through shimmy) gymnasium's check_env, plus: the action reaches the
cart through the actuator chain, the HSMC driving the environment from its observations keeps
the pendulums up, episodes are seeded as in dm_control's suite (fresh disturbances per
episode, the same sequence for the same seed, Gymnasium's reset(seed=)), and the scenario's
own policy through the environment is hsmc-mj run bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from absl.testing import absltest
from dm_env import test_utils

import hsmc_mj
from hsmc_mj.controllers.hsmc import HierarchicalSMC
from hsmc_mj.plant.dynamics import Dynamics
from hsmc_mj.plant.model import Plant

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


def test_the_reward_is_minus_the_true_states_square_as_documented():
    """The reward is -(x^T x) of the true state where the step ended (not of the noisy
    observation), on the terminating step at the state past the limit, and docs/python-api.md
    says so (it was only in env.py's docstring)."""
    from conftest import ROOT

    env = hsmc_mj.make_env(SCENARIOS / "realism" / "sensor_noise.yaml", ["timing.duration=5"])
    ts = env.reset()
    assert ts.reward is None
    while not ts.last():
        ts = env.step(np.zeros(1))
        x = env.task.state()
        assert ts.reward == -float(x @ x)
        assert ts.reward != -float(ts.observation["state"] @ ts.observation["state"])
    assert ts.discount == 0.0 and (abs(x[0]) > np.pi / 2 or abs(x[2]) > np.pi / 2)
    text = (ROOT / "docs" / "python-api.md").read_text()
    section = text[text.index("## Outside controllers"):]
    assert "The reward of a step is -(xᵀx), x the true state" in section
    assert "past the limit" in section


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
    from hsmc_mj.recorders.readback import load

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
            assert rec.meta["seed"] == env.task.episode_seed  # hsmc-mj run with it replays the episode
            # a row per step (the state before its action), then the end row: the state at the stop
            assert rec.x.shape[0] == len(states) + 1
            np.testing.assert_allclose(rec.x[:-1], np.array(states), rtol=0, atol=1e-12)
            np.testing.assert_array_equal(rec.x[-1], final)
            np.testing.assert_allclose(rec.u, [*forces, forces[-1]], rtol=0, atol=1e-12)  # the force held
            np.testing.assert_allclose(rec.t, np.arange(len(states) + 1) * 1e-3, atol=1e-9)
            assert rec.meta["end_time"] == pytest.approx(rec.t[-1])
            if status == "diverged":
                assert abs(final[0]) > np.pi / 2 or abs(final[2]) > np.pi / 2


def test_an_episode_stopped_early_ends_on_its_state_and_keeps_the_commanded_force(tmp_path):
    from hsmc_mj.recorders.readback import load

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


# -- seeding (dm_control's convention), Gymnasium through shimmy, the scenario's own policy --

def _episode(env, steps=None, policy=None):
    """One episode's observations (and the disturbance each control step held), from reset."""
    ts = env.reset()
    obs, ds = [ts.observation["state"].copy()], []
    while not ts.last() and (steps is None or len(ds) < steps):
        ts = env.step(policy(ts.observation) if policy else np.zeros(1))
        obs.append(ts.observation["state"].copy())
        ds.append(list(env.task._d))
    return np.array(obs), np.array(ds)


FIG3_SHORT = [SCENARIOS / "paper_fig3.yaml", ["timing.duration=0.05"]]


def test_consecutive_episodes_draw_fresh_disturbances():
    """The eq. (39) term draws rho ~ U[-1, 1] every control step: two episodes of one
    environment see other draws (today's bug: every episode was bit-identical), hence other
    states; both are the plant's response to |d_i| <= dbar_i."""
    env = hsmc_mj.make_env(*FIG3_SHORT, seed=3)
    (x1, d1), seed1 = _episode(env), env.task.episode_seed
    (x2, d2), seed2 = _episode(env), env.task.episode_seed
    assert seed1 != seed2
    assert not np.array_equal(d1, d2) and not np.array_equal(x1[1:], x2[1:])
    np.testing.assert_array_equal(x1[0], x2[0])  # the same initial state
    dbar = env.task.disturbance.bound
    assert np.all(np.abs(d1) <= dbar + 1e-15) and np.all(np.abs(d2) <= dbar + 1e-15)


def test_the_same_seed_reproduces_the_sequence_of_episodes():
    """make_env(s, seed=S) replays the same episodes bit for bit; S as an int or as a
    RandomState (dm_control.suite's ``random``); None is the scenario's own seed (0 here)."""
    def episodes(**kwargs):
        env = hsmc_mj.make_env(*FIG3_SHORT, **kwargs)
        return [(_episode(env)[0], env.task.episode_seed) for _ in range(3)]

    a, b = episodes(seed=5), episodes(seed=np.random.RandomState(5))
    for (xa, sa), (xb, sb) in zip(a, b):
        assert sa == sb
        np.testing.assert_array_equal(xa, xb)
    other = episodes(seed=6)
    assert not np.array_equal(a[0][0], other[0][0])
    default, zero = episodes(), episodes(seed=0)
    assert default[0][1] == np.random.RandomState(0).randint(2**32, dtype=np.int64)  # the first draw of random
    for (xa, sa), (xb, sb) in zip(default, zero):
        assert sa == sb
        np.testing.assert_array_equal(xa, xb)


def test_sensor_noise_is_fresh_per_episode_and_reproducible_by_seed():
    scenario = [SCENARIOS / "realism" / "sensor_noise.yaml", ["timing.duration=0.02", "disturbance.enabled=false"]]
    env = hsmc_mj.make_env(*scenario, seed=1)
    y1, y2 = _episode(env)[0], _episode(env)[0]
    assert not np.array_equal(y1, y2)
    again = hsmc_mj.make_env(*scenario, seed=1)
    np.testing.assert_array_equal(_episode(again)[0], y1)
    np.testing.assert_array_equal(_episode(again)[0], y2)


def _gym(scenario, overrides):
    import warnings

    with warnings.catch_warnings():  # gymnasium's MuJoCo renderer probes GLFW: no display here
        warnings.simplefilter("ignore")
        from shimmy import DmControlCompatibilityV0

    return DmControlCompatibilityV0(hsmc_mj.make_env(scenario, overrides))


def _gym_episode(genv, seed, steps=30):
    obs, _ = genv.reset(seed=seed)
    out = [obs["state"].copy()]
    for _ in range(steps):
        obs, reward, terminated, truncated, _ = genv.step(np.zeros(1))
        out.append(obs["state"].copy())
        if terminated or truncated:
            break
    return np.array(out)


def test_gymnasium_reset_seed_reproduces_an_episode():
    genv = _gym(*FIG3_SHORT)
    a = _gym_episode(genv, 11)
    fresh = _gym_episode(genv, None)  # unseeded: the next episode of the same random, a fresh one
    b = _gym_episode(genv, 11)  # seeded again: replayed whatever came between
    assert not np.array_equal(a[1:], fresh[1:])
    c = _gym_episode(genv, 12)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a[1:], c[1:])
    # and it is the dm_env environment's episode for that seed
    np.testing.assert_array_equal(_episode(hsmc_mj.make_env(*FIG3_SHORT, seed=11), steps=30)[0], a)


#: what gymnasium's check_env advises on this environment's spaces, all of them what the
#: physics is: the action is a force in newtons, unbounded without a saturation (an agent's
#: force goes to the plant as it is) and not normalized to [-1, 1] (RL agents rescale it, e.g.
#: gymnasium.wrappers.RescaleAction); the observation holds rates, which no limit bounds
SPACE_ADVICE = ("A Box action space minimum value is -infinity", "A Box action space maximum value is infinity",
                "For Box action spaces, we recommend using a symmetric and normalized space",
                "A Box observation space minimum value is -infinity", "A Box observation space maximum value is infinity")


@pytest.mark.parametrize("scenario", ["paper_fig3.yaml", "realism/saturation_100N.yaml", "realism/sensor_noise.yaml",
                                      "realism/push_mid_run.yaml"])
def test_gymnasium_check_env_passes(scenario):
    """check_env raises nothing (spaces, dtypes, reset/step seeding determinism, the
    observation inside its space) and warns of nothing but the spaces' physical ranges."""
    import warnings

    from gymnasium.utils.env_checker import check_env

    genv = _gym(SCENARIOS / scenario, ["timing.duration=0.05"])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(genv, skip_render_check=True)
    said = [str(w.message) for w in caught]
    assert all(any(a in m for a in SPACE_ADVICE) for m in said), said


PUSH = "events=[{type: push, time: 0.0105, body: upper_rod, force: [20, 0, 0], duration: 0.0113}]"
PARITY = {
    "fig3, control every 4 steps, a push": ("paper_fig3.yaml", ["timing.control_period=0.004", PUSH]),
    "the same, a half-period delay": ("paper_fig3.yaml", ["timing.control_period=0.004", PUSH,
                                                         "actuator=[{type: delay, time: 2e-3}]"]),
    "a duration not a multiple of the period (a shorter last step)": ("paper_fig3.yaml", ["timing.control_period=0.007"]),
    "euler": ("paper_fig6_hsmc.yaml", ["timing.integrator=euler"]),
    "sensor noise": ("realism/sensor_noise.yaml", []),
    "a perturbed plant": ("realism/mass_plus_20.yaml", []),
    "saturation": ("realism/saturation_100N.yaml", []),
    "lqr": ("realism/lqr_small.yaml", []),
    "single layer": ("paper_fig6_single_layer.yaml", []),
}


@pytest.mark.parametrize("case", list(PARITY), ids=list(PARITY))
def test_the_scenario_policy_through_the_env_is_the_run(case):
    """The scenario's own controller acting through the environment (hsmc_mj.scenario_policy)
    is ``hsmc-mj run`` with the episode's seed, bit for bit: the same commanded forces, the
    same states in every row (the end row included), the same MuJoCo state at the end (the
    environment's physics steps are the closed loop's operations, in the same order). The
    cases cover what happens between control updates (control every 4 physics steps, the
    paper's M(q) T^-1 d refreshed at every physics step, a push that starts between two
    updates, a delay of half a period; holding M(q) over the control step instead was off by
    2e-5 after one step), a duration that is not a whole number of control periods (the
    last step is the run's shorter one, ending at t = duration, not a whole period later),
    both integrators, a sensor (the controller's f, b at the measured y), a perturbed plant
    (f, b of the nominal model) and every built-in controller."""
    from hsmc_mj.scenario.runner import prepare, run_setup

    name, extra = PARITY[case]
    overrides = ["timing.duration=0.3", *extra]
    env = hsmc_mj.make_env(SCENARIOS / name, overrides, seed=21)
    policy = hsmc_mj.scenario_policy(env)
    ts = env.reset()
    states, commands = [], []
    while not ts.last():
        states.append(env.task.state())
        action = policy(ts.observation)
        commands.append(action[0])
        ts = env.step(action)
    states.append(env.task.state())
    setup, resolved = prepare(SCENARIOS / name, [*overrides, f"seed={env.task.episode_seed}"])
    setup.simulation.engine = "python"
    run = run_setup(setup, resolved).result
    ref = run.trajectory
    assert run.status == "completed" and ts.discount == 1.0 and ref.closed
    assert len(states) == ref.length
    np.testing.assert_array_equal(np.array(commands), ref.u_cmd[:-1])
    np.testing.assert_array_equal(np.array(states), ref.x)
    np.testing.assert_array_equal(env.physics.data.qpos, setup.simulation.data.qpos)
    np.testing.assert_array_equal(env.physics.data.qvel, setup.simulation.data.qvel)
    assert env.physics.data.time == setup.simulation.data.time


def test_the_documented_example_runs_as_written(monkeypatch, capsys):
    """The documentation's make_env example (docs/python-api.md), extracted from the page and
    run verbatim from the repository's root: it keeps the pendulums up with the scenario's own
    HSMC."""
    import re

    from conftest import ROOT

    text = (ROOT / "docs" / "python-api.md").read_text()
    section = text[text.index("## Outside controllers"):]
    section = section[: section.index("\n## ", 1)] if "\n## " in section[1:] else section
    blocks = re.findall(r"```python\n(.*?)```", section, re.S)
    assert blocks, "the make_env section of docs/python-api.md has no python example"
    monkeypatch.chdir(ROOT)
    namespace: dict = {}
    for block in blocks:
        exec(compile(block, "docs/python-api.md", "exec"), namespace)  # noqa: S102
    ts = namespace["ts"]
    assert ts.last() and ts.discount == 1.0
    assert np.max(np.abs(ts.observation["state"][[0, 2]])) < 0.02


def test_the_task_seeds_as_dm_control_suite_tasks_do():
    """task.random is what dm_control.suite.base.Task(random=...) makes of the same argument,
    and scenario_policy finds the task through Gymnasium wrappers (or says what it got)."""
    import warnings

    from gymnasium.wrappers import RescaleAction

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from dm_control.suite import base

    class SuiteTask(base.Task):
        get_observation = get_reward = lambda self, physics: None

    for make in (lambda: 4, lambda: np.random.RandomState(4)):
        ours, suite = hsmc_mj.make_env(*FIG3_SHORT, seed=make()).task.random, SuiteTask(random=make()).random
        assert isinstance(ours, np.random.RandomState)
        assert ours.get_state()[1].tolist() == suite.get_state()[1].tolist()
    given = np.random.RandomState(9)
    assert hsmc_mj.make_env(*FIG3_SHORT, seed=given).task.random is given  # used, not copied
    genv = RescaleAction(_gym(SCENARIOS / "realism" / "saturation_100N.yaml", ["timing.duration=0.05"]), -1.0, 1.0)
    assert hsmc_mj.scenario_policy(genv) == genv.unwrapped._env.task.policy
    with pytest.raises(TypeError, match="no hsmc_mj.make_env environment"):
        hsmc_mj.scenario_policy(object())


# -- make_env's arguments: the scenario forms run takes, one finite force per step, log_every --

def test_a_mapping_makes_an_environment_and_its_episodes_are_recorded_as_the_mapping(tmp_path, monkeypatch):
    monkeypatch.chdir(SCENARIOS.parent)
    mapping = {"extends": "scenarios/paper_fig6_hsmc.yaml", "timing": {"duration": 0.02}, "controller": {"k": np.float64(1.5)}}
    env = hsmc_mj.make_env(mapping, record=["mcap"], out=tmp_path, seed=2)
    mapping["timing"]["duration"] = 5.0  # the environment keeps the mapping as it was given
    monkeypatch.chdir(tmp_path)  # and its relative paths as they resolved at make_env
    policy = hsmc_mj.scenario_policy(env)
    for _ in range(2):
        ts = env.reset()
        while not ts.last():
            ts = env.step(policy(ts.observation))
    paths = env.task.recorder.paths
    assert len(paths) == 2
    for path in paths:
        rec = hsmc_mj.load(path)
        assert rec.meta["source"] == "<scenario mapping>" and rec.x.shape[0] == 21  # 20 steps and the end row
    with pytest.raises(TypeError, match=r"^hsmc_mj.make_env: scenario: expected a scenario file's path"):
        hsmc_mj.make_env(3)
    with pytest.raises(TypeError, match=r"^hsmc_mj.make_env: overrides\[0\]: expected a 'key.path=value' string"):
        hsmc_mj.make_env(SCENARIOS / "paper_fig6_hsmc.yaml", [0.5])


def test_an_invalid_scenario_names_the_users_input_as_run_does(tmp_path, monkeypatch):
    """make_env's errors are hsmc_mj.run's for the same input, naming what the user wrote: the
    settings the environment adds itself (one trajectory row; every row and the episode's
    seed in a recording) are never blamed (a too short duration was blamed on
    '--set timing.keep_rows=1', which no one wrote)."""
    monkeypatch.chdir(SCENARIOS.parent)
    short = {"extends": "scenarios/paper_fig3.yaml", "timing": {"duration": 0.0004}}
    for args in ((short, None), (SCENARIOS / "paper_fig3.yaml", ["timing.duration=0.0004"])):
        with pytest.raises(hsmc_mj.ScenarioError) as ran:
            hsmc_mj.run(*args)
        for record in ("none", "mcap"):
            with pytest.raises(hsmc_mj.ScenarioError) as made:
                hsmc_mj.make_env(*args, record=record, out=tmp_path)
            assert str(made.value) == str(ran.value)
            assert "keep_rows" not in str(made.value) and "duration must be at least one timestep" in str(made.value)


def test_any_seed_the_scenario_allows_seeds_the_task_and_a_wrong_type_is_a_typeerror():
    """A seed of 2**32 or more (the schema allows it, hsmc-mj run takes it) seeds the task from
    its SeedSequence (numpy's RandomState refused it with a bare ValueError), as make_env's
    seed= or the scenario's; below 2**32 the task's random is dm_control.suite's
    RandomState(seed), as before. A seed of the wrong type is a TypeError naming seed (they
    were numpy's casting errors), a negative one a ScenarioError."""
    big = 2**40
    expected = np.random.RandomState(np.random.MT19937(np.random.SeedSequence(big))).randint(2**32, dtype=np.int64)
    for kwargs, overrides in (({}, [f"seed={big}"]), ({"seed": big}, []), ({"seed": np.uint64(big)}, [])):
        env = hsmc_mj.make_env(*FIG3_SHORT[:1], [*FIG3_SHORT[1], *overrides], **kwargs)
        env.reset()
        assert env.task.episode_seed == expected
    small = hsmc_mj.make_env(*FIG3_SHORT, seed=2**32 - 1)
    small.reset()
    assert small.task.episode_seed == np.random.RandomState(2**32 - 1).randint(2**32, dtype=np.int64)
    for bad in ("abc", 1.5, True, [1]):
        with pytest.raises(TypeError, match=r"^hsmc_mj.make_env: seed: expected a whole number >= 0"):
            hsmc_mj.make_env(*FIG3_SHORT, seed=bad)
    with pytest.raises(hsmc_mj.ScenarioError, match="seed: expected a whole number >= 0, got -1"):
        hsmc_mj.make_env(*FIG3_SHORT, seed=-1)


def test_an_action_is_one_finite_number():
    """A number or shape (1,) (the action spec's), as documented; any other shape, None, a bool
    or a str is a ValueError naming it (a (1, 1) array was taken, None was 'got nan')."""
    env = hsmc_mj.make_env(SCENARIOS / "realism" / "saturation_100N.yaml", ["timing.duration=0.1"])
    env.reset()
    for ok in (np.array([5.0]), 6.0, [8], 9, np.float32(10.0), np.array(11.0), np.array([12], dtype=np.float32)):
        env.step(ok)
        assert env.physics.data.ctrl[0] == float(np.asarray(ok).reshape(-1)[0])
    for bad, why in ((np.array([1.0, 2.0]), r"shape \(2,\)"), (np.array([]), r"shape \(0,\)"),
                     (np.zeros((1, 2)), r"shape \(1, 2\)"), (np.array([[7.0]]), r"shape \(1, 1\)"),
                     (np.array([np.nan]), "finite"), (np.inf, "finite"), ("push", "got str 'push'"),
                     (None, "got NoneType None"), (True, "got bool True"), ([1.0, [2.0]], "got list")):
        with pytest.raises(ValueError, match=why):
            env.step(bad)
    env.step(np.array([9.0]))  # the environment steps on after a refused action
    assert env.physics.data.ctrl[0] == 9.0


@pytest.mark.parametrize("name", ["paper_fig6_hsmc.yaml", "realism/sensor_noise.yaml"])
def test_episodes_are_recorded_every_recording_log_every_steps_like_a_run(tmp_path, name):
    """The scenario's policy's episode is recorded as the run with its seed: the same rows
    (every log_every-th), states, forces and, with a sensor, the y the agent observed (the
    run's y; they were all NaN)."""
    scenario = SCENARIOS / name
    overrides = ["timing.duration=0.05", "recording.log_every=5"]
    env = hsmc_mj.make_env(scenario, overrides, record="mcap", out=tmp_path / "env", seed=4)
    policy = hsmc_mj.scenario_policy(env)
    ts = env.reset()
    observed = []
    while not ts.last():
        observed.append(ts.observation["state"].copy())
        ts = env.step(policy(ts.observation))
    (episode,) = env.task.recorder.paths
    run = hsmc_mj.run(scenario, [*overrides, f"seed={env.task.episode_seed}"], record="mcap", out=tmp_path / "run")
    ep, ref = hsmc_mj.load(episode), hsmc_mj.load(run.recordings[0])
    assert ep.meta["log_every"] == ref.meta["log_every"] == 5
    assert ep.x.shape == ref.x.shape == (11, 6)  # every 5th of 50 steps, and the end row
    np.testing.assert_array_equal(ep.t, ref.t)
    np.testing.assert_allclose(ep.x, ref.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ep.u, ref.u, rtol=0, atol=1e-12)
    if "sensor" in name:
        np.testing.assert_array_equal(ep.y[:-1], np.array(observed)[::5])  # what the agent saw
        np.testing.assert_allclose(ep.y, ref.y, rtol=0, atol=1e-12)  # the end row's NaN included
    else:
        assert ep.y is None and ref.y is None
    # an explicit log_every still wins, as hsmc-mj run's --log-every
    env = hsmc_mj.make_env(scenario, overrides, record="mcap", out=tmp_path / "two", log_every=2)
    ts = env.reset()
    while not ts.last():
        ts = env.step(np.zeros(1))
    assert hsmc_mj.load(env.task.recorder.paths[0]).meta["log_every"] == 2
    with pytest.raises(TypeError, match=r"^hsmc_mj.make_env: log_every: expected a whole number >= 1"):
        hsmc_mj.make_env(scenario, overrides, record="mcap", out=tmp_path / "bad", log_every=2.5)


EXITS_MID_EPISODE = """
import sys
import numpy as np
import hsmc_mj

env = hsmc_mj.make_env(sys.argv[1], ["timing.duration=1"], record="rrd,mcap", out=sys.argv[2])
env.reset()
for _ in range(50):
    env.step(np.zeros(1))
"""


def test_an_episode_open_at_exit_is_recorded_as_interrupted(tmp_path):
    """A process that exits mid-episode leaves its recordings complete (status interrupted,
    its 50 rows and the end row; .rrd and .mcap alike), no temporary file and no warning
    (written before threading's shutdown, the .rrd's layout is whole); close() and the
    environment's collection finish an open episode likewise."""
    import gc
    import subprocess
    import sys

    from conftest import ROOT

    done = subprocess.run([sys.executable, "-c", EXITS_MID_EPISODE, str(SCENARIOS / "paper_fig3.yaml"),
                           str(tmp_path / "exit")], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and done.stderr == "", done.stderr
    files = sorted((tmp_path / "exit").iterdir())
    assert sorted(p.suffix for p in files) == [".mcap", ".rrd"], files  # no hidden .tmp left
    recs = [hsmc_mj.load(p) for p in files]
    for rec in recs:
        assert rec.meta["status"] == "interrupted" and rec.x.shape == (51, 6)
    np.testing.assert_array_equal(recs[0].x, recs[1].x)
    for how in ("close", "collected"):
        env = hsmc_mj.make_env(SCENARIOS / "paper_fig3.yaml", ["timing.duration=1"], record="mcap", out=tmp_path / how)
        env.reset()
        for _ in range(5):
            env.step(np.zeros(1))
        if how == "close":
            env.close()
        else:
            del env
            gc.collect()
        (path,) = (tmp_path / how).iterdir()
        rec = hsmc_mj.load(path)
        assert rec.meta["status"] == "interrupted" and rec.x.shape == (6, 6)


def test_an_episode_whose_last_control_step_is_shorter_is_recorded_as_the_run(tmp_path):
    """0.05 s at a 7 ms period: 8 control steps, the last of one physics step (50 = 7 * 7 + 1).
    The episode ends at t = 0.05 as the run (not at 0.056), and its recording is the run's:
    the same rows, end row and end time."""
    scenario, overrides = SCENARIOS / "paper_fig3.yaml", ["timing.duration=0.05", "timing.control_period=0.007"]
    env = hsmc_mj.make_env(scenario, overrides, record="mcap", out=tmp_path / "env", seed=8)
    policy = hsmc_mj.scenario_policy(env)
    ts, steps = env.reset(), 0
    while not ts.last():
        ts = env.step(policy(ts.observation))
        steps += 1
    assert steps == 8 and ts.discount == 1.0 and round(env.physics.data.time / 1e-3) == 50
    run = hsmc_mj.run(scenario, [*overrides, f"seed={env.task.episode_seed}"], record="mcap", out=tmp_path / "run")
    ep, ref = hsmc_mj.load(env.task.recorder.paths[0]), hsmc_mj.load(run.recordings[0])
    assert ep.meta["status"] == ref.meta["status"] == "completed"
    assert ep.meta["end_time"] == ref.meta["end_time"] == 0.05
    np.testing.assert_array_equal(ep.t, ref.t)
    np.testing.assert_allclose(ep.x, ref.x, rtol=0, atol=1e-12)


def test_a_state_that_leaves_the_limits_on_the_last_step_ends_the_episode_as_the_run_diverges(tmp_path):
    """dm_control judges its step limit before the task's termination: an episode whose state
    left the limits on its very last step ended as a truncation (discount 1) and was recorded
    'completed', while the run of its seed is 'diverged' (found by a review). The duration
    here is the run's own divergence time, so the last step is the one that leaves."""
    from hsmc_mj.recorders.readback import load

    base = ["limits={x1: 0.6}", "expect={}"]
    probe = hsmc_mj.make_env(SCENARIOS / "paper_fig3.yaml", base, seed=0)
    probe.reset()
    seed = probe.task.episode_seed
    diverged = hsmc_mj.run(SCENARIOS / "paper_fig3.yaml", base + [f"seed={seed}"])
    assert diverged.status == "diverged"
    end = diverged.metrics["end_time"]
    run = hsmc_mj.run(SCENARIOS / "paper_fig3.yaml", base + [f"seed={seed}", f"timing.duration={end}"])
    assert run.status == "diverged" and run.metrics["end_time"] == end  # left on its last step
    env = hsmc_mj.make_env(SCENARIOS / "paper_fig3.yaml", base + [f"timing.duration={end}"], seed=0, record="mcap",
                           out=tmp_path)
    policy, ts = hsmc_mj.scenario_policy(env), env.reset()
    while not ts.last():
        ts = env.step(policy(ts.observation))
    assert ts.discount == 0.0
    np.testing.assert_array_equal(env.task.state(), run.final_state)
    rec = load(next(tmp_path.glob("*.mcap")))
    assert rec.meta["status"] == "diverged"
