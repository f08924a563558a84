"""A plug-in controller written against the public protocol only: the LQR u = -K x, with K from
the CARE on the context's linearization (scipy's solve_continuous_are), as an outside
researcher would write it. It must reproduce the built-in ``type: lqr`` exactly."""

import numpy as np
from scipy.linalg import solve_continuous_are


class PluginLQR:
    """u = -K x, K = R^-1 B^T P, A^T P + P A - P B R^-1 B^T P + Q = 0."""

    needs_dynamics = False
    layer_names = ("lyapunov", "u_linear")

    def __init__(self, context, Q, R=1.0):
        A = np.asarray(context.A)
        B = np.asarray(context.B).reshape(-1, 1)
        Qm = np.diag(np.asarray(Q, dtype=float))
        P = solve_continuous_are(A, B, Qm, np.array([[float(R)]]))
        K = (B.T @ P / float(R)).reshape(-1)
        self._negK = (-K).tolist()
        self._P = P.tolist()
        self.layers = [0.0, 0.0]
        self.parts = [0.0, 0.0, 0.0]

    def compute(self, x, f, b):
        u = 0.0
        V = 0.0
        for xi, k, row in zip(x, self._negK, self._P):
            u += k * xi
            acc = 0.0
            for xj, p in zip(x, row):
                acc += p * xj
            V += xi * acc
        self.layers[0] = V
        self.layers[1] = u
        self.parts[0] = u
        return u
