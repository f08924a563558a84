"""The compiled engine: whether it can run here and this run, and its stepper.

Optional (``pip install 'hsmc-mj[fast]'``): when numba is importable, MuJoCo's C functions
(``mj_step1``, ``mj_solveM``, ``mj_mulM``, ``mj_step2`` or ``mj_forwardSkip`` +
``mj_RungeKutta``) are called by name from compiled code on the very ``mjModel``/``mjData``
the Python bindings own, and the state map, f and b, the control law, the disturbance injection
and the trajectory rows are computed in the same order of floating-point operations as the
Python loop. The two paths give the same trajectory (tests/test_kernel.py checks it bit for
bit); only the cost per step differs (bench/closed_loop.py).

The kernel is the one stepper (:func:`hsmc_mj.loop.stepper.closed_loop`) compiled, driven by
the one driver (:func:`hsmc_mj.loop.driver.run`) that drives the Python engine: every law it runs
is a function the Python engine calls too (:mod:`hsmc_mj.compilable`), and the control law is the controller's ``compiled_law()``
(:mod:`hsmc_mj.controllers.base`; the built-in HSMC, single-layer SMC and LQR offer one, and so
may a plug-in). The compiled path covers: any controller with a compiled law, any integrator, any
time-only disturbance (precomputed from the run's seeded stream, as the Python loop draws it),
the nominal model (the plant's own, or a separate one evaluated at the state on its own
MjData, as for a perturbed plant), the limits checked at every physics step (between control
steps the limited coordinates only, as the Python loop computes them), a joint-transmission
actuator, and the realism stages: the actuator chain and its sub-period switch
(:func:`hsmc_mj.loop.actuators.chain_apply`), the sensor (:func:`hsmc_mj.loop.sensors.sensor_measure`,
its normal draws taken from the sensor's stream in blocks of rows, as the Python loop takes
them) and timed events (a chunk of the kernel ends at each event's physics step, and the
event's Python action runs between two chunks, before that step's physics, as in the Python
loop). Per-step observers are not covered (the recorders are not per-step: their writer reads
the shared trajectory as the kernel publishes its progress, row by row).
Anything else runs in Python. The first use in a process costs
about a second (loading numba and its on-disk cache), so ``engine: auto`` uses the compiled
path only for long runs or once it is loaded.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:  # pragma: no cover
    from .simulation import Simulation

__all__ = ["available", "eligible", "loaded", "load", "compiled_law", "ENGINES", "AUTO_MIN_STEPS"]

ENGINES = ("auto", "python", "compiled")
#: engine "auto" compiles a run of at least this many physics steps (the load cost amortizes)
AUTO_MIN_STEPS = 200_000

_kernel = None
_unavailable: str | None = None


def _load():
    """Compile (or load from numba's cache) the kernel; None if numba or libmujoco is missing."""
    global _kernel, _unavailable
    if _kernel is not None or _unavailable is not None:
        return _kernel
    from ..compilable import load_native

    _unavailable = load_native()
    if _unavailable is not None:
        return None
    from . import _compiled_loop  # compiled at its first call, or loaded from numba's cache

    _kernel = _compiled_loop.kernel_for
    return _kernel


def load():
    """``kernel_for(law)``: the compiled stepper for a law (raises RuntimeError when unavailable)."""
    kernel = _load()
    if kernel is None:
        raise RuntimeError(_unavailable)
    return kernel


def loaded() -> bool:
    """Whether the kernel is compiled (or loaded from cache) in this process already."""
    return _kernel is not None


def available() -> str | None:
    """None if the compiled engine can run here, else why not."""
    _load()
    return _unavailable


def eligible(sim: "Simulation") -> str | None:
    """None if this run can use the compiled loop, else the reason it cannot."""
    if compiled_law(sim.controller) is None:
        name = getattr(sim.controller, "label", None) or f"the controller {type(sim.controller).__name__}"
        return f"{name} has no compiled law"
    if sim.controller.needs_dynamics and not sim.dynamics.joint_actuator:
        return "the actuator's moment arm depends on the state"
    for obs in sim.observers:
        if getattr(obs, "per_step", True):  # e.g. real-time pacing (hsmc_mj.loop.pacing) says why
            return getattr(obs, "engine_reason", "a per-step observer is attached")
    if sim.disturbance.injection not in ("acceleration", "force"):
        return f"the injection {sim.disturbance.injection!r} has no compiled form"
    return None


def compiled_law(controller):
    """The controller's :class:`~hsmc_mj.controllers.base.CompiledLaw`, or None."""
    offer = getattr(controller, "compiled_law", None)
    return offer() if callable(offer) else None


_compiled_law = compiled_law  # the former name
