"""The paper's class beyond the cart family: each model's f and b of eq. (1), as hsmc-mj computes
them from MuJoCo, against an independent closed-form Lagrangian of that plant (written here from
the parameters in the model's header), and the out-of-class geometries refused with exit 2.

Each plant is D(q) q'' + h(q, q') = B u in its joint coordinates q (qpos order), with
h_i = sum_jk (dD_ij/dq_k - 1/2 dD_jk/dq_i) q'_j q'_k + dV/dq_i + damping_i q'_i (the Christoffel
form of Lagrange's equations), so only D, its partial derivatives and V are written per plant.
The paper's coordinates are p = T q, hence f = -T D^-1 h and b = T D^-1 B."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import pytest

from hsmc_mj.plant.dynamics import Dynamics
from hsmc_mj.plant.model import Plant

from conftest import ROOT

G = 9.81
MODELS = ROOT / "models"


@dataclass
class Lagrangian:
    """A two-coordinate plant in closed form: D(q), dD/dq_k, dV/dq, joint damping, B, and the
    map T (rows = paper coordinates, columns = qpos) the model is expected to declare."""

    D: Callable[[np.ndarray], np.ndarray]
    dD: Callable[[np.ndarray], list[np.ndarray]]
    dV: Callable[[np.ndarray], np.ndarray]
    B: np.ndarray
    T: np.ndarray
    damping: np.ndarray = field(default_factory=lambda: np.zeros(2))

    def fb(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        T_inv = np.linalg.inv(self.T)
        q, v = T_inv @ x[0::2], T_inv @ x[1::2]
        D, dD = self.D(q), self.dD(q)
        n = len(q)
        h = self.dV(q) + self.damping * v
        for i in range(n):
            for j in range(n):
                for k in range(n):
                    h[i] += (dD[k][i, j] - 0.5 * dD[i][j, k]) * v[j] * v[k]
        return -self.T @ np.linalg.solve(D, h), self.T @ np.linalg.solve(D, self.B)


def double_pendulum(m1, m2, l1, lc1, lc2, I1c, I2c, actuated: int) -> Lagrangian:
    """Two links hinged in series, upright at q = 0 (q2 relative), the motor on joint
    ``actuated``; the paper's coordinates are the absolute angles (q1, q1 + q2)."""
    a, b_, c = I1c + I2c + m1 * lc1**2 + m2 * (l1**2 + lc2**2), m2 * l1 * lc2, I2c + m2 * lc2**2

    def D(q):
        c2 = np.cos(q[1])
        return np.array([[a + 2 * b_ * c2, c + b_ * c2], [c + b_ * c2, c]])

    def dD(q):
        s2 = np.sin(q[1])
        return [np.zeros((2, 2)), np.array([[-2 * b_ * s2, -b_ * s2], [-b_ * s2, 0.0]])]

    def dV(q):  # V = g (m1 lc1 cos q1 + m2 (l1 cos q1 + lc2 cos(q1 + q2)))
        s1, s12 = np.sin(q[0]), np.sin(q[0] + q[1])
        return np.array([-G * ((m1 * lc1 + m2 * l1) * s1 + m2 * lc2 * s12), -G * m2 * lc2 * s12])

    return Lagrangian(D, dD, dV, np.eye(2)[actuated], np.array([[1.0, 0.0], [1.0, 1.0]]))


def acrobot() -> Lagrangian:
    """Spong (1995): m = 1, 1 kg, l1 = 1 m, lc = 0.5, 1 m, I_c = 0.083, 0.33 kg m^2; elbow motor."""
    return double_pendulum(1.0, 1.0, 1.0, 0.5, 1.0, 0.083, 0.33, actuated=1)


def pendubot() -> Lagrangian:
    """DFKI double pendulum (pendubot leaderboard v1); I1, I2 there are about the joints."""
    m1, m2, r1, r2 = 0.5593806151425046, 0.6043459469186889, 0.3, 0.18377686083653508
    I1, I2 = 0.053470810264216295, 0.02392374528789766
    return double_pendulum(m1, m2, 0.3, r1, r2, I1 - m1 * r1**2, I2 - m2 * r2**2, actuated=0)


def tora(aligned: bool = False) -> Lagrangian:
    """Bupp, Bernstein & Coppola (1998): q = (x, theta), the proof mass at x + e sin(theta):
    (M + m) x'' + m e cos(theta) theta'' - m e sin(theta) theta'^2 + k x = 0."""
    M, m, e, I, k = 1.3608, 0.096, 0.0592, 0.0002175, 186.3

    def D(q):
        c = m * e * np.cos(q[1])
        return np.array([[M + m, c], [c, I + m * e * e]])

    def dD(q):
        s = -m * e * np.sin(q[1])
        return [np.zeros((2, 2)), np.array([[0.0, s], [s, 0.0]])]

    return Lagrangian(D, dD, lambda q: np.array([k * q[0], 0.0]), np.array([0.0, 1.0]), np.eye(2))


def ball_beam() -> Lagrangian:
    """q = (beam angle t, ball position r), the ball's centre at height d above the pivot on the
    track: it is at (r cos t + d sin t, -r sin t + d cos t) in the beam's plane (a rotation about
    +y), so T = 1/2 (J + J_b + m (r^2 + d^2)) t'^2 + m d r' t' + 1/2 (m + J_b / R^2) r'^2."""
    m, R, Jb, J, d = 0.111, 0.015, 9.99e-6, 0.5 * 1.0**2 / 12, 0.025

    def D(q):
        return np.array([[J + Jb + m * (q[1] ** 2 + d * d), m * d], [m * d, m + Jb / R**2]])

    def dD(q):
        return [np.zeros((2, 2)), np.array([[2 * m * q[1], 0.0], [0.0, 0.0]])]

    def dV(q):  # V = m g (-r sin t + d cos t)
        t, r = q
        return np.array([-m * G * (r * np.cos(t) + d * np.sin(t)), -m * G * np.sin(t)])

    return Lagrangian(D, dD, dV, np.array([1.0, 0.0]), np.eye(2))


def furuta() -> Lagrangian:
    """The rotary pendulum in closed form (as in Cazzolato & Prime, "On the dynamics of the
    Furuta pendulum", J. Control Sci. Eng. 2011, for slender links), q = (arm phi, pendulum a):
    D11 = J1 + m_p L_r^2 + (m_p l_p^2 + J_p) sin^2 a + J_a cos^2 a, D12 = -m_p L_r l_p cos a,
    D22 = m_p l_p^2 + J_p, V = m_p g l_p cos a; J1 the arm's inertia about the vertical axis,
    J_p the pendulum's transverse and J_a its axial inertia about its centre of mass."""
    mr, Lr, mp, Lp = 0.095, 0.085, 0.024, 0.129
    J1 = mr * Lr**2 / 12 + mr * (Lr / 2) ** 2
    lp, Jp, Ja = Lp / 2, mp * Lp**2 / 12, 2.7075e-07
    P = mp * lp**2 + Jp

    def D(q):
        s, c = np.sin(q[1]), np.cos(q[1])
        return np.array([[J1 + mp * Lr**2 + P * s * s + Ja * c * c, -mp * Lr * lp * c], [-mp * Lr * lp * c, P]])

    def dD(q):
        s, c = np.sin(q[1]), np.cos(q[1])
        return [np.zeros((2, 2)), np.array([[2 * (P - Ja) * s * c, mp * Lr * lp * s], [mp * Lr * lp * s, 0.0]])]

    dV = lambda q: np.array([0.0, -mp * G * lp * np.sin(q[1])])
    return Lagrangian(D, dD, dV, np.array([1.0, 0.0]), np.array([[0.0, 1.0], [1.0, 0.0]]),
                      damping=np.array([0.0015, 0.0005]))


def reaction_wheel() -> Lagrangian:
    """q = (pendulum, wheel relative to it): D = [[d11, I_w], [I_w, I_w]], the motor's torque
    between pendulum and wheel is the generalized force (0, u)."""
    mp, lp, Ip, mw, lw, Iw = 0.2, 0.1, 1e-3, 0.3, 0.2, 3.75e-4
    D0 = np.array([[Ip + mp * lp**2 + mw * lw**2 + Iw, Iw], [Iw, Iw]])
    dV = lambda q: np.array([-G * (mp * lp + mw * lw) * np.sin(q[0]), 0.0])
    return Lagrangian(lambda q: D0, lambda q: [np.zeros((2, 2))] * 2, dV, np.array([0.0, 1.0]), np.eye(2))


IN_CLASS = {
    "acrobot": (acrobot, ("link1", "link2")),
    "pendubot": (pendubot, ("link1", "link2")),
    "tora": (tora, ("cart", "rotor")),
    "ball_beam": (ball_beam, ("beam", "ball")),
    "furuta": (furuta, ("pendulum", "arm")),
    "reaction_wheel": (reaction_wheel, ("pendulum", "wheel")),
}


@pytest.mark.parametrize("name", list(IN_CLASS))
def test_f_b_equal_the_closed_form_lagrangian(name):
    """At the origin and at random states (angles up to 1 rad, the ball and cart up to 0.3 m,
    rates up to 3 /s), to 1e-9 relative."""
    build, names = IN_CLASS[name]
    ref = build()
    plant = Plant.from_file(MODELS / f"{name}.xml")
    assert plant.names == names
    np.testing.assert_array_equal(plant.T, ref.T)
    dyn = Dynamics(plant)
    rng = np.random.default_rng(19)
    scale = np.array([1.0 if kind == "angle" else 0.3 for kind in plant.kinds])
    states = [np.zeros(4)] + [rng.uniform(-1, 1, 4) * np.ravel(np.column_stack([scale, [3.0, 3.0]])) for _ in range(30)]
    for x in states:
        f, b = (np.array(v) for v in dyn.at_state(x))
        f_ref, b_ref = ref.fb(x)
        np.testing.assert_allclose(f, f_ref, rtol=1e-9, atol=1e-9 * max(1.0, np.abs(f_ref).max()))
        np.testing.assert_allclose(b, b_ref, rtol=1e-9, atol=1e-12)


def test_every_in_class_member_has_b_nonzero_at_the_origin():
    """The premise of eq. (6): u reaches every subsystem at the equilibrium (from the closed form)."""
    for name, (build, _) in IN_CLASS.items():
        b = build().fb(np.zeros(4))[1]
        assert np.abs(b).min() > 1e-3 * np.abs(b).max(), (name, b)


def test_the_out_of_class_geometries_have_a_vanishing_b():
    """The closed forms say why: with the arm along the translation the TORA's coupling is
    -m e sin(theta), zero at rest; with the track through the pivot the ball and beam's D is
    diagonal, so b_ball = 0 at every state. MuJoCo's b agrees."""
    aligned = Dynamics(Plant.from_file(MODELS / "tora_aligned.xml")).at_state(np.zeros(4))[1]
    assert aligned[0] == pytest.approx(0.0, abs=1e-12) and abs(aligned[1]) > 1.0
    pivot = Dynamics(Plant.from_file(MODELS / "ball_beam_pivot.xml"))
    for x in np.random.default_rng(2).uniform(-1, 1, (10, 4)):
        b = pivot.at_state(x)[1]
        assert b[1] == pytest.approx(0.0, abs=1e-12) and abs(b[0]) > 1.0


@pytest.mark.parametrize("model, coordinate, controller", [
    ("tora_aligned.xml", "cart", "{type: hsmc, ordering: [cart, rotor], c: [10, 1], lambdas: [0.5]}"),
    ("ball_beam_pivot.xml", "ball", "{type: hsmc, ordering: [beam, ball], c: [5, 1], lambdas: [0.5]}"),
])
def test_out_of_class_models_are_refused_with_exit_2_naming_b(tmp_path, cli, model, coordinate, controller):
    path = tmp_path / "outside.yaml"
    path.write_text(
        f"plant: {{model: {MODELS / model}}}\ninitial_state: [0.01, 0, 0, 0]\n"
        f"controller: {controller}\nlimits: {{x3: 1.0e9}}\ndisturbance: {{enabled: false}}\ntiming: {{duration: 1}}\n"
    )
    for command in ("validate", "run"):
        proc = cli(command, path)
        err = " ".join(proc.stderr.split())
        assert proc.returncode == 2, (command, proc.stdout, proc.stderr)
        assert "Traceback" not in proc.stderr + proc.stdout
        assert str(path) in err and "plant.model" in err, err
        assert "b_i vanishes at the origin" in err and f"['{coordinate}']" in err, err


def test_a_poles_scenario_reports_its_designed_gains_and_resolves_to_a_runnable_scenario(tmp_path, cli):
    """tora_hsmc designs c and lambdas from its poles. The report's controller_gains place those
    poles (checked independently of Ackermann's formula: the eigenvalues of the equivalent-control
    closed loop (I - B (C B)^-1 C) A on MuJoCo's linearization are the poles and 0), and its
    resolved scenario holds no gains it does not use: written back, it validates and runs the
    same run bit for bit. It held the paper's c and lambdas beside the poles, and was refused."""
    import json

    import yaml

    from hsmc_mj.plant.dynamics import linearize

    scenario = ROOT / "scenarios" / "class" / "tora_hsmc.yaml"
    done = cli("run", scenario, "--record", "none", "-q", "--json", tmp_path / "a.json", "--trajectory", tmp_path / "a.csv")
    assert done.returncode == 0, done.stdout + done.stderr
    report = json.loads((tmp_path / "a.json").read_text())
    ctl = report["resolved_scenario"]["controller"]
    assert ctl["c"] is None and ctl["lambdas"] is None and ctl["poles"]
    gains = report["controller_gains"]
    resolved = report["resolved_scenario"]
    resolved["plant"]["model"] = str((scenario.parent / resolved["plant"]["model"]).resolve())  # relative to its source
    plant = Plant.from_file(resolved["plant"]["model"])
    order = [plant.index(name) for name in ctl["ordering"]]
    w = np.append(np.cumprod(gains["lambdas"][::-1])[::-1], 1.0)  # w_r = prod_{j>=r} lambda_j, w_n = 1
    C = np.zeros(2 * plant.n)
    for r, i in enumerate(order):
        C[2 * i], C[2 * i + 1] = w[r] * gains["c"][r], w[r]
    A, B = linearize(Dynamics(plant))
    closed = (np.eye(2 * plant.n) - np.outer(B, C) / (C @ B)) @ A
    placed = np.sort_complex(np.linalg.eigvals(closed))
    wanted = np.sort_complex(np.append([complex(p) for p in ctl["poles"]], 0.0))
    np.testing.assert_allclose(placed, wanted, atol=1e-5)
    again = tmp_path / "resolved.yaml"
    again.write_text(yaml.safe_dump(resolved))
    done = cli("run", again, "--record", "none", "-q", "--json", tmp_path / "b.json", "--trajectory", tmp_path / "b.csv")
    assert done.returncode == 0, done.stdout + done.stderr
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()


@pytest.mark.parametrize("scenario", ["ball_beam_hsmc.yaml", "ball_beam_lqr.yaml"])
def test_a_ball_past_the_beams_end_has_diverged(scenario):
    """The ball and beam's divergence limit is the beam's end (its geom's half-length in the
    MJCF): with the default 10 m a ball that had rolled off the 1 m beam could come back and
    count as stabilized (the class table gave the HSMC 100% of its grid; 71% with the end)."""
    import mujoco

    import hsmc_mj

    model = mujoco.MjModel.from_xml_path(str(ROOT / "models" / "ball_beam.xml"))
    half = float(model.geom_size[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "beam"), 0])
    assert half == 0.5
    path = ROOT / "scenarios" / "class" / scenario
    inside = hsmc_mj.run(path, ["timing.duration=0.05", f"initial_state=[0, 0, {half - 0.01}, 0]"])
    off = hsmc_mj.run(path, ["timing.duration=0.05", f"initial_state=[0, 0, {half + 0.01}, 0]"])
    assert inside.status == "completed" and off.status == "diverged" and off.raw.result.end_time == 0.0


@pytest.mark.parametrize("given, key", [
    ("", "initial_state"),
    ("initial_state: [0.1, 0, 0, 0]\n", "disturbance.terms.0.offset"),
    ("initial_state: [0.1, 0, 0, 0]\ndisturbance: {enabled: false}\n", "controller.c"),
])
def test_a_default_made_for_the_papers_plant_is_named_as_such(tmp_path, cli, given, key):
    """A scenario of an n = 2 plant that writes only its model met the paper's defaults (six
    initial values, three offsets, three slopes) as errors at keys it never wrote (found by an
    audit): the message says the value is the default. A wrong value it gives is plainly wrong."""
    path = tmp_path / "mine.yaml"
    path.write_text(f"plant: {{model: {ROOT / 'models' / 'cart_pendulum.xml'}}}\n{given}")
    done = cli("validate", path)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert f"{key}: expected" in done.stderr and "the default, made for the paper's plant (n = 3)" in done.stderr, done.stderr
    path.write_text(f"plant: {{model: {ROOT / 'models' / 'cart_pendulum.xml'}}}\ninitial_state: [0.1, 0, 0, 0, 1]\n")
    wrong = cli("validate", path)
    assert wrong.returncode == 2 and "initial_state: expected 4 values" in wrong.stderr and "the default," not in wrong.stderr


@pytest.mark.parametrize("model, said", [
    ("nopkg_xyz_not_installed:suite/a.xml", "read as PACKAGE:PATH, but no package 'nopkg_xyz_not_installed' is installed"),
    ("dm_control:suite/nothere.xml", "read as PACKAGE:PATH: the package 'dm_control' at "),
    ("nothere.xml", "looked relative to "),
])
def test_a_model_not_found_says_where_it_was_looked_for(tmp_path, cli, model, said):
    """A PACKAGE:PATH that is not there said "looked relative to the scenario's folder, the
    working folder and the bundled models/", which is not where it was looked for (an audit)."""
    path = tmp_path / "s.yaml"
    path.write_text(f"extends: {ROOT / 'scenarios' / 'cart_pendulum_hsmc.yaml'}\nplant: {{model: {model!r}}}\n")
    done = cli("validate", path)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert f"plant.model: model file {model!r} not found ({said}" in done.stderr, done.stderr
