"""A run's trajectory and a loaded recording as pandas DataFrames, with the same columns
(:func:`signal_columns`); :mod:`hsmc_mj.api` makes them public."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import pandas as pd

    from ..recorders.readback import Recording

__all__ = ["signal_columns", "trajectory_frame", "recording_frame"]


def signal_columns(n: int, layer_names, extras=()) -> list[tuple[str, list[str]]]:
    """The DataFrame's columns, by trajectory field (:mod:`hsmc_mj.loop.columns`): first those of
    the ``--trajectory`` CSV in its order (``t, x1..x2n, u``, with an actuator chain ``u_cmd``,
    with sensors ``y1..y2n``), then the controller's signals: ``u_equivalent``, ``u_switching``,
    ``u_compensator`` (the parts of u), the layer surfaces by their names (``S1..Sn``), the
    subsystem surfaces ``s1..sn`` and the disturbance ``d1..dn``."""
    from ..controllers.base import PART_NAMES
    from ..plant.model import state_names

    cols = [("t", ["t"]), ("x", state_names(n)), ("u", ["u"])]
    if "u_cmd" in extras:
        cols.append(("u_cmd", ["u_cmd"]))
    if "y" in extras:
        cols.append(("y", [f"y{k + 1}" for k in range(2 * n)]))
    cols += [("parts", [f"u_{p}" for p in PART_NAMES]), ("layers", list(layer_names)),
             ("surfaces", [f"s{i + 1}" for i in range(n)]), ("d", [f"d{i + 1}" for i in range(n)])]
    return cols


def _frame(arrays: Mapping[str, Any], n: int, layer_names, extras, index=None) -> "pd.DataFrame":
    import numpy as np
    import pandas as pd

    data: dict[str, np.ndarray] = {}
    for field, names in signal_columns(n, layer_names, extras):
        values = np.asarray(arrays[field], dtype=float)
        values = values.reshape(len(values), -1)
        for j, name in enumerate(names):
            data[name] = values[:, j].copy()  # owned: the run's block may be shared memory
    return pd.DataFrame(data, index=index)


def trajectory_frame(trajectory, layer_names) -> "pd.DataFrame":
    """A run's :class:`~hsmc_mj.loop.simulation.Trajectory` as a DataFrame (columns:
    :func:`signal_columns`); the index is the run's row number (its control step; a run that
    keeps a window of rows, ``timing.keep_rows``, starts past 0)."""
    import pandas as pd

    tr = trajectory
    arrays = {name: getattr(tr, name) for name in ("t", "x", "u", "u_cmd", "y", "parts", "layers", "surfaces", "d")}
    index = pd.RangeIndex(tr.base, tr.base + tr.length, name="row")
    return _frame(arrays, tr.n, layer_names, tr.extras, index)


def recording_frame(rec: "Recording") -> "pd.DataFrame":
    """A loaded recording as a DataFrame with the columns of :func:`trajectory_frame` (one row
    per logged step, the end row last), indexed by the control step (``step``)."""
    import pandas as pd

    extras = tuple(name for name in ("u_cmd", "y") if getattr(rec, name) is not None)
    n = rec.x.shape[1] // 2
    arrays = {"t": rec.t, "x": rec.x, "u": rec.u, "u_cmd": rec.u_cmd, "y": rec.y, "parts": rec.parts,
              "layers": rec.layers, "surfaces": rec.surfaces, "d": rec.d}
    return _frame(arrays, n, rec.meta["layer_names"], extras, pd.Index(rec.step, name="step"))
