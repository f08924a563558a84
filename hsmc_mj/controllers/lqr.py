"""Linear-quadratic regulator on MuJoCo's linearization at the origin: a baseline for the SMCs.

For x' = A x + B u (paper coordinates, :func:`hsmc_mj.plant.dynamics.linearize`) and the cost
J = int (x^T Q x + R u^2) dt, the optimal state feedback is

    u = -K x,    K = R^-1 B^T P,    A^T P + P A - P B R^-1 B^T P + Q = 0   (the CARE),

with P the stabilizing solution of the continuous algebraic Riccati equation, solved by
``scipy.linalg.solve_continuous_are``. The controller logs the Lyapunov value V = x^T P x as its
one "layer" (it has no sliding surfaces; ``surfaces`` are NaN) and has no parts of u (u = -K x
is neither an equivalent, a switching nor a compensator part): ``parts`` are NaN, as the
compiled-law protocol asks of a value that has no meaning (:mod:`.base`), so the plots draw
none.
"""

from __future__ import annotations

import math

import numpy as np

from ..compilable import compilable
from .base import LAW_OK, CompiledLaw

__all__ = ["LQR", "lqr_gain", "lqr_law"]


def unreachable_modes(A: np.ndarray, B: np.ndarray, tol: float = 1e-9) -> list[complex]:
    """The eigenvalues lambda of A with Re(lambda) >= 0 that u cannot move (the PBH test: rank
    [A - lambda I, B] < 2n, relative to the matrix's size): none for a stabilizable (A, B),
    for which an LQR exists whatever Q and R (Q > 0)."""
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float).reshape(-1, 1)
    out = []
    for lam in np.linalg.eigvals(A):
        if lam.real < -tol * max(1.0, abs(lam)):
            continue
        pencil = np.hstack([A - lam * np.eye(len(A)), B])
        sv = np.linalg.svd(pencil, compute_uv=False)
        if sv[-1] <= tol * max(1.0, sv[0]):
            out.append(complex(lam))
    return out


def lqr_gain(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: float) -> tuple[np.ndarray, np.ndarray]:
    """(K, P) of the continuous-time LQR: K = R^-1 B^T P, P the stabilizing CARE solution.

    Raises ValueError when no stabilizing solution exists (e.g. (A, B) not stabilizable).
    """
    from scipy.linalg import solve_continuous_are

    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float).reshape(-1, 1)
    Q = np.asarray(Q, dtype=float)
    R_mat = np.array([[float(R)]])
    try:
        P = solve_continuous_are(A, B, Q, R_mat)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise ValueError(f"the Riccati equation has no stabilizing solution: {exc}") from None
    K = (B.T @ P / float(R)).reshape(-1)
    if not np.all(np.isfinite(K)) or np.max(np.linalg.eigvals(A - B @ K[None, :]).real) >= 0:
        raise ValueError("the LQR gain does not stabilize the linearization (is (A, B) stabilizable?)")
    return K, P


@compilable
def lqr_law(x, f, b, params, state, parts, layers, surfaces):
    """u = -K x and its Lyapunov value V = x^T P x (into layers[0]); ``params`` = (-K, P).

    parts and surfaces NaN (the LQR has none); f, b and ``state`` are unused; always defined."""
    negK, P = params
    u = 0.0
    V = 0.0
    for i in range(len(negK)):
        u += negK[i] * x[i]
        row = P[i]
        acc = 0.0
        for j in range(len(negK)):
            acc += row[j] * x[j]
        V += x[i] * acc
    layers[0] = V
    for i in range(len(parts)):
        parts[i] = math.nan
    for i in range(len(surfaces)):
        surfaces[i] = math.nan
    return LAW_OK, u


class LQR:
    """u = -K x on the paper's state; K from :func:`lqr_gain` (or given)."""

    needs_dynamics = False
    layer_names = ("V",)

    def __init__(self, K: np.ndarray, P: np.ndarray | None = None):
        self.K = np.asarray(K, dtype=float).reshape(-1)
        m = self.K.size
        self.P = np.zeros((m, m)) if P is None else np.asarray(P, dtype=float)
        self.params = ((-self.K).tolist(), self.P.tolist())
        self.parts = [math.nan] * 3
        self.layers = [0.0]
        self.surfaces = [float("nan")] * (m // 2)

    def gains(self) -> dict:
        """The gain the law runs with: K of u = -K x (paper coordinates)."""
        return {"K": self.K.tolist()}

    def compute(self, x, f=None, b=None) -> float:
        """u = -K x; also V = x^T P x into ``layers`` (f, b unused: the law is linear)."""
        return lqr_law(x, f, b, self.params, (), self.parts, self.layers, self.surfaces)[1]

    def compiled_law(self) -> CompiledLaw:
        """:func:`lqr_law` with its params as arrays, for the compiled engine."""
        negK, P = self.params
        return CompiledLaw(lqr_law, (np.asarray(negK, float), np.ascontiguousarray(P, dtype=float)), np.zeros(0))
