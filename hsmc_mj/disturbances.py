"""Mismatched disturbances d_i of eq. (1): profiles that sum, and their bounds dbar_i.

Every profile gives a vector d(t) in the paper's coordinate order (one entry per x_{2i}' equation)
and a bound dbar with |d_i(t)| <= dbar_i, which the lumped compensator uses. Random profiles
draw from the run's seeded generator once per control step (zero-order hold in between).

How d reaches MuJoCo (see :func:`injection_matrix`):

* ``acceleration`` (default): the paper's x2', x4', x6' receive exactly d, i.e. the generalized
  force tau = M(q) T^-1 d is written to ``qfrc_applied`` (recomputed every physics step, since
  M(q) changes while d is held).
* ``force``: d is a generalized force conjugate to the paper's coordinates, tau = T^T d
  (a force in N on a position coordinate, a torque in N m on an absolute angle).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "Profile",
    "PaperEq39",
    "Constant",
    "Step",
    "Sine",
    "UniformNoise",
    "Disturbance",
]


class Profile:
    """One additive term of d(t)."""

    bound: np.ndarray

    def sample(self, t: float, rng: np.random.Generator, out: np.ndarray) -> None:
        """Add this term's d(t) to ``out``."""
        raise NotImplementedError


@dataclass
class PaperEq39(Profile):
    """Eq. (39): d_i = offset_i + amplitude_i rho, one rho ~ U[-1, 1] shared by all i.

    The paper's values are offset = (0.0872, 0.0872, 0), amplitude = (0.5, 0.5, 0.5), so
    dbar = (0.5872, 0.5872, 0.5).
    """

    offset: np.ndarray
    amplitude: np.ndarray

    def __post_init__(self):
        self.bound = np.abs(self.offset) + np.abs(self.amplitude)

    def sample(self, t, rng, out):
        rho = 2.0 * rng.random() - 1.0
        out += self.offset + self.amplitude * rho


@dataclass
class Constant(Profile):
    """d_i = value_i."""

    value: np.ndarray

    def __post_init__(self):
        self.bound = np.abs(self.value)

    def sample(self, t, rng, out):
        out += self.value


@dataclass
class Step(Profile):
    """d_i = value_i for t >= time (and t < until, when given), else 0."""

    value: np.ndarray
    time: float
    until: float | None = None

    def __post_init__(self):
        self.bound = np.abs(self.value)

    def sample(self, t, rng, out):
        if t >= self.time and (self.until is None or t < self.until):
            out += self.value


@dataclass
class Sine(Profile):
    """d_i = amplitude_i sin(2 pi frequency t + phase)."""

    amplitude: np.ndarray
    frequency: float
    phase: float = 0.0

    def __post_init__(self):
        self.bound = np.abs(self.amplitude)

    def sample(self, t, rng, out):
        out += self.amplitude * math.sin(2.0 * math.pi * self.frequency * t + self.phase)


@dataclass
class UniformNoise(Profile):
    """d_i ~ U[-bound_i, bound_i], independent across i and control steps."""

    amplitude: np.ndarray

    def __post_init__(self):
        self.bound = np.abs(self.amplitude)

    def sample(self, t, rng, out):
        out += self.amplitude * (2.0 * rng.random(self.amplitude.size) - 1.0)


@dataclass
class Disturbance:
    """The sum of profiles, its bound (sum of the profiles' bounds, unless overridden) and the
    injection mode. With no profiles it is identically zero."""

    n: int
    profiles: list[Profile] = field(default_factory=list)
    injection: str = "acceleration"
    bound_override: np.ndarray | None = None

    @property
    def active(self) -> bool:
        return bool(self.profiles)

    @property
    def bound(self) -> np.ndarray:
        """dbar, in the paper's coordinate order."""
        if self.bound_override is not None:
            return np.asarray(self.bound_override, dtype=float)
        total = np.zeros(self.n)
        for p in self.profiles:
            total += p.bound
        return total

    def sample(self, t: float, rng: np.random.Generator, out: np.ndarray) -> np.ndarray:
        """Write d(t) into ``out`` (length n, paper coordinate order)."""
        out[:] = 0.0
        for p in self.profiles:
            p.sample(t, rng, out)
        return out
