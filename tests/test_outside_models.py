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
