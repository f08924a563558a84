"""The range of ``ctrl`` within which the model's actuator applies gain * ctrl along its
transmission, and beyond which MuJoCo clamps it (issue 19): what hsmc-mj applies as the last
stage of the actuator chain (:func:`hsmc_mj.loop.actuators.model_stages`), so that the u it
reports, records and checks is what MuJoCo applied.

MuJoCo's clamps, in the order ``mj_fwdActuation`` applies them:

1. ``ctrlrange`` on ctrl (unless the model disables ``clampctrl``);
2. ``forcerange`` on the actuator force gain * ctrl;
3. a tendon's ``actuatorfrcrange`` on the total actuator force along the tendon (the only
   actuator's: eq. (1) is single-input);
4. a joint's ``actuatorfrcrange`` on the joint's generalized actuator force, moment * force.

Each is monotonic in ctrl, so together they are one clamp of ctrl, except 4 where the moment
arm on the joint changes with the state (a spatial tendon, a site or slider-crank) or the
actuator also moves other joints (a fixed tendon over several): there it clamps one component
of the generalized force and not the others, which is not b(x) u for any u. Such a model is
refused (:class:`~hsmc_mj.errors.ModelError`) with the limit to use instead.
"""

from __future__ import annotations

import mujoco

from ..errors import ModelError
from .objects import object_name

__all__ = ["ctrl_range", "ctrl_limits", "binding_limits"]

_JOINT_TRNS = (int(mujoco.mjtTrn.mjTRN_JOINT), int(mujoco.mjtTrn.mjTRN_JOINTINPARENT))


def ctrl_limits(model: mujoco.MjModel) -> list[tuple[str, float, float]]:
    """Each of MuJoCo's clamps 1-4 (module docstring) that acts on actuator 0 of ``model`` (a
    fixed-gain force actuator), as ``(what, lo, hi)`` in units of ctrl: its bounds divided by
    its scale (1, gain, gain, moment * gain). ``what`` names it as the model does:
    ``ctrlrange``, ``forcerange``, ``tendon 'T' actuatorfrcrange``, ``joint 'J' actuatorfrcrange``.
    Raises ModelError for a joint's ``actuatorfrcrange`` that is not a clamp of ctrl."""
    out: list[tuple[str, float, float]] = []

    def add(what: str, a: float, b: float, scale: float) -> None:
        if scale != 0.0:
            lo, hi = sorted((a / scale, b / scale))
            out.append((what, float(lo), float(hi)))

    clamps_ctrl = not model.opt.disableflags & int(mujoco.mjtDisableBit.mjDSBL_CLAMPCTRL)
    if model.actuator_ctrllimited[0] and clamps_ctrl:
        add("ctrlrange", *model.actuator_ctrlrange[0], 1.0)
    gain = float(model.actuator_gainprm[0, 0])
    if model.actuator_forcelimited[0]:
        add("forcerange", *model.actuator_forcerange[0], gain)
    trn, target = int(model.actuator_trntype[0]), int(model.actuator_trnid[0, 0])
    if trn == int(mujoco.mjtTrn.mjTRN_TENDON) and model.tendon_actfrclimited[target]:
        add(f"tendon {object_name(model, mujoco.mjtObj.mjOBJ_TENDON, target)!r} actuatorfrcrange",
            *model.tendon_actfrcrange[target], gain)
    for joint, moment in _limited_joint_moments(model):
        add(f"joint {object_name(model, mujoco.mjtObj.mjOBJ_JOINT, joint)!r} actuatorfrcrange",
            *model.jnt_actfrcrange[joint], moment * gain)
    return out


def ctrl_range(model: mujoco.MjModel) -> tuple[float, float] | None:
    """[lo, hi] of ctrl that actuator 0 of ``model`` applies unclamped, or None without a
    limit: the intersection of its clamps (:func:`ctrl_limits`)."""
    return _intersection(ctrl_limits(model))


def _intersection(limits: list[tuple[str, float, float]]) -> tuple[float, float] | None:
    """[the highest lo, the lowest hi] of the clamps, or None for none."""
    if not limits:
        return None
    return max(lo for _, lo, _ in limits), min(hi for _, _, hi in limits)


def binding_limits(model: mujoco.MjModel) -> tuple[list[str], list[str]]:
    """The clamps (:func:`ctrl_limits`) that set the low and the high end of
    :func:`ctrl_range`: what MuJoCo's clamp of u is, side by side."""
    limits = ctrl_limits(model)
    bounds = _intersection(limits)
    if bounds is None:
        return [], []
    return ([w for w, lo, _ in limits if lo == bounds[0]], [w for w, _, hi in limits if hi == bounds[1]])


def _limited_joint_moments(model: mujoco.MjModel) -> list[tuple[int, float]]:
    """(joint, the actuator's constant moment arm on it) for each joint with an
    ``actuatorfrcrange`` that the actuator moves; ModelError where that clamp is not one of ctrl."""
    limited = [j for j in range(model.njnt) if model.jnt_actfrclimited[j]]
    if not limited:
        return []
    trn, target, gear = int(model.actuator_trntype[0]), int(model.actuator_trnid[0, 0]), float(model.actuator_gear[0, 0])
    if trn in _JOINT_TRNS:  # hinge or slide: the moment arm is the gear, on its joint alone
        return [(target, gear)] if target in limited else []
    arms = _fixed_tendon_arms(model, target) if trn == int(mujoco.mjtTrn.mjTRN_TENDON) else None
    out = []
    for j in limited:
        if arms is not None and arms.get(j, 0.0) == 0.0:
            continue  # the tendon does not pass the joint: its clamp never acts on this actuator
        if arms is not None and len([a for a in arms.values() if a != 0.0]) == 1:
            out.append((j, gear * arms[j]))
            continue
        name = object_name(model, mujoco.mjtObj.mjOBJ_JOINT, j)
        how = ("its tendon also moves other joints" if arms is not None
               else _changing_arm(trn))
        raise ModelError(
            f"joint {name!r} has an actuatorfrcrange, which clamps that joint's share of the "
            f"actuator's generalized force alone: {how}, so the clamped force is not b(x) u for any u "
            "and u would not enter eq. (1) as it must. Give the limit as the actuator's forcerange "
            "(or its tendon's actuatorfrcrange) instead")
    return out


def _changing_arm(trn: int) -> str:
    """Why an actuator's moment arm on a joint is not a constant, by its transmission."""
    if trn == int(mujoco.mjtTrn.mjTRN_SITE):
        return ("it acts at a site, whose moment arm on the joint MuJoCo computes from the bodies' poses and in "
                "general changes with the state")
    if trn == int(mujoco.mjtTrn.mjTRN_SLIDERCRANK):
        return "it is a slider-crank, whose moment arm on the joint changes with the state"
    return "its moment arm on the joint changes with the state (a spatial tendon's)"


def _fixed_tendon_arms(model: mujoco.MjModel, tendon: int) -> dict[int, float] | None:
    """joint -> coefficient of a fixed tendon (length = sum coef_j q_j: its moment arms, constant),
    or None for a spatial tendon (its arms change with the state)."""
    start, count = int(model.tendon_adr[tendon]), int(model.tendon_num[tendon])
    arms: dict[int, float] = {}
    for w in range(start, start + count):
        if int(model.wrap_type[w]) != int(mujoco.mjtWrap.mjWRAP_JOINT):
            return None
        j = int(model.wrap_objid[w])
        arms[j] = arms.get(j, 0.0) + float(model.wrap_prm[w])
    return arms
