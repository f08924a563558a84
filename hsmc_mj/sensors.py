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
"""

from __future__ import annotations

import math

import numpy as np

from .disturbances import BlockStream

__all__ = ["Sensor", "GaussianStream", "SENSOR_STREAM"]

#: Second word of the sensor generator's seed, [seed, SENSOR_STREAM]: a stream apart from the
#: disturbance's np.random.default_rng(seed).
SENSOR_STREAM = 0x5E750


class GaussianStream(BlockStream):
    """N(0, 1) draws taken in blocks (the generator's own sequence whatever the block size)."""

    method = "standard_normal"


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
    """

    def __init__(self, T: np.ndarray, sigma: list[float], resolution: list[float], seed: int = 0,
                 rates: str = "true", period: float = 1e-3, rate_filter: float = 0.0):
        if rates not in ("true", "difference"):
            raise ValueError(f"rates must be 'true' or 'difference', got {rates!r}")
        T = np.asarray(T, dtype=float)
        self.n = T.shape[0]
        self.sigma = [float(s) for s in sigma]
        self.resolution = [float(r) for r in resolution]
        self._T_rows = [[(j, float(c)) for j, c in enumerate(row) if c != 0.0] for row in T]
        self._quant = [(j, r) for j, r in enumerate(self.resolution) if r > 0.0]
        self._all_sigma = list(enumerate(self.sigma))
        self.seed = seed
        self.draws = GaussianStream(np.random.default_rng([seed, SENSOR_STREAM]))
        self.y = [0.0] * (2 * self.n)
        self.differenced = rates == "difference"
        self.period, self.tau = float(period), float(rate_filter)
        self._last: list[float] | None = None  # the previous measured positions (difference)
        self._rate = [0.0] * self.n  # the estimate's filter state (difference)

    def reset(self) -> None:
        self.draws = GaussianStream(np.random.default_rng([self.seed, SENSOR_STREAM]))
        self._last = None

    def measure(self, q: list[float], v: list[float]) -> list[float]:
        """y from the true joint state (lists; q is quantized in place). One normal draw per
        state, also where sigma = 0, so that the noise on x_k never depends on the other sigmas."""
        for j, r in self._quant:
            q[j] = r * round(q[j] / r)
        y = self.y
        first = self._last is None
        for i, row in enumerate(self._T_rows):
            p = w = 0.0
            for j, c in row:
                p += c * q[j]
                w += c * v[j]
            y[2 * i] = p
            if self.differenced:  # the estimate replaces w below; its noise goes on top of it
                y[2 * i + 1] = 0.0
                if first:
                    self._rate[i] = w  # no earlier position: the estimate starts at the true rate
            else:
                y[2 * i + 1] = w
        nxt = self.draws.next
        for k, s in self._all_sigma:
            y[k] += s * nxt()
        if self.differenced:
            rates = self._rate
            if first:
                self._last = [y[2 * i] for i in range(self.n)]
            else:
                last, tau, tc = self._last, self.tau, self.period
                for i in range(self.n):
                    p = y[2 * i]
                    rates[i] = (tau * rates[i] + (p - last[i])) / (tau + tc)
                    last[i] = p
            for i in range(self.n):
                y[2 * i + 1] += rates[i]
        return y


def encoder_resolution(counts: float) -> float:
    """The angle quantum of an encoder with ``counts`` counts per revolution."""
    return 2.0 * math.pi / counts
