"""The actuator chain: what happens to the controller's force before it reaches the cart.

The chain runs once per control step (the applied force is then held until the next one,
zero-order hold) and applies its stages in the order the scenario lists them, u_0 = u_cmd:

* ``saturation``:  u <- clip(u, -u_max, u_max)
* ``slew_rate``:   u <- u_prev + clip(u - u_prev, -r T, r T)   (r in N/s, T the control period,
                   u_prev this stage's previous output, initially 0)
* ``lag``:         first-order lag tau u_a' = u - u_a, discretized exactly for a held input:
                   u_a <- u_a + (1 - exp(-T / tau)) (u - u_a), initially 0
* ``delay``:       u <- the stage's input k control steps ago (0 for the first k steps)
* ``dead_zone``:   u <- 0 if |u| <= w else u - w sgn(u)

Each stage is a small object with ``apply(u) -> u`` and ``reset()``; with no stages the loop
never calls the chain at all.
"""

from __future__ import annotations

import math
from collections import deque

__all__ = ["Stage", "Saturation", "SlewRate", "Lag", "Delay", "DeadZone", "ActuatorChain"]


class Stage:
    def apply(self, u: float) -> float:
        raise NotImplementedError

    def reset(self) -> None:
        pass


class Saturation(Stage):
    """|u| <= u_max."""

    def __init__(self, u_max: float):
        self.u_max = float(u_max)

    def apply(self, u: float) -> float:
        m = self.u_max
        return m if u > m else (-m if u < -m else u)


class SlewRate(Stage):
    """|u_j - u_{j-1}| <= rate * period."""

    def __init__(self, rate: float, period: float):
        self.step = float(rate) * float(period)
        self.prev = 0.0

    def apply(self, u: float) -> float:
        du = u - self.prev
        s = self.step
        if du > s:
            u = self.prev + s
        elif du < -s:
            u = self.prev - s
        self.prev = u
        return u

    def reset(self) -> None:
        self.prev = 0.0


class Lag(Stage):
    """tau u_a' = u - u_a, exact for an input held over the period: u_a += alpha (u - u_a)."""

    def __init__(self, tau: float, period: float):
        self.alpha = 1.0 - math.exp(-float(period) / float(tau))
        self.state = 0.0

    def apply(self, u: float) -> float:
        self.state += self.alpha * (u - self.state)
        return self.state

    def reset(self) -> None:
        self.state = 0.0


class Delay(Stage):
    """u_j <- u_{j-k}: a pure delay of k control steps (zeros before the first input)."""

    def __init__(self, steps: int):
        self.steps = int(steps)
        self.reset()

    def apply(self, u: float) -> float:
        if self.steps == 0:
            return u
        buf = self.buffer
        buf.append(u)
        return buf.popleft()

    def reset(self) -> None:
        self.buffer = deque([0.0] * self.steps)


class DeadZone(Stage):
    """0 inside |u| <= width, shifted by the width outside (continuous)."""

    def __init__(self, width: float):
        self.width = float(width)

    def apply(self, u: float) -> float:
        w = self.width
        return u - w if u > w else (u + w if u < -w else 0.0)


class ActuatorChain:
    """Stages applied in order; ``apply`` maps the commanded force to the applied one.

    ``switch_steps`` (m): the applied force changes m physics steps into the control period
    instead of at its start, the part of a delay shorter than a control period (for sampled
    control, ``timing.control_period`` > ``timestep``): until then the previous force holds."""

    def __init__(self, stages: list[Stage], switch_steps: int = 0):
        self.stages = list(stages)
        self.switch_steps = int(switch_steps)

    def __bool__(self) -> bool:
        return bool(self.stages) or self.switch_steps > 0

    def reset(self) -> None:
        for s in self.stages:
            s.reset()

    def apply(self, u: float) -> float:
        for s in self.stages:
            u = s.apply(u)
        return u

    @property
    def u_max(self) -> float | None:
        """The tightest saturation bound in the chain that no later stage can exceed
        (a dead zone only shrinks |u|), else None."""
        bound = None
        for s in self.stages:
            if isinstance(s, Saturation):
                bound = s.u_max if bound is None else min(bound, s.u_max)
            elif not isinstance(s, (DeadZone, Delay, Lag)):
                bound = None  # a slew limiter can follow its own trajectory; stay conservative
        return bound
