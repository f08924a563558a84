"""The built-in timed events: a push on a body, a change of the stepped plant's parameters.

Each ``events:`` entry is one kind (config + builder, :mod:`hsmc_mj.kinds.registry`), compiled
against the stepped plant (bodies by name, perturbed models; :mod:`hsmc_mj.loop.events`). An event
after the run's end never happens (a run shortened with ``--set``): its time is held at one
step past the end, so that its step index stays a small integer (``time: 1e308``).
"""

from __future__ import annotations

from typing import ClassVar, Literal

from ..errors import ScenarioError
from .registry import BuildContext, register
from ..base.config import NonNegative, Number, Part, PerturbConfig, Positive

__all__ = ["PushEvent", "ParameterEvent"]


def _never(ctx: BuildContext) -> float:
    return ctx.scenario.timing.duration + ctx.scenario.timing.timestep


class PushEvent(Part):
    type: Literal["push"]
    """A push: a Cartesian force on a body (MuJoCo's xfrc_applied)."""
    time: NonNegative
    """Start [s]."""
    body: str
    """The body's name in the model."""
    force: list[Number]  # Cartesian force on the body's centre of mass [N], 3 values
    """Force on the body's centre of mass [N], 3 values."""
    duration: Positive = 0.01  # impulse = force * duration
    """How long it acts [s]: impulse = force × duration."""


class ParameterEvent(Part):
    type: Literal["parameter"]
    """A change of the stepped plant mid-run; the controller is not told."""
    time: NonNegative
    """When [s]."""
    perturb: PerturbConfig  # the stepped plant from then on (relative to the nominal file)
    """The stepped plant from then on, relative to the nominal file (keys as `plant.perturb`)."""
    #: the stepped plant must be a model apart from the nominal one (:func:`hsmc_mj.scenario.build.stepped_plant`)
    changes_plant: ClassVar[bool] = True


@register("event", "push", PushEvent)
def build_push(cfg: PushEvent, ctx: BuildContext, key: str):
    """A Cartesian force on a body's centre of mass for ``duration`` seconds (xfrc_applied)."""
    import mujoco
    import numpy as np

    from ..loop.events import Push

    model = ctx.stepped_plant.model
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, cfg.body)
    if body <= 0:  # the world (body 0) does not move: a force on it does nothing
        names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, i) for i in range(1, model.nbody)]
        what = "the world body does not move" if body == 0 else f"the model has no body {cfg.body!r}"
        raise ScenarioError(ctx.source, f"{key}.body", f"{what}; its moving bodies: {', '.join(names)}")
    if len(cfg.force) != 3:
        raise ScenarioError(ctx.source, f"{key}.force", f"expected 3 values (a Cartesian force in N), got {len(cfg.force)}")
    never = _never(ctx)
    # a push that outlasts the run acts until its end: the same steps, a bounded count
    return Push(min(cfg.time, never), body, np.asarray(cfg.force, dtype=float), min(cfg.duration, never))


@register("event", "parameter", ParameterEvent)
def build_parameter(cfg: ParameterEvent, ctx: BuildContext, key: str):
    """From ``time`` on, the stepped plant is the nominal file perturbed by ``perturb``."""
    from ..plant.perturbation import compile_perturbed
    from ..loop.events import ParameterChange

    changed = compile_perturbed(ctx.nominal_plant, cfg.perturb, ctx.source, f"{key}.perturb")
    return ParameterChange(min(cfg.time, _never(ctx)), changed.model)
