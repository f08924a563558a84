"""The plant: an MJCF model with one actuator and the linear map to the paper's coordinates.

Eq. (1) is written in n second-order coordinates (x1, x3, ..., x_{2n-1}) with rates
(x2, x4, ..., x_{2n}). MuJoCo's generalized coordinates need not be those: nested hinges are
relative angles while the paper's angles are absolute. A model therefore declares, beside its
XML, a constant invertible matrix T with

    p = T qpos,   p' = T qvel,   p'' = T qacc,

where p = (x1, x3, ..., x_{2n-1}). The model declares T in MJCF ``<custom>`` data::

    <text name="hsmc:coordinates" data="lower upper cart"/>
    <numeric name="hsmc:map" size="9" data="0 1 0  0 1 1  1 0 0"/>

(rows = paper coordinates, columns = qpos), and a scenario may override both.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from .errors import ModelError

__all__ = ["Plant", "state_names"]

_MAP_NUMERIC = "hsmc:map"
_NAMES_TEXT = "hsmc:coordinates"


def state_names(n: int) -> list[str]:
    """The paper's state names x1..x_{2n}: x_{2i-1} the i-th coordinate, x_{2i} its rate."""
    return [f"x{i}" for i in range(1, 2 * n + 1)]


def _custom_numeric(model: mujoco.MjModel, name: str) -> np.ndarray | None:
    for i in range(model.nnumeric):
        if mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_NUMERIC, i) == name:
            adr, size = model.numeric_adr[i], model.numeric_size[i]
            return np.array(model.numeric_data[adr : adr + size], dtype=float)
    return None


def _custom_text(model: mujoco.MjModel, name: str) -> str | None:
    for i in range(model.ntext):
        if mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_TEXT, i) == name:
            adr, size = model.text_adr[i], model.text_size[i]
            return bytes(model.text_data[adr : adr + size]).split(b"\x00")[0].decode()
    return None


@dataclass(frozen=True)
class Plant:
    """An MJCF model that fits eq. (1): one force-like actuator, n = nv hinge/slide joints.

    Attributes:
        model: the compiled MuJoCo model.
        path: the MJCF file it came from.
        names: one name per paper coordinate (``lower``, ``upper``, ``cart``).
        kinds: ``angle`` (hinges only) or ``position`` (slides only) per paper coordinate.
        T: the map qpos -> paper coordinates (n x n); ``T_inv`` its inverse.
    """

    model: mujoco.MjModel
    path: Path
    names: tuple[str, ...]
    kinds: tuple[str, ...]
    T: np.ndarray
    T_inv: np.ndarray

    @property
    def n(self) -> int:
        """Number of subsystems (second-order coordinates) of eq. (1)."""
        return len(self.names)

    @classmethod
    def from_model(
        cls,
        model: mujoco.MjModel,
        path: Path | str = "<memory>",
        names: list[str] | None = None,
        coordinate_map: list[list[float]] | np.ndarray | None = None,
    ) -> "Plant":
        """Wrap ``model``, reading the coordinate map from its ``<custom>`` data unless given."""
        nq, nv = model.nq, model.nv
        if nq != nv:
            raise ModelError(
                f"the model has nq={nq} != nv={nv}; only hinge and slide joints fit eq. (1)"
            )
        for j in range(model.njnt):
            if int(model.jnt_type[j]) not in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)):
                raise ModelError(
                    f"joint {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j)!r} is not a "
                    "hinge or slide; only hinge and slide joints fit eq. (1)"
                )
        if model.nu != 1:
            raise ModelError(
                f"the model has {model.nu} actuators; eq. (1) is single-input: exactly one is needed"
            )
        if (
            int(model.actuator_dyntype[0]) != int(mujoco.mjtDyn.mjDYN_NONE)
            or int(model.actuator_gaintype[0]) != int(mujoco.mjtGain.mjGAIN_FIXED)
            or int(model.actuator_biastype[0]) != int(mujoco.mjtBias.mjBIAS_NONE)
        ):
            raise ModelError(
                "the actuator must be a force (a <motor>: no dynamics, fixed gain, no bias) so that "
                "u enters eq. (1) linearly"
            )

        if coordinate_map is None:
            flat = _custom_numeric(model, _MAP_NUMERIC)
            if flat is None:
                raise ModelError(
                    f"the model declares no coordinate map (<numeric name={_MAP_NUMERIC!r}>) and "
                    "the scenario gives none (plant.coordinate_map)"
                )
            if flat.size != nv * nv:
                raise ModelError(
                    f"<numeric name={_MAP_NUMERIC!r}> has {flat.size} entries; expected "
                    f"{nv}x{nv}={nv * nv} (one row per paper coordinate, one column per joint)"
                )
            T = flat.reshape(nv, nv)
        else:
            T = np.asarray(coordinate_map, dtype=float)
            if T.shape != (nv, nv):
                raise ModelError(
                    f"the coordinate map is {T.shape[0] if T.ndim else 0}x"
                    f"{T.shape[1] if T.ndim > 1 else 0}; the model has {nv} joints, so it must be "
                    f"{nv}x{nv} and cover every joint"
                )
        if not np.all(np.isfinite(T)) or abs(np.linalg.det(T)) < 1e-12:
            raise ModelError("the coordinate map is singular: it must cover every joint exactly once")

        if names is None:
            text = _custom_text(model, _NAMES_TEXT)
            names = text.split() if text else [f"q{i + 1}" for i in range(nv)]
        names = list(names)
        if len(names) != nv or len(set(names)) != nv:
            raise ModelError(f"expected {nv} distinct coordinate names, got {names}")

        kinds = []
        for row, name in zip(T, names):
            types = {int(model.jnt_type[model.dof_jntid[k]]) for k in np.flatnonzero(row)}
            if types == {int(mujoco.mjtJoint.mjJNT_HINGE)}:
                kinds.append("angle")
            elif types == {int(mujoco.mjtJoint.mjJNT_SLIDE)}:
                kinds.append("position")
            else:
                raise ModelError(f"coordinate {name!r} mixes hinge and slide joints")
        T = np.ascontiguousarray(T)
        return cls(model, Path(path), tuple(names), tuple(kinds), T, np.linalg.inv(T))

    @classmethod
    def from_file(
        cls,
        path: Path | str,
        names: list[str] | None = None,
        coordinate_map: list[list[float]] | np.ndarray | None = None,
    ) -> "Plant":
        """Load an MJCF file (see :meth:`from_model`)."""
        try:
            model = mujoco.MjModel.from_xml_path(str(path))
        except ValueError as exc:  # MuJoCo reports parse and compile errors as ValueError
            raise ModelError(f"MuJoCo cannot load the model: {str(exc).strip()}") from exc
        return cls.from_model(model, path, names, coordinate_map)

    def index(self, name: str) -> int:
        """Position of a named coordinate in the paper's ordering."""
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"no coordinate {name!r}; known: {', '.join(self.names)}") from None

    def read_state(self, data: mujoco.MjData, out: np.ndarray) -> np.ndarray:
        """Fill ``out`` (length 2n) with the paper's state: out[0::2] = T qpos, out[1::2] = T qvel."""
        out[0::2] = self.T @ data.qpos
        out[1::2] = self.T @ data.qvel
        return out

    def write_state(self, data: mujoco.MjData, x) -> None:
        """Set qpos = T^-1 (x1, x3, ...), qvel = T^-1 (x2, x4, ...) from a paper state x.

        Scalar sums over the nonzero entries of T^-1 in column order: the nominal model is
        evaluated this way at every control step, and hsmc_mj.kernel repeats the same sums."""
        rows = self.__dict__.get("_inv_rows")
        if rows is None:  # frozen dataclass: cache the sparse rows beside the fields
            rows = [[(j, float(c)) for j, c in enumerate(row) if c != 0.0] for row in self.T_inv]
            object.__setattr__(self, "_inv_rows", rows)
        x = x.tolist() if isinstance(x, np.ndarray) else x
        qpos, qvel = data.qpos, data.qvel
        for i, row in enumerate(rows):
            p = v = 0.0
            for j, c in row:
                p += c * x[2 * j]
                v += c * x[2 * j + 1]
            qpos[i] = p
            qvel[i] = v
