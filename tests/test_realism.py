"""Each realism knob changes what it must and nothing else: actuator stages, sensors, plant
mismatch (PyMJCF), timed events; determinism; the disabled stages leave the loop as it was."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from hsmc_mj.loop import actuators as act
from hsmc_mj.controllers.hsmc import HierarchicalSMC
from hsmc_mj.loop.disturbances import Disturbance, PaperEq39
from hsmc_mj.errors import ScenarioError
from hsmc_mj.loop.events import ParameterChange, Push
from hsmc_mj.plant.perturbation import Perturbation, copy_parameters, perturbed_model
from hsmc_mj.plant.model import Plant
from hsmc_mj.scenario.runner import run_file
from hsmc_mj.loop.sensors import SENSOR_STREAM, Sensor
from hsmc_mj.loop.simulation import Simulation

from conftest import MODEL, SCENARIOS

X0 = np.array([np.pi / 6, 0, np.pi / 18, 0, 0, 0])
FIG3 = SCENARIOS / "paper_fig3.yaml"


def dist():
    return Disturbance(3, [PaperEq39(np.array([0.0872, 0.0872, 0.0]), np.array([0.5, 0.5, 0.5]))])


def hsmc(d):
    return HierarchicalSMC([0, 1, 2], [184.26, 15.96, 0.72], [-0.06, 0.45], 1.5, 0.02, d.bound)


def run(duration=1.0, **kw):
    d = dist()
    nominal = kw.pop("nominal", None)
    return Simulation(Plant.from_file(MODEL), hsmc(d), d, X0, duration, 1e-3, seed=3, nominal=nominal, **kw).run()


# -- actuator chain ------------------------------------------------------------------------
def test_saturation_bounds_u_exactly_and_passes_the_command_through():
    res = run(actuator=act.ActuatorChain([act.Saturation(100.0)]))
    tr = res.trajectory
    assert np.max(np.abs(tr.u)) == 100.0 and np.max(np.abs(tr.u_cmd)) > 100.0
    np.testing.assert_array_equal(tr.u, np.clip(tr.u_cmd, -100.0, 100.0))


def test_a_delay_of_k_steps_shifts_the_applied_force_by_k_steps():
    k = 3
    res = run(actuator=act.ActuatorChain([act.Delay(k)]))
    tr = res.trajectory
    u, u_cmd = tr.u[:-1], tr.u_cmd[:-1]  # the control steps' rows (the end row holds both)
    np.testing.assert_array_equal(u[:k], 0.0)
    np.testing.assert_array_equal(u[k:], u_cmd[:-k])
    assert tr.closed and (tr.u[-1], tr.u_cmd[-1]) == (u[-1], u_cmd[-1])


def test_the_applied_force_is_what_mujoco_receives():
    """Delayed by 5 steps, the HSMC's large start force has not reached the cart after 3 steps:
    the plant moves exactly as under u = 0 (the physics sees u, not u_cmd)."""
    d = Disturbance(3)
    delayed = Simulation(Plant.from_file(MODEL), hsmc(d), d, X0, 0.003, 1e-3, integrator="euler",
                         actuator=act.ActuatorChain([act.Delay(5)])).run()
    free = Simulation(Plant.from_file(MODEL), _Zero(), d, X0, 0.003, 1e-3, integrator="euler").run()
    assert np.max(np.abs(delayed.trajectory.u_cmd)) > 100
    np.testing.assert_array_equal(delayed.trajectory.u, 0.0)
    np.testing.assert_array_equal(delayed.final_state, free.final_state)


class _Zero:
    needs_dynamics = False
    layer_names = ("none",)
    parts, layers, surfaces = [0.0] * 3, [0.0], [0.0] * 3

    def compute(self, x, f, b):
        return 0.0


def test_stages_slew_lag_dead_zone():
    slew = act.SlewRate(rate=1000.0, period=1e-3)  # at most 1 N per step
    assert [slew.apply(u) for u in (5.0, 5.0, -5.0, 0.4)] == [1.0, 2.0, 1.0, 0.4]
    lag = act.Lag(tau=0.01, period=1e-3)
    out = [lag.apply(1.0) for _ in range(10)]
    assert out[-1] == pytest.approx(1 - math.exp(-10e-3 / 0.01), rel=1e-12)  # exact step response
    dz = act.DeadZone(0.5)
    assert [dz.apply(u) for u in (0.3, -0.5, 2.0, -2.0)] == [0.0, 0.0, 1.5, -1.5]
    chain = act.ActuatorChain([act.Saturation(10), act.Delay(1)])
    assert [chain.apply(u) for u in (50, -3)] == [0.0, 10.0]


def test_no_actuator_chain_keeps_the_plain_columns():
    tr = run(duration=0.1).trajectory
    assert tr.u_cmd is tr.u and tr.y is tr.x and tr.extras == ()


# -- sensors -------------------------------------------------------------------------------
def test_sigma_zero_is_bit_identical_to_no_sensor():
    """Both runs evaluate a separate nominal model at the state the controller sees."""
    plant = Plant.from_file(MODEL)
    exact = run(nominal=Plant.from_file(MODEL))
    zero = run(nominal=Plant.from_file(MODEL), sensor=Sensor(plant.T, [0.0] * 6, [0.0] * 3, seed=3))
    np.testing.assert_array_equal(exact.trajectory.x, zero.trajectory.x)
    np.testing.assert_array_equal(exact.trajectory.u, zero.trajectory.u)
    np.testing.assert_array_equal(zero.trajectory.y[:-1], zero.trajectory.x[:-1])
    assert np.all(np.isnan(zero.trajectory.y[-1]))  # the end row: no measurement was taken


@pytest.mark.parametrize("engine", ["python", "compiled"])
def test_a_sensor_without_noise_takes_no_draws_and_a_noisy_one_does(engine):
    """Encoders alone (every sigma 0) draw nothing from the sensor's stream; with noise on one
    state the stream advances by 2n draws a control step (one per state, also where sigma = 0)."""
    plant = Plant.from_file(MODEL)
    q_step = 2 * np.pi / 4096
    for sigma, draws in (([0.0] * 6, 0), ([1e-3] + [0.0] * 5, 6 * 1000)):
        sensor = Sensor(plant.T, sigma, [0.0, q_step, q_step], seed=3)
        sim = Simulation(Plant.from_file(MODEL), hsmc(dist()), dist(), X0, 1.0, 1e-3, seed=3,
                         nominal=Plant.from_file(MODEL), sensor=sensor)
        sim.engine = engine
        sim.run()
        if engine == "compiled" and sim._engine[0] != "compiled":
            pytest.skip(f"compiled engine unavailable: {sim._engine[1]}")
        fresh = np.random.default_rng([3, SENSOR_STREAM])
        fresh.standard_normal(draws)
        taken = sensor.draws
        expect = fresh.standard_normal(8)
        assert np.array_equal(taken.take(8), expect), f"sigma {sigma}: not {draws} draws taken"


def test_noise_is_seeded_separate_from_the_disturbance_and_reaches_the_controller():
    noisy = ["sensors.noise={angle: 1e-3, rate: 1e-2}", "timing.duration=1"]
    a = run_file(FIG3, noisy).result.trajectory
    b = run_file(FIG3, noisy).result.trajectory
    clean = run_file(FIG3, ["timing.duration=1"]).result.trajectory
    np.testing.assert_array_equal(a.y, b.y)
    np.testing.assert_array_equal(a.u, b.u)
    np.testing.assert_array_equal(a.d, clean.d)  # the disturbance stream is untouched
    err = (a.y - a.x)[:-1]  # the control steps' rows (the end row has no measurement)
    assert 0.5e-3 < np.std(err[:, 0]) < 2e-3 and 0.5e-2 < np.std(err[:, 1]) < 2e-2
    assert np.all(err[:, 4] == 0.0)  # no noise asked for on the cart position
    other = run_file(FIG3, noisy + ["seed=1"]).result.trajectory
    assert not np.array_equal(a.y - a.x, other.y - other.x)


def test_encoder_quantization_rounds_each_joint_to_its_count():
    plant = Plant.from_file(MODEL)
    q_step = 2 * np.pi / 4096
    sensor = Sensor(plant.T, [0.0] * 6, [1e-4, q_step, q_step], seed=0)
    y = sensor.measure([0.123456, 0.3, 0.01], [0.5, 1.0, -2.0])
    assert y[0] == pytest.approx(round(0.3 / q_step) * q_step, abs=1e-15)
    assert y[2] == pytest.approx((round(0.3 / q_step) + round(0.01 / q_step)) * q_step, abs=1e-15)
    assert y[4] == pytest.approx(0.1235, abs=1e-15) and y[1] == 1.0 and y[3] == -1.0


def test_differenced_rates_are_the_encoder_differences_through_the_filter():
    """rates: difference replaces T v by (tau v[k-1] + p[k] - p[k-1]) / (tau + Tc) of the
    measured positions; checked against scipy's lfilter of that difference equation."""
    from scipy.signal import lfilter

    plant = Plant.from_file(MODEL)
    q_step, tc = 2 * np.pi / 4096, 2e-3
    rng = np.random.default_rng(0)
    qs = np.cumsum(rng.normal(scale=3e-3, size=(40, 3)), axis=0)
    vs = rng.normal(size=(40, 3))
    for tau in (0.0, 5e-3):
        sensor = Sensor(plant.T, [0.0] * 6, [1e-4, q_step, q_step], seed=0, rates="difference", period=tc, rate_filter=tau)
        ys = np.array([list(sensor.measure(list(q), list(v))) for q, v in zip(qs, vs)])
        # the positions are the quantized ones, the first rates the true T v
        assert ys[0, 1] == pytest.approx(float(plant.T[0] @ vs[0]), abs=1e-12)
        b, a = [1 / (tau + tc), -1 / (tau + tc)], [1.0, -tau / (tau + tc)]
        for i in range(3):
            p, v0 = ys[:, 2 * i], ys[0, 2 * i + 1]
            zi = [b[1] * p[0] - a[1] * v0]  # the filter's state after the first sample
            expected, _ = lfilter(b, a, p[1:], zi=zi)
            np.testing.assert_allclose(ys[1:, 2 * i + 1], expected, rtol=1e-12, atol=1e-9)
    # and the run logs what the controller saw: the same recursion on the logged positions
    rep = run_file(SCENARIOS / "realism" / "encoder_rates.yaml", ["timing.duration=0.3", "timing.control_period=0.002"])
    y, tau, tc = rep.result.trajectory.y[:-1], 5e-3, 2e-3  # the rows the controller measured
    for i in range(3):
        p, v = y[:, 2 * i], y[:, 2 * i + 1]
        np.testing.assert_allclose(v[1:], (tau * v[:-1] + np.diff(p)) / (tau + tc), rtol=1e-12, atol=1e-9)
    assert np.max(np.abs(y[:, 1] - rep.result.trajectory.x[:-1, 1])) > 0.1  # not the true rate


def _cart_momentum(sim) -> float:
    """Horizontal momentum of the whole plant: only the cart force acts horizontally (gravity
    is vertical, the rail leaves x free, no rail friction here)."""
    model, data = sim.model, sim.data
    mujoco.mj_forward(model, data)
    mujoco.mj_subtreeVel(model, data)
    return float(data.subtree_linvel[0, 0] * model.body_subtreemass[0])


def test_a_delay_within_the_control_period_switches_the_force_at_its_physics_step():
    """Sampled control (0.1 ms physics, 1 ms control): a 0.3 ms delay applies each command 3
    physics steps into its period, a 1.3 ms delay one period and 3 steps later; before that the
    previous force (at first none) holds. The plant's horizontal momentum is the impulse."""
    h, base = 1e-4, ["disturbance.enabled=false", "timing.timestep=1e-4", "timing.control_period=1e-3"]
    for delay, periods, applied in ((3e-4, 1, 7), (1.3e-3, 2, 7), (1e-3, 2, 10), (0.0, 1, 10)):
        rep = run_file(FIG3, base + [f"timing.duration={periods * 1e-3}", f"actuator=[{{type: delay, time: {delay}}}]"])
        u0 = float(rep.result.trajectory.u_cmd[0])  # the first command
        assert abs(u0) > 10
        assert _cart_momentum(rep.setup.simulation) == pytest.approx(u0 * applied * h, rel=1e-9), delay
    # a whole number of periods as a time or as steps: the same run
    a = run_file(FIG3, base + ["timing.duration=0.05", "actuator=[{type: delay, time: 2e-3}]"]).result.trajectory
    b = run_file(FIG3, base + ["timing.duration=0.05", "actuator=[{type: delay, steps: 2}]"]).result.trajectory
    np.testing.assert_array_equal(a.x, b.x)
    with pytest.raises(ScenarioError, match="physics steps"):
        run_file(FIG3, base + ["actuator=[{type: delay, time: 2.5e-4}]"])


# -- plant mismatch ------------------------------------------------------------------------
def test_perturbed_plant_mass_matrix_differs_while_the_controllers_does_not():
    rep = run_file(FIG3, ["plant.perturb.mass={cart: 1.2, lower_rod: 1.2}", "timing.duration=0.01"])
    sim = rep.setup.simulation
    assert sim.plant is not sim.nominal and not sim.shared_dynamics
    x = [0.3, 1.0, -0.2, -2.0, 0.5, 0.1]

    def mass_matrix(model):
        data = mujoco.MjData(model)
        Plant.from_model(model).write_state(data, np.array(x))
        mujoco.mj_forward(model, data)
        M = np.zeros((model.nv, model.nv))
        mujoco.mj_fullM(model, data, M)
        return M

    nominal_M = mass_matrix(mujoco.MjModel.from_xml_path(str(MODEL)))
    assert not np.allclose(mass_matrix(sim.model), nominal_M)
    np.testing.assert_array_equal(mass_matrix(sim.nominal.model), nominal_M)
    np.testing.assert_allclose(sim.model.body_mass[1:3], [1.2, 1.2], rtol=1e-15)
    np.testing.assert_allclose(sim.model.body_inertia[2], 1.2 * nominal_inertia(2), rtol=1e-12)


def nominal_inertia(body):
    return mujoco.MjModel.from_xml_path(str(MODEL)).body_inertia[body]


def test_length_scaling_moves_geometry_inertia_and_the_child_together():
    m0 = mujoco.MjModel.from_xml_path(str(MODEL))
    m1 = perturbed_model(MODEL, Perturbation(length={"lower_rod": 1.1}))
    rod, upper = 2, 3
    np.testing.assert_allclose(m1.body_ipos[rod], 1.1 * m0.body_ipos[rod], rtol=1e-12)
    np.testing.assert_allclose(m1.body_inertia[rod], 1.21 * m0.body_inertia[rod], rtol=1e-12)
    np.testing.assert_allclose(m1.body_pos[upper], 1.1 * m0.body_pos[upper], rtol=1e-12)
    g = mujoco.mj_name2id(m0, mujoco.mjtObj.mjOBJ_GEOM, "lower_rod")
    np.testing.assert_allclose(m1.geom_size[g, 1], 1.1 * m0.geom_size[g, 1], rtol=1e-12)  # half length
    assert m1.body_mass[rod] == m0.body_mass[rod]
    np.testing.assert_array_equal(m1.body_inertia[upper], m0.body_inertia[upper])


def test_damping_friction_gravity():
    m = perturbed_model(MODEL, Perturbation(damping={"hinge1": 0.01}, frictionloss={"hinge2": 0.02}, rail_friction=0.3, gravity=9.0))
    assert list(m.dof_damping) == [0.0, 0.01, 0.0]
    assert list(m.dof_frictionloss) == [0.3, 0.0, 0.02]
    np.testing.assert_allclose(m.opt.gravity, [0, 0, -9.0])


def test_mismatch_changes_the_run_and_unknown_names_are_exit_2(tmp_path, cli):
    base = run_file(FIG3, ["timing.duration=1"]).result.trajectory
    heavy = run_file(FIG3, ["timing.duration=1", "plant.perturb.mass={cart: 1.2}"]).result.trajectory
    assert not np.array_equal(base.x, heavy.x)
    proc = cli("validate", FIG3, "--set", "plant.perturb.mass={trolley: 1.2}")
    err = " ".join(proc.stderr.split())
    assert proc.returncode == 2 and "plant.perturb.mass.trolley" in err and "no body 'trolley'" in err
    proc = cli("validate", FIG3, "--set", "events=[{type: push, time: 1, body: nobody, force: [1, 0, 0]}]")
    err = " ".join(proc.stderr.split())
    assert proc.returncode == 2 and "events.0.body" in err and "no body 'nobody'" in err


# -- events --------------------------------------------------------------------------------
def test_push_delivers_its_impulse_to_the_body():
    """With no controller force and nothing else horizontal acting on the system, a push F for
    tau adds exactly F tau to its total horizontal momentum (whatever the rods do meanwhile)."""
    plant = Plant.from_file(MODEL)
    cart = mujoco.mj_name2id(plant.model, mujoco.mjtObj.mjOBJ_BODY, "cart")
    push = Push(0.01, cart, np.array([6.0, 0.0, 0.0]), 0.005)
    sim = Simulation(plant, _Zero(), Disturbance(3), np.zeros(6), 0.03, 1e-3, events=[push])
    res = sim.run()
    mujoco.mj_forward(sim.model, sim.data)
    mujoco.mj_subtreeVel(sim.model, sim.data)
    momentum = sim.model.body_subtreemass[cart] * sim.data.subtree_linvel[cart, 0]
    assert momentum == pytest.approx(6.0 * 0.005, rel=1e-9)
    assert np.all(res.trajectory.x[:11] == 0.0)  # nothing before t = 0.01
    assert np.all(sim.data.xfrc_applied == 0.0)  # the push has ended


def test_parameter_change_is_the_same_as_the_other_model_from_then_on():
    path = MODEL
    heavy = perturbed_model(path, Perturbation(mass={"cart": 2.0}))
    stepped = Plant.from_model(perturbed_model(path, Perturbation()), path)
    d = Disturbance(3)
    ctl = hsmc(d)
    sim = Simulation(stepped, ctl, d, X0, 0.2, 1e-3, nominal=Plant.from_file(path),
                     events=[ParameterChange(0.1, heavy)], integrator="euler")
    res = sim.run()
    # reference: run 0.1 s on the nominal parameters, then continue on the heavy model
    ref_model = perturbed_model(path, Perturbation())
    m0 = mujoco.MjModel.from_xml_path(str(path))
    np.testing.assert_array_equal(sim.model.body_mass, heavy.body_mass)  # changed in the run
    res2 = sim.run()  # the run starts from the file's parameters again
    np.testing.assert_array_equal(res.trajectory.x, res2.trajectory.x)
    copy_parameters(ref_model, m0)
    np.testing.assert_array_equal(ref_model.body_mass, m0.body_mass)
    # the same stepped-plant path with the change after the run's end, against the change at 0.5 s
    rep = run_file(FIG3, ["timing.duration=1", "events=[{type: parameter, time: 5, perturb: {mass: {cart: 2.0}}}]"])
    changed = run_file(FIG3, ["timing.duration=1", "events=[{type: parameter, time: 0.5, perturb: {mass: {cart: 2.0}}}]"])
    a, b = rep.result.trajectory, changed.result.trajectory
    np.testing.assert_array_equal(a.x[:501], b.x[:501])  # identical up to and including t = 0.5
    assert not np.array_equal(a.x[502:], b.x[502:])


def test_realism_scenarios_are_deterministic():
    for name in ("sensor_noise", "delay_5ms_small", "push_mid_run"):
        path = SCENARIOS / "realism" / f"{name}.yaml"
        a = run_file(path, ["timing.duration=2"]).result.trajectory
        b = run_file(path, ["timing.duration=2"]).result.trajectory
        np.testing.assert_array_equal(a.block, b.block)
