"""A tiny installed controller package, as ``pip install my-smc`` would leave it: its
entry point ``my_smc = my_smc:MySMC`` in group ``hsmc_mj.controllers`` makes ``type: my_smc``
a controller kind. MySMC is a boundary-layer sliding-mode law on one linear surface
s = C x (C from the params), with the equivalent control of the linearization:

    u = -(C A x) / (C B) - k sat(s / phi) / (C B).
"""

from pydantic import BaseModel, Field


class MySMC:
    class Config(BaseModel):  # validates the scenario's params (optional)
        model_config = {"extra": "forbid"}
        surface: list[float]
        k: float = Field(2.0, gt=0)
        phi: float = Field(0.05, gt=0)

    needs_dynamics = False
    layer_names = ("s",)

    def __init__(self, context, surface, k=2.0, phi=0.05):
        import numpy as np

        if len(surface) != 2 * context.n:
            raise ValueError(f"surface needs {2 * context.n} values, got {len(surface)}")
        C = np.asarray(surface, dtype=float)
        self.CA = (C @ context.A).tolist()
        self.CB = float(C @ context.B)
        self.C = C.tolist()
        self.k, self.phi = k, phi
        self.layers = [0.0]
        self.parts = [0.0, 0.0, 0.0]

    def compute(self, x, f, b):
        s = sum(c * xi for c, xi in zip(self.C, x))
        sat = max(-1.0, min(1.0, s / self.phi))
        ueq = -sum(c * xi for c, xi in zip(self.CA, x)) / self.CB
        usw = -self.k * sat / self.CB
        self.layers[0] = s
        self.parts[0], self.parts[1] = ueq, usw
        return ueq + usw
