"""The value types and small parts every scenario schema module shares.

Numbers may be written as arithmetic on pi (``pi/6``, ``-pi/36``; see :mod:`hsmc_mj.base.expr`);
poles as complex numbers (``'-5+5j'``). :class:`Part` is a config that rejects unknown keys.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, model_validator

from .expr import ExpressionError, parse_number
from ..base.safe_input import excerpt

__all__ = ["PAPER", "given", "Part", "Number", "Positive", "NonNegative", "Pole", "PerturbConfig", "SwitchingConfig",
           "rectangular"]

# The paper's section 4, for the defaults.
PAPER = {
    "c": [184.26, 15.96, 0.72],
    "lambdas": [-0.06, 0.45],
    "k": 1.5,
    "eta": 0.02,
    "initial_state": ["pi/6", 0, "pi/18", 0, 0, 0],
    "eq39_offset": [0.0872, 0.0872, 0.0],
    "eq39_amplitude": [0.5, 0.5, 0.5],
}


def _number(value: Any) -> float:
    if isinstance(value, str) or (isinstance(value, (int, float)) and not isinstance(value, bool)):
        try:
            return parse_number(value)
        except ExpressionError as exc:
            raise ValueError(f"expected a number or arithmetic on pi such as 'pi/6': {exc}") from None
    raise ValueError(f"expected a number, got {type(value).__name__} {excerpt(value, 60)}")


def _complex(value: Any) -> complex:
    if isinstance(value, str) and "j" in value:
        try:
            pole = complex(value.replace(" ", ""))
        except ValueError:
            raise ValueError(f"cannot read {excerpt(value, 60)} as a complex pole such as '-5+5j'") from None
        if not (math.isfinite(pole.real) and math.isfinite(pole.imag)):
            raise ValueError(f"the pole {excerpt(value, 60)} is not finite")
        return pole
    return complex(_number(value))


Number = Annotated[float, BeforeValidator(_number)]
Positive = Annotated[float, BeforeValidator(_number), Field(gt=0)]
NonNegative = Annotated[float, BeforeValidator(_number), Field(ge=0)]
Pole = Annotated[complex, BeforeValidator(_complex)]


def given(model: BaseModel, key: str) -> bool:
    """Whether ``model`` (a scenario) gives the dotted ``key`` (``controller.c``,
    ``disturbance.terms.0.offset``) rather than leaving it, or a part above it, to its default."""
    obj: Any = model
    for part in key.split("."):
        if isinstance(obj, BaseModel):
            if part not in obj.model_fields_set:
                return False
            obj = getattr(obj, part)
        elif isinstance(obj, (list, tuple)) and part.isdigit() and int(part) < len(obj):
            obj = obj[int(part)]
        else:
            return True
    return True


class Part(BaseModel):
    # a field's docstring is its description: the scenario reference (docs/) is generated from it
    model_config = ConfigDict(extra="forbid", validate_default=True, use_attribute_docstrings=True)


class PerturbConfig(Part):
    """How the plant MuJoCo steps differs from the nominal model the controller uses
    (see :mod:`hsmc_mj.plant.perturbation`): factors on body masses and lengths, joint damping and
    friction loss, rail friction, gravity."""

    mass: dict[str, Positive] = Field(default_factory=dict)  # body -> factor on mass and inertia
    """Body name -> factor on its mass and inertia."""
    length: dict[str, Positive] = Field(default_factory=dict)  # body -> factor on its extent
    """Body name -> factor on its extent: inertial position, geoms, child bodies; inertia × s²."""
    damping: dict[str, NonNegative] = Field(default_factory=dict)  # joint -> viscous damping
    """Joint name -> viscous damping."""
    frictionloss: dict[str, NonNegative] = Field(default_factory=dict)  # joint -> dry friction
    """Joint name -> dry friction."""
    rail_friction: NonNegative | None = None  # dry friction on the slide joint(s) [N]
    """Dry friction on the slide joint(s) [N]."""
    rail_damping: NonNegative | None = None  # viscous damping on the slide joint(s) [N s/m]
    """Viscous damping on the slide joint(s) [N s/m]."""
    gravity: NonNegative | None = None  # |g| [m/s^2]
    """|g| [m/s²], its direction kept."""


def rectangular(rows):
    """A matrix given as rows must have rows of one length (``[[1, 2], [3]]`` is refused)."""
    if rows and isinstance(rows[0], list):
        lengths = [len(r) for r in rows]
        if len(set(lengths)) > 1:
            raise ValueError(f"the rows of a matrix must have one length; these have {lengths[:12]}"
                             f"{' ...' if len(lengths) > 12 else ''}")
    return rows


class SwitchingConfig(Part):
    function: Literal["sign", "sat", "tanh"] = "sign"
    """The switching function of the reaching and compensator terms: sgn, or the boundary layers sat(s/φ) and tanh(s/φ)."""
    phi: Positive | None = None
    """Boundary-layer width φ (needed by `sat` and `tanh`)."""

    @model_validator(mode="after")
    def _phi_for_boundary_layer(self):
        if self.function != "sign" and self.phi is None:
            raise ValueError(f"switching function {self.function!r} needs a boundary-layer width phi > 0")
        return self


