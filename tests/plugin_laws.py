"""A controller outside the package that offers a compiled law, as a plug-in would: written
against the public protocol only (hsmc_mj.controllers.base, hsmc_mj.compilable)."""

from __future__ import annotations

import math

import numpy as np

from hsmc_mj.compilable import compilable
from hsmc_mj.controllers.base import LAW_OK, CompiledLaw


@compilable
def clipped_feedback_law(x, f, b, params, state, parts, layers, surfaces):
    """u = clip(-K x, -u_max, u_max), with a running count of control steps in state[0]."""
    negK, u_max = params
    u = 0.0
    for i in range(len(negK)):
        u += negK[i] * x[i]
    state[0] += 1.0
    layers[0] = state[0]
    parts[0] = u
    parts[1] = 0.0
    parts[2] = 0.0
    for i in range(len(surfaces)):
        surfaces[i] = math.nan
    return LAW_OK, max(-u_max, min(u_max, u))


class ClippedFeedback:
    needs_dynamics = False
    layer_names = ("steps",)

    def __init__(self, K, u_max: float):
        self.negK = [-float(k) for k in K]
        self.u_max = float(u_max)
        self.parts, self.layers = [0.0, 0.0, 0.0], [0.0]
        self.surfaces = [math.nan] * (len(self.negK) // 2)
        self.reset()

    def reset(self) -> None:
        self.state = np.zeros(1)

    def compute(self, x, f, b) -> float:
        return clipped_feedback_law(x, f, b, (self.negK, self.u_max), self.state, self.parts, self.layers,
                                    self.surfaces)[1]

    def compiled_law(self) -> CompiledLaw:
        return CompiledLaw(clipped_feedback_law, (np.asarray(self.negK), self.u_max), self.state)
