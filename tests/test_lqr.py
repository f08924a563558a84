"""The LQR baseline: its gain against python-control's, the Riccati residual, the closed loop,
and the controller interface (one ``type`` key switches the controller)."""

from __future__ import annotations

import numpy as np
import pytest

from hsmc_mj.controllers.lqr import LQR, lqr_gain
from hsmc_mj.plant.dynamics import Dynamics, linearize
from hsmc_mj.plant.model import Plant
from hsmc_mj.scenario.runner import run_file

from conftest import MODEL, ROOT, SCENARIOS

Q = np.diag([100.0, 1.0, 100.0, 1.0, 10.0, 1.0])
R = 0.01


@pytest.fixture(scope="module")
def AB():
    return linearize(Dynamics(Plant.from_file(MODEL)))


def test_gain_equals_python_controls_lqr(AB):
    control = pytest.importorskip("control")
    A, B = AB
    K, P = lqr_gain(A, B, Q, R)
    K_ref, P_ref, _ = control.lqr(A, B.reshape(-1, 1), Q, R)
    np.testing.assert_allclose(K, np.asarray(K_ref).reshape(-1), rtol=1e-8)
    np.testing.assert_allclose(P, P_ref, rtol=1e-8, atol=1e-10)


def test_gain_equals_the_hamiltonian_eigenvector_solution(AB):
    """P = X2 X1^-1 from the stable invariant subspace of the Hamiltonian matrix (an independent
    route to the CARE's stabilizing solution)."""
    A, B = AB
    Bc = B.reshape(-1, 1)
    H = np.block([[A, -Bc @ Bc.T / R], [-Q, -A.T]])
    w, V = np.linalg.eig(H)
    stable = V[:, w.real < 0]
    m = A.shape[0]
    P_ref = np.real(stable[m:] @ np.linalg.inv(stable[:m]))
    K, P = lqr_gain(A, B, Q, R)
    np.testing.assert_allclose(P, P_ref, rtol=1e-7, atol=1e-9)
    residual = A.T @ P + P @ A - P @ Bc @ Bc.T @ P / R + Q
    assert np.max(np.abs(residual)) < 1e-6 * np.max(np.abs(Q))
    assert np.max(np.linalg.eigvals(A - Bc @ K[None, :]).real) < 0


def test_compute_is_minus_K_x_and_logs_the_lyapunov_value(AB):
    K, P = lqr_gain(*AB, Q, R)
    ctl = LQR(K, P)
    x = [0.1, -0.2, 0.05, 0.3, -0.1, 0.2]
    assert ctl.compute(x) == pytest.approx(-K @ np.array(x), rel=1e-13)
    assert ctl.layers[0] == pytest.approx(np.array(x) @ P @ np.array(x), rel=1e-13)
    # u = -K x has no equivalent, switching or compensator part: NaN, as the law protocol asks
    assert np.isnan(ctl.parts).all() and ctl.needs_dynamics is False


def test_one_key_switches_the_controller():
    base = SCENARIOS / "paper_fig6_hsmc.yaml"
    runs = {
        kind: run_file(base, ov + ["timing.duration=2"])
        for kind, ov in {
            "hsmc": [],
            "single_layer": ["controller={type: single_layer, poles: [-13, -9, -5+5j, -5-5j, -1]}"],
            "lqr": ["controller={type: lqr, Q: [100, 1, 100, 1, 10, 1], R: 0.01}"],
        }.items()
    }
    for kind, rep in runs.items():
        assert rep.setup.scenario.controller.type == kind
        assert rep.result.status == "completed", kind
    assert isinstance(runs["lqr"].setup.simulation.controller, LQR)
    assert not np.array_equal(runs["lqr"].result.trajectory.u, runs["hsmc"].result.trajectory.u)


def test_lqr_scenario_gain_is_the_linearizations(AB):
    rep = run_file(ROOT / "scenarios" / "realism" / "lqr_small.yaml", ["timing.duration=0.01"])
    K, _ = lqr_gain(*AB, Q, R)
    np.testing.assert_allclose(rep.setup.simulation.controller.K, K, rtol=1e-9)


@pytest.mark.parametrize("text, key, fragment", [
    ("controller: {type: lqr, Q: [1, 1, 1]}", "controller.Q", "expected 6 values"),
    ("controller: {type: lqr, Q: [[1, 2], [3, 4]]}", "controller.Q", "6x6 matrix"),
    ("controller: {type: lqr, R: 0}", "controller.R", "greater than 0"),
])
def test_bad_lqr_input_is_exit_2(tmp_path, cli, text, key, fragment):
    path = tmp_path / "bad.yaml"
    path.write_text(f"plant: {{model: {MODEL}}}\n{text}\n")
    proc = cli("validate", path)
    err = " ".join(proc.stderr.split())
    assert proc.returncode == 2 and key in err and fragment in err and "Traceback" not in err, err
