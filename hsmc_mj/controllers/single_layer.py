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

import numpy as np

from .base import ControlUndefined
from .switching import make_switching

__all__ = ["SingleLayerSMC", "ackermann_surface", "sliding_poles"]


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
        self.sw = make_switching(switching, phi)
        self.switching, self.phi_inv = switching, (1.0 / phi if phi > 0.0 else 0.0)  # for hsmc_mj.kernel
        self.parts = [0.0, 0.0, 0.0]
        self.layers = [0.0]
        self.surfaces = [float("nan")] * n
        self._rows = list(zip(self.C.tolist(), self.CA.tolist()))

    def compute(self, x, f=None, b=None) -> float:
        """u at state x (paper coordinates); f and b are not used (the law is linear)."""
        S = CAx = 0.0
        for xi, (c, ca) in zip(x, self._rows):
            S += c * xi
            CAx += ca * xi
        self.layers[0] = S
        sw = self.sw(S)
        parts = self.parts
        parts[0] = -CAx / self.CB
        parts[1] = -(self.k * S + self.eta * sw) / self.CB
        parts[2] = -self._comp * sw / self.CB
        return parts[0] + parts[1] + parts[2]
