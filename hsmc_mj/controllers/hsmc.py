"""Hierarchical sliding-mode control with the lumped compensator, Qian, Liu & Yi (2009), sec. 2.

For subsystems taken in the order r = 1..n (a permutation of the paper's coordinates):

    s_r    = c_r x_{2r-1} + x_{2r}                                  (3)
    u_eq,r = -(c_r x_{2r} + f_r) / b_r                              (6)
    S_1 = s_1,  S_r = lambda_{r-1} S_{r-1} + s_r                    (7)
    S_n = sum_r w_r s_r,  w_r = prod_{j=r}^{n-1} lambda_j,  w_n = 1  (9)
    u_n = [sum_r w_r b_r u_eq,r - k S_n - eta sw(S_n)] / sum_r w_r b_r   (17)
    u = u_n + u_cn                                                  (19)

The compensator u_cn (18) has three modes:

* ``robust`` (default): u_cn = -(sum_r |w_r| dbar_r) sw(S_n) / sum_r w_r b_r, the form the proof of
  Theorem 1 (eq. 24) needs: it dominates sum_r w_r d_r whatever the sign of d.
* ``as_printed``: u_cn = sum_r w_r dbar_r / sum_r w_r b_r, eq. (18) literally (a constant-sign
  offset that cannot bound a disturbance of either sign).
* ``none``: u_cn = 0.
"""

from __future__ import annotations

import numpy as np

from .base import ControlUndefined
from .switching import make_switching

__all__ = ["HierarchicalSMC", "COMPENSATOR_MODES", "layer_weights"]

COMPENSATOR_MODES = ("robust", "as_printed", "none")


def layer_weights(lambdas: np.ndarray | list[float]) -> np.ndarray:
    """w_r = prod_{j=r}^{n-1} lambda_j (w_n = 1): S_n = sum_r w_r s_r, eq. (9)."""
    lambdas = np.asarray(lambdas, dtype=float)
    n = lambdas.size + 1
    w = np.ones(n)
    for r in range(n - 2, -1, -1):
        w[r] = w[r + 1] * lambdas[r]
    return w


class HierarchicalSMC:
    """The HSMC law (17) plus the lumped compensator (18-19) for eq. (1) of any n.

    Args:
        order: paper-coordinate index (0-based) of subsystem r = 1..n.
        c: surface slopes c_r, in subsystem order (eq. 3).
        lambdas: lambda_1..lambda_{n-1} (the paper's a_1, a_2), eq. (7).
        k, eta: reaching-law gains of the last layer, eq. (15).
        dbar: disturbance bounds, in the paper's coordinate order.
        compensator: ``robust``, ``as_printed`` or ``none``.
        switching, phi: ``sign`` (the paper), ``sat`` or ``tanh`` with width phi.
        singular_tol: |b_r| < tol max|b| or |sum w_r b_r| < tol sum |w_r b_r| is undefined.
    """

    needs_dynamics = True

    def __init__(
        self,
        order: list[int],
        c: list[float],
        lambdas: list[float],
        k: float,
        eta: float,
        dbar: list[float] | np.ndarray,
        compensator: str = "robust",
        switching: str = "sign",
        phi: float = 0.0,
        singular_tol: float = 1e-9,
    ):
        n = len(order)
        if sorted(order) != list(range(n)):
            raise ValueError(f"order {order} is not a permutation of 0..{n - 1}")
        if len(c) != n or len(lambdas) != n - 1 or len(dbar) != n:
            raise ValueError("c and dbar need n entries, lambdas n-1")
        if compensator not in COMPENSATOR_MODES:
            raise ValueError(f"compensator must be one of {COMPENSATOR_MODES}")
        self.n = n
        self.order = [int(i) for i in order]
        self.c = [float(v) for v in c]
        self.lambdas = [float(v) for v in lambdas]
        self.w = [float(v) for v in layer_weights(self.lambdas)]
        self.k = float(k)
        self.eta = float(eta)
        dbar_sub = [float(dbar[i]) for i in self.order]
        self.compensator = compensator
        # the numerators of u_cn are constants: sum |w_r| dbar_r (robust), sum w_r dbar_r (printed)
        self._comp_robust = sum(abs(w) * d for w, d in zip(self.w, dbar_sub))
        self._comp_printed = sum(w * d for w, d in zip(self.w, dbar_sub))
        self.sw = make_switching(switching, phi)
        self.switching, self.phi_inv = switching, (1.0 / phi if phi > 0.0 else 0.0)  # for hsmc_mj.kernel
        self.tol = float(singular_tol)
        self.layer_names = tuple(f"S{r + 1}" for r in range(n))
        self.parts = [0.0, 0.0, 0.0]
        self.layers = [0.0] * n
        self.surfaces = [0.0] * n
        self._terms = [
            (r, i, 2 * i, 2 * i + 1, c_r, w_r, lam)
            for r, (i, c_r, w_r, lam) in enumerate(zip(self.order, self.c, self.w, [0.0] + self.lambdas))
        ]
        self._sign = switching == "sign"
        # u_cn * den = comp_gain * sw(S_n) + comp_const for each mode of eq. (18)
        self._comp_gain = -self._comp_robust if compensator == "robust" else 0.0
        self._comp_const = self._comp_printed if compensator == "as_printed" else 0.0

    def compute(self, x, f, b) -> float:
        """u of eq. (19) at state x (paper coordinates) given f(x), b(x) of the nominal model.

        Scalar arithmetic on sequences of floats (lists are fastest): this runs every step."""
        S = num = den = den_abs = b_max = 0.0  # num = sum_r w_r b_r u_eq,r = -sum_r w_r (c_r x_2r + f_r)
        b_min = float("inf")
        layers, surfaces = self.layers, self.surfaces
        for r, i, ip, iv, c_r, w_r, lam in self._terms:
            b_r = b[i]
            vel = x[iv]
            s_r = c_r * x[ip] + vel
            S = lam * S + s_r  # lambda_0 = 0: S_1 = s_1
            surfaces[i] = s_r
            layers[r] = S
            num -= w_r * (c_r * vel + f[i])
            wb = w_r * b_r
            den += wb
            den_abs += wb if wb > 0.0 else -wb
            ab = b_r if b_r > 0.0 else -b_r
            if ab > b_max:
                b_max = ab
            if ab < b_min:
                b_min = ab
        tol = self.tol
        if b_min <= tol * b_max or (den if den > 0.0 else -den) <= tol * den_abs:
            worst = "a b_i" if b_min <= tol * b_max else "sum_r w_r b_r"
            raise ControlUndefined(
                f"{worst} vanishes (b = {[round(float(v), 12) for v in b]}, sum w_r b_r = {den:.3g}): "
                "u_eq,i of eq. (6) or u_n of eq. (17) is undefined"
            )
        if self._sign:
            sw = 1.0 if S > 0.0 else (-1.0 if S < 0.0 else 0.0)
        else:
            sw = self.sw(S)
        parts = self.parts
        inv = 1.0 / den
        p0 = parts[0] = num * inv
        p1 = parts[1] = -(self.k * S + self.eta * sw) * inv
        p2 = parts[2] = self._comp_gain * sw * inv + self._comp_const * inv
        return p0 + p1 + p2


def gains_from_surface(C: np.ndarray | list[float], order: list[int]) -> tuple[list[float], list[float]]:
    """HSMC gains whose last layer S_n is a linear surface C x (up to the factor C_{2n}).

    S_n = sum_r w_r (c_r x_{2r-1} + x_{2r}) (eq. 9) equals C x / C_{last} when, for subsystem r at
    paper coordinate i_r, c_r = C_{2 i_r - 1} / C_{2 i_r} and w_r = C_{2 i_r} / C_{2 i_n}; with
    w_r = prod_{j >= r} lambda_j this gives lambda_{n-1} = w_{n-1}, lambda_r = w_r / w_{r+1}.
    The paper's eq. (40) C gives its c = (184.26, 15.96, 0.72) this way (its lambdas were
    chosen otherwise). On the linear model the HSMC is then the single-layer SMC on C, so the
    sliding motion has C's poles; on the nonlinear model u_eq uses MuJoCo's f, b.
    """
    C = np.asarray(C, dtype=float).reshape(-1)
    pos, vel = C[0::2], C[1::2]
    if np.any(vel[order] == 0.0):
        raise ValueError("a rate coefficient C_{2i} is zero: the surface is not of the form of eq. (3)")
    c = [float(pos[i] / vel[i]) for i in order]
    w = [float(vel[i] / vel[order[-1]]) for i in order]
    lambdas = [w[r] / w[r + 1] for r in range(len(order) - 1)]
    return c, lambdas
