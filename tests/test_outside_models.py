"""A model brought from outside, written the way people write MJCF (MuJoCo's defaults: angles in
degrees, autolimits on, no hsmc-mj custom data), with only a scenario beside it.

The product promise: it runs and the u it reports is what the actuator applied, or it is refused
before running in one paragraph that names the file, the actuator and what was expected (exit 2,
no traceback). The references are MuJoCo's own results for the same model (its actuator force,
its accelerations), never hsmc-mj's output.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

#: a cart-pole as a researcher writes it: geoms give the masses, the cart's slide first in qpos
CART_POLE = """<mujoco model="{name}">
  <compiler autolimits="true"/>
  <option timestep="0.002"{option}>{flags}</option>
  <worldbody>
    <site name="anchor" pos="-1 0 0" size="0.01"/>
    <body name="cart">
      <joint name="slider" type="slide" axis="1 0 0"/>
      <geom name="cart" type="box" size="0.1 0.05 0.05" mass="1" contype="0" conaffinity="0"/>
      <site name="cartsite" size="0.01"/>
      <body name="pole">
        <joint name="hinge" type="hinge" axis="0 1 0"/>
        <geom name="pole" type="capsule" fromto="0 0 0 0 0 0.5" size="0.02" mass="0.2" contype="0" conaffinity="0"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    {actuator}
  </actuator>
</mujoco>
"""
SCENARIO = ("plant: {{model: {model}}}\ninitial_state: [0, 0, 0.2, 0]\ntiming: {{duration: 0.2}}\n"
            "controller: {{type: lqr, Q: [1, 1, 10, 1], R: 0.01}}\ndisturbance: {{enabled: false}}\nexpect: {{}}\n")
MOTOR = '<motor name="push" joint="slider"/>'


def model_file(tmp_path: Path, name: str, actuator: str = MOTOR, option: str = "", flags: str = "") -> Path:
    path = tmp_path / f"{name}.xml"
    path.write_text(CART_POLE.format(name=name, actuator=actuator, option=option, flags=flags))
    return path


def scenario_file(tmp_path: Path, model: Path) -> Path:
    path = tmp_path / f"{model.stem}.yaml"
    path.write_text(SCENARIO.format(model=model.name))
    return path


def actuator_force(model_path: Path, ctrl: float, qpos=(0.0, 0.2), qvel=(0.0, 0.0)) -> np.ndarray:
    """MuJoCo's own generalized actuator force for ``ctrl`` at a state (mj_forward)."""
    model = mujoco.MjModel.from_xml_path(str(model_path))
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:], data.ctrl[0] = qpos, qvel, ctrl
    mujoco.mj_forward(model, data)
    return data.qfrc_actuator.copy()


def refusal(cli, tmp_path: Path, model: Path) -> str:
    """validate's refusal of ``model``'s scenario: exit 2, one paragraph, no traceback; the
    message with its whitespace as printed."""
    done = cli("validate", scenario_file(tmp_path, model))
    assert done.returncode == 2, done.stdout + done.stderr
    said = done.stderr.strip()
    assert "Traceback" not in said and "\n" not in said, said  # one paragraph
    assert said.startswith("error: ") and f"{model.name}: " in said, said  # names the file
    return said


@pytest.mark.parametrize("option, flags", [("", '<flag actuation="disable"/>'), (' actuatorgroupdisable="2"', "")],
                         ids=["flag_actuation", "actuatorgroupdisable"])
def test_a_model_whose_actuator_is_disabled_is_refused(tmp_path, cli, option, flags):
    """MuJoCo applies no actuator force at all when the model disables actuation (or the
    actuator's group): every u reported would be a force the plant never got. It reported
    |u| = 286 N on a run that diverged for want of any force."""
    model = model_file(tmp_path, "off", '<motor name="push" joint="slider" group="2"/>', option, flags)
    assert not actuator_force(model, 5.0).any()  # MuJoCo's own: nothing reaches the joints
    said = refusal(cli, tmp_path, model)
    assert "actuator 'push'" in said and ("actuation" in said if flags else "actuatorgroupdisable" in said), said


#: actuators whose force is not gain * ctrl: the element, what the message must name
NOT_A_FORCE = {
    "position": ('<position name="push" joint="slider" kp="50"/>', "biastype"),
    "velocity": ('<velocity name="push" joint="slider" kv="5"/>', "biastype"),
    "general_affine": ('<general name="push" joint="slider" gainprm="4" biastype="affine" biasprm="0.5 0 0"/>',
                       "biastype"),
    "filter": ('<general name="push" joint="slider" dyntype="filter" dynprm="0.05"/>', "dyntype"),
    "integrator": ('<general name="push" joint="slider" dyntype="integrator" actlimited="true" actrange="-5 5"/>',
                   "dyntype"),
    "intvelocity": ('<intvelocity name="push" joint="slider" kp="10" actrange="-1 1"/>', "dyntype"),
    "damper": ('<damper name="push" joint="slider" kv="1" ctrlrange="0 1"/>', "gaintype"),
}


@pytest.mark.parametrize("name", list(NOT_A_FORCE))
def test_an_actuator_whose_force_is_not_gain_times_ctrl_is_refused_by_name_and_attribute(tmp_path, cli, name):
    """A servo, an actuator with an activation state or a state-dependent gain or bias: MuJoCo's
    force for one ctrl changes with the state or lags it (checked on MuJoCo's own), so u cannot
    enter eq. (1) as b(x) u. The refusal names the actuator and the attribute that makes it so
    (it said only "the actuator must be a force")."""
    actuator, attribute = NOT_A_FORCE[name]
    model = model_file(tmp_path, name, actuator)
    moved = actuator_force(model, 0.5, qpos=(0.3, 0.2), qvel=(1.0, 0.0))
    still = actuator_force(model, 0.5)
    one = actuator_force(model, 1.0)
    lags = not one.any()  # an activation, 0 at the start, that has yet to follow ctrl
    assert lags or not np.allclose(moved, still) or not np.allclose(one, 2 * still)  # not g(x) u
    said = refusal(cli, tmp_path, model)
    assert "actuator 'push'" in said and attribute in said and "<motor>" in said, said


@pytest.mark.parametrize("attribute", ["ctrlrange", "forcerange"])
def test_an_actuator_range_written_high_before_low_is_refused(tmp_path, cli, attribute):
    """MuJoCo (its limited attribute left at 'auto') takes a range written high before low as
    no limit: its own actuator force at ctrl 100 is 100, unclamped. The run went on unclamped,
    where the model's author meant +-5; it is refused, naming the actuator and the range."""
    model = model_file(tmp_path, "reversed", f'<motor name="push" joint="slider" {attribute}="5 -5"/>')
    assert actuator_force(model, 100.0)[0] == 100.0  # MuJoCo's own: no clamp
    said = refusal(cli, tmp_path, model)
    assert f"actuator 'push' has {attribute} \"5 -5\", low above high" in said and '"-5 5"' in said, said


def test_two_actuators_are_refused_by_their_names(tmp_path, cli):
    model = model_file(tmp_path, "two", MOTOR + '<motor name="twist" joint="hinge"/>')
    said = refusal(cli, tmp_path, model)
    assert "2 actuators" in said and "'push'" in said and "'twist'" in said, said


def test_mujocos_own_load_error_is_one_paragraph(tmp_path, cli):
    """MuJoCo's compiler error spans lines ("... Element name 'push', id 0, line 21"): the
    refusal is one paragraph that keeps all of it."""
    model = model_file(tmp_path, "noauto", '<motor name="push" joint="slider" ctrlrange="-2 2"/>')
    model.write_text(model.read_text().replace('autolimits="true"', 'autolimits="false"'))
    with pytest.raises(ValueError) as raised:
        mujoco.MjModel.from_xml_path(str(model))
    assert "\n" in str(raised.value).strip()  # MuJoCo's own message spans lines
    said = refusal(cli, tmp_path, model)
    assert "ctrllimited" in said and "Element name 'push'" in said, said


GRAVCOMP_POLE = ('<body name="pole">', '<body name="pole" gravcomp="0.5">')
GRAVCOMP_HINGE = ('<joint name="hinge" type="hinge" axis="0 1 0"/>',
                  '<joint name="hinge" type="hinge" axis="0 1 0" actuatorgravcomp="true"/>')


def gravcomp_model(tmp_path: Path, hinge_extra: str = "") -> Path:
    """The cart-pole with half the pole's weight compensated through the hinge's actuator
    channel (``actuatorgravcomp``), as a robot arm's motors do."""
    path = model_file(tmp_path, "gravcomp")
    hinge = GRAVCOMP_HINGE[1].replace("/>", f" {hinge_extra}/>")
    path.write_text(path.read_text().replace(*GRAVCOMP_POLE).replace(GRAVCOMP_HINGE[0], hinge))
    return path


def test_gravity_compensation_through_the_actuator_channel_is_in_f(tmp_path, cli):
    """With ``actuatorgravcomp`` MuJoCo adds the compensation to qfrc_actuator, which f did not
    read: f (and the linearization, the LQR) missed half the pole's weight. The reference is
    MuJoCo's own acceleration of the file as written: T qacc at ctrl = 0 is f, the difference
    for ctrl = 1 is b; and the run's trajectory is a plain mj_step of that file driven by the
    run's own u."""
    import csv

    from hsmc_mj.plant.dynamics import Dynamics, linearize
    from hsmc_mj.plant.model import Plant

    path = gravcomp_model(tmp_path)
    model = mujoco.MjModel.from_xml_path(str(path))
    assert model.jnt_actgravcomp[1]
    data = mujoco.MjData(model)
    plant = Plant.from_file(path)
    dynamics = Dynamics(plant)
    for x in ([0, 0, 0.2, 0], [0.1, 0.3, -0.4, 1.0], [-0.3, -0.2, 0.6, -2.0]):
        qacc = []
        for ctrl in (0.0, 1.0):
            data.qpos[:], data.qvel[:], data.ctrl[0] = x[0::2], x[1::2], ctrl
            mujoco.mj_forward(model, data)
            qacc.append(data.qacc.copy())
        f, b = dynamics.at_state(np.array(x, dtype=float))
        np.testing.assert_allclose(f, qacc[0], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(b, qacc[1] - qacc[0], rtol=1e-9, atol=1e-12)
    # the linearization against MuJoCo's own finite differences of the file as written
    A, B = linearize(dynamics)
    model.opt.timestep = 1e-6
    Ad, Bd = np.zeros((4, 4)), np.zeros((4, 1))
    mujoco.mjd_transitionFD(model, mujoco.MjData(model), 1e-7, 1, Ad, Bd, None, None)
    order = [0, 2, 1, 3]  # MuJoCo's (q1, q2, v1, v2) -> (x1, x2, x3, x4)
    # (its rows of the rates, x2' and x4': the others hold O(h) terms of the discrete step)
    rates = ((Ad - np.eye(4)) / 1e-6)[np.ix_(order, order)][1::2]
    np.testing.assert_allclose(A[1::2], rates, rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(B[1::2], (Bd[:, 0] / 1e-6)[order][1::2], rtol=1e-4, atol=1e-8)
    # the run steps the file's physics: a plain mj_step driven by the run's u
    done = cli("run", scenario_file(tmp_path, path), "--record", "none", "--trajectory", tmp_path / "t.csv")
    assert done.returncode == 0, done.stdout + done.stderr
    with open(tmp_path / "t.csv") as fh:
        rows = [{k: float(v) for k, v in r.items()} for r in csv.DictReader(fh)]
    model = mujoco.MjModel.from_xml_path(str(path))
    model.opt.timestep, model.opt.integrator = 0.001, mujoco.mjtIntegrator.mjINT_RK4
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:] = [rows[0]["x1"], rows[0]["x3"]], [rows[0]["x2"], rows[0]["x4"]]
    for row, after in zip(rows, rows[1:]):
        data.ctrl[0] = row["u"]
        mujoco.mj_step(model, data)
        np.testing.assert_allclose([data.qpos[0], data.qvel[0], data.qpos[1], data.qvel[1]],
                                   [after["x1"], after["x2"], after["x3"], after["x4"]], rtol=0, atol=1e-12)


def test_gravity_compensation_clamped_with_the_actuator_is_refused(tmp_path, cli):
    """A joint with actuatorgravcomp and an actuatorfrcrange: MuJoCo clamps the compensation
    (plus any actuator force on the joint) to the range, a force of the state that f cannot
    hold as MuJoCo's passive one (MuJoCo's own: tilted 1.2 rad, the hinge gets 0.1 N m of the
    0.23 N m that compensate half the pole's weight)."""
    path = gravcomp_model(tmp_path, 'actuatorfrcrange="-0.1 0.1"')
    np.testing.assert_allclose(abs(actuator_force(path, 0.0, qpos=(0.0, 1.2))[1]), 0.1, rtol=1e-12)
    said = refusal(cli, tmp_path, path)
    assert "joint 'hinge'" in said and "actuatorgravcomp" in said and "forcerange" in said, said


#: a motor on another transmission than a joint: (actuator, extra MJCF, the dof it drives and
#: the unit the dof's generalized force has)
TRANSMISSIONS = {
    "tendon_gear_2": ('<motor name="push" tendon="t" gear="2"/>',
                      '<tendon><fixed name="t"><joint joint="slider" coef="1"/></fixed></tendon>', 0, "N"),
    "site_gear_3": ('<motor name="push" site="cartsite" gear="3 0 0 0 0 0"/>', "", 0, "N"),
    "site_torque": ('<motor name="push" site="polesite" gear="0 0 0 0 1 0"/>', "", 1, "N m"),
    "tendon_over_the_hinge": ('<motor name="push" tendon="t" gear="2"/>',
                              '<tendon><fixed name="t"><joint joint="hinge" coef="1"/></fixed></tendon>', 1, "N m"),
    "tendon_gear_1": ('<motor name="push" tendon="t"/>',
                      '<tendon><fixed name="t"><joint joint="slider" coef="1"/></fixed></tendon>', 0, "N"),
}


@pytest.mark.parametrize("name", list(TRANSMISSIONS))
def test_u_on_a_tendon_or_site_says_what_the_transmission_gets(tmp_path, cli, name):
    """A motor with gear 2 on a tendon (coef 1 over the slide) or gear 3 at a site pushes with
    2 u or 3 u (MuJoCo's own qfrc_actuator at ctrl = 1): u is a command, unit ctrl, and the
    labels say what the transmission gets, as for a joint's gear (it was labelled "N" as though
    the cart got u itself); a site's gear about an axis is a torque [N m] (labelled "N")."""
    from hsmc_mj.palette import input_note
    from hsmc_mj.plant.model import input_quantity

    actuator, extra, dof, unit = TRANSMISSIONS[name]
    path = model_file(tmp_path, name, actuator)
    xml = path.read_text().replace("  <actuator>", f"  {extra}\n  <actuator>", 1)
    path.write_text(xml.replace('<joint name="hinge" type="hinge" axis="0 1 0"/>',
                                '<joint name="hinge" type="hinge" axis="0 1 0"/><site name="polesite" pos="0 0 0.25"/>'))
    model = mujoco.MjModel.from_xml_path(str(path))
    per_u = actuator_force(path, 1.0, qpos=(0.0, 0.0))
    assert np.count_nonzero(per_u) == 1 and per_u[dof] != 0.0  # MuJoCo's own: it drives that dof alone
    u = input_quantity(model)
    target = "tendon" if "tendon" in name else "site"
    if per_u[dof] == 1.0:
        assert u["unit"] == unit and input_note(u) == "", u
    else:
        assert u["unit"] == "ctrl", u
        assert input_note(u) == f"{target} gets {per_u[dof]:g} u [{unit}]", (u, per_u)
    if dof == 1:
        return  # a torque on the pole alone: the cart-pole is then not controllable (momentum is kept)
    done = cli("run", scenario_file(tmp_path, path), "--record", "none")
    said = " ".join(done.stdout.split())
    assert done.returncode in (0, 1), done.stdout + done.stderr
    assert "max_abs_u │ " in said and f" │ {u['unit']} " in said.split("max_abs_u", 1)[1][:60], said


@pytest.mark.parametrize("actuator", ['<motor name="push" joint="slider" gear="3" ctrlrange="-2 3"/>',
                                      '<motor name="push" joint="slider" ctrlrange="0 5"/>'],
                         ids=["asymmetric", "one_sided"])
def test_make_envs_action_spec_is_the_range_mujoco_applies(tmp_path, actuator):
    """make_env's action spec bounded an asymmetric ctrlrange by its larger side ([-3, 3] for
    ctrlrange -2 3, [-5, 5] for a one-sided 0 5): an agent sampling the spec sent commands MuJoCo
    clamps. The reference is MuJoCo's own clamp: its actuator force is flat beyond the spec's
    ends and moves just inside them."""
    import hsmc_mj

    model = model_file(tmp_path, "ranged", actuator)
    env = hsmc_mj.make_env(scenario_file(tmp_path, model))
    spec = env.action_spec()
    lo, hi = float(np.ravel(spec.minimum)[0]), float(np.ravel(spec.maximum)[0])

    def force(ctrl: float) -> float:
        return float(actuator_force(model, ctrl)[0])

    assert force(lo - 1.0) == force(lo) and force(hi + 1.0) == force(hi)  # MuJoCo clamps beyond
    assert force(lo + 1e-3) != force(lo) and force(hi - 1e-3) != force(hi)  # and not inside


@pytest.mark.parametrize("actuator, joint_gets", [(MOTOR, 1.0), ('<motor name="push" joint="slider" gear="3"/>', 3.0),
                                                  ('<general name="push" joint="slider" gainprm="4" gear="-0.5"/>', -2.0)],
                         ids=["motor", "gear_3", "general_gain_4"])
def test_the_runs_json_says_what_u_is(tmp_path, cli, actuator, joint_gets):
    """--json's max_abs_u, actuator_range and the metrics are in u's units, which it did not
    state: with gear 3, max_abs_u = 2 is 6 N on the cart. ``input`` now says it as the
    recordings do; the reference is MuJoCo's own generalized force at ctrl = 1."""
    import json

    model = model_file(tmp_path, "said", actuator)
    assert actuator_force(model, 1.0)[0] == joint_gets
    done = cli("run", scenario_file(tmp_path, model), "--record", "none", "--json", tmp_path / "r.json")
    assert done.returncode in (0, 1), done.stdout + done.stderr
    said = json.loads((tmp_path / "r.json").read_text())["input"]
    assert said["target"] == "joint" and said["gear"] * said.get("gain", 1.0) == joint_gets, said
    assert said["unit"] == ("N" if joint_gets == 1.0 else "ctrl") and said.get("force_unit", "N") == "N", said


def test_linearize_says_what_bs_column_is_per(tmp_path, cli):
    """B is per unit of the actuator's ctrl: with gear 3 and ctrlrange +-2, B = 3 b_N (MuJoCo's
    own qacc per unit ctrl) and u is applied within [-2, 2]; linearize printed B with no word of
    either (--json, the tables)."""
    import json

    model = model_file(tmp_path, "geared", '<motor name="push" joint="slider" gear="3" ctrlrange="-2 2"/>')
    spec = scenario_file(tmp_path, model)
    done = cli("linearize", spec, "--json")
    assert done.returncode == 0, done.stderr
    out = json.loads(done.stdout)
    m = mujoco.MjModel.from_xml_path(str(model))
    data = mujoco.MjData(m)
    qacc = []
    for ctrl in (0.0, 1.0):
        data.ctrl[0] = ctrl
        mujoco.mj_forward(m, data)
        qacc.append(data.qacc.copy())
    np.testing.assert_allclose(out["B"][1::2], qacc[1] - qacc[0], rtol=1e-9)  # per unit of ctrl
    assert out["input"]["unit"] == "ctrl" and out["input"]["gear"] == actuator_force(model, 1.0)[0] == 3.0
    assert out["actuator_range"] == [-2.0, 2.0]
    said = " ".join(cli("linearize", spec).stdout.split())
    assert "B is per unit of u: u is the actuator's ctrl, a command (joint gets 3 u [N])" in said, said
    assert "applies u within [-2, 2]" in said, said


EQUALITY = '<equality><joint name="couple" joint1="hinge" joint2="slider" polycoef="0 0.5 0 0 0"{active}/></equality>'


@pytest.mark.parametrize("inactive", ["", ' active="false"'], ids=["active", "inactive"])
def test_an_equality_constraint_is_refused_and_an_inactive_one_runs(tmp_path, cli, inactive):
    """An active <equality> ties the joints with a constraint force f and b do not hold (MuJoCo's
    own: its qacc is not M^-1 (tau_passive - c + g u) while the constraint acts); the run went on,
    its law blind to it, and diverged without a word. An inactive one is no constraint."""
    model = model_file(tmp_path, "tied")
    model.write_text(model.read_text().replace("  <actuator>", "  " + EQUALITY.format(active=inactive) + "\n  <actuator>"))
    m = mujoco.MjModel.from_xml_path(str(model))
    data = mujoco.MjData(m)
    data.qpos[:] = (0.0, 0.2)
    mujoco.mj_forward(m, data)
    unconstrained = np.linalg.solve(_full_inertia(m, data), data.qfrc_passive - data.qfrc_bias)
    if inactive:
        done = cli("validate", scenario_file(tmp_path, model))
        assert done.returncode == 0, done.stderr
        np.testing.assert_allclose(data.qacc, unconstrained, rtol=1e-9, atol=1e-12)
        return
    assert not np.allclose(data.qacc, unconstrained)  # the constraint acts
    said = refusal(cli, tmp_path, model)
    assert "<equality> <joint name='couple'>" in said and "'hinge' and 'slider'" in said, said


def _full_inertia(model, data) -> np.ndarray:
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    return M


PID = ('<plugin name="push" plugin="mujoco.pid" instance="pid" joint="slider"/>',
       '<extension><plugin plugin="mujoco.pid"><instance name="pid"><config key="kp" value="40"/></instance>'
       '</plugin></extension>')


def test_a_plug_in_actuator_is_refused(tmp_path, cli):
    """An actuator whose force a MuJoCo plug-in computes (mujoco.pid: kp (ctrl - q)) has the
    default fixed gain, no bias and no dyntype, so it passed as a motor and ran with u reported
    as the cart's force (MuJoCo's own force for ctrl = 1 changes with q: it is not g u)."""
    model = model_file(tmp_path, "pid", PID[0])
    model.write_text(model.read_text().replace("  <option", PID[1] + "\n  <option", 1))
    assert actuator_force(model, 1.0, qpos=(0.3, 0.0))[0] != actuator_force(model, 1.0)[0]
    said = refusal(cli, tmp_path, model)
    assert "actuator 'push'" in said and "plug-in" in said and "'pid'" in said and "<motor>" in said, said


@pytest.mark.parametrize("actuator, unreachable", [('<motor name="push" joint="slider" gear="0"/>', 3),
                                                   ('<motor name="twist" joint="hinge"/>', 2)],
                         ids=["gear_0", "torque_on_the_pole"])
def test_an_lqr_on_a_plant_u_cannot_stabilize_names_the_model(tmp_path, cli, actuator, unreachable):
    """A gear of 0, or a torque between cart and pole (the cart's momentum is then kept: no u
    moves the cart's position and speed), leaves modes of the linearization out of u's reach: no
    Q and R give an LQR. It said "controller.Q: the Riccati equation has no stabilizing solution".
    The reference is MuJoCo's own linearization (mjd_transitionFD) and the PBH rank test on it."""
    model = model_file(tmp_path, "unreachable", actuator)
    m = mujoco.MjModel.from_xml_path(str(model))
    m.opt.timestep = 1e-6
    Ad, Bd = np.zeros((4, 4)), np.zeros((4, 1))
    mujoco.mjd_transitionFD(m, mujoco.MjData(m), 1e-7, 1, Ad, Bd, None, None)
    A, B = (Ad - np.eye(4)) / 1e-6, Bd / 1e-6
    lost = [lam for lam in np.linalg.eigvals(A) if lam.real > -1e-3
            and np.linalg.matrix_rank(np.hstack([A - lam * np.eye(4), B]), tol=1e-3) < 4]
    assert len(lost) == unreachable
    said = refusal(cli, tmp_path, model)
    assert "plant.model: unreachable.xml: " in said and "not stabilizable by u" in said and "controller.Q" not in said, said


#: force actuators as people write them, each run end to end: (actuator, the slide's extra
#: attributes, extra MJCF before <actuator>, <default> body)
SUPPORTED = {
    "gear_3_ctrlrange": ('<motor name="push" joint="slider" gear="3" ctrlrange="-2 2"/>', "", "", ""),
    "negative_gear": ('<motor name="push" joint="slider" gear="-2.5" ctrlrange="-2 3"/>', "", "", ""),
    "ctrllimited_true": ('<motor name="push" joint="slider" ctrllimited="true" ctrlrange="-2 2"/>', "", "", ""),
    "ctrllimited_false": ('<motor name="push" joint="slider" ctrllimited="false" ctrlrange="-2 2"/>', "", "", ""),
    "ctrl_and_force": ('<motor name="push" joint="slider" gear="2" ctrlrange="-3 3" forcerange="-2.5 4"/>', "", "", ""),
    "joint_actuatorfrcrange": ('<motor name="push" joint="slider" gear="2"/>', 'actuatorfrcrange="-3 3"', "", ""),
    "general_gain": ('<general name="push" joint="slider" gainprm="4" forcerange="-3 5"/>', "", "", ""),
    "tendon": ('<motor name="push" tendon="t" gear="2" ctrlrange="-3 3"/>', "",
               '<tendon><fixed name="t" actuatorfrcrange="-2 2"><joint joint="slider" coef="0.5"/></fixed></tendon>', ""),
    "site": ('<motor name="push" site="cartsite" gear="3 0 0 0 0 0" ctrlrange="-3 3"/>', "", "", ""),
    "default_class": ('<motor name="push" class="strong" joint="slider"/>', "", "",
                      '<default class="strong"><motor gear="4" ctrlrange="-0.5 0.5" forcerange="-1.5 1.5"/></default>'),
    "damping_armature": ('<motor name="push" joint="slider" ctrlrange="-5 5"/>', 'damping="0.5" armature="0.1"', "", ""),
    "included": ('<include file="actuator.xml"/>', "", "", ""),
}


@pytest.mark.parametrize("name", list(SUPPORTED))
def test_a_supported_actuator_runs_as_mujoco_steps_it_and_reports_what_it_applied(tmp_path, cli, name):
    """The run's trajectory is a plain mj_step of the file as written, driven by the commands
    (MuJoCo's own clamps); u in the CSV, the .rrd, the .mcap and --json's max_abs_u is the
    command as MuJoCo applies it (its qfrc_actuator for u_cmd is that for u)."""
    import csv
    import json

    import hsmc_mj

    actuator, joint, extra, default = SUPPORTED[name]
    path = model_file(tmp_path, name, actuator if name != "included" else "")
    xml = path.read_text().replace('<joint name="slider" type="slide" axis="1 0 0"/>',
                                   f'<joint name="slider" type="slide" axis="1 0 0" {joint}/>')
    xml = xml.replace("  <actuator>", f"  {extra}\n  <default>{default}</default>\n  <actuator>", 1)
    if name == "included":
        (tmp_path / "actuator.xml").write_text('<mujoco><actuator><motor name="push" joint="slider" gear="2" '
                                               'ctrlrange="-2 2"/></actuator></mujoco>')
        xml = xml.replace("<actuator>\n    \n  </actuator>", actuator)
    path.write_text(xml)
    out = tmp_path / "out"
    done = cli("run", scenario_file(tmp_path, path), "--record", "rrd,mcap", "--out", out, "--json", tmp_path / "r.json",
               "--trajectory", tmp_path / "t.csv")
    assert done.returncode == 0, done.stdout + done.stderr
    with open(tmp_path / "t.csv") as fh:
        rows = [{k: float(v) for k, v in r.items()} for r in csv.DictReader(fh)]
    model = mujoco.MjModel.from_xml_path(str(path))
    model.opt.timestep, model.opt.integrator = 0.001, mujoco.mjtIntegrator.mjINT_RK4
    data, probe = mujoco.MjData(model), mujoco.MjData(model)
    data.qpos[:], data.qvel[:] = [rows[0]["x1"], rows[0]["x3"]], [rows[0]["x2"], rows[0]["x4"]]

    def qfrc(ctrl: float) -> np.ndarray:
        probe.qpos[:], probe.qvel[:], probe.ctrl[0] = data.qpos, data.qvel, ctrl
        mujoco.mj_forward(model, probe)
        return probe.qfrc_actuator.copy()

    for row, after in zip(rows, rows[1:]):
        command = row.get("u_cmd", row["u"])
        np.testing.assert_allclose(qfrc(command), qfrc(row["u"]), rtol=1e-15, atol=1e-15)  # u is what MuJoCo applies
        data.ctrl[0] = command
        mujoco.mj_step(model, data)
        np.testing.assert_allclose([data.qpos[0], data.qvel[0], data.qpos[1], data.qvel[1]],
                                   [after["x1"], after["x2"], after["x3"], after["x4"]], rtol=0, atol=1e-12)
    assert any(r.get("u_cmd", r["u"]) != r["u"] for r in rows) == ("u_cmd" in rows[0] and name != "ctrllimited_false")
    u = np.array([r["u"] for r in rows])
    for recording in sorted(out.iterdir()):
        np.testing.assert_array_equal(hsmc_mj.load(recording).to_pandas()["u"].to_numpy(), u)
    assert json.loads((tmp_path / "r.json").read_text())["max_abs_u"] == float(np.max(np.abs(u[:-1])))


def test_a_run_that_reaches_a_tendons_range_says_where_and_when(tmp_path, cli):
    """A limited tendon (a cable with a length range, here a fixed one along the rail) is an end
    stop as a joint's range is: MuJoCo's limit constraint, which f and b do not hold. The run
    said nothing of it (only joints' ranges were reported); it now says when, at the first row
    where MuJoCo itself has the tendon's limit constraint active."""
    import csv
    import json

    path = model_file(tmp_path, "cable")
    path.write_text(path.read_text().replace(
        "  <actuator>", '  <tendon><fixed name="cable" range="-0.02 0.02"><joint joint="slider" coef="1"/></fixed>'
        "</tendon>\n  <actuator>", 1))
    done = cli("run", scenario_file(tmp_path, path), "--record", "none", "--json", tmp_path / "r.json",
               "--trajectory", tmp_path / "t.csv")
    assert done.returncode in (0, 1), done.stdout + done.stderr
    stops = json.loads((tmp_path / "r.json").read_text())["end_stops"]
    model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)

    def limit_active(row: dict) -> bool:
        data.qpos[:], data.qvel[:] = [row["x1"], row["x3"]], [row["x2"], row["x4"]]
        mujoco.mj_forward(model, data)
        return bool(np.any(data.efc_type[: data.nefc] == mujoco.mjtConstraint.mjCNSTR_LIMIT_TENDON))

    with open(tmp_path / "t.csv") as fh:
        rows = [{k: float(v) for k, v in r.items()} for r in csv.DictReader(fh)]
    first = next(k for k, r in enumerate(rows) if limit_active(r))  # MuJoCo's own: the cable goes taut
    assert stops == [{"tendon": "cable", "range": [-0.02, 0.02], "unit": "m", "t": rows[first]["t"],
                      "extreme": stops[0]["extreme"]}] and abs(stops[0]["extreme"]) >= 0.02, stops
    said = " ".join(done.stdout.split())
    assert f"tendon 'cable' reached its range [-0.02, 0.02] m at t = {rows[first]['t']:.4g} s" in said, said


@pytest.mark.parametrize("controller", ["{type: lqr, Q: [1, 1, 10, 1], R: 0.01}",
                                        "{type: hsmc, ordering: [hinge, slider], poles: [-6, -3, -1.5]}"])
def test_a_model_whose_origin_is_no_equilibrium_is_refused(tmp_path, cli, controller):
    """hsmc-mj's origin is qpos = 0; a joint's ``ref`` (here the pole's, 10 degrees) makes the
    pose the file draws qpos = ref, and qpos = 0 a tilted pole that no constant u holds (MuJoCo's
    own: its qacc at rest is not along b(0) there, and is 0 at qpos = ref). The laws, designed at
    the origin, ran to hold the tilt (the cart ran off, the run 'passed')."""
    path = model_file(tmp_path, "tilted")
    path.write_text(path.read_text().replace('autolimits="true"', 'autolimits="true" angle="degree"').replace(
        '<joint name="hinge" type="hinge" axis="0 1 0"/>', '<joint name="hinge" type="hinge" axis="0 1 0" ref="10"/>'))
    model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)

    def qacc(qpos, ctrl: float) -> np.ndarray:
        data.qpos[:], data.qvel[:], data.ctrl[0] = qpos, 0.0, ctrl
        mujoco.mj_forward(model, data)
        return data.qacc.copy()

    f, b = qacc([0, 0], 0.0), qacc([0, 0], 1.0) - qacc([0, 0], 0.0)
    residual = f - b * (b @ f) / (b @ b)  # the least that any constant u leaves
    assert np.linalg.norm(residual) > 1.0
    np.testing.assert_allclose(qacc(model.qpos0, 0.0), 0.0, atol=1e-12)  # at rest where the file draws it
    spec = scenario_file(tmp_path, path)
    spec.write_text(spec.read_text().replace("{type: lqr, Q: [1, 1, 10, 1], R: 0.01}", controller))
    done = cli("validate", spec)
    said = done.stderr.strip()
    assert done.returncode == 2 and "\n" not in said and "Traceback" not in said, done.stdout + said
    assert "plant.model: tilted.xml: " in said and "not an equilibrium" in said and "joint 'hinge'" in said, said
    assert "ref" in said, said


def test_a_vertical_slide_held_by_a_constant_u_is_an_equilibrium(tmp_path, cli):
    """Gravity along an actuated slide: qpos = 0 is at rest with a constant u (f(0) along b(0)),
    so it is not refused as no equilibrium (the LQR is refused for another reason: in free fall
    at u = 0 the pole's mode is out of u's reach)."""
    path = model_file(tmp_path, "lift")
    path.write_text(path.read_text().replace('<joint name="slider" type="slide" axis="1 0 0"/>',
                                             '<joint name="slider" type="slide" axis="0 0 1"/>'))
    spec = scenario_file(tmp_path, path)
    spec.write_text(spec.read_text().replace("controller: {type: lqr, Q: [1, 1, 10, 1], R: 0.01}",
                                             "controller: {type: lqr, Q: [1, 1, 1, 1], R: 1}\n"
                                             "limits: {angle: 3.2}").replace("[0, 0, 0.2, 0]", "[0, 0, 0.001, 0]"))
    done = cli("validate", spec)
    assert done.returncode == 2 and "not stabilizable" in done.stderr and "not an equilibrium" not in done.stderr, done.stderr


def test_a_joint_range_under_a_site_actuator_is_refused_saying_it_is_a_sites(tmp_path, cli):
    """A site's moment arm is MuJoCo's function of the bodies' poses, so a joint's
    actuatorfrcrange under it is refused; the refusal said the arm "changes with the state",
    which a researcher with a site on a cart that only slides (MuJoCo's own: the same arm at two
    states) reads as false. It now says the actuator acts at a site and why that is refused."""
    path = model_file(tmp_path, "thruster", '<motor name="push" site="cartsite" gear="2 0 0 0 0 0"/>')
    path.write_text(path.read_text().replace('<joint name="slider" type="slide" axis="1 0 0"/>',
                                             '<joint name="slider" type="slide" axis="1 0 0" actuatorfrcrange="-4 4"/>'))
    np.testing.assert_array_equal(actuator_force(path, 1.0), actuator_force(path, 1.0, qpos=(0.3, 0.5)))
    said = refusal(cli, tmp_path, path)
    assert "joint 'slider'" in said and "acts at a site" in said and "forcerange" in said, said


def test_a_mass_perturbation_of_a_body_whose_geoms_give_its_mass(tmp_path, cli):
    """plant.perturb.mass on a body without <inertial> (its geoms give its mass, as here) was
    refused. It is now the body MuJoCo compiles when the geom's mass is s times: the
    reference is MuJoCo's own compile of the file with pole's geom mass 0.2 -> 0.3."""
    from hsmc_mj.plant.perturbation import Perturbation, perturbed_model

    path = model_file(tmp_path, "geoms")
    mine = perturbed_model(path, Perturbation(mass={"pole": 1.5}))
    heavier = tmp_path / "heavier.xml"
    heavier.write_text(path.read_text().replace('size="0.02" mass="0.2"', 'size="0.02" mass="0.3"'))
    reference = mujoco.MjModel.from_xml_path(str(heavier))
    for name in ("body_mass", "body_inertia", "body_ipos", "body_iquat", "body_subtreemass"):
        np.testing.assert_allclose(getattr(mine, name), getattr(reference, name), rtol=1e-12, atol=1e-15, err_msg=name)
    done = cli("run", scenario_file(tmp_path, path), "--set", "plant.perturb.mass.pole=1.5", "--record", "none")
    assert done.returncode in (0, 1), done.stdout + done.stderr  # runs (no refusal, exit 2)


def test_a_mass_perturbation_where_the_geoms_override_any_inertial_is_refused(tmp_path, cli):
    path = model_file(tmp_path, "fromgeom")
    path.write_text(path.read_text().replace('<compiler autolimits="true"/>',
                                             '<compiler autolimits="true" inertiafromgeom="true"/>'))
    done = cli("validate", scenario_file(tmp_path, path), "--set", "plant.perturb.mass.pole=1.5")
    said = " ".join(done.stderr.split())
    assert done.returncode == 2 and "plant.perturb.mass.pole" in said and 'inertiafromgeom="true"' in said, said
    assert "Traceback" not in said


def test_a_run_says_where_mujoco_applies_dry_friction(tmp_path, cli):
    """frictionloss is a constraint force of MuJoCo's that f and b leave out: a run says where
    (the joint, its bound and unit, from MuJoCo's compiled dof_frictionloss) and the paper's
    model, which has none, says nothing of it."""
    path = model_file(tmp_path, "rough")
    path.write_text(path.read_text().replace('type="hinge" axis="0 1 0"', 'type="hinge" axis="0 1 0" frictionloss="0.05"'))
    assert mujoco.MjModel.from_xml_path(str(path)).dof_frictionloss.tolist() == [0.0, 0.05]
    done = cli("run", scenario_file(tmp_path, path), "--set", "plant.perturb.rail_friction=0.3", "--record", "none")
    said = " ".join(done.stdout.split())
    assert done.returncode in (0, 1), said + done.stderr
    assert ("MuJoCo applies dry friction (frictionloss) at joint 'slider' (0.3 N), joint 'hinge' (0.05 N m): a "
            "constraint force that f and b of eq. (1) do not include") in said, said
    from conftest import SCENARIOS

    paper = cli("run", SCENARIOS / "paper_fig3.yaml", "--set", "timing.duration=0.05", "--record", "none")
    assert paper.returncode in (0, 1) and "dry friction" not in paper.stdout, paper.stdout
