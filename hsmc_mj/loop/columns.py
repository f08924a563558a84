"""The trajectory's column layout, defined once: which columns of a row hold which signal.

A row (one per control step, see :class:`hsmc_mj.loop.simulation.Trajectory`) is, in this order:
``t`` (1), ``x`` (2n, paper coordinates), ``u`` (1, the applied force), ``parts`` (3,
:data:`~hsmc_mj.controllers.base.PART_NAMES`), ``layers`` (the controller's layer surfaces),
``surfaces`` (n, s_1..s_n in paper order), ``d`` (n, the disturbance held over the step), then
the optional ``u_cmd`` (1, the force before the actuator chain) and ``y`` (2n, the measured
state) when the run has them. A recorded run's rows end with the moving bodies' poses
(7 per body: x y z, then the orientation w x y z: MuJoCo's xpos and xquat at the row's state),
which the compiled loop copies from the stepped MjData, so that the writers need not compute
MuJoCo's kinematics again for every row (a Python-engine run leaves them NaN, to the writers). :class:`Layout` gives each name's columns; the trajectory's
views, both engines' row writes and the recorders all take them from here.
"""

from __future__ import annotations

__all__ = ["Layout", "COLUMNS", "OPTIONAL", "SCALARS", "POSE"]

#: the columns every row has, in order
COLUMNS = ("t", "x", "u", "parts", "layers", "surfaces", "d")
#: the columns a run may add after them, in order
OPTIONAL = ("u_cmd", "y")
#: the names whose one column is viewed as a vector (the rest are 2-D views)
SCALARS = ("t", "u", "u_cmd")
#: a body's pose columns: position x y z [m], orientation quaternion w x y z
POSE = 7


class Layout:
    """The columns of a trajectory row for n subsystems, ``n_layers`` layer surfaces, the
    optional columns ``extras`` (a subset of :data:`OPTIONAL`) and the poses of ``bodies``
    moving bodies (none: 0).

    ``names`` lists the row's signals in column order; ``slices[name]`` is its slice of a row,
    ``start(name)`` its first column, ``poses`` the slice of the bodies' poses (after the
    signals; empty without bodies), ``width`` the row's length."""

    def __init__(self, n: int, n_layers: int, extras: tuple[str, ...] = (), bodies: int = 0):
        unknown = set(extras) - set(OPTIONAL)
        if unknown:
            raise ValueError(f"unknown optional columns {sorted(unknown)} (known: {', '.join(OPTIONAL)})")
        widths = {"t": 1, "x": 2 * n, "u": 1, "parts": 3, "layers": n_layers, "surfaces": n, "d": n,
                  "u_cmd": 1, "y": 2 * n}
        self.n, self.n_layers = n, n_layers
        self.extras = tuple(e for e in OPTIONAL if e in extras)
        self.names = COLUMNS + self.extras
        self.slices: dict[str, slice] = {}
        start = 0
        for name in self.names:
            self.slices[name] = slice(start, start + widths[name])
            start += widths[name]
        self.bodies = int(bodies)
        self.poses = slice(start, start + POSE * self.bodies)
        self.width = self.poses.stop

    def start(self, name: str) -> int:
        """The first column of ``name``."""
        return self.slices[name].start

    def view(self, block, name: str):
        """``name``'s columns of a block of rows (a vector for :data:`SCALARS`)."""
        sl = self.slices[name]
        return block[:, sl.start] if name in SCALARS else block[:, sl]
