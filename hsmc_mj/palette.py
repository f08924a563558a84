"""The one palette (and the units) of every signal, used alike by the Rerun blueprint (:mod:`.recorders.rerun_recorder`),
the matplotlib figures of ``plot``/``report`` (:mod:`.analysis.figures`) and the docs' figures.

Each panel has a colour set of its own (no colour is shared by two panels), and within a
panel each series a colour of its own, the same in every tool: x1 is the same blue in Rerun
and in ``plot``. Every colour reads on a white page (matplotlib) and on Rerun's dark theme.
A model with more coordinates than a set has colours cycles through the set.
"""

from __future__ import annotations

__all__ = ["STATES", "FORCE", "LAYERS", "SURFACES", "DISTURBANCES", "PUSHES", "PANEL_SETS", "PUSH_SCENARIO", "rgb",
           "state_color", "force_color", "layer_color", "surface_color", "disturbance_color", "push_color",
           "is_position", "position_unit", "rate_unit", "rate_units", "disturbance_units", "input_note",
           "LYAPUNOV", "layer_signal", "ROA_OUTCOMES"]

#: the paper's coordinates x1, x3, x5, ... (and their rates and measured values): Tableau blue,
#: orange, green, purple
STATES = ("#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#17a589")
#: the control force: u applied, u_cmd commanded, then the parts (equivalent, switching, compensator)
FORCE = {"u": "#d62728", "u_cmd": "#6a3d9a", "equivalent": "#17becf", "switching": "#bcbd22",
         "compensator": "#e377c2"}
#: further parts a plug-in controller may have
FORCE_MORE = ("#f4a582", "#b2abd2")
#: the layer surfaces S_1..S_n: brown, gold, magenta, teal
LAYERS = ("#a0522d", "#e6ab02", "#d81b60", "#00897b")
#: the subsystem surfaces s_1..s_n: light blue, salmon, light green, lavender
SURFACES = ("#6baed6", "#fc9272", "#74c476", "#bcbddc")
#: the disturbances d_1..d_n: indigo, dark orange, olive green, ochre
DISTURBANCES = ("#5e60ce", "#d95f02", "#66a61e", "#a6761d")
#: the pushes: the viewer's on each coordinate, then the scenario's timed pushes (Cartesian |F|)
PUSHES = ("#f781bf", "#ffd92f", "#4dd0e1", "#b15928")
PUSH_SCENARIO = "#ff4500"

#: a region-of-attraction map's starts that do not settle, by outcome (colour-blind safe: the
#: Okabe-Ito vermillion and reddish purple, and greys, none in the settling time's viridis); and
#: the starts of a refined map not simulated, taken from their cell (roa.refine)
ROA_OUTCOMES = {"diverged": "#d55e00", "unsettled": "#cc79a7", "failed": "#5f5f5f", "success_unsettled": "#56b4e9",
                "inferred_settles": "#cfe8c9", "inferred_unsettled": "#d9d9d9"}

#: every panel's set, by name (for tests and docs)
PANEL_SETS = {"states": STATES, "force": tuple(FORCE.values()) + FORCE_MORE, "layers": LAYERS,
              "surfaces": SURFACES, "disturbances": DISTURBANCES, "pushes": PUSHES + (PUSH_SCENARIO,)}


def rgb(color: str) -> tuple[int, int, int]:
    """``"#rrggbb"`` as 0..255 integers (what Rerun takes)."""
    return tuple(int(color[i:i + 2], 16) for i in (1, 3, 5))


def _cycle(colors, i: int) -> str:
    return colors[i % len(colors)]


def state_color(i: int) -> str:
    """Coordinate i (0-based): x_{2i+1}, its rate x_{2i+2}, its measured y."""
    return _cycle(STATES, i)


def force_color(name: str, j: int = 0) -> str:
    """``u``, ``u_cmd`` or a part's name (``equivalent``...); an unknown part by its index."""
    return FORCE.get(name) or _cycle(FORCE_MORE, j)


def layer_color(i: int) -> str:
    return _cycle(LAYERS, i)


def surface_color(i: int) -> str:
    return _cycle(SURFACES, i)


def disturbance_color(i: int) -> str:
    return _cycle(DISTURBANCES, i)


def push_color(i: int | None) -> str:
    """The viewer's push on coordinate i; None: the scenario's timed pushes."""
    return PUSH_SCENARIO if i is None else _cycle(PUSHES, i)


#: a coordinate's unit by its kind (:data:`hsmc_mj.plant.model.KINDS`)
KIND_UNITS = {"angle": "rad", "rotor": "rad", "position": "m"}


def kinds_of(names, kinds=None) -> list[str]:
    """Each coordinate's kind: ``kinds`` (the plant's, which recordings store as
    ``coordinate_kinds``), else, for a recording made before they were stored, guessed from
    the name (the cart is a position, every other coordinate an angle)."""
    if kinds:
        return list(kinds)
    return ["position" if c == "cart" or c.startswith(("cart", "slider", "x_")) else "angle" for c in names]


def is_position(kind: str) -> bool:
    """Whether a coordinate of this kind is a position [m] rather than an angle [rad]."""
    return kind == "position"


def position_unit(kind: str) -> str:
    return KIND_UNITS.get(kind, "rad")


def rate_unit(kind: str) -> str:
    return position_unit(kind) + "/s"


def rate_units(kinds) -> str:
    """The units of a sum of the coordinates' rates (a surface), each once, in order: "rad/s, m/s"."""
    return ", ".join(dict.fromkeys(rate_unit(k) for k in kinds))


#: the LQR's one recorded "layer" (:class:`hsmc_mj.controllers.lqr.LQR`): its Lyapunov value,
#: the cost-to-go of its cost J, so in J's units (whatever Q and R weigh)
LYAPUNOV = {"name": "V", "quantity": "Lyapunov value", "label": "V = xᵀPx (LQR cost-to-go)",
            "unit": "cost J = ∫ xᵀQx + R u² dt"}


def _is_surface(name: str) -> bool:
    """A sliding surface's recorded name: the HSMC's S1..Sn, the single-layer S_s."""
    return name == "S_s" or (name[:1] == "S" and name[1:].isdigit())


def layer_signal(layer_names, kinds) -> dict[str, str]:
    """What a controller's recorded "layers" are, from their names (what the controller
    declares as ``layer_names``): ``quantity`` (a panel's name) and ``unit``. Sliding surfaces
    (S1..Sn, S_s) are in the coordinates' rates; the LQR's V (:data:`LYAPUNOV`) in its cost's
    units; a plug-in's own signals have the unit the plug-in gives them (none known here)."""
    names = list(layer_names)
    if names and all(_is_surface(n) for n in names):
        return {"quantity": "layer surfaces" if len(names) > 1 else "sliding surface", "unit": rate_units(kinds)}
    if names == [LYAPUNOV["name"]]:
        return {"quantity": LYAPUNOV["quantity"], "unit": LYAPUNOV["unit"]}
    return {"quantity": "controller signals", "unit": "as the controller defines them"}


def disturbance_units(resolved: dict, kinds) -> list[str]:
    """The unit of each d_i: an acceleration (``disturbance.injection: acceleration``, the
    default) or a generalized force (``force``: N m on an angle, N on a position)."""
    injection = ((resolved or {}).get("disturbance") or {}).get("injection", "acceleration")
    if injection == "force":
        return ["N" if is_position(k) else "N m" for k in kinds]
    return [f"{position_unit(k)}/s\u00b2" for k in kinds]


def input_note(u: dict | None) -> str:
    """What the actuator and its transmission's target (a joint, a tendon, a site) get from u,
    for labels ("" when it is u itself), short enough for a Rerun panel's title: "force g u [N],
    joint gets k u" (the actuator's force with a gain g other than 1; k = gear * g), "joint gets
    k u [N]" (gain 1), "tendon gets k u [N]". Recordings made before the gain or the target was
    recorded have gain 1 and a joint."""
    u = u or {}
    gain, gear = float(u.get("gain", 1.0)), u.get("gear", 1.0)
    unit = f" [{u.get('force_unit', 'N')}]"
    said = [f"force {gain:g} u{unit}"] if gain != 1.0 else []
    if gear is not None and float(gear) != 1.0:  # its unit said once: the force's, where given
        said.append(f"{u.get('target', 'joint')} gets {float(gear) * gain:g} u" + ("" if said else unit))
    return ", ".join(said)
