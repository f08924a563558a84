"""A mass-only perturbation (a Monte Carlo's plants) compiled from MuJoCo's spec is the model the
PyMJCF way compiles from the perturbed XML, bit for bit (hsmc_mj/plant/perturbation.py): the
reference is MuJoCo's whole model binary (``mj_saveModel``) of the XML PyMJCF writes."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from hsmc_mj.plant import perturbation
from hsmc_mj.plant.perturbation import Perturbation, PerturbationError, load_mjcf, perturbed_model

MODELS = sorted((Path(__file__).resolve().parents[1] / "models").glob("*.xml"))


def _binary(model: mujoco.MjModel) -> bytes:
    buf = np.empty(mujoco.mj_sizeModel(model), dtype=np.uint8)
    mujoco.mj_saveModel(model, None, buf)
    return buf.tobytes()


def _bodies_with_inertials(path: Path) -> list[str]:
    root = load_mjcf().from_path(str(path))
    return [b.name for b in root.find_all("body") if b.name and b.inertial is not None]


@pytest.mark.parametrize("path", MODELS, ids=[p.stem for p in MODELS])
def test_masses_set_on_the_spec_compile_to_the_perturbed_xmls_model(path):
    try:
        bodies = _bodies_with_inertials(path)
    except ValueError as exc:  # PyMJCF cannot read it: no perturbation of it either way
        assert path.stem != "cart_double_pendulum"
        with pytest.raises(ValueError):
            perturbed_model(path, Perturbation(mass={"x": 1.1}))
        pytest.skip(f"PyMJCF: {exc}")
    assert bodies
    rng = np.random.default_rng(len(path.stem))
    for _ in range(5):
        p = Perturbation(mass={b: float(rng.uniform(0.5, 1.5)) for b in bodies if rng.random() < 0.8 or b == bodies[0]})
        fast = perturbed_model(path, p)
        assert _binary(fast) == _binary(perturbation._pymjcf_perturbed(path, p))
        assert fast.body_mass.tolist() != mujoco.MjModel.from_xml_path(str(path)).body_mass.tolist()


def test_the_spec_path_is_the_one_taken_and_refusals_are_the_pymjcf_ones(tmp_path, monkeypatch):
    path = [p for p in MODELS if p.stem == "cart_double_pendulum"][0]
    calls = []
    monkeypatch.setattr(perturbation, "_pymjcf_perturbed", lambda *a: calls.append(a) or None)
    perturbed_model(path, Perturbation(mass={"cart": 1.1}))
    assert calls == []  # masses alone: the spec
    perturbed_model(path, Perturbation(mass={"cart": 1.1}, damping={"hinge1": 0.1}))
    assert len(calls) == 1  # anything more: PyMJCF
    monkeypatch.undo()
    with pytest.raises(PerturbationError, match="no body 'wheel'"):
        perturbed_model(path, Perturbation(mass={"wheel": 1.1}))
    with pytest.raises(ValueError):  # a zero mass: MuJoCo refuses the XML (the PyMJCF way words it)
        perturbed_model(path, Perturbation(mass={"lower_rod": 0.0}))
    # an edited file is read again
    copy = tmp_path / "m.xml"
    copy.write_text(path.read_text())
    a = perturbed_model(copy, Perturbation(mass={"cart": 2.0}))
    copy.write_text(path.read_text().replace('mass="1" diaginertia="0.001', 'mass="3" diaginertia="0.001'))
    b = perturbed_model(copy, Perturbation(mass={"cart": 2.0}))
    assert a.body_mass[1] == 2.0 and b.body_mass[1] == 6.0


@pytest.mark.parametrize("path", MODELS[:6], ids=[p.stem for p in MODELS[:6]])
def test_a_model_given_anothers_values_saves_to_its_bytes(path):
    """copy_model_values (a study worker's reuse of a built run for another Monte Carlo plant):
    the model a run set up (its timestep, integrator, flags) takes another perturbation's values
    and then is that model, byte for byte, with the run's options."""
    try:
        bodies = _bodies_with_inertials(path)
    except ValueError as exc:
        pytest.skip(f"PyMJCF: {exc}")
    held = perturbed_model(path, Perturbation(mass={bodies[0]: 1.07}))
    held.opt.timestep, held.opt.integrator = 0.002, int(mujoco.mjtIntegrator.mjINT_EULER)
    other = perturbed_model(path, Perturbation(mass={b: 0.9 + 0.05 * k for k, b in enumerate(bodies)}))
    other.opt.timestep, other.opt.integrator = held.opt.timestep, held.opt.integrator
    assert _binary(held) != _binary(other)
    perturbation.copy_model_values(held, other)
    assert _binary(held) == _binary(other)
    with pytest.raises(ValueError, match="structure"):
        perturbation.copy_model_values(held, mujoco.MjModel.from_xml_string("<mujoco><worldbody/></mujoco>"))


def test_a_parameter_change_makes_the_model_the_other_compiled_one():
    """copy_parameters (a parameter event mid-run; make_env's reset to the pristine model): the
    stepped model, with the run's options, becomes byte for byte the other perturbation's
    compiled model (lengths, damping and gravity besides masses)."""
    path = MODELS[[p.stem for p in MODELS].index("cart_double_pendulum")]
    held = perturbed_model(path, Perturbation(mass={"cart": 1.1}))
    held.opt.timestep, held.opt.integrator = 0.0005, int(mujoco.mjtIntegrator.mjINT_RK4)
    other = perturbed_model(path, Perturbation(mass={"lower_rod": 0.8}, length={"lower_rod": 1.2}, gravity=9.5,
                                               rail_damping=0.3))
    other.opt.timestep, other.opt.integrator = held.opt.timestep, held.opt.integrator
    perturbation.copy_parameters(held, other)
    assert _binary(held) == _binary(other)
