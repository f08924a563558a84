"""The class, not one plant: the n = 2 and n = 4 models against an analytic Lagrangian model,
the PyMJCF generator, HSMC gains from a pole-placement surface, and the model errors (exit 2)."""

from __future__ import annotations

import numpy as np
import pytest

from hsmc_mj.controllers.hsmc import gains_from_surface, layer_weights
from hsmc_mj.controllers.single_layer import ackermann_surface
from hsmc_mj.plant.dynamics import Dynamics, linearize
from hsmc_mj.plant.models_gen import SHIPPED, cart_pendulum
from hsmc_mj.plant.model import Plant
from hsmc_mj.scenario.runner import run_file

import mujoco

from conftest import DATA, MODEL, ROOT, SCENARIOS

G = 9.81


def analytic_fb(x, masses, lengths, M=1.0, g=G):
    """f, b of a cart with k serial thin uniform rods (full length l_i, centre of mass at l_i/2,
    I_i = m_i l_i^2 / 12), in the paper's coordinates (absolute angles theta_1..theta_k, cart x).

    From the Lagrangian with beta_j = l_j (m_j/2 + sum_{i>j} m_i):
      D_jj = l_j^2 (m_j/3 + sum_{i>j} m_i),  D_jk = l_j beta_k cos(theta_j - theta_k) (j < k),
      D_jx = beta_j cos theta_j,  D_xx = M + sum m_i,
      h_j = sum_k D_jk|cos->sin theta_k'^2 - g beta_j sin theta_j,  h_x = -sum_j beta_j sin theta_j theta_j'^2,
    and D q'' + h = (0, ..., 0, u): f = -D^-1 h, b = D^-1 e_x.
    """
    k = len(masses)
    th, w = np.asarray(x[0 : 2 * k : 2]), np.asarray(x[1 : 2 * k : 2])
    m, l = np.asarray(masses, float), np.asarray(lengths, float)
    above = np.array([m[j + 1 :].sum() for j in range(k)])
    beta = l * (m / 2 + above)
    D = np.zeros((k + 1, k + 1))
    h = np.zeros(k + 1)
    for j in range(k):
        D[j, j] = l[j] ** 2 * (m[j] / 3 + above[j])
        D[j, k] = D[k, j] = beta[j] * np.cos(th[j])
        h[j] = -g * beta[j] * np.sin(th[j])
        for i in range(k):
            if i != j:
                a = l[min(i, j)] * beta[max(i, j)]
                D[j, i] = a * np.cos(th[j] - th[i])
                h[j] += a * np.sin(th[j] - th[i]) * w[i] ** 2
        h[k] -= beta[j] * np.sin(th[j]) * w[j] ** 2
    D[k, k] = M + m.sum()
    e = np.zeros(k + 1)
    e[k] = 1.0
    return -np.linalg.solve(D, h), np.linalg.solve(D, e)


def test_the_analytic_model_reproduces_the_check_values_for_n_3():
    """The general formula is the n = 3 model of docs/paper-model.md ("Analytic model"), at its
    "Check values" (independently established)."""
    f, b = analytic_fb([np.pi / 6, 0, np.pi / 18, 0, 0, 0], [1, 1], [0.1, 0.1])
    np.testing.assert_allclose(f, [127.29, -95.63, -3.942], rtol=1e-3)
    np.testing.assert_allclose(b, [-5.2194, -1.1955, 0.5790], rtol=1e-4)
    f, b = analytic_fb([0.3, 1, -0.2, -2, 0.5, 0.1], [1, 1], [0.1, 0.1])
    np.testing.assert_allclose(f, [103.84, -121.48, -2.9742], rtol=1e-3)
    np.testing.assert_allclose(b, [-7.1508, -0.6694, 0.6858], rtol=1e-4)


@pytest.mark.parametrize("name, links", [("cart_pendulum.xml", 1), ("cart_double_pendulum.xml", 2), ("cart_triple_pendulum.xml", 3)])
def test_model_f_b_equal_the_analytic_lagrangian_model(name, links):
    plant = Plant.from_file(ROOT / "models" / name)
    assert plant.n == links + 1 and plant.kinds == ("angle",) * links + ("position",)
    dyn = Dynamics(plant)
    rng = np.random.default_rng(links)
    for _ in range(100):
        x = rng.uniform(-1, 1, 2 * plant.n) * np.tile([1.2, 3.0], plant.n)
        f, b = dyn.at_state(x)
        f_ref, b_ref = analytic_fb(x, [1.0] * links, [0.1] * links)
        scale_f = np.max(np.abs(f_ref))
        np.testing.assert_allclose(f, f_ref, rtol=1e-9, atol=1e-9 * scale_f)
        np.testing.assert_allclose(b, b_ref, rtol=1e-9, atol=1e-12)


def test_generator_with_other_masses_and_lengths_matches_the_analytic_model():
    masses, lengths = [0.7, 1.3, 0.4], [0.2, 0.15, 0.1]
    model = mujoco.MjModel.from_xml_string(cart_pendulum(3, masses, lengths, cart_mass=2.5).to_xml_string())
    dyn = Dynamics(Plant.from_model(model))
    x = np.array([0.3, -1.0, -0.2, 2.0, 0.5, 0.7, 0.1, -0.4])
    f, b = dyn.at_state(x)
    f_ref, b_ref = analytic_fb(x, masses, lengths, M=2.5)
    np.testing.assert_allclose(f, f_ref, rtol=1e-9)
    np.testing.assert_allclose(b, b_ref, rtol=1e-9)


def test_generated_two_rod_model_is_the_papers_plant():
    generated = Plant.from_model(mujoco.MjModel.from_xml_string(cart_pendulum(2).to_xml_string()))
    paper = Plant.from_file(MODEL)
    assert generated.names == paper.names
    np.testing.assert_array_equal(generated.T, paper.T)
    x = np.array([0.3, 1, -0.2, -2, 0.5, 0.1])
    for a, b in zip(Dynamics(generated).at_state(x), Dynamics(paper).at_state(x)):
        np.testing.assert_allclose(a, b, rtol=1e-12)


@pytest.mark.parametrize("name, links", list(SHIPPED.items()))
def test_shipped_models_are_what_the_generator_writes(name, links):
    shipped = mujoco.MjModel.from_xml_path(str(ROOT / "models" / name))
    fresh = mujoco.MjModel.from_xml_string(cart_pendulum(links, model_name=name[:-4]).to_xml_string())
    for field in ("body_mass", "body_inertia", "body_ipos", "body_pos", "jnt_type", "numeric_data"):
        np.testing.assert_array_equal(getattr(shipped, field), getattr(fresh, field))


def test_paper_slopes_are_ratios_of_the_eq40_surface():
    """c_r = C_{2i-1}/C_{2i}: eq. (40)'s C gives the paper's c (184.26, 15.96, 0.72) to its
    printed digits, and lambda_1 = C_2/C_4 is the paper's a1 = -0.06."""
    C = [-2.2296, -0.0121, 3.1639, 0.1982, 0.2026, 0.2813]
    c, lambdas = gains_from_surface(C, [0, 1, 2])
    np.testing.assert_allclose(c, [184.26, 15.96, 0.72], rtol=3e-3)
    assert lambdas[0] == pytest.approx(-0.06, abs=2e-3)
    # the weights reproduce C's rate coefficients: S_n = C x / C_6
    np.testing.assert_allclose(layer_weights(lambdas), np.array(C[1::2]) / C[5], rtol=1e-12)


@pytest.mark.parametrize("scenario, c_ref, lambdas_ref", [
    ("cart_pendulum_hsmc.yaml", [11.5867, 3.3333], [0.1321]),
    ("cart_triple_pendulum_hsmc.yaml", [105.0544, 36.9481, 19.729, 0.6166], [-0.1179, -0.7565, 4.3084]),
])
def test_hsmc_gains_from_poles_and_the_runs(scenario, c_ref, lambdas_ref):
    rep = run_file(SCENARIOS / scenario)
    ctl = rep.setup.simulation.controller
    np.testing.assert_allclose(ctl.c, c_ref, rtol=1e-4)
    np.testing.assert_allclose(ctl.lambdas, lambdas_ref, rtol=1e-3)
    # the last layer is the pole-placement surface (up to scale): S_n = C x / C_2n
    plant = rep.setup.nominal_plant
    A, B = linearize(Dynamics(plant))
    C = ackermann_surface(A, B, rep.setup.scenario.controller.poles)
    x = np.random.default_rng(0).normal(size=2 * plant.n)
    f, b = Dynamics(plant).at_state(x)
    ctl.compute(list(x), f, b)
    assert ctl.layers[-1] == pytest.approx(C @ x / C[-1], rel=1e-9)
    assert rep.passed and rep.result.status == "completed"


def _invalid(cli, path, key, *fragments):
    for command in ("validate", "run"):
        proc = cli(command, path)
        err = " ".join(proc.stderr.split())
        assert proc.returncode == 2, (command, proc.stdout, proc.stderr)
        assert "Traceback" not in proc.stderr + proc.stdout
        assert str(path) in err and key in err, err
        for fragment in fragments:
            assert fragment in err, (fragment, err)


def test_more_than_one_actuator_is_exit_2(tmp_path, cli):
    path = tmp_path / "two.yaml"
    path.write_text(f"plant: {{model: {DATA / 'two_actuators.xml'}}}\ninitial_state: [0, 0, 0, 0]\n")
    _invalid(cli, path, "plant.model", "2 actuators", "exactly one")


def test_b_vanishing_at_the_origin_is_exit_2(cli):
    _invalid(cli, DATA / "decoupled.yaml", "plant.model", "b_i vanishes at the origin", "['pendulum']")


@pytest.mark.parametrize("mapping, fragment", [
    ("[[0, 1], [1, 0]]", "must be 3x3 and cover every joint"),
    ("[[0, 1, 0], [0, 2, 0], [1, 0, 0]]", "singular"),
])
def test_a_map_that_does_not_cover_the_joints_is_exit_2(tmp_path, cli, mapping, fragment):
    path = tmp_path / "map.yaml"
    path.write_text(f"plant: {{model: {MODEL}, coordinate_map: {mapping}}}\n")
    _invalid(cli, path, "plant.coordinate_map", fragment)


def test_any_one_input_mjcf_with_its_map_in_the_scenario(tmp_path):
    """A model without <custom> data works when the scenario gives names and the map."""
    xml = cart_pendulum(1).to_xml_string()
    model_path = tmp_path / "bare.xml"
    root = mujoco.MjModel.from_xml_string(xml)
    spec = mujoco.MjSpec.from_string(xml)
    for item in list(spec.texts) + list(spec.numerics):
        spec.delete(item)
    model_path.write_text(spec.to_xml())
    assert mujoco.MjModel.from_xml_path(str(model_path)).nnumeric == 0 and root.nnumeric == 1
    scenario = tmp_path / "bare.yaml"
    scenario.write_text(
        "plant: {model: bare.xml, coordinates: [cart, rod], coordinate_map: [[1, 0], [0, 1]]}\n"
        "initial_state: [0, 0, 0.2, 0]\n"
        "controller: {type: hsmc, ordering: [rod, cart], poles: [-10, -5+5j, -5-5j]}\n"
        "disturbance: {enabled: false}\ntiming: {duration: 5}\n"
    )
    rep = run_file(scenario)
    assert rep.result.status == "completed" and abs(rep.result.final_state[2]) < 1e-3
