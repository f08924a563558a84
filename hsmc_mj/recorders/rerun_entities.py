"""The entity paths of a run's .rrd: one table, which the recorder, its blueprint and the
reader (:mod:`.read_rrd`) share."""

__all__ = ["ENTITY", "PER_COORDINATE", "coordinate_entity"]

#: entity paths of the logged signals (readback uses the same table)
ENTITY = {
    "positions": "signals/state/positions",  # x1, x3, ..., x_{2n-1}: angles and cart position
    "rates": "signals/state/rates",  # x2, x4, ..., x_{2n}  (these four: a child per coordinate)
    "u": "signals/control/u",  # the force applied to the plant
    "u_cmd": "signals/control/u_cmd",  # with an actuator chain: the controller's commanded force
    "y_positions": "signals/measured/positions",  # with sensors: the measured state y
    "y_rates": "signals/measured/rates",
    "parts": "signals/control/parts",  # equivalent, switching, compensator
    "layers": "signals/surfaces/layers",  # S_1..S_n (or S_s)
    "surfaces": "signals/surfaces/subsystems",  # s_1..s_n
    "d": "signals/disturbances/d",
    "push": "signals/disturbances/push",  # hsmc-mj view: the viewer's pushes, generalized forces
    "push_scenario": "signals/disturbances/push_scenario",  # the scenario's timed pushes, |F|
    "events": "events",
    "meta": "meta/run",
    "scenario": "meta/scenario",
}

#: the state's and the measured state's entities: a child entity per coordinate (its index), so
#: that a panel showing some coordinates (the angles, not the cart) selects their entities and
#: its legend lists only them. Rerun 0.41's ``SeriesLines(visible_series=...)`` hides a series
#: of an entity but keeps it, greyed, in the legend; its component-mapping selectors pick fields
#: of a struct, not the instances of a batch. Recordings before this had one entity of n columns.
PER_COORDINATE = ("positions", "rates", "y_positions", "y_rates")


def coordinate_entity(key: str, i: int) -> str:
    """The entity of coordinate ``i``'s series of ``ENTITY[key]`` (a key of PER_COORDINATE)."""
    return f"{ENTITY[key]}/{i}"
