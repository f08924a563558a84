"""Plug-in controllers for the tests: one that records what it is given, and ones that fail."""

import math

from pydantic import BaseModel, Field


class Probe:
    """u = 0 (for a short run: the pendulum falls, but not past the limits): it records
    (x, f, b) of its first calls and counts its reset() calls."""

    instances = []

    def __init__(self, context, gain=1.0, needs_dynamics=True, calls=5):
        self.context = context
        self.gain = gain
        self.needs_dynamics = needs_dynamics
        self.calls = calls
        self.seen = []
        self.resets = 0
        Probe.instances.append(self)

    def reset(self):
        self.resets += 1
        self.seen = []

    def compute(self, x, f, b):
        if len(self.seen) < self.calls:
            self.seen.append((list(x), None if f is None else list(f), None if b is None else list(b)))
        return 0.0


class Raises:
    def __init__(self, context, gain):
        if gain <= 0:
            raise ValueError(f"gain must be positive, got {gain}")

    def compute(self, x, f, b):
        return 0.0


class NoCompute:
    def __init__(self, context):
        self.compute = 3.0  # not callable


class ComputeRaises:
    needs_dynamics = False

    def __init__(self, context, after=3):
        self.after = after
        self.calls = 0

    def compute(self, x, f, b):
        self.calls += 1
        if self.calls > self.after:
            raise ZeroDivisionError("the plug-in divided by zero")
        return 0.0


class ComputeNaN:
    needs_dynamics = False

    def __init__(self, context):
        pass

    def compute(self, x, f, b):
        return math.nan


class ComputeText:
    needs_dynamics = False

    def __init__(self, context):
        pass

    def compute(self, x, f, b):
        return "1.5"


class ResetRaises:
    needs_dynamics = False

    def __init__(self, context):
        pass

    def reset(self):
        raise RuntimeError("no reset today")

    def compute(self, x, f, b):
        return 0.0


not_a_class = 42


class Validated:
    """Its params are checked by its pydantic Config before it is built."""

    class Config(BaseModel):
        model_config = {"extra": "forbid"}
        gain: float = Field(1.0, gt=0)

    needs_dynamics = False

    def __init__(self, context, gain=1.0):
        self.gain = gain

    def compute(self, x, f, b):
        return -self.gain * x[0]
