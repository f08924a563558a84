"""A PyMJCF generator of cart + k serially hinged thin-rod inverted pendulums (n = k + 1).

The plant of eq. (1) for any n, built like the paper's (see ``models/cart_double_pendulum.xml``):
a cart of mass M on a frictionless x rail, force u on it; rod i a uniform thin rod of mass m_i and
FULL length l_i, its centre of mass at l_i / 2 and inertia m_i l_i^2 / 12 about it (explicit
``<inertial>``: a capsule's derived inertia is not a thin rod's); rod i+1 hinged at rod i's tip.
Geoms only draw (mass 0, contacts disabled).

The paper's coordinates are the rods' ABSOLUTE angles from vertical (rod 1 first) and then the
cart position; MuJoCo's nested hinges are relative, so the declared map is

    x_{2i-1} = hinge_1 + ... + hinge_i   (i = 1..k),     x_{2n-1} = slide.

    python -m hsmc_mj.plant.models_gen        regenerates models/cart_pendulum.xml (n = 2) and
                                        models/cart_triple_pendulum.xml (n = 4)
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from .perturbation import load_mjcf

__all__ = ["cart_pendulum", "coordinate_names", "coordinate_map", "SHIPPED"]

#: Generated files in models/ and their number of rods.
SHIPPED = {"cart_pendulum.xml": 1, "cart_triple_pendulum.xml": 3}

_ROD_NAMES = {1: ["pendulum"], 2: ["lower", "upper"], 3: ["lower", "middle", "upper"]}
_COLOURS = ["0.85 0.45 0.15 1", "0.9 0.7 0.2 1", "0.55 0.75 0.3 1", "0.5 0.3 0.7 1"]


def coordinate_names(links: int) -> list[str]:
    """The paper-coordinate names: the rods bottom to top, then ``cart``."""
    rods = _ROD_NAMES.get(links, [f"rod{i + 1}" for i in range(links)])
    return [*rods, "cart"]


def coordinate_map(links: int) -> np.ndarray:
    """T with p = T qpos, qpos = (slide, hinge_1..hinge_k): absolute angles, then the cart."""
    n = links + 1
    T = np.zeros((n, n))
    for i in range(links):
        T[i, 1 : i + 2] = 1.0  # absolute angle of rod i = sum of the relative hinges below it
    T[links, 0] = 1.0
    return T


def cart_pendulum(
    links: int,
    rod_mass: float | Sequence[float] = 1.0,
    rod_length: float | Sequence[float] = 0.1,
    cart_mass: float = 1.0,
    gravity: float = 9.81,
    model_name: str | None = None,
) -> "mjcf.RootElement":
    """The MJCF (PyMJCF element tree) of a cart with ``links`` thin rods; defaults are the paper's."""
    if links < 1:
        raise ValueError("a cart pendulum needs at least one rod")
    masses = [float(rod_mass)] * links if np.isscalar(rod_mass) else [float(v) for v in rod_mass]
    lengths = [float(rod_length)] * links if np.isscalar(rod_length) else [float(v) for v in rod_length]
    if len(masses) != links or len(lengths) != links:
        raise ValueError(f"expected {links} rod masses and lengths")
    names = coordinate_names(links)
    root = load_mjcf().RootElement(model=model_name or f"cart_{links}_link_pendulum")
    root.compiler.angle = "radian"
    root.compiler.inertiafromgeom = "false"
    root.compiler.autolimits = True
    root.option.timestep = 0.001
    root.option.integrator = "RK4"
    root.option.gravity = [0.0, 0.0, -gravity]
    root.option.flag.contact = "disable"
    root.visual.__getattr__("global").offwidth = 1280
    root.visual.__getattr__("global").offheight = 720
    root.custom.add("text", name="hsmc:coordinates", data=" ".join(names))
    T = coordinate_map(links)
    root.custom.add("numeric", name="hsmc:map", size=T.size, data=T.reshape(-1).tolist())
    root.default.geom.contype = 0
    root.default.geom.conaffinity = 0
    root.default.geom.mass = 0

    world = root.worldbody
    world.add("light", pos=[0, -1, 1.5], dir=[0, 1, -1])
    world.add("geom", name="floor", type="plane", size=[2, 1, 0.01], pos=[0, 0, -0.06], rgba=[0.9, 0.9, 0.9, 1])
    world.add("geom", name="rail", type="box", size=[1.5, 0.006, 0.006], pos=[0, 0, -0.03], rgba=[0.4, 0.4, 0.45, 1])
    total = sum(lengths)
    world.add("camera", name="side", pos=[0, -0.8 * max(1.0, total / 0.2), 0.5 * total], xyaxes=[1, 0, 0, 0, 0, 1])
    cart = world.add("body", name="cart")
    cart.add("joint", name="slide", type="slide", axis=[1, 0, 0])
    cart.add("inertial", pos=[0, 0, 0], mass=cart_mass, diaginertia=[1e-3, 1e-3, 1e-3])
    cart.add("geom", name="cart", type="box", size=[0.04, 0.025, 0.02], pos=[0, 0, -0.01], rgba=[0.2, 0.35, 0.7, 1])
    parent, pos = cart, [0.0, 0.0, 0.0]
    for i, (m, l) in enumerate(zip(masses, lengths)):
        rod = parent.add("body", name=f"{names[i]}_rod", pos=pos)
        rod.add("joint", name=f"hinge{i + 1}", type="hinge", axis=[0, 1, 0])
        inertia = m * l * l / 12.0  # thin uniform rod about its centre of mass
        rod.add("inertial", pos=[0, 0, l / 2], mass=m, diaginertia=[inertia, inertia, 1e-10])
        rod.add("geom", name=f"{names[i]}_rod", type="capsule", size=[0.006], fromto=[0, 0, 0, 0, 0, l],
                rgba=_COLOURS[i % len(_COLOURS)])
        parent, pos = rod, [0.0, 0.0, l]
    root.actuator.add("motor", name="cart_force", joint="slide", gear=[1])
    return root


def _write(path: Path, links: int) -> None:
    xml = cart_pendulum(links, model_name=path.stem).to_xml_string()
    header = (
        f"<!--\n  Generated by `python -m hsmc_mj.plant.models_gen` (hsmc_mj/plant/models_gen.py): a cart (M = 1 kg) with\n"
        f"  {links} thin uniform rod(s), m = 1 kg and FULL length l = 0.1 m each, centre of mass at l/2,\n"
        f"  inertia m l^2 / 12; n = {links + 1} subsystems. The map in <custom> gives the paper's\n"
        f"  coordinates: the rods' absolute angles (sums of the relative hinges), then the cart.\n-->\n"
    )
    path.write_text(header + xml)


if __name__ == "__main__":
    models = Path(__file__).resolve().parents[2] / "models"
    for name, links in SHIPPED.items():
        _write(models / name, links)
        print(f"wrote {models / name}")
