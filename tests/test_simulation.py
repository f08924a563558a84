"""The closed loop: disturbance injection, the optimized loop against a plain reference,
determinism, timestep convergence, divergence and failure handling."""

from __future__ import annotations

import numpy as np
import pytest

from hsmc_mj.controllers.hsmc import HierarchicalSMC
from hsmc_mj.loop.disturbances import Constant, Disturbance, PaperEq39
from hsmc_mj.plant.model import Plant
from hsmc_mj.scenario.runner import run_file
from hsmc_mj.loop.simulation import Simulation

from conftest import MODEL, SCENARIOS
from reference_loop import reference_run

X0 = np.array([np.pi / 6, 0, np.pi / 18, 0, 0, 0])
PAPER_D = lambda: Disturbance(3, [PaperEq39(np.array([0.0872, 0.0872, 0.0]), np.array([0.5, 0.5, 0.5]))])


class Constant_u:
    """A controller that applies a fixed force (to isolate the plant and the disturbance)."""

    needs_dynamics = False
    layer_names = ("none",)

    def __init__(self, u=0.0):
        self.u = u
        self.parts = [0.0, 0.0, 0.0]
        self.layers = [0.0]
        self.surfaces = [0.0, 0.0, 0.0]

    def compute(self, x, f, b):
        return self.u


def paper_hsmc(dbar, compensator="robust"):
    return HierarchicalSMC([0, 1, 2], [184.26, 15.96, 0.72], [-0.06, 0.45], 1.5, 0.02, dbar, compensator)


@pytest.mark.parametrize("x0", [np.zeros(6), np.array([0.4, 1.0, -0.3, -2.0, 0.2, 0.5])])
def test_acceleration_injection_adds_exactly_d_to_the_papers_rates(x0):
    """With Euler, v' = v + h a: the paper's rates change by exactly h d more than without."""
    d = np.array([0.3, -0.7, 0.25])
    h = 1e-3
    runs = []
    for profiles in ([], [Constant(d)]):
        plant = Plant.from_file(MODEL)
        sim = Simulation(plant, Constant_u(2.0), Disturbance(3, profiles), x0, h, h, integrator="euler")
        res = sim.run()
        runs.append(res.final_state)
    delta = (runs[1] - runs[0])[1::2] / h
    np.testing.assert_allclose(delta, d, rtol=1e-9, atol=1e-9)


def test_force_injection_applies_the_conjugate_generalized_force():
    d = np.array([0.3, -0.7, 0.25])
    plant = Plant.from_file(MODEL)
    sim = Simulation(plant, Constant_u(), Disturbance(3, [Constant(d)], "force"), X0, 2e-3, 1e-3, integrator="euler")
    sim.run()
    # tau = T^T d: the lower hinge gets the torques on both absolute angles, the upper its own
    np.testing.assert_allclose(sim.data.qfrc_applied, [d[2], d[0] + d[1], d[1]], rtol=1e-15)


def test_eq39_bounds_and_samples():
    dist = PAPER_D()
    np.testing.assert_allclose(dist.bound, [0.5872, 0.5872, 0.5])
    from hsmc_mj.loop.disturbances import UniformStream

    draws = UniformStream(np.random.default_rng(0))
    samples = np.array([list(dist.sample(0.0, draws, [0.0] * 3)) for _ in range(2000)])
    assert np.all(np.abs(samples) <= dist.bound + 1e-15)
    np.testing.assert_allclose(samples[:, 0], samples[:, 1])  # one rho for d1 and d2
    np.testing.assert_allclose(samples[:, 2], samples[:, 0] - 0.0872)
    assert samples[:, 2].min() < -0.49 and samples[:, 2].max() > 0.49


def test_a_block_of_d_is_bit_for_bit_the_steps_one_by_one():
    """Disturbance.sample_block (the loops draw d a block at a time) against sample, step by
    step, with every profile kind, two random ones interleaving their draws, a window that
    ends mid-way, and streams whose buffers the blocks straddle."""
    from hsmc_mj.loop.disturbances import Sine, Step, UniformNoise, UniformStream

    dist = Disturbance(3, [PaperEq39(np.array([0.0872, -0.03, 0.0]), np.array([0.5, 0.25, 0.5])),
                           Sine(np.array([0.1, -0.2, 0.3]), 1.7, 0.4), Step(np.array([1.0, 0.0, -2.0]), 0.25, 0.61),
                           UniformNoise(np.array([0.05, 0.0, 0.2])), Constant(np.array([-0.0, 1e-3, 3.0]))])
    h, every, rows = 1e-3, 3, 400
    one = UniformStream(np.random.default_rng(11), block=7)
    blocks = UniformStream(np.random.default_rng(11), block=64)
    step_by_step = np.array([dist.sample(r * every * h, one, [0.0] * 3) for r in range(rows)])
    r = np.arange(rows)
    by_block = np.concatenate([dist.sample_block(r[a:b] * every * h, blocks) for a, b in ((0, 5), (5, 133), (133, 400))])
    assert by_block.tobytes() == step_by_step.tobytes()  # bit for bit, -0.0 included
    assert one.next() == blocks.next()  # the same draws consumed


@pytest.mark.parametrize("integrator", ["rk4", "euler", "implicitfast"])
@pytest.mark.parametrize("injection", ["acceleration", "force"])
def test_optimized_loop_equals_the_reference_loop(integrator, injection):
    if injection == "acceleration":
        dist = PAPER_D()
    else:  # as generalized forces the rods' small inertia turns eq. (39) into large accelerations
        dist = Disturbance(3, [PaperEq39(np.array([1e-3, 1e-3, 0.0]), np.array([5e-3, 5e-3, 0.5]))], "force")
    steps, h, every = 600, 1e-3, 2
    plant = Plant.from_file(MODEL)
    sim = Simulation(plant, paper_hsmc(dist.bound), dist, X0, steps * h, h, every, integrator, seed=7)
    res = sim.run()
    ref_plant = Plant.from_file(MODEL)
    xs, us, ds, x_end = reference_run(ref_plant, paper_hsmc(dist.bound), dist, X0, steps, h, integrator, 7, every,
                                      final=True)
    tr = res.trajectory
    # one row per control step, then the end row: the state at t = duration, u and d held
    assert tr.closed and tr.length == len(us) + 1 == steps // every + 1
    np.testing.assert_allclose(tr.x[:-1], xs, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(tr.u[:-1], us, rtol=1e-12, atol=1e-9)
    np.testing.assert_array_equal(tr.d[:-1], ds)
    assert tr.t[-1] == steps * h == res.end_time
    np.testing.assert_allclose(tr.x[-1], x_end, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(tr.x[-1], res.final_state)
    assert tr.u[-1] == tr.u[-2] and np.array_equal(tr.d[-1], tr.d[-2])
    assert np.all(np.isnan(tr.parts[-1])) and np.all(np.isnan(tr.layers[-1])) and np.all(np.isnan(tr.surfaces[-1]))


def test_a_separate_nominal_model_gives_the_same_run_as_the_shared_one():
    dist = PAPER_D()
    plant = Plant.from_file(MODEL)
    shared = Simulation(plant, paper_hsmc(dist.bound), dist, X0, 0.5, 1e-3, seed=3).run()
    assert Simulation(plant, paper_hsmc(dist.bound), dist, X0, 0.5, 1e-3).shared_dynamics
    separate_sim = Simulation(plant, paper_hsmc(dist.bound), dist, X0, 0.5, 1e-3, nominal=Plant.from_file(MODEL), seed=3)
    assert not separate_sim.shared_dynamics
    separate = separate_sim.run()
    np.testing.assert_allclose(shared.trajectory.x, separate.trajectory.x, rtol=1e-12, atol=1e-12)


def test_same_seed_is_bit_identical_and_another_seed_differs():
    path = SCENARIOS / "paper_fig3.yaml"
    a = run_file(path, ["timing.duration=3"]).result.trajectory
    b = run_file(path, ["timing.duration=3"]).result.trajectory
    c = run_file(path, ["timing.duration=3", "seed=1"]).result.trajectory
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.u, b.u)
    np.testing.assert_array_equal(a.d, b.d)
    assert not np.array_equal(a.d, c.d)
    assert not np.array_equal(a.x, c.x)


def test_halving_the_timestep_changes_settling_times_by_less_than_10_percent():
    """The integration step alone, with the disturbance off: eq. (39)'s white noise is drawn per
    control step, so its effect changes with the step by itself, and x1's transient peak near
    2.4 s (0.014-0.021 rad with the disturbance on) straddles the 0.02 rad band."""
    path = SCENARIOS / "paper_fig3.yaml"
    coarse = run_file(path, ["disturbance.enabled=false"]).metrics
    fine = run_file(path, ["disturbance.enabled=false", "timing.timestep=5e-4"]).metrics
    for key in ("settle_time.x1", "settle_time.x3", "settle_time.x5"):
        assert coarse[key] is not None and fine[key] is not None, key
        assert abs(fine[key] - coarse[key]) < 0.10 * coarse[key], (key, coarse[key], fine[key])


def test_zero_order_hold_applies_u_between_control_updates():
    rep = run_file(SCENARIOS / "paper_fig3.yaml", ["timing.duration=1", "timing.control_period=5e-3"])
    tr = rep.result.trajectory
    assert tr.length == 200 + 1  # and the end row
    np.testing.assert_allclose(np.diff(tr.t), 5e-3, rtol=1e-9)
    assert tr.t[-1] == 1.0
    assert rep.result.status == "completed"


def test_single_layer_from_the_large_state_diverges_with_time_and_reason():
    rep = run_file(SCENARIOS / "paper_single_layer_large.yaml")
    assert rep.result.status == "diverged"
    assert "x1" in rep.result.reason or "x3" in rep.result.reason
    assert 0 < rep.result.end_time < 2
    assert rep.metrics["diverged"] is True and rep.metrics["settle_time.x1"] is None


def test_a_huge_force_is_reported_as_divergence_not_a_crash():
    plant = Plant.from_file(MODEL)
    limits = {0: np.pi / 2, 2: np.pi / 2, 4: 10.0}
    res = Simulation(plant, Constant_u(1e4), Disturbance(3), X0, 1.0, 1e-3, limits=limits).run()
    assert res.status == "diverged" and "exceeds the limit" in res.reason
    assert res.end_time < 0.5
    # without limits the blow-up is caught when the state leaves MuJoCo's range of 1e10
    res = Simulation(Plant.from_file(MODEL), Constant_u(1e8), Disturbance(3), X0, 1.0, 1e-3).run()
    assert res.status == "diverged" and "beyond 1e10" in res.reason and res.end_time < 1.0


def test_a_force_beyond_what_mujoco_accepts_fails_the_run():
    plant = Plant.from_file(MODEL)
    res = Simulation(plant, Constant_u(1e300), Disturbance(3), X0, 1.0, 1e-3).run()
    assert res.status == "failed" and "u = 1e+300" in res.reason


def test_a_non_finite_control_fails_the_run():
    plant = Plant.from_file(MODEL)
    res = Simulation(plant, Constant_u(float("nan")), Disturbance(3), X0, 1.0, 1e-3).run()
    assert res.status == "failed" and "nan" in res.reason


LIMITS = {0: np.pi / 2, 2: np.pi / 2, 4: 10.0}


def _falling(steps, every=500, limits=LIMITS):
    """The pendulums fall under a zero force held for ``every`` physics steps at a time."""
    sim = Simulation(Plant.from_file(MODEL), Constant_u(0.0), Disturbance(3), X0, steps * 1e-3, 1e-3,
                     control_every=every, limits=limits, engine="python")
    return sim.run()


def test_a_run_that_leaves_its_limits_between_control_steps_diverges_at_that_physics_step():
    res = _falling(2000)
    assert res.status == "diverged" and "exceeds the limit" in res.reason
    s = res.steps
    assert s % 500 != 0 and res.end_time == s * 1e-3  # between two control steps
    assert any(abs(res.final_state[i]) > lim for i, lim in LIMITS.items())
    # the step before, the state was within every limit: a run that ends there completes
    before = _falling(s - 1)
    assert before.status == "completed" and before.end_time == (s - 1) * 1e-3
    assert all(abs(before.final_state[i]) <= lim for i, lim in LIMITS.items())
    # the end row is the state that left the limits, at that physics step's time
    tr = res.trajectory
    assert tr.closed and tr.t[-1] == res.end_time and np.array_equal(tr.x[-1], res.final_state)
    assert tr.length == s // 500 + 2  # the control steps 0, 500, ... and the end row


def test_the_final_state_is_checked_against_the_limits_too():
    """A run whose state leaves its limits on its very last physics step is not completed."""
    s = _falling(2000).steps  # the first physics step whose state is beyond the limits
    res = _falling(s)  # the run ends at that state (t = duration)
    assert res.status == "diverged" and "exceeds the limit" in res.reason and res.end_time == s * 1e-3


def test_a_rate_limit_is_checked_between_control_steps():
    res = _falling(2000, limits={1: 3.0})  # |x2| (the lower pendulum's rate) beyond 3 rad/s
    assert res.status == "diverged" and res.reason.startswith("|x2|") and res.steps % 500 != 0
    assert abs(res.final_state[1]) > 3.0 and abs(_falling(res.steps - 1, limits={1: 3.0}).final_state[1]) <= 3.0


def test_without_limits_a_held_force_runs_to_the_end_between_control_steps():
    res = _falling(300, limits={})
    assert res.status == "completed" and res.trajectory.length == 1 + 1  # row 0 and the end row


def test_the_end_row_makes_max_abs_cover_the_final_state(cli, tmp_path, monkeypatch):
    """The issue's case: one control step a second. It ended "completed" with x5 = 48.9 against
    a limit of 10 (the state was checked only at control steps)."""
    import json

    for engine in ("python", "compiled"):
        monkeypatch.setenv("HSMC_MJ_ENGINE", engine)
        out = tmp_path / f"{engine}.json"
        res = cli("run", SCENARIOS / "paper_fig3.yaml", "--set", "timing.control_period=1", "--set", "timing.duration=1",
                  "--record", "none", "--json", out)
        assert res.returncode == 1, res.stdout + res.stderr  # an expectation failed (status: completed)
        m = json.loads(out.read_text())["metrics"]
        assert m["status"] == "diverged" and 0 < m["end_time"] < 1
        assert round(m["end_time"] / 1e-3) % 1000 != 0  # at a physics step, not a control step
        for k in range(1, 7):
            assert m[f"max_abs.x{k}"] >= m[f"final_abs.x{k}"], k
    assert json.loads((tmp_path / "python.json").read_text())["metrics"] == json.loads((tmp_path / "compiled.json").read_text())["metrics"]


def test_the_last_row_of_a_completed_run_is_its_state_at_the_end():
    rep = run_file(SCENARIOS / "paper_fig3.yaml", ["timing.duration=0.5", "timing.control_period=3e-3"])
    tr, res = rep.result.trajectory, rep.result
    assert res.status == "completed" and tr.closed
    # 500 steps, a control step every 3: rows at steps 0, 3, ..., 498 and the end row at 500
    assert tr.length == 167 + 1 and tr.t[-2] == 498e-3 and tr.t[-1] == 0.5 == res.end_time
    np.testing.assert_array_equal(tr.x[-1], res.final_state)
    for k in range(6):
        assert rep.metrics[f"max_abs.x{k + 1}"] >= rep.metrics[f"final_abs.x{k + 1}"]


def test_a_run_that_starts_beyond_its_limits_ends_on_its_initial_state():
    x0 = np.array([2.0, 0, 0, 0, 0, 0])  # the lower rod past horizontal
    res = Simulation(Plant.from_file(MODEL), Constant_u(5.0), Disturbance(3), x0, 1.0, 1e-3, limits=LIMITS,
                     engine="python").run()
    tr = res.trajectory
    assert res.status == "diverged" and res.end_time == 0.0 and res.reason.startswith("|x1| = 2")
    # no control step ran: the end row alone, no force applied yet
    assert tr.closed and tr.length == 1 and tr.t[0] == 0.0 and tr.u[0] == 0.0
    np.testing.assert_array_equal(tr.x[0], x0)


def _with_actuator(motor: str, tendon: str = "") -> Plant:
    """The paper's model with its motor replaced by ``motor`` (and a ``<tendon>`` block)."""
    import mujoco

    xml = MODEL.read_text().replace('<motor name="cart_force" joint="slide" gear="1"/>', motor)
    xml = xml.replace("  <actuator>", tendon + "\n  <actuator>")
    return Plant.from_model(mujoco.MjModel.from_xml_string(xml), MODEL)


def test_a_tendon_transmission_runs_in_python_as_the_joint_it_moves():
    """A motor on a fixed tendon of the slide (coefficient 2) is the joint motor of gear 2,
    reached through the other path of the one stepper: its moment arm is read from MuJoCo's
    actuator_moment at every control step (the compiled engine refuses it and says why)."""
    dist = PAPER_D()
    tendon = '  <tendon><fixed name="t"><joint joint="slide" coef="2"/></fixed></tendon>'
    by_tendon = _with_actuator('<motor name="cart_force" tendon="t" gear="1"/>', tendon)
    by_joint = _with_actuator('<motor name="cart_force" joint="slide" gear="2"/>')
    runs = []
    for plant in (by_tendon, by_joint):
        sim = Simulation(plant, paper_hsmc(dist.bound), dist, X0, 0.5, 1e-3, seed=5, engine="compiled")
        runs.append((sim.engine_choice(), sim.run()))
    (why, tendon_run), (how, joint_run) = runs
    assert why == ("python", "the actuator's moment arm depends on the state") and tendon_run.engine == "python"
    assert tendon_run.status == joint_run.status == "completed"
    np.testing.assert_allclose(tendon_run.trajectory.block, joint_run.trajectory.block, rtol=1e-12, atol=1e-12)
    assert np.max(np.abs(tendon_run.trajectory.u)) > 1.0  # the law acted through it


def test_both_engines_run_the_one_stepper():
    """The Python engine's loop and the compiled kernel are the same function's code (the
    stepper, its globals bound per engine), not two copies of the sequence."""
    from hsmc_mj.loop import kernel, stepper

    assert stepper.python_stepper().__code__ is stepper.closed_loop.__code__
    if kernel.available() is None:
        from hsmc_mj.compilable import compiled

        law = paper_hsmc(PAPER_D().bound).compiled_law().law
        assert kernel.load()(compiled(law)).py_func.__code__ is stepper.closed_loop.__code__


def test_an_interrupted_python_run_keeps_the_rows_the_stepper_counted():
    """Ctrl-C inside the Python engine's stepper (here: raised by the controller at its 40th
    call) ends the run interrupted with the 39 complete rows and the end row, not a traceback."""
    class Interrupting(Constant_u):
        calls = 0

        def compute(self, x, f, b):
            self.calls += 1
            if self.calls == 40:
                raise KeyboardInterrupt
            return 0.0

    res = Simulation(Plant.from_file(MODEL), Interrupting(), Disturbance(3), X0, 1.0, 1e-3, engine="python").run()
    tr = res.trajectory
    assert res.status == "interrupted" and res.reason.startswith("interrupted")
    assert tr.length == 39 + 1 and tr.closed and list(tr.t[:39]) == [k * 1e-3 for k in range(39)]
    assert res.end_time == 39e-3 and tr.t[-1] == res.end_time
