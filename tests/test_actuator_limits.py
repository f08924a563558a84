"""The model's own actuator limits, coordinate kinds and the default coordinate map (issue 19).

MuJoCo clamps ``ctrl`` to an actuator's ``ctrlrange``, its force to ``forcerange`` and a
joint's total actuator force to ``actuatorfrcrange``, silently. hsmc-mj applies the same clamp
as the last stage of the actuator chain, so the u it reports, records and checks is what the
actuator applied (u_cmd the commanded value). The references here are MuJoCo's own clamps
(a model limited one way runs as one limited another) and the scenario's saturation stage.
"""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path

import mujoco
import numpy as np
import pytest

from conftest import MODEL, SCENARIOS
from hsmc_mj.loop.actuators import model_range
from hsmc_mj.plant.dynamics import Dynamics
from hsmc_mj.plant.model import Plant

PAPER_XML = MODEL.read_text()
MOTOR = re.compile(r"<motor ([^/]*)/>")


def with_motor(tmp_path: Path, name: str, extra: str, xml: str = PAPER_XML) -> Path:
    """The paper's model with ``extra`` attributes on its motor (and the rest unchanged)."""
    path = tmp_path / f"{name}.xml"
    path.write_text(MOTOR.sub(lambda m: f"<motor {m.group(1)} {extra}/>", xml, count=1))
    return path


def scenario(tmp_path: Path, name: str, model: Path, body: str = "") -> Path:
    path = tmp_path / f"{name}.yaml"
    path.write_text(f"extends: {SCENARIOS / 'paper_fig3.yaml'}\nname: {name}\nplant: {{model: {model}}}\n"
                    f"expect: {{diverged: true}}\n{body}")
    return path


def rows(path: Path) -> list[dict[str, float]]:
    with open(path) as fh:
        return [{k: float(v) for k, v in r.items()} for r in csv.DictReader(fh)]


def test_a_models_ctrlrange_runs_exactly_as_the_scenarios_saturation_stage(tmp_path, cli, engine):
    model = with_motor(tmp_path, "paper_50", 'ctrlrange="-50 50"')
    mine = scenario(tmp_path, "ctrlrange_50", model)
    a = cli("run", mine, "--record", "none", "--trajectory", tmp_path / "a.csv", "--json", tmp_path / "a.json")
    b = cli("run", SCENARIOS / "realism" / "saturation_50N.yaml", "--record", "none",
            "--trajectory", tmp_path / "b.csv", "--json", tmp_path / "b.json")
    assert a.returncode == 0 and b.returncode == 0, (a.stdout, a.stderr, b.stderr)
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()  # step for step
    report = json.loads((tmp_path / "a.json").read_text())
    assert report["max_abs_u"] == 50.0 and report["actuator_range"] == [-50.0, 50.0]
    first = rows(tmp_path / "a.csv")[0]
    assert first["u"] == 50.0 and first["u_cmd"] > 200  # the paper's 292.7 N command, as applied
    assert "clamps it to [-50, 50] (its ctrlrange)" in a.stdout


@pytest.mark.parametrize("limit", ['forcerange="-20 35"', "actuatorfrcrange"])
def test_an_asymmetric_limit_is_mujocos_own_clamp(tmp_path, cli, limit):
    """ctrlrange, forcerange and the joint's actuatorfrcrange clamp at different points of
    MuJoCo's actuation; hsmc-mj's one clamp of u reproduces each, bit for bit."""
    reference = with_motor(tmp_path, "ctrl", 'ctrlrange="-20 35"')
    if limit == "actuatorfrcrange":  # on the slide joint, with a gear: force = 2.5 ctrl
        xml = re.sub(r'(<joint name="slide"[^/]*)/>', r'\1 actuatorfrcrange="-50 87.5"/>', PAPER_XML, count=1)
        other = with_motor(tmp_path, "other", "", xml.replace('gear="1"', 'gear="2.5"'))
        reference = with_motor(tmp_path, "ctrl", 'ctrlrange="-20 35"', PAPER_XML.replace('gear="1"', 'gear="2.5"'))
    else:
        other = with_motor(tmp_path, "other", limit)
    out = {}
    for name, model in (("ctrl", reference), ("other", other)):
        done = cli("run", scenario(tmp_path, name, model, "timing: {duration: 0.5}\n"), "--record", "none",
                   "--trajectory", tmp_path / f"{name}.csv", "--json", tmp_path / f"{name}.json")
        assert done.returncode in (0, 1), done.stderr
        out[name] = rows(tmp_path / f"{name}.csv")
        said = " ".join(done.stdout.split())
        binding = "ctrlrange" if name == "ctrl" else "forcerange" if "forcerange" in limit else "joint 'slide' actuatorfrcrange"
        assert f"clamps it to [-20, 35] (its {binding});" in said, said  # the limit that sets u's clamp
    assert out["ctrl"] == out["other"]
    u = np.array([r["u"] for r in out["ctrl"][:-1]])
    cmd = np.array([r["u_cmd"] for r in out["ctrl"][:-1]])
    assert u.max() == 35.0 and u.min() >= -20.0 and (u == -20.0).any()
    assert np.array_equal(u, np.clip(cmd, -20.0, 35.0))


def test_the_clamp_of_u_names_the_limit_at_each_end(tmp_path):
    """Where two limits act, each end of u's range is set by the tighter one: here the
    ctrlrange below (-3 > -5) and the forcerange above (6 < 7), as MuJoCo's actuator_force
    shows at commands beyond both."""
    from hsmc_mj.plant.actuator_limits import binding_limits, ctrl_limits

    model = mujoco.MjModel.from_xml_path(str(with_motor(tmp_path, "m", 'ctrlrange="-3 7" forcerange="-5 6"')))
    assert ctrl_limits(model) == [("ctrlrange", -3.0, 7.0), ("forcerange", -5.0, 6.0)]
    assert binding_limits(model) == (["ctrlrange"], ["forcerange"])
    data = mujoco.MjData(model)
    for cmd, applied in ((-100.0, -3.0), (100.0, 6.0)):
        data.ctrl[0] = cmd
        mujoco.mj_forward(model, data)
        assert data.actuator_force[0] == applied


def test_the_applied_u_is_what_mujocos_actuator_applies(tmp_path):
    """MuJoCo's own actuator_force after its clamps, at commands inside and beyond the range."""
    model = mujoco.MjModel.from_xml_path(str(with_motor(tmp_path, "m", 'ctrlrange="-3 7" forcerange="-5 9"')))
    lo, hi = model_range(model)
    data = mujoco.MjData(model)
    for cmd in (-100.0, -4.0, 0.5, 6.0, 8.0, 100.0):
        data.ctrl[0] = cmd
        mujoco.mj_forward(model, data)
        assert data.actuator_force[0] == float(np.clip(cmd, lo, hi))
    assert (lo, hi) == (-3.0, 7.0)


def test_a_dm_control_model_runs_unmodified_and_reports_the_applied_torque(tmp_path, cli):
    """dm_control's acrobot (elbow motor, gear 2, ctrlrange +-1), from the installed package,
    with the default coordinate map (its joints in qpos order, named after them)."""
    import dm_control

    path = Path(dm_control.__file__).parent / "suite" / "acrobot.xml"
    before = path.read_bytes()
    spec = tmp_path / "acrobot.yaml"
    spec.write_text("plant: {model: 'dm_control:suite/acrobot.xml'}\ninitial_state: [0.05, 0, 0, 0]\n"
                    "controller: {type: lqr, Q: [10, 1, 10, 1], R: 1}\ndisturbance: {enabled: false}\n"
                    "timing: {duration: 1}\nexpect: {}\n")
    done = cli("run", spec, "--record", "none", "--json", tmp_path / "r.json", "--trajectory", tmp_path / "t.csv")
    assert done.returncode in (0, 1), done.stderr
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["actuator_range"] == [-1.0, 1.0] and report["max_abs_u"] <= 1.0
    assert max(abs(r["u_cmd"]) for r in rows(tmp_path / "t.csv")) > 1.0  # the LQR asks for more
    assert path.read_bytes() == before
    plant = Plant.from_file(path)
    assert plant.names == ("shoulder", "elbow") and plant.kinds == ("angle", "angle")
    assert np.array_equal(plant.T, np.eye(2))
    # b includes the gear: MuJoCo's qacc for ctrl = 1 minus that for ctrl = 0 is b (d = 0)
    data = mujoco.MjData(plant.model)
    qacc = []
    for ctrl in (0.0, 1.0):
        data.ctrl[0] = ctrl
        mujoco.mj_forward(plant.model, data)
        qacc.append(data.qacc.copy())
    assert np.allclose(Dynamics(plant).at_state(np.zeros(4))[1], qacc[1] - qacc[0], rtol=1e-12, atol=1e-12)


WHEEL = """<mujoco model="wheel">
  <worldbody>
    <body name="wheel">
      <joint name="spin" type="hinge" axis="0 0 1"/>
      <inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
      <geom type="cylinder" size="0.1 0.01" mass="0" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <actuator><motor joint="spin" gear="1"/></actuator>
</mujoco>
"""


def test_a_rotor_turns_freely_and_its_kind_is_reported(tmp_path, cli):
    """A hinge declared ``rotor`` has no divergence limit: a wheel spun at 10 rad/s under a weak
    LQR turns far past pi/2 before it is brought back; as an ``angle`` (a hinge's default) that
    is "diverged"."""
    (tmp_path / "wheel.xml").write_text(WHEEL)
    spec = tmp_path / "spin.yaml"
    spec.write_text("plant: {model: wheel.xml}\ncontroller: {type: lqr, Q: [1, 1], R: 100}\n"
                    "initial_state: [0, 10]\ntiming: {duration: 4}\ndisturbance: {enabled: false}\n")
    as_angle = cli("run", spec, "--record", "none", "--json", tmp_path / "a.json")
    as_rotor = cli("run", spec, "--set", "plant.kinds=[rotor]", "--record", "none", "--json", tmp_path / "r.json")
    a, r = (json.loads((tmp_path / f).read_text()) for f in ("a.json", "r.json"))
    assert as_angle.returncode == 1 and a["status"] == "diverged" and "x1" in a["reason"], as_angle.stdout
    assert as_rotor.returncode == 0 and r["status"] == "completed", as_rotor.stdout
    assert r["coordinate_kinds"] == ["rotor"] and r["limits"] == [None, None] and a["limits"][0] == np.pi / 2
    assert r["metrics"]["max_abs.x1"] > np.pi / 2


def test_kinds_from_the_model_and_bad_kinds_are_clear_errors(tmp_path, cli):
    xml = PAPER_XML.replace('<text name="hsmc:coordinates"', '<text name="hsmc:kinds" data="angle rotor position"/>\n'
                            '    <text name="hsmc:coordinates"')
    assert "hsmc:kinds" in xml
    path = tmp_path / "kinds.xml"
    path.write_text(xml)
    assert Plant.from_file(path).kinds == ("angle", "rotor", "position")
    spec = scenario(tmp_path, "bad", path, "")
    done = cli("validate", spec, "--set", "plant.kinds=[angle, position, position]")
    assert done.returncode == 2 and "plant.kinds" in done.stderr and "hinge" in done.stderr, done.stderr
    done = cli("validate", spec, "--set", "plant.kinds=[angle, wheel, position]")
    assert done.returncode == 2 and "plant.kinds" in done.stderr and "rotor" in done.stderr, done.stderr


# -- every clamp MuJoCo applies, as one clamp of ctrl ------------------------------------------
CART_POLE = (SCENARIOS.parent / "models" / "cart_pendulum.xml").read_text()
ACTUATOR = re.compile(r"<actuator>.*</actuator>", re.S)
SLIDE = '<joint name="slide" class="/" type="slide" axis="1 0 0"'
#: name -> (what replaces the actuator, extra attributes on the slide joint, <option> flags,
#: the range of ctrl MuJoCo applies unclamped, worked out by hand from its clamps)
LIMITED = {
    "gain_and_gear": ('<general name="a" joint="slide" gear="2" gainprm="5" ctrlrange="-10 10" forcerange="-30 30"/>',
                      "", "", (-6.0, 6.0)),  # force 5 ctrl within +-30
    "tendon_range": ('<motor name="a" tendon="t" gear="1"/>', "", "", (-3.0, 3.0)),
    "joint_range_through_a_tendon": ('<motor name="a" tendon="t" gear="1.5"/>', 'actuatorfrcrange="-6 6"', "",
                                     (-2.0, 2.0)),  # the slide gets 1.5 * 2 * ctrl, within +-6
    "jointinparent": ('<motor name="a" jointinparent="slide" gear="4" ctrlrange="-9 9"/>', 'actuatorfrcrange="-8 8"', "",
                      (-2.0, 2.0)),
    "clampctrl_off": ('<motor name="a" joint="slide" ctrlrange="-5 5"/>', "", 'clampctrl="disable"', None),
    "clampctrl_off_forcerange": ('<motor name="a" joint="slide" ctrlrange="-5 5" forcerange="-4 7"/>', "",
                                 'clampctrl="disable"', (-4.0, 7.0)),
}


def limited_model(tmp_path: Path, name: str, actuator: str, joint: str = "", flags: str = "", tendon: str = "") -> Path:
    tendons = tendon or '<tendon><fixed name="t"><joint joint="slide" coef="2"/></fixed></tendon>'
    if "tendon_range" in name:
        tendons = tendons.replace('<fixed name="t"', '<fixed name="t" actuatorfrcrange="-3 3"')
    xml = ACTUATOR.sub(tendons + "\n  <actuator>" + actuator + "</actuator>", CART_POLE)
    xml = xml.replace(SLIDE, SLIDE + " " + joint).replace('<flag contact="disable"/>', f'<flag contact="disable" {flags}/>')
    path = tmp_path / f"{name}.xml"
    path.write_text(xml)
    return path


@pytest.mark.parametrize("name", list(LIMITED))
def test_the_range_is_exactly_where_mujoco_applies_ctrl_unclamped(tmp_path, name):
    """The reference is MuJoCo's own generalized actuator force: at any command it is what the
    clamped command gives, and inside the range it is linear in ctrl (no clamp of MuJoCo's
    bites there)."""
    actuator, joint, flags, expected = LIMITED[name]
    model = Plant.from_file(limited_model(tmp_path, name, actuator, joint, flags)).model
    assert model_range(model) == expected
    data = mujoco.MjData(model)

    def qfrc(ctrl: float) -> np.ndarray:
        data.ctrl[0] = ctrl
        mujoco.mj_forward(model, data)
        return data.qfrc_actuator.copy()

    unit = qfrc(1.0)
    lo, hi = expected or (-1e4, 1e4)
    for cmd in (-1e4, -50.0, -7.5, -3.0, -1.0, 0.25, 2.5, 6.5, 11.0, 1e4):
        clamped = float(np.clip(cmd, lo, hi))
        # equal to the last bits (a tendon's clamp scales the force by range / total: one rounding)
        np.testing.assert_allclose(qfrc(cmd), qfrc(clamped), rtol=4e-16, atol=0)
        np.testing.assert_allclose(qfrc(clamped), clamped * unit, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("tendon, why", [
    ('<tendon><fixed name="t"><joint joint="slide" coef="2"/><joint joint="hinge1" coef="0.1"/></fixed></tendon>',
     "also moves other joints"),
    ('<tendon><spatial name="t"><site site="s0"/><site site="s1"/></spatial></tendon>', "changes with the state")],
    ids=["fixed_over_two_joints", "spatial"])
def test_a_joint_range_that_is_no_clamp_of_ctrl_is_refused_with_what_to_use(tmp_path, cli, tendon, why):
    """A joint's actuatorfrcrange clamps its own component of the generalized force: through a
    tendon over several joints, or a moment arm that changes, that is not b(x) u for any u."""
    path = limited_model(tmp_path, "refused", '<motor name="a" tendon="t"/>', 'actuatorfrcrange="-6 6"', tendon=tendon)
    xml = path.read_text().replace('<body name="cart">', '<site name="s0" pos="-1 0 0"/>\n    <body name="cart">')
    path.write_text(xml.replace('<joint name="hinge1"', '<site name="s1"/>\n        <joint name="hinge1"'))
    spec = scenario(tmp_path, "refused", path, "initial_state: [0.1, 0, 0, 0]\ncontroller: {type: lqr, Q: [1, 1, 1, 1], R: 1}\n")
    done = cli("validate", spec)
    assert done.returncode == 2, done.stdout + done.stderr
    said = " ".join(done.stderr.split())
    assert "joint 'slide'" in said and why in said and "forcerange" in said and "Traceback" not in said, said


def test_a_tendon_actuators_limit_is_reported_and_applied_by_the_cli(tmp_path, cli):
    """The audit's case: a motor on a fixed tendon (coef 2) and the slide's actuatorfrcrange of
    +-6 N: MuJoCo applies ctrl within +-3; the run reports that range, u within it, u_cmd beyond."""
    path = limited_model(tmp_path, "tendon", '<motor name="a" tendon="t"/>', 'actuatorfrcrange="-6 6"')
    spec = tmp_path / "tendon.yaml"
    spec.write_text(f"plant: {{model: {path}}}\ninitial_state: [pi/8, 0, 0, 0]\ntiming: {{duration: 0.5}}\n"
                    "controller: {type: lqr, Q: [100, 1, 1, 1], R: 0.001}\ndisturbance: {enabled: false}\nexpect: {}\n")
    done = cli("run", spec, "--record", "none", "--json", tmp_path / "r.json", "--trajectory", tmp_path / "t.csv")
    assert done.returncode in (0, 1), done.stderr
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["actuator_range"] == [-3.0, 3.0] and report["metrics"]["max_abs_u"] == 3.0
    assert max(abs(r["u_cmd"]) for r in rows(tmp_path / "t.csv")) > 3.0  # the LQR asks for more


@pytest.mark.parametrize("kind", ["ball", "free"])
def test_a_ball_or_free_joint_is_refused_by_its_name(tmp_path, cli, kind):
    """Only hinges and slides fit eq. (1): the error names the joint and its type (it said only
    nq != nv, which a ball or free joint also gives)."""
    joint = '<joint name="hinge1" class="/" type="hinge" axis="0 1 0"/>'
    assert joint in CART_POLE
    if kind == "ball":
        xml, name = CART_POLE.replace(joint, '<joint name="hinge1" class="/" type="ball"/>'), "hinge1"
    else:  # a free joint is a top-level body's: a floating one beside the cart
        xml, name = CART_POLE.replace('<body name="cart">', '<body name="floater"><freejoint name="floating"/>'
                                      '<inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/></body>\n    <body name="cart">'), "floating"
    path = tmp_path / f"{kind}.xml"
    path.write_text(xml)
    spec = scenario(tmp_path, kind, path, "controller: {type: lqr, Q: [1, 1, 1, 1], R: 1}\n")
    done = cli("validate", spec)
    said = " ".join(done.stderr.split())
    assert done.returncode == 2 and f"joint {name!r} is a {kind} joint" in said and "Traceback" not in said, said


def test_a_run_that_reaches_a_joints_end_stop_says_where_and_when(tmp_path, cli):
    """dm_control's cart-pole from a 0.6 rad tilt drives its cart into the rail's end (the
    slider's range, +-1.8 m). MuJoCo's limit constraint acts there, which f and b do not model:
    the run says so, at the first row where MuJoCo itself has that constraint active (checked
    with MuJoCo's own constraint list at the rows' states). The shipped start reaches no end."""
    spec = SCENARIOS / "class" / "dm_cartpole_hsmc.yaml"
    done = cli("run", spec, "--set", "initial_state=[0,0,0.6,0]", "--record", "none", "--json", tmp_path / "r.json",
               "--trajectory", tmp_path / "t.csv")
    assert done.returncode in (0, 1), done.stderr
    said = " ".join(done.stdout.split())
    report = json.loads((tmp_path / "r.json").read_text())
    [stop] = report["end_stops"]
    assert stop["joint"] == "slider" and stop["range"] == [-1.8, 1.8] and abs(stop["extreme"]) > 1.8
    assert stop["unit"] == "m"  # a slide's position
    assert (f"joint 'slider' reached its range [-1.8, 1.8] m at t = {stop['t']:.4g} s (to {stop['extreme']:.4g} m)"
            in said), said
    plant = Plant.from_file(report["resolved_scenario"]["plant"]["model"].replace(
        "dm_control:", str(Path(__import__("dm_control").__file__).parent) + "/"))
    model, data = plant.model, mujoco.MjData(plant.model)

    def limit_active(row: dict) -> bool:
        x = np.array([row[f"x{k + 1}"] for k in range(2 * plant.n)])
        data.qpos[:], data.qvel[:] = plant.T_inv @ x[0::2], plant.T_inv @ x[1::2]
        mujoco.mj_forward(model, data)
        return bool(np.any(data.efc_type[: data.nefc] == mujoco.mjtConstraint.mjCNSTR_LIMIT_JOINT))

    table = rows(tmp_path / "t.csv")
    first = next(k for k, r in enumerate(table) if r["t"] == stop["t"])
    assert limit_active(table[first]) and not any(limit_active(r) for r in table[:first])
    shipped = cli("run", spec, "--record", "none", "--json", tmp_path / "s.json")
    assert shipped.returncode == 0 and json.loads((tmp_path / "s.json").read_text())["end_stops"] == []
