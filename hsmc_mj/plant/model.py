"""The plant: an MJCF model with one actuator and the linear map to the paper's coordinates.

Eq. (1) is written in n second-order coordinates (x1, x3, ..., x_{2n-1}) with rates
(x2, x4, ..., x_{2n}). MuJoCo's generalized coordinates need not be those: nested hinges are
relative angles while the paper's angles are absolute. A model therefore declares, beside its
XML, a constant invertible matrix T with

    p = T qpos,   p' = T qvel,   p'' = T qacc,

where p = (x1, x3, ..., x_{2n-1}). The model declares T in MJCF ``<custom>`` data::

    <text name="hsmc:coordinates" data="lower upper cart"/>
    <numeric name="hsmc:map" size="9" data="0 1 0  0 1 1  1 0 0"/>

(rows = paper coordinates, columns = qpos), and a scenario may override both. A model that
declares no map (dm_control's suite models, say) gets the default: the identity, i.e. the joint
coordinates in qpos order, named after their joints.

Each coordinate has a kind, which sets its default divergence limit and settling band
(:data:`KINDS`): ``angle`` (a hinge angle that must stay near upright), ``rotor`` (a hinge that
turns freely: a wheel, a rotor, a Furuta arm) or ``position`` (a slide). The default is ``angle``
for hinges and ``position`` for slides; a model declares others in
``<text name="hsmc:kinds" data="angle rotor"/>`` and a scenario may override them
(``plant.kinds``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from ..compilable import compilable
from ..errors import ModelError
from .model_checks import check_model_files, non_finite_fields
from .actuator_limits import ctrl_range
from .objects import angular, object_name

__all__ = ["Plant", "state_names", "Sparse", "sparse_rows", "paper_state", "joint_state", "sparse_matvec", "input_quantity", "input_facts", "dry_friction"]


class Sparse(list):
    """A matrix's nonzero entries as (row, column, value) triples, row by row and each row in
    column order: the form both engines iterate (``for i, j, c in M``; a Python list of
    tuples is the fastest form for CPython). :meth:`typed` gives the numba typed list the
    compiled engine takes."""

    def typed(self) -> tuple:
        """The entries as a tuple of (int, int, float) triples: numba types it as a homogeneous
        tuple of (int64, int64, float64), iterated as the list is. (Not a ``numba.typed.List``:
        its methods compile in every process, about a second, and are never cached.)"""
        return tuple((int(i), int(j), float(c)) for i, j, c in self)


def sparse_rows(M: np.ndarray) -> Sparse:
    """The :class:`Sparse` form of the matrix M (its entries != 0, row-major)."""
    return Sparse((i, j, float(c)) for i, row in enumerate(np.asarray(M, dtype=float)) for j, c in enumerate(row) if c != 0.0)


@compilable
def paper_state(T, qpos, qvel, x) -> float:
    """x = T(q, v): x_{2i-1} = sum_j T_ij q_j, x_{2i} = sum_j T_ij v_j (T :class:`Sparse`, sums
    over its nonzero entries in column order) into x (2n); returns sum_i |x_i| (not finite or
    huge: the state has blown up)."""
    for k in range(len(x)):
        x[k] = 0.0
    for i, j, c in T:
        x[2 * i] += c * qpos[j]
        x[2 * i + 1] += c * qvel[j]
    size = 0.0
    for k in range(0, len(x), 2):
        size += abs(x[k]) + abs(x[k + 1])
    return size


@compilable
def sparse_matvec(M, v, out) -> None:
    """out = M v (M :class:`Sparse`; sums over its nonzero entries in column order)."""
    for k in range(len(out)):
        out[k] = 0.0
    for i, j, c in M:
        out[i] += c * v[j]


@compilable
def joint_state(T_inv, x, qpos, qvel) -> None:
    """q = T^-1 (x1, x3, ...), v = T^-1 (x2, x4, ...) into qpos, qvel (T_inv :class:`Sparse`):
    the inverse of :func:`paper_state`, the nominal model's state at a measured x."""
    sparse_matvec(T_inv, x[0::2], qpos)
    sparse_matvec(T_inv, x[1::2], qvel)

_MAP_NUMERIC = "hsmc:map"
_NAMES_TEXT = "hsmc:coordinates"
_KINDS_TEXT = "hsmc:kinds"

_HINGE, _SLIDE = int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)
#: a coordinate's kind -> the joint type its map row may sum (hinges or slides)
KINDS = {"angle": _HINGE, "rotor": _HINGE, "position": _SLIDE}

def state_names(n: int) -> list[str]:
    """The paper's state names x1..x_{2n}: x_{2i-1} the i-th coordinate, x_{2i} its rate."""
    return [f"x{i}" for i in range(1, 2 * n + 1)]


#: hsmc-mj's <custom> data: its name -> the element it must be
_CUSTOM = {_MAP_NUMERIC: "numeric", _NAMES_TEXT: "text", _KINDS_TEXT: "text"}


def _check_custom(model: mujoco.MjModel) -> None:
    """Refuse ``<custom>`` data named ``hsmc:...`` that hsmc-mj would not read: an unknown name
    (``hsmc:kind``) or the wrong element (a ``<text name="hsmc:map">``). Both were ignored, the
    run silently on the identity map (found by an audit)."""
    for element, count, obj in (("numeric", model.nnumeric, mujoco.mjtObj.mjOBJ_NUMERIC),
                                ("text", model.ntext, mujoco.mjtObj.mjOBJ_TEXT)):
        for i in range(count):
            name = mujoco.mj_id2name(model, obj, i) or ""
            if not name.startswith("hsmc:") or _CUSTOM.get(name) == element:
                continue
            known = ", ".join(f"<{kind} name={key!r}>" for key, kind in _CUSTOM.items())
            if name in _CUSTOM:
                raise ModelError(f"<{element} name={name!r}> must be a <{_CUSTOM[name]}> element; hsmc-mj reads {known}")
            raise ModelError(f"<{element} name={name!r}> is not custom data hsmc-mj reads ({known}): a misspelling?")


def _custom_numeric(model: mujoco.MjModel, name: str) -> np.ndarray | None:
    for i in range(model.nnumeric):
        if mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_NUMERIC, i) == name:
            adr, size = model.numeric_adr[i], model.numeric_size[i]
            return np.array(model.numeric_data[adr : adr + size], dtype=float)
    return None


def _custom_text(model: mujoco.MjModel, name: str) -> str | None:
    for i in range(model.ntext):
        if mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_TEXT, i) == name:
            adr, size = model.text_adr[i], model.text_size[i]
            return bytes(model.text_data[adr : adr + size]).split(b"\x00")[0].decode("utf-8", "replace")
    return None


def _coordinate_map(model: mujoco.MjModel, coordinate_map) -> np.ndarray:
    """T from the scenario, else the model's ``hsmc:map``, else the identity (qpos order)."""
    nv = model.nv
    if coordinate_map is None:
        flat = _custom_numeric(model, _MAP_NUMERIC)
        if flat is None:
            return np.eye(nv)
        if flat.size != nv * nv:
            raise ModelError(
                f"<numeric name={_MAP_NUMERIC!r}> has {flat.size} entries; expected "
                f"{nv}x{nv}={nv * nv} (one row per paper coordinate, one column per joint)"
            )
        return flat.reshape(nv, nv)
    rows = list(coordinate_map)
    if any(np.ndim(r) != 1 or len(r) != len(rows[0]) for r in rows):
        raise ModelError(f"the coordinate map's rows differ in length ({[np.size(r) for r in rows[:8]]}); "
                         f"expected {nv} rows of {nv} numbers", "coordinate_map")
    T = np.asarray(rows, dtype=float)
    if T.shape != (nv, nv):
        raise ModelError(
            f"the coordinate map is {T.shape[0] if T.ndim else 0}x"
            f"{T.shape[1] if T.ndim > 1 else 0}; the model has {nv} joints, so it must be "
            f"{nv}x{nv} and cover every joint", "coordinate_map",
        )
    return T


def _coordinate_names(model: mujoco.MjModel, names) -> list[str]:
    """The scenario's names, else the model's ``hsmc:coordinates``, else the joints' names in
    qpos order (``q1``, ``q2``, ... for unnamed joints)."""
    key = None if names is None else "coordinates"
    nv = model.nv
    if names is None:
        text = _custom_text(model, _NAMES_TEXT)
        if text:
            names = text.split()
        else:
            joint = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, int(model.dof_jntid[k])) for k in range(nv)]
            names = [j if j else f"q{k + 1}" for k, j in enumerate(joint)]
            if len(set(names)) != nv:
                names = [f"q{k + 1}" for k in range(nv)]
    names = list(names)
    if len(names) != nv or len(set(names)) != nv:
        shown = names if len(names) <= 12 else names[:12] + ["..."]
        raise ModelError(f"expected {nv} distinct coordinate names (one per joint), got {len(names)}: {shown}", key)
    return names


def input_quantity(model: mujoco.MjModel) -> dict:
    """What the control input u (the actuator's ``ctrl``) is, for labels: ``{"quantity",
    "unit", "gear", "target"}`` (and ``"gain"``, ``"force_unit"`` for a command). ``target``
    is what the transmission drives (``joint``, ``tendon``, ``site``, ``crank``) and ``gear``
    its scale (:func:`_transmission_scale`). With gain 1 and scale 1, u is the force the
    target gets: a torque [N m] on a hinge or about a site's axis, a force [N] on a slide,
    along a tendon or a site's axis. Otherwise it is a command (unit ``ctrl``; ``force_unit``
    the target's): the actuator's force is gain * u and the target gets gear * gain * u
    (:func:`hsmc_mj.palette.input_note`). dm_control's cart-pole (gear 10, ctrl in [-1, 1])
    was labelled "1 N" where its cart gets 10 N; a tendon's or site's gear was not counted."""
    gain = float(model.actuator_gainprm[0, 0])
    target, quantity, gear = _transmission_scale(model)
    unit = "N m" if quantity == "torque" else "N"
    out = {"quantity": quantity, "unit": unit, "gear": gear, "target": target}
    if gain != 1.0 or gear != 1.0:
        out.update(quantity="command", unit="ctrl", gain=gain, force_unit=unit)
    return out


def input_facts(model: mujoco.MjModel) -> dict:
    """What u is and how much of it the model's actuator applies, as ``run --json`` and
    ``linearize --json`` say it: ``input`` (:func:`input_quantity`, the unit of u, of B's
    column and of u's metrics) and ``actuator_range`` ([lo, hi] of u beyond which MuJoCo
    clamps it, :func:`hsmc_mj.plant.actuator_limits.ctrl_range`; None without a limit)."""
    bounds = ctrl_range(model)
    return {"input": input_quantity(model), "actuator_range": None if bounds is None else list(bounds)}


def dry_friction(model: mujoco.MjModel) -> list[tuple[str, float, str]]:
    """The joints' and tendons' dry friction MuJoCo applies (``frictionloss`` > 0), as
    (``joint 'NAME'`` or ``tendon 'NAME'``, the friction force's bound, its unit): a
    constraint force, which f and b of eq. (1) do not include (MuJoCo's bias and passive
    forces leave it out)."""
    out = []
    for j in range(model.njnt):
        loss = float(model.dof_frictionloss[model.jnt_dofadr[j]])
        if loss > 0.0:
            name = object_name(model, mujoco.mjtObj.mjOBJ_JOINT, j)
            out.append((f"joint {name!r}", loss, "N m" if angular(model, "joint", j) else "N"))
    for k in range(model.ntendon):
        loss = float(model.tendon_frictionloss[k])
        if loss > 0.0:
            name = object_name(model, mujoco.mjtObj.mjOBJ_TENDON, k)
            out.append((f"tendon {name!r}", loss, "N m" if angular(model, "tendon", k) else "N"))
    return out


_JOINT_TRANSMISSIONS = (int(mujoco.mjtTrn.mjTRN_JOINT), int(mujoco.mjtTrn.mjTRN_JOINTINPARENT))


def _transmission_scale(model: mujoco.MjModel) -> tuple[str, str, float | None]:
    """(target, quantity, scale) of actuator 0's transmission: what it drives, whether that
    gets a force or a torque, and how much of it per unit of actuator force. A joint, a tendon
    or a slider-crank: its gear (``gear[0]``; a hinge, or a fixed tendon over hinges, gets a
    torque). A site: its 6-vector gear
    (force, then torque, in the site's frame) along one axis, the component there (a torque
    if it is a rotation), or along several, its length; None for a wrench (force and torque)."""
    trn, gear = int(model.actuator_trntype[0]), np.array(model.actuator_gear[0], dtype=float)
    if trn in _JOINT_TRANSMISSIONS:
        return "joint", "torque" if angular(model, "joint", model.actuator_trnid[0, 0]) else "force", float(gear[0])
    if trn == int(mujoco.mjtTrn.mjTRN_TENDON):
        return "tendon", "torque" if angular(model, "tendon", model.actuator_trnid[0, 0]) else "force", float(gear[0])
    if trn != int(mujoco.mjtTrn.mjTRN_SITE):
        return "crank", "force", float(gear[0])
    force, torque = gear[:3], gear[3:]
    if force.any() and torque.any():
        return "site", "force", None
    part = force if force.any() else torque
    nonzero = part[part != 0.0]
    scale = float(nonzero[0]) if len(nonzero) == 1 else float(np.linalg.norm(part))
    return "site", "force" if force.any() else "torque", scale


def _coordinate_kinds(model: mujoco.MjModel, T: np.ndarray, names: list[str], kinds, map_key) -> tuple[str, ...]:
    """One kind per coordinate (:data:`KINDS`): the scenario's, else the model's ``hsmc:kinds``,
    else ``angle`` for a hinge row and ``position`` for a slide row."""
    key = "kinds" if kinds is not None else None
    if kinds is None:
        text = _custom_text(model, _KINDS_TEXT)
        kinds = text.split() if text else None
        if kinds is not None and len(kinds) != len(names):
            raise ModelError(f"<text name={_KINDS_TEXT!r}> names {len(kinds)} kinds; expected {len(names)}, "
                             "one per paper coordinate")
    elif len(kinds) != len(names):
        raise ModelError(f"expected {len(names)} kinds, one per coordinate ({', '.join(names)}), got {len(kinds)}", key)
    out = []
    for i, (row, name) in enumerate(zip(T, names)):
        types = {int(model.jnt_type[model.dof_jntid[k]]) for k in np.flatnonzero(row)}
        if len(types) != 1:
            raise ModelError(f"coordinate {name!r} mixes hinge and slide joints", map_key)
        joint = types.pop()
        kind = kinds[i] if kinds is not None else ("angle" if joint == _HINGE else "position")
        if kind not in KINDS:
            raise ModelError(f"coordinate {name!r} has kind {kind!r}; expected one of {', '.join(KINDS)}", key)
        if KINDS[kind] != joint:
            what = "hinge" if joint == _HINGE else "slide"
            raise ModelError(f"coordinate {name!r} is a {what} coordinate and cannot be of kind {kind!r} "
                             f"(angle and rotor are hinges, position is a slide)", key)
        out.append(kind)
    return tuple(out)


def _actuator_name(model: mujoco.MjModel, i: int) -> str:
    """The actuator's name as the MJCF gives it, or ``#i`` for an unnamed one."""
    return object_name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, i)


#: what a force actuator is, said in every refusal of one that is not
_FORCE = ("expected a force actuator, a <motor> (or a <general> with gaintype 'fixed', biastype 'none' and "
          "dyntype 'none'), whose force is gain * ctrl at once, so that u enters eq. (1) as b(x) u")


def _check_actuator(model: mujoco.MjModel) -> None:
    """Refuse a model whose actuators are not the one force actuator of eq. (1): not exactly
    one; one whose force is not gain * ctrl at once (MuJoCo's force = gain(x) act + bias(x):
    a ``dyntype`` gives it an activation state that lags ctrl, an affine ``gaintype`` or any
    ``biastype`` makes it depend on the state, as a <position>, <velocity> or <damper> servo);
    one acting through contacts (an <adhesion>'s body transmission); or one MuJoCo never applies
    (``<flag actuation="disable"/>``, or its group in ``actuatorgroupdisable``). Each message
    names the actuator and the attribute. An actuator plug-in (``<plugin>`` in ``<actuator>``,
    MuJoCo's ``mujoco.pid``) computes its own force, whatever its gain, bias and dyntype say."""
    if model.nu != 1:
        names = ", ".join(repr(_actuator_name(model, i)) for i in range(min(model.nu, 8)))
        more = " and more" if model.nu > 8 else ""
        raise ModelError(f"the model has {model.nu} actuators{f' ({names}{more})' if model.nu else ''}; eq. (1) "
                         "is single-input: exactly one is needed")
    what = f"actuator {_actuator_name(model, 0)!r}"
    for attr, value, none, why in (
            ("dyntype", model.actuator_dyntype[0], mujoco.mjtDyn.mjDYN_NONE,
             "an activation state that its force follows, lagging ctrl (a filter, an integrator, <intvelocity>, "
             "<cylinder>, <muscle>)"),
            ("gaintype", model.actuator_gaintype[0], mujoco.mjtGain.mjGAIN_FIXED,
             "a gain that depends on the state (a <damper>: force -kv qdot ctrl)"),
            ("biastype", model.actuator_biastype[0], mujoco.mjtBias.mjBIAS_NONE,
             "a force added to gain * ctrl that depends on the state or is constant (a <position> or <velocity> "
             "servo: kp (ctrl - q) - kv qdot; a <general> with biasprm); a servo's loop belongs in the controller")):
        if int(value) != int(none):
            kind = type(none)(int(value)).name.split("_", 1)[1].lower()
            raise ModelError(f"{what} has {attr} {kind!r}: {why}; {_FORCE}")
    plugin = int(model.actuator_plugin[0])
    if plugin >= 0:
        instance = object_name(model, mujoco.mjtObj.mjOBJ_PLUGIN, plugin)
        raise ModelError(f"{what} is a plug-in actuator (instance {instance!r}): its force is what the plug-in "
                         f"computes (mujoco.pid's kp (ctrl - q), say), not gain * ctrl; {_FORCE}")
    if int(model.actuator_trntype[0]) == int(mujoco.mjtTrn.mjTRN_BODY):
        raise ModelError(f"{what} acts on a body through its contacts (an <adhesion>), not along a joint, tendon or "
                         f"site; {_FORCE}")
    if model.opt.disableflags & int(mujoco.mjtDisableBit.mjDSBL_ACTUATION):
        raise ModelError(f"the model disables actuation (<flag actuation=\"disable\"/>): MuJoCo never applies {what}, "
                         "so no u would reach the plant; remove the flag")
    group = int(model.actuator_group[0])
    if 0 <= group < 31 and model.opt.disableactuator & (1 << group):
        raise ModelError(f"the model's <option actuatorgroupdisable> disables actuator group {group}, which {what} is "
                         "in: MuJoCo never applies it, so no u would reach the plant; remove the group from actuatorgroupdisable")
    _check_reversed_ranges(model, what)


def _check_reversed_ranges(model: mujoco.MjModel, what: str) -> None:
    """Refuse an actuator range written high before low: MuJoCo's ``ctrllimited`` and
    ``forcelimited`` default ("auto") take such a range as no limit at all (and ``true``
    refuses it), so a model meant to clamp u at +-5 ran unclamped, reported as it ran."""
    for attr, limited, bounds in (("ctrlrange", model.actuator_ctrllimited[0], model.actuator_ctrlrange[0]),
                                  ("forcerange", model.actuator_forcelimited[0], model.actuator_forcerange[0])):
        lo, hi = (float(v) for v in bounds)
        if not limited and lo > hi:
            raise ModelError(f"{what} has {attr} \"{lo:g} {hi:g}\", low above high: MuJoCo takes it as no limit at "
                             f"all (its {attr.replace('range', 'limited')} 'auto'), so u would not be clamped; write it "
                             f"\"{hi:g} {lo:g}\", or remove it for no limit")


#: what an equality constraint of each kind ties, where its ``eq_objtype`` does not say
_EQ_OBJECTS = {"joint": mujoco.mjtObj.mjOBJ_JOINT, "tendon": mujoco.mjtObj.mjOBJ_TENDON}


def _check_equality(model: mujoco.MjModel) -> None:
    """Refuse an active ``<equality>`` constraint (unless ``<flag equality="disable"/>``): MuJoCo
    holds it with a constraint force that f and b do not include, so the joints it ties are not
    the independent coordinates eq. (1) is written in (a model with one ran, its law blind to the
    constraint, and diverged without a word)."""
    if model.opt.disableflags & int(mujoco.mjtDisableBit.mjDSBL_EQUALITY):
        return
    for e in np.flatnonzero(model.eq_active0):
        kind = mujoco.mjtEq(int(model.eq_type[e])).name.removeprefix("mjEQ_").lower()
        objtype = _EQ_OBJECTS.get(kind, mujoco.mjtObj(int(model.eq_objtype[e])))  # a connect/weld's: body or site
        ties = [object_name(model, objtype, i)
                for i in (model.eq_obj1id[e], model.eq_obj2id[e]) if int(i) >= 0]
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_EQUALITY, int(e))
        raise ModelError(
            f"<equality> <{kind}{f' name={name!r}' if name else ''}> ties {' and '.join(map(repr, ties)) or 'the world'}: "
            "MuJoCo holds it with a constraint force that f and b of eq. (1) do not include, so the joints are not "
            "the independent coordinates eq. (1) needs; expected no active equality constraint (remove it, give it "
            "active=\"false\", or write the plant in its independent joints)")


def _gravcomp_as_passive(model: mujoco.MjModel) -> None:
    """Move a joint's gravity compensation from MuJoCo's actuator forces to its passive ones
    (``jnt_actgravcomp`` off, in ``model`` itself): with ``actuatorgravcomp="true"`` MuJoCo adds
    a body's ``gravcomp`` force to ``qfrc_actuator``, which f = T M^-1 (tau_passive - c) does
    not read, so f, the linearization and every law built on them missed it (half of gravity
    on a pole with gravcomp 0.5: A off by 2x). The force and the motion are MuJoCo's own either
    way (it sums the same force into the same total). Refused (ModelError) where the joint also
    has an ``actuatorfrcrange``: MuJoCo clamps the actuator's force and the compensation
    together, a clamp of ctrl that moves with the state."""
    for j in np.flatnonzero(model.jnt_actgravcomp):
        if model.jnt_actfrclimited[j]:
            name = object_name(model, mujoco.mjtObj.mjOBJ_JOINT, j)
            raise ModelError(
                f"joint {name!r} has actuatorgravcomp and an actuatorfrcrange: MuJoCo clamps the gravity "
                "compensation and the actuator's force together, so the range of u it applies moves with the "
                "state and is no clamp of u; give the limit as the actuator's forcerange (or drop "
                "actuatorgravcomp: the compensation is then a passive force)")
        model.jnt_actgravcomp[j] = 0


@dataclass(frozen=True)
class Plant:
    """An MJCF model that fits eq. (1): one force-like actuator, n = nv hinge/slide joints.

    Attributes:
        model: the compiled MuJoCo model.
        path: the MJCF file it came from.
        names: one name per paper coordinate (``lower``, ``upper``, ``cart``).
        kinds: per paper coordinate, ``angle`` or ``rotor`` (hinges only) or ``position``
            (slides only): see :data:`KINDS`.
        T: the map qpos -> paper coordinates (n x n); ``T_inv`` its inverse.
    """

    model: mujoco.MjModel
    path: Path
    names: tuple[str, ...]
    kinds: tuple[str, ...]
    T: np.ndarray
    T_inv: np.ndarray

    @property
    def n(self) -> int:
        """Number of subsystems (second-order coordinates) of eq. (1)."""
        return len(self.names)

    @classmethod
    def from_model(
        cls,
        model: mujoco.MjModel,
        path: Path | str = "<memory>",
        names: list[str] | None = None,
        coordinate_map: list[list[float]] | np.ndarray | None = None,
        kinds: list[str] | None = None,
    ) -> "Plant":
        """Wrap ``model``, reading the coordinate map, names and kinds from its ``<custom>``
        data unless given (defaults: the identity map, the joints' names, kinds by joint type)."""
        nq, nv = model.nq, model.nv
        _check_custom(model)
        bad = non_finite_fields(model)
        if bad:
            raise ModelError(f"the model holds non-finite numbers (NaN or inf) in {', '.join(bad[:6])}"
                             f"{' and more' if len(bad) > 6 else ''}; every parameter must be a finite number")
        for j in range(model.njnt):  # first: a ball or free joint is named (it is also nq != nv)
            kind = int(model.jnt_type[j])
            if kind not in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)):
                what = mujoco.mjtJoint(kind).name.removeprefix("mjJNT_").lower()
                name = object_name(model, mujoco.mjtObj.mjOBJ_JOINT, j)
                raise ModelError(f"joint {name!r} is a {what} joint, not a hinge or slide; only hinge and "
                                 "slide joints fit eq. (1)")
        if nq != nv:
            raise ModelError(
                f"the model has nq={nq} != nv={nv}; only hinge and slide joints fit eq. (1)"
            )
        _check_actuator(model)
        _check_equality(model)
        _gravcomp_as_passive(model)
        ctrl_range(model)  # its limits are one clamp of u, or a ModelError that says why not
        T = _coordinate_map(model, coordinate_map)
        map_key = None if coordinate_map is None else "coordinate_map"
        if not np.all(np.isfinite(T)) or abs(np.linalg.det(T)) < 1e-12:
            raise ModelError("the coordinate map is singular: it must cover every joint exactly once", map_key)

        names = _coordinate_names(model, names)
        kinds = _coordinate_kinds(model, T, names, kinds, map_key)
        T = np.ascontiguousarray(T)
        return cls(model, Path(path), tuple(names), kinds, T, np.linalg.inv(T))

    @classmethod
    def from_file(
        cls,
        path: Path | str,
        names: list[str] | None = None,
        coordinate_map: list[list[float]] | np.ndarray | None = None,
        kinds: list[str] | None = None,
    ) -> "Plant":
        """Load an MJCF file (see :meth:`from_model`); the file and those it names must be
        regular files of bounded size (:func:`check_model_files`)."""
        check_model_files(Path(path))
        try:
            model = mujoco.MjModel.from_xml_path(str(path))
        except ValueError as exc:  # MuJoCo reports parse and compile errors as ValueError
            said = " ".join(line.strip() for line in str(exc).splitlines() if line.strip())  # one paragraph
            raise ModelError(f"MuJoCo cannot load the model: {said}") from exc
        return cls.from_model(model, path, names, coordinate_map, kinds)

    def index(self, name: str) -> int:
        """Position of a named coordinate in the paper's ordering."""
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"no coordinate {name!r}; known: {', '.join(self.names)}") from None

    def read_state(self, data: mujoco.MjData, out: np.ndarray) -> np.ndarray:
        """Fill ``out`` (length 2n) with the paper's state: out[0::2] = T qpos, out[1::2] = T qvel."""
        out[0::2] = self.T @ data.qpos
        out[1::2] = self.T @ data.qvel
        return out

    @property
    def T_sparse(self) -> Sparse:
        """T as :class:`Sparse` (the state map of :func:`paper_state`), made once."""
        return self._sparse("T")

    @property
    def T_inv_sparse(self) -> Sparse:
        """T^-1 as :class:`Sparse` (the state write of :func:`joint_state`), made once."""
        return self._sparse("T_inv")

    def _sparse(self, name: str) -> Sparse:
        key = f"_{name}_sparse"
        done = self.__dict__.get(key)
        if done is None:  # frozen dataclass: cache beside the fields
            done = sparse_rows(getattr(self, name))
            object.__setattr__(self, key, done)
        return done

    def write_state(self, data: mujoco.MjData, x) -> None:
        """Set qpos = T^-1 (x1, x3, ...), qvel = T^-1 (x2, x4, ...) from a paper state x
        (:func:`joint_state`, the one definition both engines use)."""
        joint_state(self.T_inv_sparse, x.tolist() if isinstance(x, np.ndarray) else x, data.qpos, data.qvel)
