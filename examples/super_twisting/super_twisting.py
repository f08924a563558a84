"""A super-twisting (second-order) sliding-mode law on the paper's last layer S_n: a plug-in.

Written against hsmc-mj's public plug-in protocol only (``hsmc_mj``, ``hsmc_mj.compilable``) (docs/plugins.md):
a class built as ``SuperTwistingHSMC(context, **params)`` with ``compute(x, f, b)`` and
``reset()``, and a compiled form of the same law (``compiled_law``) so that it also runs on
the compiled engine, bit for bit.

The surfaces are the paper's: s_r = c_r x_{2r-1} + x_{2r} (eq. 3) and S_n = sum_r w_r s_r with
w_r = prod_{j>=r} lambda_j (eq. 9), so along eq. (1)

    dS_n/dt = sum_r w_r (c_r x_{2r} + f_r) + (sum_r w_r b_r) u + sum_r w_r d_r.

The HSMC (eq. 17) cancels the first sum and adds -k S_n - eta sgn(S_n): a discontinuous u. The
super-twisting algorithm (Levant 1993) replaces the switching term by a continuous one and an
integral:

    u = [-sum_r w_r (c_r x_{2r} + f_r) - k S_n - alpha |S_n|^(1/2) sgn(S_n) + v] / sum_r w_r b_r,
    dv/dt = -beta sgn(S_n),

so the discontinuity is integrated (u is continuous) and v takes up the slowly varying part of
sum_r w_r d_r. S_n and dS_n/dt reach zero in finite time when |d/dt sum_r w_r d_r| <= L and,
e.g., alpha = 1.5 sqrt(L), beta = 1.1 L (Moreno & Osorio 2012). Eq. (39)'s noise, redrawn every
control step, has no such bound: the theorem does not cover it, and what happens is measured
(README). v is integrated over the control period (explicit Euler, as a sampled
implementation would be). The logged parts are the equivalent control, the continuous
twisting term and v's share: u = parts[0] + parts[1] + parts[2].
"""

from __future__ import annotations

import math

import numpy as np

from hsmc_mj import LAW_OK, CompiledLaw, ControlUndefined
from hsmc_mj.compilable import compilable

#: the law's status when sum_r w_r b_r vanishes (u is undefined)
DEN_VANISHES = 1


@compilable
def super_twisting_law(x, f, b, params, state, parts, layers, surfaces):
    """u of the super-twisting law above at state x; state[0] is v (updated for the next step)."""
    order, c, w, k, alpha, beta, period = params
    S = 0.0
    num = 0.0  # -sum_r w_r (c_r x_2r + f_r)
    den = 0.0  # sum_r w_r b_r
    for r in range(len(order)):
        i = order[r]
        vel = x[2 * i + 1]
        s_r = c[r] * x[2 * i] + vel  # eq. (3)
        surfaces[i] = s_r
        S += w[r] * s_r  # eq. (9)
        num -= w[r] * (c[r] * vel + f[i])
        den += w[r] * b[i]
    if den == 0.0:
        return DEN_VANISHES, den
    sgn = 1.0 if S > 0.0 else (-1.0 if S < 0.0 else 0.0)
    v = state[0]
    parts[0] = num / den
    parts[1] = -(k * S + alpha * math.sqrt(abs(S)) * sgn) / den
    parts[2] = v / den
    layers[0] = S
    layers[1] = v
    state[0] = v - beta * sgn * period  # dv/dt = -beta sgn(S_n)
    return LAW_OK, parts[0] + parts[1] + parts[2]


class SuperTwistingHSMC:
    """Super-twisting SMC on the HSMC's last layer S_n (the paper's c, lambdas and ordering).

    Args:
        context: hsmc-mj's ControllerContext (n, control_period are used).
        c: surface slopes c_r, subsystem order (eq. 3).
        lambdas: lambda_1..lambda_{n-1} (eq. 7).
        k: linear reaching gain; alpha, beta: super-twisting gains.
        order: paper-coordinate index of subsystem r (default 0..n-1: the paper's), or
        ordering: the subsystems' coordinate names (as the built-in hsmc's ``ordering``).
        poles: instead of c and lambdas, the 2n-1 sliding-mode poles: C is placed by
            Ackermann's formula on context.A, context.B and c, lambdas follow from it (the
            built-in hsmc's ``poles:``, hsmc_mj.gains_from_surface), so one plant's HSMC
            and super-twisting rows share their surfaces.
    """

    needs_dynamics = True
    layer_names = ("S_n", "v")

    def __init__(self, context, c=None, lambdas=None, k=1.5, alpha=1.0, beta=1.0, order=None, ordering=None, poles=None):
        n = context.n
        if ordering is not None:
            order = [list(context.coordinate_names).index(name) for name in ordering]
        order = list(range(n)) if order is None else [int(i) for i in order]
        if sorted(order) != list(range(n)):
            raise ValueError(f"order must be a permutation of 0..{n - 1}, got {order}")
        if poles is not None:
            from hsmc_mj import ackermann_surface, gains_from_surface

            C = ackermann_surface(np.asarray(context.A), np.asarray(context.B), [complex(p) for p in poles])
            c, lambdas = gains_from_surface(C, order)
        if c is None or lambdas is None:
            raise ValueError("give c and lambdas, or poles")
        if len(c) != n or len(lambdas) != n - 1:
            raise ValueError(f"c needs {n} slopes and lambdas {n - 1} values, got {len(c)} and {len(lambdas)}")
        if min(alpha, beta, k) < 0:
            raise ValueError("k, alpha and beta must be >= 0")
        w = [1.0] * n  # w_r = prod_{j>=r} lambda_j, eq. (9)
        for r in range(n - 2, -1, -1):
            w[r] = w[r + 1] * float(lambdas[r])
        self.params = (order, [float(v) for v in c], w, float(k), float(alpha), float(beta),
                       float(context.control_period))
        self.parts, self.layers, self.surfaces = [0.0] * 3, [0.0] * 2, [0.0] * n
        self.state = np.zeros(1)

    def reset(self):
        """v = 0 at the start of every run or episode."""
        self.state = np.zeros(1)

    def compute(self, x, f, b):
        status, u = super_twisting_law(x, f, b, self.params, self.state, self.parts, self.layers, self.surfaces)
        if status != LAW_OK:
            raise ControlUndefined(f"sum_r w_r b_r = {u:.3g} vanishes: the super-twisting u is undefined")
        return u

    def compiled_law(self):
        """The same law for the compiled engine: params as arrays, v in ``self.state``."""
        order, c, w, k, alpha, beta, period = self.params
        arrays = (np.asarray(order, dtype=np.int64), np.asarray(c, float), np.asarray(w, float))
        return CompiledLaw(super_twisting_law, arrays + (k, alpha, beta, period), self.state)
