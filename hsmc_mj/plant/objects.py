"""A compiled model's joints and tendons as messages name them: their names, and whether their
position is an angle (so that the force along them is a torque). Written once here for the
refusals, the run's announcements and the reports (end stops, dry friction, u's unit)."""

from __future__ import annotations

import mujoco

__all__ = ["object_name", "angular", "over_hinges"]

_HINGE = int(mujoco.mjtJoint.mjJNT_HINGE)


def object_name(model: mujoco.MjModel, obj, index: int) -> str:
    """The object's name as the MJCF gives it, or ``#index`` for an unnamed one."""
    return mujoco.mj_id2name(model, obj, int(index)) or f"#{index}"


def over_hinges(model: mujoco.MjModel, tendon: int) -> bool:
    """Whether a tendon is a fixed one over hinges alone: its length is in radians (times its
    coefficients), so the force along it is a torque [N m]."""
    wraps = range(int(model.tendon_adr[tendon]), int(model.tendon_adr[tendon] + model.tendon_num[tendon]))
    return all(int(model.wrap_type[w]) == int(mujoco.mjtWrap.mjWRAP_JOINT)
               and int(model.jnt_type[model.wrap_objid[w]]) == _HINGE for w in wraps)


def angular(model: mujoco.MjModel, what: str, index: int) -> bool:
    """Whether joint (``what="joint"``) or tendon (``"tendon"``) ``index`` has an angle for its
    position: a hinge, or a fixed tendon over hinges (a sum of coef * angle). Its position is
    then in rad and a force along it in N m; otherwise (a slide, any other tendon) m and N."""
    if what == "joint":
        return int(model.jnt_type[index]) == _HINGE
    return over_hinges(model, index)
