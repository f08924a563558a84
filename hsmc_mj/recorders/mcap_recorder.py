"""The MCAP recording of a run, for Foxglove (and Rerun, which reads MCAP too).

* ``/signals``: ``hsmc_mj.Signals`` (protobuf, its schema built at run time), one message per
  logged step with every signal as a named field (Foxglove plots ``/signals.x1``,
  ``/signals.u``, ``/signals.layer_S1``, ``/signals.d1``...): ``step`` and ``t``, the state
  x1..x2n, u and its parts u_equivalent, u_switching, u_compensator, the layer surfaces
  layer_S1.. (layer_S_s, layer_V), the subsystem surfaces s1..sn and the disturbances
  d1..dn, then with an actuator chain ``u_cmd`` (the commanded force; ``u`` is the applied
  one) and with sensors the measured state y1..y2n (non-finite values as they are).
* ``/tf``: ``foxglove.FrameTransforms``, world -> each body, MuJoCo's poses at each logged step.
* ``/scene``: one ``foxglove.SceneUpdate`` with every geom, frame-locked to its body.
* ``/events``: ``foxglove.Log`` messages (settling times, how the run ended).
* metadata records ``hsmc-mj.run`` (scenario, run id, status, pass/fail, versions, metrics...)
  and ``hsmc-mj.scenario`` (the resolved scenario as YAML).

Log times are simulation time in nanoseconds from 0; a row's ``/signals`` and ``/tf`` messages
follow each other, so the file is in log-time order. The rows are encoded a batch at a time
into Message records with numpy (:mod:`.mcap_rows`, from templates that the protobuf library
serializes) and appended to the file by :class:`.mcap_file.McapFile`, whose records are the
``mcap`` library's; chunked and zstd-compressed.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from foxglove_schemas_protobuf.Color_pb2 import Color
from foxglove_schemas_protobuf.CubePrimitive_pb2 import CubePrimitive
from foxglove_schemas_protobuf.CylinderPrimitive_pb2 import CylinderPrimitive
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.Log_pb2 import Log
from foxglove_schemas_protobuf.Point3_pb2 import Point3
from foxglove_schemas_protobuf.Pose_pb2 import Pose
from foxglove_schemas_protobuf.Quaternion_pb2 import Quaternion
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from foxglove_schemas_protobuf.SpherePrimitive_pb2 import SpherePrimitive
from foxglove_schemas_protobuf.TriangleListPrimitive_pb2 import TriangleListPrimitive
from foxglove_schemas_protobuf.Vector3_pb2 import Vector3
from mcap_protobuf.schema import build_file_descriptor_set

from .. import __version__
from ..loop.columns import COLUMNS, OPTIONAL
from .buffer import LoggedRows
from .files import PendingFile
from .geometry import PLANE_HALF_SIZE, Geom, body_names, model_geoms
from .mcap_file import McapFile
from .mcap_rows import SIGNALS_TYPE, RowRecords, SignalsMessage
from .meta import RowsDigest, RunInfo, event_ns, sealed_fields
from .tf_batch import FrameTransformsBatch

__all__ = ["McapSink", "TOPICS", "signal_fields", "field_names"]

TOPICS = {"signals": "/signals", "tf": "/tf", "scene": "/scene", "events": "/events"}
WORLD_FRAME = "world"


def signal_fields(info: RunInfo, extras: tuple[str, ...] = ()) -> list[str]:
    """The field names of ``/signals`` (after ``step`` and ``t``), in column order."""
    return field_names(info.state_names, info.part_names, info.layer_names, len(info.coordinate_names),
                       extras=extras)


def field_names(state_names, part_names, layer_names, n: int, layer_prefix: str = "layer_",
                extras: tuple[str, ...] = ()) -> list[str]:
    """x1..x2n, u, u_<part>..., layer_<layer surface>..., s1..sn, d1..dn, then for the
    trajectory's ``extras`` u_cmd and y1..y2n. The layer surfaces
    carry a prefix because protobuf (proto3) refuses field names that differ only in case
    (``S1`` and ``s1``): their JSON names would clash. (The JSON rows of recordings from before
    had none.)"""
    names = [*state_names, "u", *(f"u_{p}" for p in part_names), *(f"{layer_prefix}{name}" for name in layer_names),
             *(f"s{i + 1}" for i in range(n)), *(f"d{i + 1}" for i in range(n))]
    if "u_cmd" in extras:
        names.append("u_cmd")
    if "y" in extras:
        names += [f"y{k + 1}" for k in range(2 * n)]
    return names


def _signal_columns(buf: LoggedRows, extras: tuple[str, ...] = ()) -> np.ndarray:
    """t and the signals of each row, in ``/signals`` field order after ``step``."""
    names = COLUMNS + tuple(e for e in OPTIONAL if e in extras)  # the trajectory's column order
    return np.column_stack([buf.column(name) for name in names])


def _color(rgba: np.ndarray) -> Color:
    r, g, b, a = (float(c) for c in rgba)
    return Color(r=r, g=g, b=b, a=a)


def _pose(g: Geom, offset_z: float = 0.0) -> Pose:
    w, x, y, z = (float(v) for v in g.quat)
    p = g.pos.astype(float)
    if offset_z:  # a point offset_z along the geom's own z axis, in the body frame
        p = p + offset_z * _rotate_z(g.quat)
    return Pose(position=Vector3(x=p[0], y=p[1], z=p[2]), orientation=Quaternion(w=w, x=x, y=y, z=z))


def _rotate_z(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q
    return np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])


def _add_geom(entity, g: Geom) -> None:
    s, color = g.size, _color(g.rgba)
    if g.kind in ("box", "plane"):
        hx, hy, hz = (s[0] or PLANE_HALF_SIZE, s[1] or PLANE_HALF_SIZE, 1e-4) if g.kind == "plane" else s[:3]
        entity.cubes.append(CubePrimitive(pose=_pose(g), size=Vector3(x=2 * hx, y=2 * hy, z=2 * hz), color=color))
    elif g.kind in ("capsule", "cylinder"):
        r, h = float(s[0]), float(s[1])
        entity.cylinders.append(CylinderPrimitive(pose=_pose(g), size=Vector3(x=2 * r, y=2 * r, z=2 * h),
                                                  bottom_scale=1.0, top_scale=1.0, color=color))
        if g.kind == "capsule":  # Foxglove has no capsule: a cylinder and two end spheres
            for end in (-h, h):
                entity.spheres.append(SpherePrimitive(pose=_pose(g, end), size=Vector3(x=2 * r, y=2 * r, z=2 * r), color=color))
    elif g.kind in ("sphere", "ellipsoid"):
        hx, hy, hz = (s[0], s[0], s[0]) if g.kind == "sphere" else s[:3]
        entity.spheres.append(SpherePrimitive(pose=_pose(g), size=Vector3(x=2 * hx, y=2 * hy, z=2 * hz), color=color))
    else:  # mesh
        entity.triangles.append(TriangleListPrimitive(
            pose=_pose(g), points=[Point3(x=float(a), y=float(b), z=float(c)) for a, b, c in g.vertices],
            indices=[int(i) for i in g.faces.ravel()], color=color,
        ))


def scene_update(model) -> SceneUpdate:
    """Every geom as a primitive of its body's entity (frame = body name, frame-locked)."""
    names = body_names(model)
    update = SceneUpdate()
    entities = {}
    for g in model_geoms(model):
        if g.body not in entities:
            frame = names[g.body] if g.body else WORLD_FRAME
            entities[g.body] = update.entities.add(frame_id=frame, id=f"geoms/{frame}", frame_locked=True)
        _add_geom(entities[g.body], g)
    return update


class McapSink:
    """Writes ``<out>/<scenario>-<run id>.mcap``: :meth:`open` (channels, scene), then
    :meth:`append` for each batch of logged rows, then :meth:`close` (events, metadata)."""

    suffix = ".mcap"

    def __init__(self, final: Path, source: str):
        self.file = PendingFile(final, source)
        self.writer = None
        self.digest = RowsDigest()  # of the rows as appended, stored with the outcome

    def open(self, sim, info: RunInfo) -> None:
        self.writer = mcap = McapFile(self.file.tmp, library=f"hsmc-mj {__version__}")
        channels = {}
        for key, cls in (("scene", SceneUpdate), ("tf", FrameTransforms), ("events", Log)):
            fds = build_file_descriptor_set(cls).SerializeToString()
            channels[key] = mcap.add_channel(TOPICS[key], "protobuf", mcap.add_schema(cls.DESCRIPTOR.full_name, "protobuf", fds))
        self.extras = tuple(sim.trajectory.extras)
        signals = SignalsMessage(signal_fields(info, self.extras))
        channels["signals"] = mcap.add_channel(TOPICS["signals"], "protobuf", mcap.add_schema(SIGNALS_TYPE, "protobuf", signals.schema))
        self.channels = channels
        # static first: the scene at t = 0, so a viewer has the geometry before the first pose
        mcap.add_message(channels["scene"], 0, scene_update(sim.model).SerializeToString())
        tf = FrameTransformsBatch(WORLD_FRAME, body_names(sim.model)[1:])
        self.rows = RowRecords(signals, tf, channels["signals"], channels["tf"])

    def append(self, rows: LoggedRows) -> None:
        if rows.length == 0:
            return
        self.digest.update_rows(rows)
        ns = np.rint(rows.column("t") * 1e9).astype(np.int64)
        for batch in self.rows.runs(rows.column("step"), ns, _signal_columns(rows, self.extras), rows.column("xpos"), rows.column("xquat")):
            self.writer.add_records(*batch)

    def close(self, info: RunInfo, events: list[tuple[float, str, str]]) -> None:
        """Finish the file: events, metadata, summary and footer (OSError if a write fails)."""
        try:
            level = {"INFO": Log.INFO, "WARN": Log.WARNING, "ERROR": Log.ERROR}
            for te, lvl, text in events:
                te_ns = event_ns(te)  # as the .rrd stores it (the digest seals it)
                msg = Log(level=level.get(lvl, Log.INFO), message=text, name="hsmc-mj")
                msg.timestamp.FromNanoseconds(te_ns)
                self.writer.add_message(self.channels["events"], te_ns, msg.SerializeToString())
            # the same digests as the .rrd's (readback verifies them, besides the CRCs)
            self.writer.add_metadata("hsmc-mj.run", sealed_fields(info, self.digest, events))
            self.writer.add_metadata("hsmc-mj.scenario", {"yaml": info.scenario_yaml})
            self.writer.close()
        except BaseException:
            self.discard()
            raise
        self.writer = None

    def publish(self) -> Path:
        """Give the finished file its name (after :meth:`close`)."""
        return self.file.commit()

    def discard(self) -> None:
        if self.writer is not None:
            try:
                self.writer.discard()
            finally:
                self.writer = None
        self.file.discard()
