"""The built-in actuator stages: saturation, slew rate, first-order lag, delay, dead zone.

Each ``actuator:`` entry is one kind (config + builder, :mod:`hsmc_mj.kinds.registry`); the chain
applies them in the scenario's order at the control period (:mod:`hsmc_mj.loop.actuators`). A
builder returns the stage and the physics steps it delays the moment the applied force changes
within a control period (only a delay given as a time that is not a whole number of periods).
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, model_validator

from ..errors import ScenarioError
from .registry import BuildContext, register
from ..base.config import NonNegative, Part, Positive

__all__ = ["SaturationStage", "SlewRateStage", "LagStage", "DelayStage", "DeadZoneStage"]


def _period(ctx: BuildContext) -> float:
    return ctx.scenario.timing.period


class SaturationStage(Part):
    type: Literal["saturation"]
    """Clips the force."""
    u_max: Positive  # |u| <= u_max [N]
    """|u| ≤ u_max [N]."""


class SlewRateStage(Part):
    type: Literal["slew_rate"]
    """Limits the force's rate of change."""
    rate: Positive  # |du/dt| <= rate [N/s]
    """|du/dt| ≤ rate [N/s]."""


class LagStage(Part):
    type: Literal["lag"]
    """A first-order lag, exact for a held input."""
    tau: Positive  # first-order time constant [s]
    """Time constant [s]."""


class DelayStage(Part):
    type: Literal["delay"]
    """A pure delay of the force."""
    steps: Annotated[int, Field(ge=0)] | None = None  # control steps
    """Delay in control steps (0 before the first k); give this or `time`."""
    # or a time, a whole number of physics steps [s]: whole control periods delay the command,
    # the rest of a period delays the moment the applied force changes within the period
    time: NonNegative | None = None
    """Delay [s], a whole number of physics steps: whole control periods delay the command, the rest of a period delays the moment the applied force changes within it."""

    @model_validator(mode="after")
    def _one(self):
        if (self.steps is None) == (self.time is None):
            raise ValueError("give exactly one of 'steps' (control steps) or 'time' (seconds)")
        return self


class DeadZoneStage(Part):
    type: Literal["dead_zone"]
    """A dead zone."""
    width: Positive  # |u| <= width gives 0 [N]
    """|u| ≤ width gives 0 [N]."""


@register("actuator", "saturation", SaturationStage)
def build_saturation(cfg: SaturationStage, ctx: BuildContext, key: str):
    """u = clip(u_cmd, -u_max, u_max)."""
    from ..loop.actuators import Saturation

    return Saturation(cfg.u_max), 0


@register("actuator", "slew_rate", SlewRateStage)
def build_slew_rate(cfg: SlewRateStage, ctx: BuildContext, key: str):
    """|u_k - u_{k-1}| <= rate * control period."""
    from ..loop.actuators import SlewRate

    return SlewRate(cfg.rate, _period(ctx)), 0


@register("actuator", "lag", LagStage)
def build_lag(cfg: LagStage, ctx: BuildContext, key: str):
    """tau u_a' = u - u_a, exact for an input held over the control period."""
    from ..loop.actuators import Lag

    return Lag(cfg.tau, _period(ctx)), 0


@register("actuator", "delay", DelayStage)
def build_delay(cfg: DelayStage, ctx: BuildContext, key: str):
    """A delay of whole control steps, plus (for a time) the physics steps of a period left over."""
    from ..loop.actuators import Delay

    t = ctx.scenario.timing
    steps_run = int(round(t.duration / t.timestep))
    control_steps = (steps_run + t.control_every - 1) // t.control_every
    steps, rest = cfg.steps, 0
    if steps is None:  # a time: whole control periods, and physics steps of a period
        ratio = cfg.time / t.timestep
        if abs(ratio - round(ratio)) > 1e-6:
            raise ScenarioError(ctx.source, f"{key}.time", f"{cfg.time} s is not a whole number of physics "
                                f"steps ({t.timestep:g} s); delays are resolved to the physics step")
        if ratio > 1e15:
            raise ScenarioError(ctx.source, f"{key}.time", f"{cfg.time:g} s is longer than the run "
                                f"({t.duration:g} s)")
        steps, rest = divmod(int(round(ratio)), t.control_every)
    if steps > control_steps:
        where = f"{key}.steps" if cfg.steps is not None else f"{key}.time"
        raise ScenarioError(ctx.source, where, f"a delay of {steps} control steps is longer than the run "
                            f"({control_steps} control steps): the command would never arrive")
    return Delay(steps), rest


@register("actuator", "dead_zone", DeadZoneStage)
def build_dead_zone(cfg: DeadZoneStage, ctx: BuildContext, key: str):
    """0 inside |u| <= width, shifted by the width outside (continuous)."""
    from ..loop.actuators import DeadZone

    return DeadZone(cfg.width), 0
