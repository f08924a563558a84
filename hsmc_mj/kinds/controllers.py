"""The built-in controller kinds: the paper's HSMC, the single-layer SMC and the LQR.

Each kind is its config (the scenario's ``controller:`` mapping) and its builder, registered
with :func:`hsmc_mj.kinds.registry.register` exactly as a plug-in kind is. The builders check what
needs the model (vector lengths, the ordering, b_i at the origin) and raise ScenarioError.
"""

from __future__ import annotations

from typing import Literal

import mujoco
import numpy as np
from pydantic import Field, field_validator, model_validator

from ..errors import OutsideClass, ScenarioError
from ..plant.objects import object_name
from .registry import BuildContext, register
from ..base.config import PAPER, NonNegative, Number, Part, Pole, Positive, SwitchingConfig, rectangular

__all__ = ["HSMCConfig", "SingleLayerConfig", "LQRConfig"]

#: the HSMC's default singular_tol: |b_i| (or |sum w_r b_r|) below it times max |b| is no input
DEFAULT_SINGULAR_TOL = 1e-9


class HSMCConfig(Part):
    """The hierarchical controller, eqs. (3)-(19); defaults are the paper's gains. With ``poles``
    the c_i and lambdas follow from the pole-placement surface C (Ackermann, on MuJoCo's
    linearization): c_r = C_{2i-1} / C_{2i}, lambdas from the ratios of the C_{2i}
    (:func:`hsmc_mj.controllers.hsmc.gains_from_surface`)."""

    type: Literal["hsmc"] = "hsmc"
    """The hierarchical sliding-mode controller."""
    ordering: list[str] | None = None  # default: the model's coordinate order
    """Subsystems in layer order: S1 = s_first, S2 = λ1 S1 + s_second, ...; default: the model's coordinate order."""
    c: list[Positive] | None = None
    """Subsystem surface slopes, s_i = c_i x_{2i-1} + x_{2i} (eq. 3); default: the paper's (none with `poles`)."""
    lambdas: list[Number] | None = None
    """Layer weights (the paper's a1, a2): S_{i+1} = λ_i S_i + s_{i+1} (eqs. 7, 9); default: the paper's (none with `poles`)."""
    poles: list[Pole] | None = None
    """Instead of `c` and `lambdas`: 2n-1 sliding-mode poles (complex as `-5+5j`); C placed by Ackermann's formula on MuJoCo's linearization, c and λ derived from it."""
    k: Positive = PAPER["k"]
    """Proportional reaching gain k of eq. (17)."""
    eta: NonNegative = PAPER["eta"]
    """Switching reaching gain η of eq. (17)."""
    compensator: Literal["robust", "as_printed", "none"] = "robust"
    """`robust`: the proof's -(Σ|w_r| d̄_r) sw(S_n)/Σ w_r b_r; `as_printed`: eq. (18) literally; `none`."""
    dbar: list[NonNegative] | None = None  # default: the disturbance's own bound
    """The disturbance bound d̄ the compensator uses; default: the disturbance's own bound."""
    switching: SwitchingConfig = Field(default_factory=SwitchingConfig)
    """The switching function sw."""
    singular_tol: Positive = DEFAULT_SINGULAR_TOL
    """|b_i| or |Σ w_r b_r| below this (relative) makes the law undefined: the run ends `failed`."""

    @model_validator(mode="after")
    def _gains_or_poles(self):
        # the paper's gains are the default only without poles: a resolved scenario with poles
        # then holds no gains it does not use, and validates again as it is
        if self.poles is not None:
            if self.c is not None or self.lambdas is not None:
                raise ValueError("give either 'poles' (c and lambdas designed from them) or 'c' and 'lambdas', not both")
            return self
        if self.c is None:
            self.c = list(PAPER["c"])
        if self.lambdas is None:
            self.lambdas = list(PAPER["lambdas"])
        return self


class SingleLayerConfig(Part):
    """The single-layer SMC of eq. (40): a given surface, or one placed by Ackermann's formula."""

    type: Literal["single_layer"] = "single_layer"
    """The single-layer sliding-mode controller of eq. (40)."""
    surface: list[Number] | None = None
    """The surface C (2n values) of s = C x; give this or `poles`."""
    poles: list[Pole] | None = None
    """2n-1 sliding-mode poles; C placed by Ackermann's formula on MuJoCo's linearization, normalised to C B = 1."""
    k: Positive = PAPER["k"]
    """Proportional reaching gain."""
    eta: NonNegative = PAPER["eta"]
    """Switching reaching gain."""
    compensator: Literal["none", "robust"] = "none"
    """`robust` adds the disturbance compensator on s, else `none`."""
    dbar: list[NonNegative] | None = None
    """The disturbance bound d̄ the compensator uses; default: the disturbance's own bound."""
    switching: SwitchingConfig = Field(default_factory=SwitchingConfig)
    """The switching function."""

    @model_validator(mode="after")
    def _one_surface(self):
        if (self.surface is None) == (self.poles is None):
            raise ValueError("give exactly one of 'surface' (C of eq. 40) or 'poles' (to design C)")
        return self


class LQRConfig(Part):
    """LQR on MuJoCo's linearization at the origin: u = -K x minimizing int x'Qx + R u^2 dt."""

    type: Literal["lqr"] = "lqr"
    """LQR on MuJoCo's linearization at the origin: u = -K x."""
    Q: list[NonNegative] | list[list[Number]] = Field(default_factory=lambda: [1.0])  # diagonal or 2n x 2n
    """State weight: a diagonal (2n values) or a 2n × 2n matrix."""
    R: Positive = 1.0
    """Input weight."""

    @field_validator("Q")
    @classmethod
    def _rectangular(cls, Q):
        return rectangular(Q)



def _dbar(cfg, ctx: BuildContext) -> np.ndarray:
    """The controller's design bound: its own ``dbar``, else the disturbance's."""
    if cfg.dbar is not None:
        return ctx.vector(cfg.dbar, "controller.dbar", "one bound per paper coordinate")
    return ctx.dbar


def _origin_at_rest(plant, source: str, tol: float = 1e-8) -> None:
    """Refuse a plant whose origin (qpos = 0, qvel = 0) is no equilibrium for any constant u:
    the built-in laws drive x to 0 and are designed there, so f(0) + b(0) u0 = 0 must hold for
    some u0 (f(0) along b(0); u0 = 0 for a plant at rest at qpos = 0, a trim otherwise). A
    joint's ``ref`` is the usual cause: MuJoCo draws the body at qpos = ref, so the pose in the
    file is not hsmc-mj's origin."""
    from ..plant.dynamics import Dynamics

    f, b = (np.array(v) for v in Dynamics(plant).at_state(np.zeros(2 * plant.n)))
    u0 = -float(b @ f) / float(b @ b) if b.any() else 0.0
    left = f + b * u0  # the acceleration no constant u removes
    if np.linalg.norm(left) <= tol * max(1.0, float(np.linalg.norm(f))):
        return
    model = plant.model
    refs = [f"joint {object_name(model, mujoco.mjtObj.mjOBJ_JOINT, j)!r} has ref "
            f"{float(model.qpos0[model.jnt_qposadr[j]]):.4g}" for j in range(model.njnt)
            if model.qpos0[model.jnt_qposadr[j]] != 0.0]
    why = (f" ({', '.join(refs)}: MuJoCo draws the body at qpos = ref, so the pose in the file is not the origin)"
           if refs else "")
    raise ScenarioError(
        source, "plant.model",
        f"{plant.path.name}: the origin (qpos = 0, qvel = 0) is not an equilibrium of the model for any constant u"
        f"{why}: f(0) = {[float(f'{v:.4g}') for v in f]} is not along b(0) = {[float(f'{v:.4g}') for v in b]}, "
        "and the controller drives x to 0 and is designed there; expected a model at rest at qpos = 0 (every "
        "joint's ref 0, the upright pose drawn in the file)")


def _b_at_origin_nonzero(plant, order: list[int], tol: float, source: str) -> None:
    """Eq. (6) divides by every b_i: the HSMC is undefined where one vanishes, and the origin is
    where it must work."""
    from ..plant.dynamics import Dynamics

    b = np.abs(np.array(Dynamics(plant).at_state(np.zeros(2 * plant.n))[1]))
    small = [plant.names[i] for i in order if b[i] <= tol * b.max()]
    shown = [float(f'{v:.4g}') for v in b]
    if b.max() > 0.0 and small and not any(b[i] <= DEFAULT_SINGULAR_TOL * b.max() for i in order):
        # none vanishes by the default tolerance: it is the scenario's tolerance that refuses them
        raise ScenarioError(
            source, "controller.singular_tol",
            f"{tol:g} makes the law undefined at the origin already: |b_i| <= singular_tol * max |b| there for "
            f"{small} (b(0) = {shown}); singular_tol is relative to max |b| (default {DEFAULT_SINGULAR_TOL:g})")
    if b.max() == 0.0 or small:
        raise OutsideClass(
            source, "plant.model",
            f"{plant.path.name}: b_i vanishes at the origin for {small or list(plant.names)} "
            f"(b(0) = {shown}): the force u does not reach "
            "that subsystem, so u_eq,i of eq. (6) is undefined; eq. (1) needs every b_i != 0",
        )


def _gains_from_poles(ctx: BuildContext, poles, order: list[int]):
    from ..controllers.hsmc import gains_from_surface
    from ..controllers.single_layer import ackermann_surface

    n, source = ctx.n, ctx.source
    if len(poles) != 2 * n - 1:
        raise ScenarioError(source, "controller.poles", f"expected {2 * n - 1} sliding-mode poles (2n-1), got {len(poles)}")
    A, B = ctx.linearization()
    try:
        c, lambdas = gains_from_surface(ackermann_surface(A, B, poles), order)
    except ValueError as exc:
        raise ScenarioError(source, "controller.poles", str(exc)) from None
    if min(c) <= 0:
        raise ScenarioError(source, "controller.poles", f"these poles give slopes c = {c}; eq. (3) needs every c_i > 0")
    return c, lambdas


@register("controller", "hsmc", HSMCConfig)
def build_hsmc(cfg: HSMCConfig, ctx: BuildContext):
    """The hierarchical SMC of eqs. (3)-(19) on the nominal plant."""
    from ..controllers.hsmc import HierarchicalSMC

    plant, n, source = ctx.nominal_plant, ctx.n, ctx.source
    dbar = _dbar(cfg, ctx)
    ordering = cfg.ordering if cfg.ordering is not None else list(plant.names)
    unknown = [o for o in ordering if o not in plant.names]
    missing = [p for p in plant.names if p not in ordering]
    if unknown or missing or len(ordering) != n:
        problems = []
        if unknown:
            problems.append(f"unknown {unknown}")
        if missing:
            problems.append(f"missing {missing}")
        if len(ordering) != n and not (unknown or missing):
            problems.append("a subsystem appears twice")
        raise ScenarioError(
            source, "controller.ordering",
            f"expected each of the model's subsystems {list(plant.names)} exactly once ({'; '.join(problems)})",
        )
    order = [plant.index(o) for o in ordering]
    _origin_at_rest(plant, source)
    _b_at_origin_nonzero(plant, order, cfg.singular_tol, source)
    if cfg.poles is not None:
        c, lambdas = _gains_from_poles(ctx, cfg.poles, order)
    else:
        c = ctx.vector(cfg.c, "controller.c", "one slope c_i per subsystem")
        lambdas = ctx.vector(cfg.lambdas, "controller.lambdas", "lambda_1..lambda_{n-1}", n - 1)
    sw = cfg.switching
    return HierarchicalSMC(order, c, lambdas, cfg.k, cfg.eta, dbar, cfg.compensator, sw.function,
                           sw.phi or 0.0, cfg.singular_tol)


@register("controller", "single_layer", SingleLayerConfig)
def build_single_layer(cfg: SingleLayerConfig, ctx: BuildContext):
    """The single-layer SMC of eq. (40) on the nominal plant's linearization."""
    from ..controllers.base import ControlUndefined
    from ..controllers.single_layer import SingleLayerSMC, ackermann_surface

    n, source = ctx.n, ctx.source
    _origin_at_rest(ctx.nominal_plant, source)
    dbar = _dbar(cfg, ctx)
    A, B = ctx.linearization()
    if cfg.surface is not None:
        C = ctx.vector(cfg.surface, "controller.surface", "C of eq. (40), one per state", 2 * n)
    else:
        if len(cfg.poles) != 2 * n - 1:
            raise ScenarioError(source, "controller.poles", f"expected {2 * n - 1} sliding-mode poles (2n-1), got {len(cfg.poles)}")
        try:
            C = ackermann_surface(A, B, cfg.poles)
        except ValueError as exc:
            raise ScenarioError(source, "controller.poles", str(exc)) from None
    sw = cfg.switching
    try:
        return SingleLayerSMC(A, B, C, cfg.k, cfg.eta, dbar, cfg.compensator, sw.function, sw.phi or 0.0)
    except ControlUndefined as exc:
        raise ScenarioError(source, "controller.surface", str(exc)) from None


@register("controller", "lqr", LQRConfig)
def build_lqr(cfg: LQRConfig, ctx: BuildContext):
    """u = -K x with K from the CARE on the nominal plant's linearization."""
    from ..controllers.lqr import LQR, lqr_gain, unreachable_modes

    n, source = ctx.n, ctx.source
    _origin_at_rest(ctx.nominal_plant, source)
    A, B = ctx.linearization()
    modes = unreachable_modes(A, B)
    if modes:  # the plant's, not Q's: no weights give a gain (the CARE's own error named controller.Q)
        shown = ", ".join(f"{m.real:.4g}" if m.imag == 0 else f"{m:.4g}" for m in modes[:6])
        raise ScenarioError(
            source, "plant.model",
            f"{ctx.nominal_plant.path.name}: its linearization at the origin is not stabilizable by u, so no LQR "
            f"exists for any Q and R: u cannot move the modes with eigenvalues {shown} (B = "
            f"{[float(f'{v:.4g}') for v in B]}); expected an actuator that "
            "reaches every unstable or undamped mode (check its joint, gear and gain)")
    if cfg.Q and isinstance(cfg.Q[0], list):
        Q = np.asarray(cfg.Q, dtype=float)
        if Q.shape != (2 * n, 2 * n):
            raise ScenarioError(source, "controller.Q", f"expected a {2 * n}x{2 * n} matrix or {2 * n} diagonal weights")
        if not np.allclose(Q, Q.T) or np.min(np.linalg.eigvalsh(Q)) < -1e-12:
            raise ScenarioError(source, "controller.Q", "expected a symmetric positive semidefinite matrix")
    else:
        Q = np.diag(ctx.vector(cfg.Q, "controller.Q", "diagonal weights, one per state x1..x2n", 2 * n))
    try:
        K, P = lqr_gain(A, B, Q, cfg.R)
    except ValueError as exc:
        raise ScenarioError(source, "controller.Q", str(exc)) from None
    return LQR(K, P)
