"""Timed events: things that happen to the plant at a given time, whatever the controller does.

* ``push``: a Cartesian force F (N) on a body's centre of mass, ``xfrc_applied[body] = (F, 0)``,
  from ``time`` for ``duration`` seconds: an impulse of F * duration (N s).
* ``parameter``: at ``time`` the stepped plant's parameters become those of another PyMJCF
  perturbation of the same file (:func:`hsmc_mj.plant.perturbation.copy_parameters`). The controller's
  nominal model does not change.

Events are compiled to physics-step indices before the run (:func:`schedule`); the Python loop
compares one integer per physics step against the next event's step, and does nothing else
when there are none. The driver (:func:`hsmc_mj.loop.driver.run`, both engines) ends a span of
its kernel at each event's step and runs the very same actions between two chunks, before that
step's physics: the two engines apply them at the same instant, in the same order.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import mujoco
import numpy as np

from ..plant.perturbation import copy_parameters
from .steps import first_step_at

__all__ = ["Push", "ParameterChange", "Event", "schedule"]


@dataclass
class Push:
    time: float
    body: int
    force: np.ndarray
    duration: float


@dataclass
class ParameterChange:
    time: float
    model: mujoco.MjModel  # compiled from the same file with the event's perturbation


Event = Push | ParameterChange


def schedule(events: list[Event], model: mujoco.MjModel, data: mujoco.MjData, timestep: float) -> list[tuple[int, Callable[[], None]]]:
    """(physics step, action) pairs sorted by step: the action runs before that step's physics.

    A push starting at t acts on the steps k with t <= k h < t + duration (at least one step).
    """
    actions: list[tuple[int, int, Callable[[], None]]] = []
    for order, ev in enumerate(events):
        start = first_step_at(ev.time, timestep)
        if isinstance(ev, Push):
            stop = max(start + 1, first_step_at(ev.time + ev.duration, timestep))
            force = np.asarray(ev.force, dtype=float)
            body = ev.body

            def on(body=body, force=force):
                data.xfrc_applied[body, :3] += force

            def off(body=body, force=force):
                data.xfrc_applied[body, :3] -= force

            actions.append((start, 2 * order + 1, on))
            actions.append((stop, 2 * order, off))  # a push ends before another one starts
        else:
            actions.append((start, 2 * order + 1, lambda src=ev.model: copy_parameters(model, src)))
    actions.sort(key=lambda a: (a[0], a[1]))
    return [(step, fn) for step, _, fn in actions]
