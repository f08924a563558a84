"""The conventional single-layer sliding-mode controller of the paper's comparison, eq. (40).

On the model linearized at the origin, x' = A x + B u, with the surface S_s = C x:

    u = -(C A x) / (C B) - (k S_s + eta sw(S_s)) / (C B)

(the linear model's equivalent control plus the same switching law as the hierarchical
controller). C is either given or designed by pole placement (Ackermann's formula for sliding
surfaces): with the desired sliding-mode polynomial P(s) = prod_{j=1}^{2n-1} (s - p_j),

    C = e^T P(A),   e^T = [0 ... 0 1] [B, AB, ..., A^{2n-1} B]^-1,

which gives C B = 1 and puts the 2n-1 poles of the motion on S_s = 0 at p_j.
"""

from __future__ import annotations

import math

import numpy as np

from ..compilable import compilable
from .base import LAW_OK, CompiledLaw, ControlUndefined
from .switching import switch, switching_kind

__all__ = ["SingleLayerSMC", "ackermann_surface", "sliding_poles", "single_layer_law"]


def ackermann_surface(A: np.ndarray, B: np.ndarray, poles: list[complex] | np.ndarray) -> np.ndarray:
    """C with C B = 1 whose sliding motion (on C x = 0) has the 2n-1 given poles."""
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float).reshape(-1)
    m = A.shape[0]
    poles = np.asarray(poles, dtype=complex)
    if poles.size != m - 1:
        raise ValueError(f"a sliding surface for {m} states needs {m - 1} poles, got {poles.size}")
    ctrb = np.column_stack([np.linalg.matrix_power(A, j) @ B for j in range(m)])
    if np.linalg.matrix_rank(ctrb) < m:
        raise ValueError("(A, B) is not controllable: no surface places these poles")
    e = np.linalg.solve(ctrb.T, np.eye(m)[-1])  # e^T = last row of ctrb^-1
    coeffs = np.poly(poles)  # monic, highest power first
    if np.max(np.abs(coeffs.imag)) > 1e-9 * np.max(np.abs(coeffs)):
        raise ValueError("complex poles must come in conjugate pairs")
    P = np.zeros_like(A)
    for a in coeffs.real:  # Horner: P(A) = (...((A + a1 I) A + a2 I) ...)
        P = P @ A + a * np.eye(m)
    C = e @ P
    return C / (C @ B)


def sliding_poles(A: np.ndarray, B: np.ndarray, C: np.ndarray) -> np.ndarray:
    """The 2n-1 poles of the sliding motion on C x = 0 under equivalent control.

    They are the eigenvalues of (I - B C / (C B)) A without the one at zero that belongs to the
    direction off the surface.
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float).reshape(-1)
    C = np.asarray(C, dtype=float).reshape(-1)
    closed = (np.eye(A.shape[0]) - np.outer(B, C) / (C @ B)) @ A
    eig = np.linalg.eigvals(closed)
    eig = np.delete(eig, np.argmin(np.abs(eig)))
    return eig[np.lexsort((eig.imag, eig.real))]


@compilable
def single_layer_law(x, f, b, params, state, parts, layers, surfaces):
    """u of eq. (40) at x: S_s = C x, u = -(C A x) / (C B) - (k S_s + eta sw(S_s)) / (C B)
    - comp sw(S_s) / (C B) (comp = sum_i |C_2i| dbar_i for the robust compensator, else 0).

    ``params`` = (C, CA, CB, k, eta, comp, sw_kind, phi_inv); f, b and ``state`` are unused
    (the law is linear). Fills parts, layers[0] = S_s and NaN surfaces; always defined."""
    C, CA, CB, k, eta, comp, sw_kind, phi_inv = params
    S = 0.0
    CAx = 0.0
    for i in range(len(C)):
        S += C[i] * x[i]
        CAx += CA[i] * x[i]
    layers[0] = S
    for i in range(len(surfaces)):
        surfaces[i] = math.nan
    sw = switch(sw_kind, S, phi_inv)
    p0 = -CAx / CB
    p1 = -(k * S + eta * sw) / CB
    p2 = -comp * sw / CB
    parts[0] = p0
    parts[1] = p1
    parts[2] = p2
    return LAW_OK, p0 + p1 + p2


class SingleLayerSMC:
    """Single-layer SMC of eq. (40) on the linear model (A, B), optional robust compensator."""

    needs_dynamics = False
    layer_names = ("S_s",)

    def __init__(
        self,
        A: np.ndarray,
        B: np.ndarray,
        C: np.ndarray,
        k: float,
        eta: float,
        dbar: np.ndarray | None = None,
        compensator: str = "none",
        switching: str = "sign",
        phi: float = 0.0,
        singular_tol: float = 1e-9,
    ):
        self.A = np.asarray(A, dtype=float)
        self.B = np.asarray(B, dtype=float).reshape(-1)
        self.C = np.asarray(C, dtype=float).reshape(-1)
        self.CB = float(self.C @ self.B)
        if abs(self.CB) <= singular_tol * float(np.abs(self.C) @ np.abs(self.B)):
            raise ControlUndefined("C B = 0: the single-layer equivalent control is undefined")
        self.CA = self.C @ self.A  # the equivalent control is -(CA) x / (CB)
        self.k = float(k)
        self.eta = float(eta)
        if compensator not in ("none", "robust"):
            raise ValueError("the single-layer controller's compensator is 'none' or 'robust'")
        n = self.B.size // 2
        dbar = np.zeros(n) if dbar is None else np.asarray(dbar, dtype=float)
        # the disturbances enter the rate equations: S_s' gets sum_i C_{2i} d_i
        self._comp = float(np.abs(self.C[1::2]) @ dbar) if compensator == "robust" else 0.0
        self.switching = switching
        sw_kind, self.phi_inv = switching_kind(switching, phi)
        self.parts = [0.0, 0.0, 0.0]
        self.layers = [0.0]
        self.surfaces = [float("nan")] * n
        self.params = (self.C.tolist(), self.CA.tolist(), self.CB, self.k, self.eta, self._comp, sw_kind, self.phi_inv)

    def gains(self) -> dict:
        """The gains the law runs with: the surface C of eq. (40) (placed from poles or given), k, eta."""
        return {"surface": self.C.tolist(), "k": self.k, "eta": self.eta}

    def compute(self, x, f=None, b=None) -> float:
        """u at state x (paper coordinates); f and b are not used (the law is linear)."""
        return single_layer_law(x, f, b, self.params, (), self.parts, self.layers, self.surfaces)[1]

    def compiled_law(self) -> CompiledLaw:
        """:func:`single_layer_law` with its params as arrays, for the compiled engine."""
        C, CA, *scalars = self.params
        return CompiledLaw(single_layer_law, (np.asarray(C, float), np.asarray(CA, float), *scalars), np.zeros(0))
