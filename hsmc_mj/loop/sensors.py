"""Sensor realism: what the controller measures instead of the true state, at the control rate.

Per control step, from the true joint positions q and velocities v (MuJoCo's qpos, qvel):

1. quantization of the joint encoders:  q_j <- r_j round(q_j / r_j), with r_j = 2 pi / counts for
   a hinge (``encoder_counts`` per revolution) and ``position_resolution`` (m) for a slide;
2. the map to the paper's coordinates:  y_{2i-1} = (T q)_i,  y_{2i} = (T v)_i;
3. additive Gaussian noise:  y_k <- y_k + sigma_k z_k,  z_k ~ N(0, 1) independent, drawn from
   the sensor's own generator (seeded from the scenario seed, a stream apart from the
   disturbance's: same seed -> the same noise, and turning noise on does not change d);
4. with ``rates: difference``, the rates are not measured but estimated from the measured
   positions, as on a rig with encoders only: the backward difference over the control period
   Tc through a first-order low-pass of time constant tau (the "dirty derivative"
   s / (tau s + 1), discretized by backward Euler):
       y_{2i}[k] = (tau y_{2i}[k-1] + (p_i[k] - p_i[k-1])) / (tau + Tc),
   p_i the measured (quantized, noisy) position; tau = 0 is the plain difference. At the first
   control step there is no earlier position: the estimate starts at the true rate (the rig
   starts at rest, or knows its initial rate). Noise on a rate (``rate`` sigma) is added to
   the estimate.

The controller (and its nominal f, b) sees y; the trajectory keeps the true x and logs y.

The arithmetic is written once, in :func:`sensor_measure`: a plain function over sequences and
scalars that CPython runs for the Python engine and numba compiles for the compiled one
(:mod:`hsmc_mj.compilable`; the state map is :func:`hsmc_mj.plant.model.paper_state`'s). It
takes the step's 2n normal draws ``z`` as an argument: both engines take them from the
sensor's generator in blocks (:meth:`Sensor.noise_block`), the same numbers in the same order.
"""

from __future__ import annotations

import math

import numpy as np

from ..compilable import compilable
from .disturbances import BlockStream
from ..plant.model import paper_state, sparse_rows

__all__ = ["Sensor", "GaussianStream", "SENSOR_STREAM", "sensor_measure", "NoiseRows"]

#: Second word of the sensor generator's seed, [seed, SENSOR_STREAM]: a stream apart from the
#: disturbance's np.random.default_rng(seed).
SENSOR_STREAM = 0x5E750


class GaussianStream(BlockStream):
    """N(0, 1) draws taken in blocks (the generator's own sequence whatever the block size)."""

    method = "standard_normal"


@compilable
def sensor_measure(T, resolution, sigma, differenced, tau, period, q, v, z, memory, qbuf, y):
    """y (length 2n, written in place and returned) from the true joint positions q and
    velocities v.

    T: the map to the paper's coordinates (:class:`~hsmc_mj.plant.model.Sparse`); resolution[j]:
    joint j's quantum (0: none); sigma[k]: the noise on y_k; z: this step's 2n standard normal
    draws; differenced: rates estimated from the positions through the filter of time constant
    tau at the period; memory (1 + 2n floats): [started, the n rate estimates, the n last
    positions], all 0 at the start of a run; qbuf (nv floats): work space. With
    qbuf_j = r_j round(q_j / r_j) (q_j itself where r_j = 0) and (p, w) =
    :func:`~hsmc_mj.plant.model.paper_state` (T, qbuf, v):
        y_{2i} = p_i + sigma_{2i} z_{2i}
        y_{2i+1} = w_i + sigma_{2i+1} z_{2i+1}                      (rates measured)
        y_{2i+1} = (0 + sigma_{2i+1} z_{2i+1}) + e_i                 (differenced)
    with e_i = w_i at the first step, then e_i <- (tau e_i + (y_{2i} - y_{2i}[k-1])) / (tau + Tc).
    q and v are not changed. Plain Python over sequences and scalars (:mod:`hsmc_mj.compilable`).
    """
    n = len(y) // 2
    first = memory[0] == 0.0
    for j in range(len(qbuf)):
        qj = q[j]
        r = resolution[j]
        if r > 0.0:
            qj = r * round(qj / r)
        qbuf[j] = qj
    paper_state(T, qbuf, v, y)
    if differenced:  # the estimate replaces w below; its noise goes on top of it
        for i in range(n):
            if first:
                memory[1 + i] = y[2 * i + 1]  # no earlier position: the estimate starts at the true rate
            y[2 * i + 1] = 0.0
    for k in range(2 * n):
        y[k] += sigma[k] * z[k]
    if differenced:
        for i in range(n):
            p = y[2 * i]
            if not first:
                memory[1 + i] = (tau * memory[1 + i] + (p - memory[1 + n + i])) / (tau + period)
            memory[1 + n + i] = p
            y[2 * i + 1] += memory[1 + i]
    memory[0] = 1.0
    return y


class Sensor:
    """Quantized encoders plus Gaussian noise, in the paper's coordinates.

    Args:
        T: the map qpos -> paper coordinates (n x n).
        sigma: noise standard deviation per paper state (length 2n; 0 = exact).
        resolution: quantum per joint (length n; 0 = none).
        seed: the scenario seed (the generator is ``default_rng([seed, SENSOR_STREAM])``).
        rates: ``true`` (T v plus noise) or ``difference`` (estimated from the positions).
        period: the control period Tc [s] (``difference``).
        rate_filter: the low-pass time constant tau [s] of the estimate (``difference``).

    :func:`sensor_measure` runs on this object's lists in the Python engine and on
    :meth:`arrays` in the compiled one.
    """

    def __init__(self, T: np.ndarray, sigma: list[float], resolution: list[float], seed: int = 0,
                 rates: str = "true", period: float = 1e-3, rate_filter: float = 0.0):
        if rates not in ("true", "difference"):
            raise ValueError(f"rates must be 'true' or 'difference', got {rates!r}")
        T = np.asarray(T, dtype=float)
        self.n = T.shape[0]
        self.T = sparse_rows(T)
        self.sigma = [float(s) for s in sigma]
        self.resolution = [float(r) for r in resolution]
        self.seed = seed
        self.draws = GaussianStream(np.random.default_rng([seed, SENSOR_STREAM]))
        self.y = [0.0] * (2 * self.n)
        self.differenced = rates == "difference"
        self.period, self.tau = float(period), float(rate_filter)
        self.memory = [0.0] * (1 + 2 * self.n)  # [started, rate estimates, last positions]
        self._q = [0.0] * T.shape[1]

    def reset(self) -> None:
        self.draws = GaussianStream(np.random.default_rng([self.seed, SENSOR_STREAM]))
        self.memory = [0.0] * len(self.memory)

    def noise_block(self, rows: int) -> np.ndarray:
        """The next ``rows`` control steps' draws, (rows, 2n): one normal draw per state and
        step, also where sigma = 0, so that the noise on x_k never depends on the other sigmas.
        A sensor without noise (every sigma 0: encoders alone) takes none: zeros (its y is the
        same, and 2n normal draws a step cost about as much as the sensor's own arithmetic)."""
        if not any(self.sigma):
            return np.zeros((rows, 2 * self.n))
        return self.draws.take(rows * 2 * self.n).reshape(rows, 2 * self.n)

    def measure(self, q, v, z=None) -> list[float]:
        """y from the true joint state (q, v are not changed), with this step's draws ``z``
        (default: the next 2n of the stream). Returns the sensor's own buffer ``y``."""
        if z is None:
            z = self.noise_block(1)[0].tolist()
        return sensor_measure(self.T, self.resolution, self.sigma, self.differenced, self.tau, self.period,
                              q, v, z, self.memory, self._q, self.y)

    def arrays(self) -> tuple:
        """:func:`sensor_measure`'s arguments but the state and draws, as numpy arrays for the
        compiled engine: (T, resolution, sigma, differenced, tau, period), then a fresh copy of
        the memory and the work space (memory, qbuf)."""
        return ((self.T.typed(), np.array(self.resolution), np.array(self.sigma), self.differenced, self.tau,
                 self.period), (np.array(self.memory), np.zeros(len(self._q))))


    def kernel_args(self, compiled: bool) -> tuple:
        """The stepper's ``sensor`` but its draws and output (:func:`hsmc_mj.loop.stepper.closed_loop`):
        (True, T, resolution, sigma, differenced, tau, period, memory, qbuf), with a fresh copy
        of the memory; numpy arrays for the compiled engine (:meth:`arrays`), lists for CPython."""
        if compiled:
            fixed, work = self.arrays()
            return (True, *fixed, *work)
        return (True, self.T, list(self.resolution), list(self.sigma), self.differenced, self.tau,
                self.period, list(self.memory), [0.0] * len(self._q))

    @staticmethod
    def idle_args(T, nv: int, compiled: bool) -> tuple:
        """The stepper's ``sensor`` of a run without one (typed alike, never read): T the
        plant's :class:`~hsmc_mj.plant.model.Sparse` map."""
        n = len({i for i, _, _ in T})
        if compiled:
            return (False, T.typed(), np.zeros(nv), np.zeros(2 * n), False, 0.0, 1.0, np.zeros(1 + 2 * n), np.zeros(nv))
        return (False, T, [0.0] * nv, [0.0] * (2 * n), False, 0.0, 1.0, [0.0] * (1 + 2 * n), [0.0] * nv)


class NoiseRows:
    """The sensor's draws by row for the Python engine, taken from its stream in blocks of
    ``ahead`` rows (:meth:`Sensor.noise_block`; the compiled engine takes blocks too)."""

    def __init__(self, sensor: Sensor, rows: int, ahead: int = 1024):
        self.sensor, self.total, self.ahead = sensor, rows, ahead
        self.first = 0
        self.rows: list[list[float]] = []

    def at(self, row: int) -> list[float]:
        if row - self.first >= len(self.rows):
            self.first = row
            self.rows = self.sensor.noise_block(min(self.ahead, self.total - row)).tolist()
        return self.rows[row - self.first]


def encoder_resolution(counts: float) -> float:
    """The angle quantum of an encoder with ``counts`` counts per revolution."""
    return 2.0 * math.pi / counts
