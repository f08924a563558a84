"""The built-in disturbance terms d(t): eq. (39), constant, step, sine, uniform noise.

Each entry of ``disturbance.terms`` is one kind (config + builder, :mod:`hsmc_mj.kinds.registry`);
the disturbance is their sum (:mod:`hsmc_mj.loop.disturbances`). Every vector has one value per
paper coordinate (n).
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, model_validator

from .registry import BuildContext, register
from ..base.config import PAPER, NonNegative, Number, Part, Positive

__all__ = ["Eq39Term", "ConstantTerm", "StepTerm", "SineTerm", "UniformTerm"]


class Eq39Term(Part):
    """d_i = offset_i + amplitude_i rho, rho ~ U[-1, 1] shared, eq. (39)."""

    type: Literal["paper_eq39"]
    """The paper's eq. (39): d_i = offset_i + amplitude_i ρ, one ρ ~ U[-1, 1] shared, redrawn every control step."""
    offset: list[Number] = Field(default_factory=lambda: list(PAPER["eq39_offset"]))
    """The constant part (n values)."""
    amplitude: list[Number] = Field(default_factory=lambda: list(PAPER["eq39_amplitude"]))
    """The factor on ρ (n values)."""


class ConstantTerm(Part):
    type: Literal["constant"]
    """A constant disturbance."""
    value: list[Number]
    """d (n values)."""


class StepTerm(Part):
    type: Literal["step"]
    """A step: `value` from `time` until `until`."""
    value: list[Number]
    """d while on (n values)."""
    time: NonNegative
    """Start [s]."""
    until: NonNegative | None = None
    """End [s], after `time`; default: the end of the run."""

    @model_validator(mode="after")
    def _ends_after_it_starts(self):
        if self.until is not None and self.until <= self.time:
            raise ValueError(f"until ({self.until:g} s) must come after time ({self.time:g} s): the step would never be on")
        return self


class SineTerm(Part):
    type: Literal["sine"]
    """A sinusoid: amplitude sin(2π frequency t + phase)."""
    amplitude: list[Number]
    """n values."""
    frequency: Annotated[Positive, Field(le=1e9)]
    """[Hz], at most 1e9 (far above any control rate, which aliases it anyway; beyond, 2π frequency t overflows)."""
    phase: Number = 0.0
    """[rad]."""


class UniformTerm(Part):
    type: Literal["uniform"]
    """Independent uniform noise per subsystem, redrawn every control step."""
    amplitude: list[NonNegative]
    """d_i ~ U[-a_i, a_i] (n values)."""


def _vec(cfg, ctx: BuildContext, key: str, name: str):
    return ctx.vector(getattr(cfg, name), f"{key}.{name}", "one per paper coordinate")


@register("disturbance", "paper_eq39", Eq39Term)
def build_eq39(cfg: Eq39Term, ctx: BuildContext, key: str):
    """d_i = offset_i + amplitude_i rho, rho ~ U[-1, 1] shared, eq. (39)."""
    from ..loop.disturbances import PaperEq39

    return PaperEq39(_vec(cfg, ctx, key, "offset"), _vec(cfg, ctx, key, "amplitude"))


@register("disturbance", "constant", ConstantTerm)
def build_constant(cfg: ConstantTerm, ctx: BuildContext, key: str):
    """d_i = value_i."""
    from ..loop.disturbances import Constant

    return Constant(_vec(cfg, ctx, key, "value"))


@register("disturbance", "step", StepTerm)
def build_step(cfg: StepTerm, ctx: BuildContext, key: str):
    """d_i = value_i for t >= time (and t < until, when given), else 0."""
    from ..loop.disturbances import Step

    return Step(_vec(cfg, ctx, key, "value"), cfg.time, cfg.until)


@register("disturbance", "sine", SineTerm)
def build_sine(cfg: SineTerm, ctx: BuildContext, key: str):
    """d_i = amplitude_i sin(2 pi frequency t + phase)."""
    from ..loop.disturbances import Sine

    return Sine(_vec(cfg, ctx, key, "amplitude"), cfg.frequency, cfg.phase)


@register("disturbance", "uniform", UniformTerm)
def build_uniform(cfg: UniformTerm, ctx: BuildContext, key: str):
    """d_i ~ U[-amplitude_i, amplitude_i], independent across i and control steps."""
    from ..loop.disturbances import UniformNoise

    return UniformNoise(_vec(cfg, ctx, key, "amplitude"))
