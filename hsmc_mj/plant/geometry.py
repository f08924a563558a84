"""The drawable geometry of an MJCF model, read from its compiled geoms (so any model draws itself).

Each geom is described in its body's frame (MuJoCo's ``geom_pos``/``geom_quat``), so a viewer
places it with the body's pose at every step. Quaternions here are MuJoCo's (w, x, y, z).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

__all__ = ["Geom", "model_geoms", "body_names", "plant_frame", "PLANE_HALF_SIZE"]

#: half size drawn for an infinite plane (MuJoCo's size 0 means "infinite")
PLANE_HALF_SIZE = 1.0


@dataclass(frozen=True)
class Geom:
    """One geom: its MuJoCo type name, size (MuJoCo's convention), local pose and colour."""

    name: str
    body: int  # 0 is the world body
    kind: str  # box, capsule, cylinder, sphere, ellipsoid, plane, mesh
    size: np.ndarray  # MuJoCo geom_size (half sizes / radius, half length)
    pos: np.ndarray  # in the body frame
    quat: np.ndarray  # (w, x, y, z), in the body frame
    rgba: np.ndarray  # 0..1
    vertices: np.ndarray | None = None  # mesh only, in the geom frame
    faces: np.ndarray | None = None


_KINDS = {
    int(mujoco.mjtGeom.mjGEOM_PLANE): "plane",
    int(mujoco.mjtGeom.mjGEOM_SPHERE): "sphere",
    int(mujoco.mjtGeom.mjGEOM_CAPSULE): "capsule",
    int(mujoco.mjtGeom.mjGEOM_ELLIPSOID): "ellipsoid",
    int(mujoco.mjtGeom.mjGEOM_CYLINDER): "cylinder",
    int(mujoco.mjtGeom.mjGEOM_BOX): "box",
    int(mujoco.mjtGeom.mjGEOM_MESH): "mesh",
}


def body_names(model: mujoco.MjModel) -> list[str]:
    """A unique, non-empty name per body (index = body id; 0 is ``world``)."""
    names = []
    for i in range(model.nbody):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, i) or f"body{i}"
        names.append(name if name not in names else f"{name}_{i}")
    return names


def model_geoms(model: mujoco.MjModel) -> list[Geom]:
    """Every visible geom MuJoCo can draw as a primitive or a mesh (height fields are skipped)."""
    out: list[Geom] = []
    used: set[str] = set()
    for g in range(model.ngeom):
        kind = _KINDS.get(int(model.geom_type[g]))
        if kind is None or model.geom_rgba[g][3] == 0:
            continue
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom{g}"
        if name in used:
            name = f"{name}_{g}"
        used.add(name)
        mat = int(model.geom_matid[g])
        rgba = np.array(model.mat_rgba[mat] if mat >= 0 else model.geom_rgba[g], dtype=float)
        verts = faces = None
        if kind == "mesh":
            m = int(model.geom_dataid[g])
            va, vn = int(model.mesh_vertadr[m]), int(model.mesh_vertnum[m])
            fa, fn = int(model.mesh_faceadr[m]), int(model.mesh_facenum[m])
            verts = np.array(model.mesh_vert[va : va + vn], dtype=float)
            faces = np.array(model.mesh_face[fa : fa + fn], dtype=np.uint32)
        out.append(Geom(
            name, int(model.geom_bodyid[g]), kind, np.array(model.geom_size[g], dtype=float),
            np.array(model.geom_pos[g], dtype=float), np.array(model.geom_quat[g], dtype=float),
            rgba, verts, faces,
        ))
    return out


def _radius(g: Geom) -> float:
    """A sphere about the geom's centre that holds it."""
    s = g.size
    if g.kind == "mesh" and g.vertices is not None and len(g.vertices):
        return float(np.linalg.norm(g.vertices, axis=1).max())
    if g.kind == "capsule":
        return float(s[0] + s[1])
    if g.kind == "cylinder":
        return float(np.hypot(s[0], s[1]))
    if g.kind == "sphere":
        return float(s[0])
    return float(np.linalg.norm(s[:3]))  # box, ellipsoid


def plant_frame(model: mujoco.MjModel, qpos: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi): the box in world coordinates that holds the geoms of the moving bodies (not the
    world's floor and rail) at ``qpos`` (default: the model's reference pose, rods upright), so a
    viewer can frame the cart and the rods rather than the whole scene."""
    data = mujoco.MjData(model)
    if qpos is not None:
        data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for g in model_geoms(model):
        if g.body == 0:
            continue
        rot = data.xmat[g.body].reshape(3, 3)
        centre = data.xpos[g.body] + rot @ g.pos
        r = _radius(g)
        lo, hi = np.minimum(lo, centre - r), np.maximum(hi, centre + r)
    if not np.isfinite(lo).all():  # nothing moves: the bodies' origins
        pts = data.xpos[1:] if model.nbody > 1 else np.zeros((1, 3))
        lo, hi = pts.min(axis=0) - 0.1, pts.max(axis=0) + 0.1
    return lo, hi
