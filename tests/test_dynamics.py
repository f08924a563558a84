"""f and b from MuJoCo against the analytic Lagrangian model; the linearization at the origin.

The reference values are those of docs/paper-model.md: the model of its section "Analytic model",
the f, b of "Check values" and the coefficients of "Linearization at the origin".
"""

from __future__ import annotations

import numpy as np
import pytest

from hsmc_mj.plant.dynamics import Dynamics, linearize
from hsmc_mj.plant.model import Plant

from conftest import MODEL

M_CART, M1, M2, L1, L2, G = 1.0, 1.0, 1.0, 0.1, 0.1, 9.81


def analytic_fb(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """D(q) q'' + h(q, q') = (0, 0, u) with q = (x1, x3, x5), thin uniform rods of full length l
    (docs/paper-model.md, "Analytic model")."""
    x1, x2, x3, x4 = x[0], x[1], x[2], x[3]
    D = np.array(
        [
            [(M1 / 3 + M2) * L1**2, 0.5 * M2 * L1 * L2 * np.cos(x1 - x3), (M1 / 2 + M2) * L1 * np.cos(x1)],
            [0.5 * M2 * L1 * L2 * np.cos(x1 - x3), M2 * L2**2 / 3, 0.5 * M2 * L2 * np.cos(x3)],
            [(M1 / 2 + M2) * L1 * np.cos(x1), 0.5 * M2 * L2 * np.cos(x3), M_CART + M1 + M2],
        ]
    )
    h = np.array(
        [
            0.5 * M2 * L1 * L2 * x4**2 * np.sin(x1 - x3) - (M1 / 2 + M2) * G * L1 * np.sin(x1),
            -0.5 * M2 * L1 * L2 * x2**2 * np.sin(x1 - x3) - 0.5 * M2 * G * L2 * np.sin(x3),
            -(M1 / 2 + M2) * L1 * x2**2 * np.sin(x1) - 0.5 * M2 * L2 * x4**2 * np.sin(x3),
        ]
    )
    return -np.linalg.solve(D, h), np.linalg.solve(D, np.array([0.0, 0.0, 1.0]))


@pytest.fixture(scope="module")
def dynamics() -> Dynamics:
    return Dynamics(Plant.from_file(MODEL))


def test_model_declares_the_paper_coordinates(dynamics):
    plant = dynamics.plant
    assert plant.names == ("lower", "upper", "cart")
    assert plant.kinds == ("angle", "angle", "position")
    # x3 is the upper rod's absolute angle: hinge1 + hinge2
    np.testing.assert_array_equal(plant.T, [[0, 1, 0], [0, 1, 1], [1, 0, 0]])


def test_positive_angles_lean_toward_plus_x(dynamics):
    """docs/paper-model.md, "Coordinates and signs": at x1 = x3 = 0.2 the upper rod's hinge is at
    l sin 0.2 and its centre of mass at 1.5 l sin 0.2 (x = 0.0298 m); u > 0 accelerates the cart
    toward +x and tips the lower rod back."""
    import mujoco

    plant = dynamics.plant
    data = mujoco.MjData(plant.model)
    plant.write_state(data, [0.2, 0, 0.2, 0, 0, 0])
    mujoco.mj_forward(plant.model, data)
    np.testing.assert_allclose(data.qpos, [0, 0.2, 0], atol=1e-15)  # hinge2 is relative: 0
    upper = plant.model.body("upper_rod").id
    np.testing.assert_allclose(data.xpos[upper][[0, 2]], [L1 * np.sin(0.2), L1 * np.cos(0.2)], rtol=1e-12)
    np.testing.assert_allclose(data.xipos[upper][0], 1.5 * L1 * np.sin(0.2), rtol=1e-12)
    assert round(data.xipos[upper][0], 4) == 0.0298
    _, b = dynamics.at_state(np.zeros(6))
    assert b[2] > 0 and b[0] < 0


def test_model_mass_properties_are_the_papers():
    model = Plant.from_file(MODEL).model
    np.testing.assert_allclose(model.body_mass[1:], [1.0, 1.0, 1.0])
    np.testing.assert_allclose(model.body_inertia[2:, :2], 1.0 * 0.1**2 / 12)
    np.testing.assert_allclose(model.body_ipos[2:, 2], 0.05)
    assert np.all(model.geom_contype == 0) and np.all(model.geom_conaffinity == 0)
    assert np.all(model.dof_damping == 0) and np.all(model.dof_frictionloss == 0)


# docs/paper-model.md, "Check values", as printed there (strings: the printed digits matter)
CHECK_VALUES = [
    (np.zeros(6), ("0", "0", "0"), ("-10", "3.3333", "0.7778")),
    ((np.pi / 6, 0, np.pi / 18, 0, 0, 0), ("127.29", "-95.63", "-3.942"), ("-5.2194", "-1.1955", "0.5790")),
    ((0.3, 1, -0.2, -2, 0.5, 0.1), ("103.84", "-121.48", "-2.9742"), ("-7.1508", "-0.6694", "0.6858")),
]


def assert_rounds_to(values, printed):
    """Each value rounds to its printed decimal string: |value - printed| <= half a unit in the
    last printed place (an integer string, such as "-10" or "0", is held to 1e-12)."""
    for value, text in zip(values, printed):
        decimals = len(text.split(".")[1]) if "." in text else None
        tol = 0.5 * 10.0 ** -decimals if decimals is not None else 1e-12
        assert abs(value - float(text)) <= tol, (value, text)


@pytest.mark.parametrize("x, f_ref, b_ref", CHECK_VALUES)
def test_check_values_of_docs_paper_model(dynamics, x, f_ref, b_ref):
    f, b = dynamics.at_state(np.asarray(x, dtype=float))
    assert_rounds_to(f, f_ref)
    assert_rounds_to(b, b_ref)


@pytest.mark.parametrize("x, f_ref, b_ref", CHECK_VALUES)
def test_analytic_model_gives_the_check_values(x, f_ref, b_ref):
    """The check values belong to the analytic model as written, not only to MuJoCo's."""
    f, b = analytic_fb(np.asarray(x, dtype=float))
    assert_rounds_to(f, f_ref)
    assert_rounds_to(b, b_ref)


def test_f_and_b_equal_the_analytic_model_at_random_states(dynamics):
    rng = np.random.default_rng(12345)
    for _ in range(200):
        x = rng.uniform([-1.2, -8, -1.2, -8, -2, -3], [1.2, 8, 1.2, 8, 2, 3])
        f, b = dynamics.at_state(x)
        f_ref, b_ref = analytic_fb(x)
        np.testing.assert_allclose(f, f_ref, rtol=1e-9, atol=1e-9 * np.max(np.abs(f_ref)))
        np.testing.assert_allclose(b, b_ref, rtol=1e-9)


def test_f_from_stepped_data_equals_f_at_state(dynamics):
    """The shared path (reading the plant's own mj_step1 results) is the same function."""
    import mujoco

    plant = dynamics.plant
    data = mujoco.MjData(plant.model)
    x = np.array([0.4, -1.0, 0.1, 2.0, 0.3, -0.5])
    plant.write_state(data, x)
    mujoco.mj_step1(plant.model, data)
    other = Dynamics(plant)
    f1, b1 = (v.copy() for v in dynamics.from_data(data))
    f2, b2 = other.at_state(x)
    np.testing.assert_allclose(f1, f2, rtol=1e-14, atol=1e-12)
    np.testing.assert_allclose(b1, b2, rtol=1e-14)


def test_linearization_at_the_origin_equals_docs_paper_model(dynamics):
    """docs/paper-model.md, "Linearization at the origin": x2' = 441.45 x1 - 147.15 x3 - 10 u,
    x4' = -441.45 x1 + 343.35 x3 + 3.3333 u, x6' = -14.715 x1 + 1.635 x3 + 0.7778 u (exact
    decimals: the finite differences agree to 1e-6)."""
    A, B = linearize(dynamics)
    expected_rows = {
        1: [441.45, 0, -147.15, 0, 0, 0],
        3: [-441.45, 0, 343.35, 0, 0, 0],
        5: [-14.715, 0, 1.635, 0, 0, 0],
    }
    for i, row in expected_rows.items():
        np.testing.assert_allclose(A[i], row, rtol=1e-6, atol=1e-6)
    for i in (0, 2, 4):
        assert A[i, i + 1] == 1 and np.count_nonzero(A[i]) == 1
    np.testing.assert_allclose(B, [0, -10, 0, 10 / 3, 0, 7 / 9], rtol=1e-9)


def test_linearization_matches_the_analytic_jacobian_away_from_the_origin(dynamics):
    x0 = np.array([0.2, 0.5, -0.1, -0.3, 0.1, 0.2])
    A, _ = linearize(dynamics, x0)
    eps = 1e-6
    for j in range(6):
        dx = np.zeros(6)
        dx[j] = eps
        col = (analytic_fb(x0 + dx)[0] - analytic_fb(x0 - dx)[0]) / (2 * eps)
        np.testing.assert_allclose(A[1::2, j], col, rtol=1e-6, atol=1e-5)


# -- the lean stages against MuJoCo's whole position and velocity stages ---------------------

PASSIVE_SITE_MODEL = """
<mujoco>
  <option density="1.2" viscosity="0.002"/>
  <worldbody>
    <body name="cart">
      <joint name="slide" type="slide" axis="1 0 0" damping="0.3" stiffness="2"/>
      <geom type="box" size="0.1 0.05 0.05" mass="1"/>
      <site name="handle" pos="0 0 0.05"/>
      <body name="pole" gravcomp="0.3">
        <joint name="hinge" type="hinge" axis="0 1 0" damping="0.01"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.2" size="0.01" mass="0.5"/>
        <site name="tip" pos="0 0 0.2"/>
      </body>
    </body>
  </worldbody>
  <actuator><motor site="tip" gear="1 0 0 0 0 0"/></actuator>
</mujoco>
"""


def _stage_outputs(model, state, stages) -> list[np.ndarray]:
    """What f and b read after ``stages`` ran at ``state`` (qpos, qvel)."""
    import mujoco

    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:] = state
    stages(model, data)
    return [np.array(a) for a in (data.M, data.qLD, data.qLDiagInv, data.qfrc_bias, data.qfrc_passive,
                                  data.actuator_moment)]


@pytest.mark.parametrize("source", sorted(p.name for p in (MODEL.parent).glob("*.xml")) + ["passive+site"])
def test_lean_nominal_stages_equal_mujocos_whole_stages_bit_for_bit(source):
    """nominal_stages(lean=True), the compiled engine's evaluation of the nominal model at a
    measured state, leaves M, its factorization, c, tau_passive and the moment arm exactly as
    mj_fwdPosition + mj_fwdVelocity do (the moment arm where it depends on q), at random states of every bundled model and of one
    with every passive force and a site transmission (a moment arm that depends on q)."""
    import mujoco

    from hsmc_mj.plant.dynamics import _has_passive_forces, lean_stages, nominal_stages

    model = (mujoco.MjModel.from_xml_string(PASSIVE_SITE_MODEL) if source == "passive+site"
             else mujoco.MjModel.from_xml_path(str(MODEL.parent / source)))
    assert lean_stages(model)
    has_passive = _has_passive_forces(model)
    transmission = int(model.actuator_trntype[0]) != int(mujoco.mjtTrn.mjTRN_JOINT)
    if source == "passive+site":
        assert has_passive and transmission
    rng = np.random.default_rng(7)
    for _ in range(20):
        state = (rng.uniform(-1, 1, model.nq), rng.uniform(-3, 3, model.nv))
        whole = _stage_outputs(model, state, lambda m, d: (mujoco.mj_fwdPosition(m, d), mujoco.mj_fwdVelocity(m, d)))
        lean = _stage_outputs(model, state, lambda m, d: nominal_stages(
            m, d, True, has_passive, transmission, d.qfrc_bias, d.qpos, np.full(m.nq, np.nan)))
        read = whole if transmission else whole[:-1]  # a joint's moment arm is the constant gear
        for a, b in zip(read, lean):
            np.testing.assert_array_equal(a, b)
        if has_passive:
            assert np.any(whole[4] != 0.0)


def test_models_with_tendons_take_the_whole_stages():
    import mujoco

    from hsmc_mj.plant.dynamics import lean_stages

    xml = PASSIVE_SITE_MODEL.replace("<actuator>", """<tendon><fixed name="t"><joint joint="slide" coef="1"/>
      <joint joint="hinge" coef="0.1"/></fixed></tendon><actuator>""")
    assert not lean_stages(mujoco.MjModel.from_xml_string(xml))


def test_nominal_stages_keep_the_position_stages_only_while_q_stays():
    """On one MjData, evaluations at a repeated q (an encoder's count unchanged) with new rates,
    then at a new q, equal MuJoCo's whole stages at each state, bit for bit."""
    import mujoco

    from hsmc_mj.plant.dynamics import _has_passive_forces, nominal_stages

    model = mujoco.MjModel.from_xml_string(PASSIVE_SITE_MODEL)
    data, last_q = mujoco.MjData(model), np.full(model.nq, np.nan)
    rng = np.random.default_rng(3)
    q = rng.uniform(-1, 1, model.nq)
    for k in range(12):
        if k % 3 == 0:
            q = rng.uniform(-1, 1, model.nq)
        v = rng.uniform(-3, 3, model.nv)
        data.qpos[:], data.qvel[:] = q, v
        nominal_stages(model, data, True, _has_passive_forces(model), True, data.qfrc_bias, data.qpos, last_q)
        whole = _stage_outputs(model, (q, v), lambda m, d: (mujoco.mj_fwdPosition(m, d), mujoco.mj_fwdVelocity(m, d)))
        np.testing.assert_array_equal(last_q, q)
        for a, b in zip(whole, [data.M, data.qLD, data.qLDiagInv, data.qfrc_bias, data.qfrc_passive,
                                data.actuator_moment]):
            np.testing.assert_array_equal(a, b)
