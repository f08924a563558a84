"""Each controller equation against a hand computation at a fixed state."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hsmc_mj.controllers.base import ControlUndefined
from hsmc_mj.controllers.hsmc import HierarchicalSMC, layer_weights
from hsmc_mj.controllers.single_layer import SingleLayerSMC, ackermann_surface, sliding_poles
from hsmc_mj.controllers.switching import make_switching
from hsmc_mj.plant.dynamics import Dynamics, linearize
from hsmc_mj.plant.model import Plant

from conftest import MODEL

C = [184.26, 15.96, 0.72]
A1, A2 = -0.06, 0.45
K, ETA = 1.5, 0.02
DBAR = [0.5872, 0.5872, 0.5]
X = np.array([0.3, -1.2, 0.1, 0.7, -0.25, 0.4])
F = np.array([103.8, -121.5, -2.97])
B = np.array([-7.15, -0.669, 0.686])
# eq. (40) as printed; docs/paper-model.md, "Identification by eq. (40)"
EQ40 = np.array([-2.2296, -0.0121, 3.1639, 0.1982, 0.2026, 0.2813])
EQ40_POLES = [-13, -9, -5 + 5j, -5 - 5j, -1]


def sgn(v):
    return math.copysign(1.0, v) if v else 0.0


def hand_hsmc(x, f, b, compensator):
    """Eqs. (3), (6), (7), (17), (18) written out for n = 3, ordering lower, upper, cart."""
    x1, x2, x3, x4, x5, x6 = x
    s1, s2, s3 = C[0] * x1 + x2, C[1] * x3 + x4, C[2] * x5 + x6
    S1 = s1
    S2 = A1 * S1 + s2
    S3 = A2 * S2 + s3
    ueq = [-(C[0] * x2 + f[0]) / b[0], -(C[1] * x4 + f[1]) / b[1], -(C[2] * x6 + f[2]) / b[2]]
    den = A1 * A2 * b[0] + A2 * b[1] + b[2]
    eq = (A1 * A2 * b[0] * ueq[0] + A2 * b[1] * ueq[1] + b[2] * ueq[2]) / den
    sw = -(K * S3 + ETA * sgn(S3)) / den
    if compensator == "robust":
        comp = -(abs(A1 * A2) * DBAR[0] + abs(A2) * DBAR[1] + DBAR[2]) * sgn(S3) / den
    elif compensator == "as_printed":
        comp = (A1 * A2 * DBAR[0] + A2 * DBAR[1] + DBAR[2]) / den
    else:
        comp = 0.0
    return eq, sw, comp, (S1, S2, S3), (s1, s2, s3)


@pytest.mark.parametrize("compensator", ["robust", "as_printed", "none"])
def test_hsmc_equals_the_hand_computation(compensator):
    ctrl = HierarchicalSMC([0, 1, 2], C, [A1, A2], K, ETA, DBAR, compensator)
    u = ctrl.compute(X, F, B)
    eq, sw, comp, layers, surfaces = hand_hsmc(X, F, B, compensator)
    np.testing.assert_allclose(ctrl.parts, [eq, sw, comp], rtol=1e-13)
    np.testing.assert_allclose(ctrl.layers, layers, rtol=1e-13)
    np.testing.assert_allclose(ctrl.surfaces, surfaces, rtol=1e-13)
    assert u == pytest.approx(eq + sw + comp, rel=1e-13)


def test_layer_weights_are_the_products_of_eq_9():
    np.testing.assert_allclose(layer_weights([A1, A2]), [A1 * A2, A2, 1.0])
    np.testing.assert_allclose(layer_weights([2.0, 3.0, 5.0]), [30.0, 15.0, 5.0, 1.0])


def test_hsmc_reaching_law_holds_on_the_nominal_system():
    """With u = u_n and no disturbance, S_n' = -k S_n - eta sgn(S_n) (eq. 15, i = n)."""
    ctrl = HierarchicalSMC([0, 1, 2], C, [A1, A2], K, ETA, DBAR, "none")
    u = ctrl.compute(X, F, B)
    w = layer_weights([A1, A2])
    s_dot = [C[r] * X[2 * r + 1] + F[r] + B[r] * u for r in range(3)]  # eq. (5)
    S3_dot = float(np.dot(w, s_dot))
    S3 = ctrl.layers[-1]
    assert S3_dot == pytest.approx(-K * S3 - ETA * sgn(S3), rel=1e-10)


def test_robust_compensator_dominates_any_admissible_disturbance():
    """V' = S S' <= -eta |S| - k S^2 for every |d_i| <= dbar_i (eq. 24)."""
    ctrl = HierarchicalSMC([0, 1, 2], C, [A1, A2], K, ETA, DBAR, "robust")
    u = ctrl.compute(X, F, B)
    w = layer_weights([A1, A2])
    S = ctrl.layers[-1]
    for corner in np.array(np.meshgrid(*[[-1, 1]] * 3)).T.reshape(-1, 3):
        d = corner * np.array(DBAR)
        S_dot = sum(w[r] * (C[r] * X[2 * r + 1] + F[r] + B[r] * u + d[r]) for r in range(3))
        assert S * S_dot <= -ETA * abs(S) - K * S**2 + 1e-9


def test_ordering_permutes_the_subsystems():
    """Ordering (upper, lower, cart): S1 = s_upper, S2 = a1 s_upper + s_lower, ..."""
    ctrl = HierarchicalSMC([1, 0, 2], [C[1], C[0], C[2]], [A1, A2], K, ETA, DBAR, "none")
    ctrl.compute(X, F, B)
    s_low, s_up, s_cart = C[0] * X[0] + X[1], C[1] * X[2] + X[3], C[2] * X[4] + X[5]
    np.testing.assert_allclose(ctrl.surfaces, [s_low, s_up, s_cart], rtol=1e-13)
    np.testing.assert_allclose(ctrl.layers, [s_up, A1 * s_up + s_low, A2 * (A1 * s_up + s_low) + s_cart], rtol=1e-13)
    den = A1 * A2 * B[1] + A2 * B[0] + B[2]
    eq = -(A1 * A2 * (C[1] * X[3] + F[1]) + A2 * (C[0] * X[1] + F[0]) + (C[2] * X[5] + F[2])) / den
    assert ctrl.parts[0] == pytest.approx(eq, rel=1e-13)


def test_hsmc_refuses_a_vanishing_b_or_denominator():
    ctrl = HierarchicalSMC([0, 1, 2], C, [A1, A2], K, ETA, DBAR)
    with pytest.raises(ControlUndefined, match="b_i"):
        ctrl.compute(X, F, np.array([-7.15, 0.0, 0.686]))
    # sum w_r b_r = 0: b3 = -(a1 a2 b1 + a2 b2)
    b = np.array([-7.15, -0.669, 0.0])
    b[2] = -(A1 * A2 * b[0] + A2 * b[1])
    with pytest.raises(ControlUndefined, match="sum_r w_r b_r"):
        ctrl.compute(X, F, b)


def test_boundary_layer_switching():
    sat = make_switching("sat", 0.1)
    assert sat(0.05) == pytest.approx(0.5) and sat(-1.0) == -1.0 and sat(0.2) == 1.0
    assert make_switching("tanh", 0.1)(0.05) == pytest.approx(math.tanh(0.5))
    sign = make_switching("sign")
    assert (sign(-3.0), sign(0.0), sign(2.0)) == (-1.0, 0.0, 1.0)
    with pytest.raises(ValueError):
        make_switching("sat", 0.0)


@pytest.fixture(scope="module")
def linear_model():
    return linearize(Dynamics(Plant.from_file(MODEL)))


def test_ackermann_reproduces_eq_40(linear_model):
    """Pole placement on MuJoCo's linearization gives the paper's surface to its 4 decimals
    (docs/paper-model.md, "Identification by eq. (40)")."""
    A, B = linear_model
    surface = ackermann_surface(A, B, EQ40_POLES)
    np.testing.assert_allclose(surface, EQ40, atol=5e-5)
    np.testing.assert_array_equal(np.round(surface, 4), EQ40)
    assert surface @ B == pytest.approx(1.0, abs=1e-12)


def _two_rods(rod_length=0.1, com=None, inertia=None):
    """The generator's cart + 2 rods (hsmc_mj.plant.models_gen), optionally with each rod's centre of
    mass moved to ``com`` above its hinge and its inertia about it set to ``inertia``."""
    import mujoco

    from hsmc_mj.plant.models_gen import cart_pendulum

    root = cart_pendulum(2, rod_length=rod_length)
    if com is not None:
        for body in root.find_all("body"):
            if body.name.endswith("_rod"):
                body.inertial.pos = [0, 0, com]
                body.inertial.diaginertia = [inertia, inertia, 1e-12]
    return Plant.from_model(mujoco.MjModel.from_xml_string(root.to_xml_string()))


# docs/paper-model.md, "Identification by eq. (40)": each candidate plant's C from the same poles
@pytest.mark.parametrize("build, C_ref", [
    pytest.param({}, EQ40, id="thin rods, full length l"),
    pytest.param({"com": 0.1, "inertia": 1e-12}, [-3.2696, -0.0578, 4.6846, 0.3557, 0.3039, 0.4219],
                 id="point masses at the tips"),
    pytest.param({"rod_length": 0.2}, [-3.8896, 0.2111, 7.7530, 0.7084, 0.8105, 1.1250],
                 id="l read as the half length"),  # hinge 2 at 2l, COM at l, I = m (2l)^2 / 12
    pytest.param({"com": 0.05, "inertia": 1e-12}, [-0.7075, -0.0008, 0.9400, 0.0457, 0.0507, 0.0703],
                 id="point masses at the middles"),
])
def test_only_thin_rods_of_full_length_reproduce_eq_40(build, C_ref):
    A, B = linearize(Dynamics(_two_rods(**build)))
    surface = ackermann_surface(A, B, EQ40_POLES)
    np.testing.assert_array_equal(np.round(surface, 4), C_ref)
    if build:  # the other readings of the paper miss eq. (40) by far more than its rounding
        assert np.max(np.abs(surface - EQ40)) > 1.5


def test_ackermann_places_the_poles_it_is_given(linear_model):
    A, B = linear_model
    poles = np.array([-20.0, -7.0, -3 - 2j, -3 + 2j, -0.5])
    placed = sliding_poles(A, B, ackermann_surface(A, B, poles))
    np.testing.assert_allclose(np.sort_complex(placed), np.sort_complex(poles), rtol=1e-6)


def test_single_layer_law_equals_the_hand_computation(linear_model):
    A, B = linear_model
    ctrl = SingleLayerSMC(A, B, EQ40, K, ETA)
    u = ctrl.compute(X)
    S = float(EQ40 @ X)
    CB = float(EQ40 @ B)
    expected = -float(EQ40 @ A @ X) / CB - (K * S + ETA * sgn(S)) / CB
    assert u == pytest.approx(expected, rel=1e-12)
    assert ctrl.layers[0] == pytest.approx(S)
    # on the linear model the reaching law holds exactly: S' = C (A x + B u) = -k S - eta sgn S
    assert float(EQ40 @ (A @ X + B * u)) == pytest.approx(-K * S - ETA * sgn(S), rel=1e-10)
