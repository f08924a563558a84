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

import math

import numpy as np

from ..compilable import compilable
from .base import LAW_OK, CompiledLaw, ControlUndefined
from .switching import switch, switching_kind

__all__ = ["HierarchicalSMC", "COMPENSATOR_MODES", "layer_weights", "hsmc_law", "B_VANISHES", "DEN_VANISHES"]

COMPENSATOR_MODES = ("robust", "as_printed", "none")

#: statuses of :func:`hsmc_law` where the law is undefined: a b_i, or sum_r w_r b_r, vanishes
B_VANISHES, DEN_VANISHES = 1, 2


def layer_weights(lambdas: np.ndarray | list[float]) -> np.ndarray:
    """w_r = prod_{j=r}^{n-1} lambda_j (w_n = 1): S_n = sum_r w_r s_r, eq. (9)."""
    lambdas = np.asarray(lambdas, dtype=float)
    n = lambdas.size + 1
    w = np.ones(n)
    for r in range(n - 2, -1, -1):
        w[r] = w[r + 1] * lambdas[r]
    return w


@compilable
def hsmc_law(x, f, b, params, state, parts, layers, surfaces):
    """u = u_n + u_cn of eqs. (17)-(19) at the paper state x, given f(x), b(x) of eq. (1).

    ``params`` = (order, c, w, lam, k, eta, comp_gain, comp_const, sw_kind, phi_inv, tol):
    for subsystem r (paper coordinate i = order[r]) s_r = c_r x_{2i-1} + x_{2i} (3),
    S_r = lam_r S_{r-1} + s_r with lam_0 = 0 (7), so S_n = sum_r w_r s_r (9);
    num = sum_r w_r b_r u_eq,r = -sum_r w_r (c_r x_2i + f_i) (6), den = sum_r w_r b_r;
    u_n = [num - k S_n - eta sw(S_n)] / den (17) and u_cn = (comp_gain sw(S_n) + comp_const) / den
    (18: comp_gain = -sum |w_r| dbar_r for the robust form, comp_const = sum w_r dbar_r as
    printed). Fills parts (u_eq, switching, compensator), layers (S_r, subsystem order) and
    surfaces (s_r, paper order). Undefined (status B_VANISHES or DEN_VANISHES, value den) when
    min |b_i| <= tol max |b_i| or |den| <= tol sum |w_r b_r|. ``state`` is unused."""
    order, c, w, lam, k, eta, comp_gain, comp_const, sw_kind, phi_inv, tol = params
    S = 0.0
    num = 0.0
    den = 0.0
    den_abs = 0.0
    b_max = 0.0
    b_min = math.inf
    for r in range(len(order)):
        i = order[r]
        b_r = b[i]
        w_r = w[r]
        c_r = c[r]
        vel = x[2 * i + 1]
        s_r = c_r * x[2 * i] + vel
        S = lam[r] * S + s_r  # lambda_0 = 0: S_1 = s_1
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
    if b_min <= tol * b_max:
        return B_VANISHES, den
    if (den if den > 0.0 else -den) <= tol * den_abs:
        return DEN_VANISHES, den
    sw = switch(sw_kind, S, phi_inv)
    inv = 1.0 / den
    p0 = num * inv
    p1 = -(k * S + eta * sw) * inv
    p2 = comp_gain * sw * inv + comp_const * inv
    parts[0] = p0
    parts[1] = p1
    parts[2] = p2
    return LAW_OK, p0 + p1 + p2


class HierarchicalSMC:
    """The HSMC law (17) plus the lumped compensator (18-19) for eq. (1) of any n
    (:func:`hsmc_law`).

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
        self.switching = switching
        sw_kind, self.phi_inv = switching_kind(switching, phi)
        self.tol = float(singular_tol)
        self.layer_names = tuple(f"S{r + 1}" for r in range(n))
        self.parts = [0.0, 0.0, 0.0]
        self.layers = [0.0] * n
        self.surfaces = [0.0] * n
        # u_cn * den = comp_gain * sw(S_n) + comp_const for each mode of eq. (18)
        comp_gain = -self._comp_robust if compensator == "robust" else 0.0
        comp_const = self._comp_printed if compensator == "as_printed" else 0.0
        self.params = (self.order, self.c, self.w, [0.0] + self.lambdas, self.k, self.eta,
                       comp_gain, comp_const, sw_kind, self.phi_inv, self.tol)
        self._state: list[float] = []

    def gains(self) -> dict:
        """The gains the law runs with (those designed from poles included): c_i (eq. 3),
        lambdas (eqs. 7, 9), k and eta (eq. 17), in layer order."""
        return {"c": list(self.c), "lambdas": list(self.lambdas), "k": self.k, "eta": self.eta}

    def compute(self, x, f, b) -> float:
        """u of eq. (19) at state x (paper coordinates) given f(x), b(x) of the nominal model."""
        status, u = hsmc_law(x, f, b, self.params, self._state, self.parts, self.layers, self.surfaces)
        if status != LAW_OK:
            worst = "a b_i" if status == B_VANISHES else "sum_r w_r b_r"
            raise ControlUndefined(
                f"{worst} vanishes (b = {[round(float(v), 12) for v in b]}, sum w_r b_r = {u:.3g}): "
                "u_eq,i of eq. (6) or u_n of eq. (17) is undefined"
            )
        return u

    def compiled_law(self) -> CompiledLaw:
        """:func:`hsmc_law` with its params as arrays, for the compiled engine."""
        order, c, w, lam, k, eta, comp_gain, comp_const, sw_kind, phi_inv, tol = self.params
        arrays = (np.asarray(order, dtype=np.int64), np.asarray(c, float), np.asarray(w, float), np.asarray(lam, float))
        params = arrays + (k, eta, comp_gain, comp_const, int(sw_kind), phi_inv, tol)
        return CompiledLaw(hsmc_law, params, np.zeros(0))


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
