"""Mismatched disturbances d_i of eq. (1): profiles that sum, and their bounds dbar_i.

Every profile gives a vector d(t) in the paper's coordinate order (one entry per x_{2i}' equation)
and a bound dbar with |d_i(t)| <= dbar_i, which the lumped compensator uses. Random profiles
draw from the run's seeded generator once per control step (zero-order hold in between).

How d reaches MuJoCo (see :class:`hsmc_mj.loop.simulation.Simulation`):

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
    "BlockStream",
    "UniformStream",
    "Profile",
    "PaperEq39",
    "Constant",
    "Step",
    "Sine",
    "UniformNoise",
    "Disturbance",
]


class BlockStream:
    """Draws from a generator taken in blocks, so that a draw costs no numpy call.

    ``rng.random(k)`` (or ``rng.standard_normal(k)``) yields the same numbers as k single calls,
    so the stream is the generator's own sequence whatever the block size: runs stay
    reproducible by seed. ``method`` names the generator's method.
    """

    method = "random"

    def __init__(self, rng: np.random.Generator, block: int = 4096):
        self.rng = rng
        self.block = block
        self._draw = getattr(rng, self.method)
        self._buf: list[float] = []
        self._i = 0

    def next(self) -> float:
        i = self._i
        if i >= len(self._buf):
            self._buf = self._draw(self.block).tolist()
            i = 0
        self._i = i + 1
        return self._buf[i]

    def take(self, count: int) -> np.ndarray:
        """The next ``count`` draws at once: the numbers ``count`` calls of :meth:`next` give."""
        i = self._i
        held = self._buf[i : i + count]
        self._i = i + len(held)
        rest = count - len(held)
        if rest == 0:
            return np.array(held, dtype=float)
        return np.concatenate([np.array(held, dtype=float), self._draw(rest)])


class UniformStream(BlockStream):
    """U[0, 1) draws (the random disturbance profiles)."""

    method = "random"


class Profile:
    """One additive term of d(t); ``bound`` is its dbar (a numpy array, paper order).

    ``add`` gives one control step's term, ``add_block`` many steps' at once with the same
    floating-point operations in the same order (so bit for bit the same numbers), from the
    ``draws_per_row`` draws each step takes, in the order ``add`` takes them."""

    bound: np.ndarray
    draws_per_row: int = 0

    def add(self, t: float, draws: UniformStream, out: list[float]) -> None:
        """Add this term's d(t) to ``out``."""
        raise NotImplementedError

    def add_block(self, t: np.ndarray, u: np.ndarray, out: np.ndarray) -> None:
        """Add the term at each time ``t[r]`` to ``out[r]`` (rows, n); ``u[r]`` holds row r's
        draws (rows, draws_per_row)."""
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
        self._terms = list(zip(np.asarray(self.offset, float).tolist(), np.asarray(self.amplitude, float).tolist()))

    draws_per_row = 1

    def add(self, t, draws, out):
        rho = 2.0 * draws.next() - 1.0
        for i, (off, amp) in enumerate(self._terms):
            out[i] += off + amp * rho

    def add_block(self, t, u, out):
        rho = 2.0 * u[:, 0] - 1.0
        for i, (off, amp) in enumerate(self._terms):
            out[:, i] += off + amp * rho


@dataclass
class Constant(Profile):
    """d_i = value_i."""

    value: np.ndarray

    def __post_init__(self):
        self.bound = np.abs(self.value)
        self._value = np.asarray(self.value, float).tolist()

    def add(self, t, draws, out):
        for i, v in enumerate(self._value):
            out[i] += v

    def add_block(self, t, u, out):
        for i, v in enumerate(self._value):
            out[:, i] += v


@dataclass
class Step(Profile):
    """d_i = value_i for t >= time (and t < until, when given), else 0."""

    value: np.ndarray
    time: float
    until: float | None = None

    def __post_init__(self):
        self.bound = np.abs(self.value)
        self._value = np.asarray(self.value, float).tolist()

    def add(self, t, draws, out):
        if t >= self.time and (self.until is None or t < self.until):
            for i, v in enumerate(self._value):
                out[i] += v

    def add_block(self, t, u, out):
        on = t >= self.time
        if self.until is not None:
            on &= t < self.until
        for i, v in enumerate(self._value):
            out[on, i] += v


@dataclass
class Sine(Profile):
    """d_i = amplitude_i sin(2 pi frequency t + phase)."""

    amplitude: np.ndarray
    frequency: float
    phase: float = 0.0

    def __post_init__(self):
        self.bound = np.abs(self.amplitude)
        self._amplitude = np.asarray(self.amplitude, float).tolist()

    def add(self, t, draws, out):
        s = math.sin(2.0 * math.pi * self.frequency * t + self.phase)
        for i, a in enumerate(self._amplitude):
            out[i] += a * s

    def add_block(self, t, u, out):
        # libm's sin, as add takes it (numpy's own may differ in the last bit)
        s = np.array([math.sin(v) for v in (2.0 * math.pi * self.frequency * t + self.phase).tolist()])
        for i, a in enumerate(self._amplitude):
            out[:, i] += a * s


@dataclass
class UniformNoise(Profile):
    """d_i ~ U[-amplitude_i, amplitude_i], independent across i and control steps."""

    amplitude: np.ndarray

    def __post_init__(self):
        self.bound = np.abs(self.amplitude)
        self._amplitude = np.asarray(self.amplitude, float).tolist()
        self.draws_per_row = len(self._amplitude)

    def add(self, t, draws, out):
        for i, a in enumerate(self._amplitude):
            out[i] += a * (2.0 * draws.next() - 1.0)

    def add_block(self, t, u, out):
        for i, a in enumerate(self._amplitude):
            out[:, i] += a * (2.0 * u[:, i] - 1.0)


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

    def sample(self, t: float, draws: UniformStream, out: list[float]) -> list[float]:
        """Write d(t) into ``out`` (a list of n floats, paper coordinate order) and return it."""
        for i in range(self.n):
            out[i] = 0.0
        for p in self.profiles:
            p.add(t, draws, out)
        return out

    def sample_block(self, t: np.ndarray, draws: UniformStream) -> np.ndarray:
        """d at each of the control steps' times ``t`` (rows, n): bit for bit what
        :meth:`sample` gives step by step, taking the same draws from ``draws`` in the same
        order (each step's draws profile by profile), in a few numpy operations per profile."""
        t = np.asarray(t, dtype=float)
        out = np.zeros((t.size, self.n))
        per_row = [p.draws_per_row for p in self.profiles]
        total = sum(per_row)
        u = draws.take(t.size * total).reshape(t.size, total) if total else np.zeros((t.size, 0))
        col = 0
        for p, k in zip(self.profiles, per_row):
            p.add_block(t, u[:, col : col + k], out)
            col += k
        return out
