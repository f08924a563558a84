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

and last, the model's own actuator limits (:func:`model_range`: ``ctrlrange``, ``forcerange``,
the joint's ``actuatorfrcrange``), which MuJoCo would otherwise apply silently after the
controller: a symmetric range is a ``saturation`` stage, an asymmetric one a ``ceiling`` and a
``floor`` stage (u <- min(u, hi), u <- max(u, lo)). So u, as run, recorded and checked, is what
the actuator applied, and u_cmd the commanded value.

Every stage's arithmetic is written once, in :func:`chain_apply`: a plain function over
sequences and scalars that CPython runs for the Python engine and numba compiles for the
compiled one (:mod:`hsmc_mj.compilable`), so that both engines apply the very same operations.
A chain is three sequences (``kinds``, ``params``, ``offsets``, one entry per stage) and one
of floats, ``memory``, holding every stage's state (slew: the previous output; lag: u_a; delay of k steps:
the ring's head index, then the k held inputs, oldest at the head). The stage objects below
are the builders' and the tests' form: ``apply(u) -> u`` and ``reset()`` on a stage's own
memory; an :class:`ActuatorChain` holds its stages' memory in one list of its own. With no
stages the loop never calls the chain at all.
"""

from __future__ import annotations

import math

import numpy as np

from ..compilable import compilable
from ..plant.actuator_limits import ctrl_range

__all__ = ["Stage", "Saturation", "SlewRate", "Lag", "Delay", "DeadZone", "ActuatorChain", "chain_apply",
           "Ceiling", "Floor", "model_range", "model_stages",
           "SATURATION", "SLEW_RATE", "LAG", "DELAY", "DEAD_ZONE", "CEILING", "FLOOR"]

#: stage kinds (``kinds`` entries of :func:`chain_apply`)
SATURATION, SLEW_RATE, LAG, DELAY, DEAD_ZONE, CEILING, FLOOR = 0, 1, 2, 3, 4, 5, 6


@compilable
def chain_apply(kinds, params, offsets, memory, u):
    """u after the stages ``kinds[i]`` with parameter ``params[i]`` and state at
    ``memory[offsets[i]:]``, in order (one control step; the memory advances):

    * SATURATION (param u_max):  u <- u_max if u > u_max, -u_max if u < -u_max, else u
    * SLEW_RATE (param s = r T):  du = u - u_prev; u <- u_prev + s if du > s, u_prev - s if
      du < -s, else u; u_prev <- u
    * LAG (param alpha = 1 - exp(-T / tau)):  u_a <- u_a + alpha (u - u_a); u <- u_a
    * DELAY (param k):  u <- the input of k calls ago (0 for the first k), k = 0: u
    * DEAD_ZONE (param w):  u <- u - w if u > w, u + w if u < -w, else 0
    * CEILING (param hi):  u <- hi if u > hi, else u
    * FLOOR (param lo):  u <- lo if u < lo, else u

    Plain Python over sequences and scalars (:func:`hsmc_mj.compilable.compilable`): the Python
    engine runs it on lists, the compiled engine on the arrays of :meth:`ActuatorChain.arrays`.
    """
    for i in range(len(kinds)):
        kind = kinds[i]
        a = params[i]
        at = offsets[i]
        if kind == SATURATION:
            u = a if u > a else (-a if u < -a else u)
        elif kind == SLEW_RATE:
            prev = memory[at]
            du = u - prev
            if du > a:
                u = prev + a
            elif du < -a:
                u = prev - a
            memory[at] = u
        elif kind == LAG:
            ua = memory[at]
            ua += a * (u - ua)
            memory[at] = ua
            u = ua
        elif kind == DELAY:
            k = int(a)
            if k > 0:
                head = int(memory[at])
                slot = at + 1 + head
                held = memory[slot]
                memory[slot] = u
                head += 1
                memory[at] = 0.0 if head == k else float(head)
                u = held
        elif kind == DEAD_ZONE:
            u = u - a if u > a else (u + a if u < -a else 0.0)
        elif kind == CEILING:
            u = a if u > a else u
        else:  # FLOOR
            u = a if u < a else u
    return u


class Stage:
    """One stage: its ``kind``, its parameter ``param`` and ``size`` floats of state."""

    kind: int = -1
    size: int = 0

    @property
    def param(self) -> float:
        raise NotImplementedError

    def _memory(self) -> list[float]:
        if getattr(self, "_mem", None) is None or len(self._mem) != self.size:
            self._mem = [0.0] * self.size
        return self._mem

    def apply(self, u: float) -> float:
        """This stage alone on its own memory (:func:`chain_apply` with one stage)."""
        return chain_apply((self.kind,), (self.param,), (0,), self._memory(), u)

    def reset(self) -> None:
        self._mem = [0.0] * self.size


class Saturation(Stage):
    """|u| <= u_max."""

    kind = SATURATION

    def __init__(self, u_max: float):
        self.u_max = float(u_max)

    @property
    def param(self) -> float:
        return self.u_max


class SlewRate(Stage):
    """|u_j - u_{j-1}| <= rate * period."""

    kind, size = SLEW_RATE, 1

    def __init__(self, rate: float, period: float):
        self.step = float(rate) * float(period)

    @property
    def param(self) -> float:
        return self.step


class Lag(Stage):
    """tau u_a' = u - u_a, exact for an input held over the period: u_a += alpha (u - u_a)."""

    kind, size = LAG, 1

    def __init__(self, tau: float, period: float):
        self.alpha = 1.0 - math.exp(-float(period) / float(tau))

    @property
    def param(self) -> float:
        return self.alpha


class Delay(Stage):
    """u_j <- u_{j-k}: a pure delay of k control steps (zeros before the first input)."""

    kind = DELAY

    def __init__(self, steps: int):
        self.steps = int(steps)
        self.size = 1 + self.steps if self.steps > 0 else 0

    @property
    def param(self) -> float:
        return float(self.steps)


class DeadZone(Stage):
    """0 inside |u| <= width, shifted by the width outside (continuous)."""

    kind = DEAD_ZONE

    def __init__(self, width: float):
        self.width = float(width)

    @property
    def param(self) -> float:
        return self.width


class Ceiling(Stage):
    """u <= hi (one side of an asymmetric range)."""

    kind = CEILING

    def __init__(self, hi: float):
        self.hi = float(hi)

    @property
    def param(self) -> float:
        return self.hi


class Floor(Stage):
    """u >= lo (the other side)."""

    kind = FLOOR

    def __init__(self, lo: float):
        self.lo = float(lo)

    @property
    def param(self) -> float:
        return self.lo


def model_range(model) -> tuple[float, float] | None:
    """The range [lo, hi] of ctrl that actuator 0 of ``model`` (a fixed-gain motor) applies, or
    None when it has no limit: MuJoCo's clamps (``ctrlrange``, ``forcerange``, a tendon's or a
    joint's ``actuatorfrcrange``) as one clamp of ctrl (:func:`hsmc_mj.plant.actuator_limits.ctrl_range`)."""
    return ctrl_range(model)


def model_stages(model) -> list[Stage]:
    """The stages that apply :func:`model_range` (none without a limit): a symmetric range is
    a :class:`Saturation`, so a model's ctrlrange of +-50 runs exactly as a scenario's
    ``saturation: 50`` stage."""
    bounds = model_range(model)
    if bounds is None:
        return []
    lo, hi = bounds
    if lo == -hi:
        return [Saturation(hi)]
    return [s for s, edge in ((Ceiling(hi), hi), (Floor(lo), lo)) if math.isfinite(edge)]


class ActuatorChain:
    """Stages applied in order; ``apply`` maps the commanded force to the applied one.

    ``switch_steps`` (m): the applied force changes m physics steps into the control period
    instead of at its start, the part of a delay shorter than a control period (for sampled
    control, ``timing.control_period`` > ``timestep``): until then the previous force holds."""

    def __init__(self, stages: list[Stage], switch_steps: int = 0):
        self.stages = list(stages)
        self.switch_steps = int(switch_steps)
        sizes = [s.size for s in self.stages]
        #: the chain as :func:`chain_apply` takes it (lists; :meth:`arrays` for the compiled engine)
        self.kinds = [s.kind for s in self.stages]
        self.params = [s.param for s in self.stages]
        self.offsets = [sum(sizes[:i]) for i in range(len(sizes))]
        self.memory = [0.0] * sum(sizes)

    def __bool__(self) -> bool:
        return bool(self.stages) or self.switch_steps > 0

    def reset(self) -> None:
        self.memory = [0.0] * len(self.memory)

    def apply(self, u: float) -> float:
        return chain_apply(self.kinds, self.params, self.offsets, self.memory, u)

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(kinds, params, offsets, memory) as numpy arrays for the compiled engine; the memory
        is a fresh copy of the chain's (never empty: numba wants a typed array)."""
        return (np.array(self.kinds, dtype=np.int64), np.array(self.params, dtype=float),
                np.array(self.offsets, dtype=np.int64), np.array(self.memory + [0.0], dtype=float))

    def kernel_args(self, compiled: bool) -> tuple:
        """The stepper's ``chain`` (:func:`hsmc_mj.loop.stepper.closed_loop`): (active, kinds,
        params, offsets, memory, switch_steps, hold), with a fresh copy of the memory and
        hold = [-1, 0] (no delayed switch pending); numpy arrays for the compiled engine,
        lists for CPython (faster for its scalar access)."""
        if compiled:
            kinds, params, offsets, memory = self.arrays()
            return (bool(self.stages), kinds, params, offsets, memory, self.switch_steps, np.array([-1.0, 0.0]))
        return (bool(self.stages), list(self.kinds), list(self.params), list(self.offsets), self.memory + [0.0],
                self.switch_steps, [-1.0, 0.0])

    @property
    def u_range(self) -> tuple[float, float]:
        """[lo, hi] that the chain's output never leaves (either end may be infinite), from its
        clamps (saturation, ceiling, floor) and the stages that cannot leave their inputs'
        range (a dead zone shrinks |u|; a delay and a lag hold or blend past inputs and 0,
        which a range that excludes 0 may not hold: then it widens to 0)."""
        lo, hi = -math.inf, math.inf
        for s in self.stages:
            if isinstance(s, Saturation):
                lo, hi = max(lo, -s.u_max), min(hi, s.u_max)
            elif isinstance(s, Ceiling):
                hi = min(hi, s.hi)
            elif isinstance(s, Floor):
                lo = max(lo, s.lo)
            elif isinstance(s, (DeadZone, Delay, Lag)):
                lo, hi = min(lo, 0.0), max(hi, 0.0)  # 0: a dead zone's, a delay's and a lag's start
            else:
                lo, hi = -math.inf, math.inf  # a slew limiter can follow its own trajectory; stay conservative
        return lo, hi

    @property
    def u_max(self) -> float | None:
        """A bound on |u| that the chain's output never exceeds (:attr:`u_range`), else None."""
        bound = max(abs(v) for v in self.u_range)
        return bound if math.isfinite(bound) else None
