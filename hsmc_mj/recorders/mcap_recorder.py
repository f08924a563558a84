"""The MCAP recording of a run, for Foxglove (and Rerun, which reads MCAP too).

* JSON-schema channel ``/signals``: one message per logged step with every signal as a named
  field (Foxglove plots ``/signals.x1``, ``/signals.u``, ``/signals.S1``, ``/signals.d1``...):
  the state x1..x2n, u and its parts u_equivalent, u_switching, u_compensator, the layer
  surfaces, the subsystem surfaces s1..sn and the disturbances d1..dn; non-finite values are
  ``null``. (One channel, not one per group: the Python writer costs ~20 us per message.)
* ``/tf``: ``foxglove.FrameTransforms``, world -> each body, MuJoCo's poses at each logged step.
* ``/scene``: one ``foxglove.SceneUpdate`` with every geom, frame-locked to its body.
* ``/events``: ``foxglove.Log`` messages (settling times, how the run ended).
* metadata records ``hsmc-mj.run`` (scenario, run id, status, pass/fail, versions, metrics...)
  and ``hsmc-mj.scenario`` (the resolved scenario as YAML).

Log times are simulation time in nanoseconds from 0. Written with the ``mcap`` writer, Foxglove
protobuf schemas from ``foxglove-schemas-protobuf``; chunked and zstd-compressed.
"""

from __future__ import annotations

import io
import json
import re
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
from mcap.writer import CompressionType, Writer
from mcap_protobuf.schema import register_schema

from .. import __version__
from .buffer import SampleBuffer
from .files import PendingFile
from .geometry import PLANE_HALF_SIZE, Geom, body_names, model_geoms
from .meta import RunInfo

__all__ = ["McapSink", "TOPICS", "signal_fields"]

TOPICS = {"signals": "/signals", "tf": "/tf", "scene": "/scene", "events": "/events"}
WORLD_FRAME = "world"
_NONFINITE = re.compile(rb"(?<=: )-?(?:nan|inf)")


def signal_fields(info: RunInfo) -> list[str]:
    """The field names of ``/signals`` (after ``step`` and ``t``), in column order."""
    n = len(info.coordinate_names)
    return [*info.state_names, "u", *(f"u_{p}" for p in info.part_names), *info.layer_names,
            *(f"s{i + 1}" for i in range(n)), *(f"d{i + 1}" for i in range(n))]


def _signal_columns(buf: SampleBuffer) -> np.ndarray:
    return np.column_stack([buf.column("x"), buf.column("u"), buf.column("parts"), buf.column("layers"),
                            buf.column("surfaces"), buf.column("d")])


def _json_lines(step: np.ndarray, t: np.ndarray, names: list[str], values: np.ndarray) -> list[bytes]:
    """One JSON object per row, formatted in one vectorized pass (%.17g round-trips doubles)."""
    fmt = '{"step": %d, "t": %.17g' + "".join(f', "{name}": %.17g' for name in names) + "}"
    out = io.BytesIO()
    # savetxt formats every column with the row's format; step is exact below 2**53
    np.savetxt(out, np.column_stack([step.astype(float), t, values]), fmt=fmt, delimiter="", newline="\n")
    return _NONFINITE.sub(b"null", out.getvalue()).splitlines()


def _json_schema(title: str, names: list[str]) -> bytes:
    props = {"step": {"type": "integer", "description": "control step (trajectory row)"},
             "t": {"type": "number", "description": "simulation time [s]"}}
    props.update({name: {"type": ["number", "null"]} for name in names})
    return json.dumps({"title": title, "type": "object", "properties": props}).encode()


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
    """Writes ``<out>/<scenario>-<run id>.mcap``."""

    suffix = ".mcap"

    def __init__(self, final: Path, source: str):
        self.file = PendingFile(final, source)

    def discard(self) -> None:
        self.file.discard()

    def write(self, sim, buf: SampleBuffer, info: RunInfo, events: list[tuple[float, str, str]]) -> Path:
        with open(self.file.tmp, "wb") as fh:
            w = Writer(fh, compression=CompressionType.ZSTD)
            w.start(profile="", library=f"hsmc-mj {__version__}")
            self._write(w, sim, buf, info, events)
            w.finish()
        return self.file.commit()

    def _write(self, w: Writer, sim, buf: SampleBuffer, info: RunInfo, events) -> None:
        k = buf.length
        step, t = buf.column("step"), buf.column("t")
        ns = np.rint(t * 1e9).astype(np.int64).tolist()
        steps = step.tolist()
        # static first: the scene at t = 0, so a viewer has the geometry before the first pose
        scene_ch = w.register_channel(TOPICS["scene"], "protobuf", register_schema(w, SceneUpdate))
        w.add_message(scene_ch, log_time=0, publish_time=0, data=scene_update(sim.model).SerializeToString())
        fields = signal_fields(info)
        schema = w.register_schema("hsmc_mj.Signals", "jsonschema", _json_schema("hsmc-mj signals", fields))
        ch = w.register_channel(TOPICS["signals"], "json", schema)
        if k:
            for i, line in enumerate(_json_lines(step, t, fields, _signal_columns(buf))):
                w.add_message(ch, log_time=ns[i], publish_time=ns[i], sequence=steps[i], data=line)
        self._transforms(w, buf, ns, steps)
        log_ch = w.register_channel(TOPICS["events"], "protobuf", register_schema(w, Log))
        level = {"INFO": Log.INFO, "WARN": Log.WARNING, "ERROR": Log.ERROR}
        for te, lvl, text in events:
            te_ns = int(round(te * 1e9))
            msg = Log(level=level.get(lvl, Log.INFO), message=text, name="hsmc-mj")
            msg.timestamp.FromNanoseconds(te_ns)
            w.add_message(log_ch, log_time=te_ns, publish_time=te_ns, data=msg.SerializeToString())
        w.add_metadata("hsmc-mj.run", info.fields())
        w.add_metadata("hsmc-mj.scenario", {"yaml": info.scenario_yaml})

    @staticmethod
    def _transforms(w: Writer, buf: SampleBuffer, ns: list[int], steps: list[int]) -> None:
        ch = w.register_channel(TOPICS["tf"], "protobuf", register_schema(w, FrameTransforms))
        msg = FrameTransforms()
        tfs = [msg.transforms.add(parent_frame_id=WORLD_FRAME, child_frame_id=name) for name in buf.body_names]
        pos = buf.column("xpos").tolist()
        quat = buf.column("xquat").tolist()
        # one message object, mutated in place: building fresh messages costs twice as much
        for i in range(buf.length):
            sec, nsec = divmod(ns[i], 1_000_000_000)
            for tf, p, q in zip(tfs, pos[i], quat[i]):
                tf.timestamp.seconds = sec
                tf.timestamp.nanos = nsec
                tr, rot = tf.translation, tf.rotation
                tr.x, tr.y, tr.z = p
                rot.w, rot.x, rot.y, rot.z = q
            w.add_message(ch, log_time=ns[i], publish_time=ns[i], sequence=steps[i], data=msg.SerializeToString())
