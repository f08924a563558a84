"""The compiled engine's bindings of the one stepper (:func:`hsmc_mj.loop.stepper.closed_loop`):
imported by :func:`hsmc_mj.loop.kernel._load` only, once libmujoco's symbols are loadable, so
that importing :mod:`hsmc_mj.loop.kernel` never imports numba.

:func:`kernel_for` compiles a copy of the stepper (:func:`hsmc_mj.compilable.specialized`,
``cache=True``) whose MuJoCo calls are ``ExternalFunction`` symbols called on the addresses of
the very ``mjModel``/``mjData`` the Python bindings own, whose ``view`` is the identity and
``buffer`` a numpy array, and whose ``law`` is the controller's compiled law (see
:mod:`hsmc_mj.controllers.base`). The arithmetic it calls (state map, f and b, limits,
disturbance map, actuator chain, sensor) is the @compilable functions the Python engine runs.

MuJoCo's C functions are module-level globals of the copy: numba keys a cached closure by its
pickled closure variables, which differ in every process (so a closure never hits the on-disk
cache), while globals are not part of the key.
"""

from __future__ import annotations

import numpy as np
from numba import types

from ..compilable import compilable, compiled, specialized
from ..plant.dynamics import nominal_stages
from .stepper import closed_loop

__all__ = ["kernel_for", "compiled"]

P, I, V = types.uintp, types.intc, types.void
MUJOCO = {
    "mj_step1": types.ExternalFunction("mj_step1", V(P, P)),
    "mj_step2": types.ExternalFunction("mj_step2", V(P, P)),
    "mj_solveM": types.ExternalFunction("mj_solveM", V(P, P, P, P, I)),
    "mj_mulM": types.ExternalFunction("mj_mulM", V(P, P, P, P)),
    "mj_forwardSkip": types.ExternalFunction("mj_forwardSkip", V(P, P, I, I)),
    "mj_RungeKutta": types.ExternalFunction("mj_RungeKutta", V(P, P, I)),
}
#: :func:`hsmc_mj.plant.dynamics.nominal_stages`'s MuJoCo calls
NOMINAL = {
    name: types.ExternalFunction(name, V(P, P))
    for name in ("mj_fwdPosition", "mj_fwdVelocity", "mj_kinematics", "mj_comPos", "mj_makeM", "mj_factorM",
                 "mj_transmission", "mj_comVel", "mj_passive")
} | {"mj_rne": types.ExternalFunction("mj_rne", V(P, P, I, P))}


@compilable
def array_view(a):
    """The compiled ``view``: the array itself."""
    return a


@compilable
def array_buffer(n):
    """The compiled ``buffer``: n zeros."""
    return np.zeros(n)


def kernel_for(law):
    """:func:`~hsmc_mj.loop.stepper.closed_loop` compiled with ``law`` (a numba dispatcher) as
    its control law, cached on disk per law (:func:`hsmc_mj.compilable.specialized`)."""
    stages = specialized(nominal_stages, **NOMINAL)
    return specialized(closed_loop, law=law, view=compiled(array_view), buffer=compiled(array_buffer),
                       nominal_stages=stages, **MUJOCO)
