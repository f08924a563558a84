"""The MCAP recording of a run, for Foxglove (and Rerun, which reads MCAP too).

* JSON-schema channel ``/signals``: one message per logged step with every signal as a named
  field (Foxglove plots ``/signals.x1``, ``/signals.u``, ``/signals.S1``, ``/signals.d1``...):
  the state x1..x2n, u and its parts u_equivalent, u_switching, u_compensator, the layer
  surfaces, the subsystem surfaces s1..sn and the disturbances d1..dn; non-finite values are
  ``null``. (One channel, not one per group: every message costs a few microseconds.)
* ``/tf``: ``foxglove.FrameTransforms``, world -> each body, MuJoCo's poses at each logged step.
* ``/scene``: one ``foxglove.SceneUpdate`` with every geom, frame-locked to its body.
* ``/events``: ``foxglove.Log`` messages (settling times, how the run ended).
* metadata records ``hsmc-mj.run`` (scenario, run id, status, pass/fail, versions, metrics...)
  and ``hsmc-mj.scenario`` (the resolved scenario as YAML).

Log times are simulation time in nanoseconds from 0. Written with the Rust-backed MCAP writer of
``foxglove-sdk`` (its own :class:`foxglove.Context`, so recordings in one process never share
channels), from messages encoded beforehand: the Foxglove protobuf messages by
``foxglove-schemas-protobuf`` (one message object per topic, mutated in place), the JSON rows by
``orjson`` in one vectorized pass; chunked and zstd-compressed.
"""

from __future__ import annotations

import json
from pathlib import Path

import foxglove
import numpy as np
import orjson
from foxglove.mcap import MCAPCompression, MCAPWriteOptions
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
from .buffer import SampleBuffer
from .files import PendingFile
from .geometry import PLANE_HALF_SIZE, Geom, body_names, model_geoms
from .meta import RunInfo

__all__ = ["McapSink", "TOPICS", "signal_fields"]

TOPICS = {"signals": "/signals", "tf": "/tf", "scene": "/scene", "events": "/events"}
WORLD_FRAME = "world"
#: target uncompressed chunk size (the writer's default is 1 MiB)
CHUNK_SIZE = 1 << 20


def signal_fields(info: RunInfo) -> list[str]:
    """The field names of ``/signals`` (after ``step`` and ``t``), in column order."""
    n = len(info.coordinate_names)
    return [*info.state_names, "u", *(f"u_{p}" for p in info.part_names), *info.layer_names,
            *(f"s{i + 1}" for i in range(n)), *(f"d{i + 1}" for i in range(n))]


def _signal_columns(buf: SampleBuffer) -> np.ndarray:
    return np.column_stack([buf.column("x"), buf.column("u"), buf.column("parts"), buf.column("layers"),
                            buf.column("surfaces"), buf.column("d")])


def _json_lines(step: np.ndarray, t: np.ndarray, names: list[str], values: np.ndarray) -> list[bytes]:
    """One JSON object per row, formatted in one vectorized pass: orjson writes every double as
    its shortest round-tripping decimal (non-finite ones as ``null``), then the tokens are
    interleaved with the constant key pieces and joined once."""
    k = len(step)
    if k == 0:
        return []
    table = np.ascontiguousarray(np.column_stack([t, values]), dtype=np.float64)
    m = table.shape[1]
    tokens = orjson.dumps(table.ravel(), option=orjson.OPT_SERIALIZE_NUMPY)[1:-1].split(b",")
    keys = [b'{"step": ', b', "t": ', *(f', "{name}": '.encode() for name in names)]
    stride = 2 * (m + 1) + 1
    parts: list = [b"}\n"] * (k * stride)
    parts[0::stride] = [keys[0]] * k
    parts[1::stride] = orjson.dumps(np.ascontiguousarray(step, dtype=np.int64), option=orjson.OPT_SERIALIZE_NUMPY)[1:-1].split(b",")
    for j in range(m):
        parts[2 * j + 2::stride] = [keys[j + 1]] * k
        parts[2 * j + 3::stride] = tokens[j::m]
    return b"".join(parts).split(b"\n")[:-1]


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


def _raw_log(channel: foxglove.Channel):
    """``log(data: bytes, log_time: int)`` for pre-encoded messages: the channel's native
    ``BaseChannel.log`` (``Channel.log`` only adds type checks, a third of the cost per message)."""
    base = getattr(channel, "base", None)
    if base is not None and hasattr(base, "log"):
        return base.log
    return lambda data, log_time: channel.log(data, log_time=log_time)


class McapSink:
    """Writes ``<out>/<scenario>-<run id>.mcap``."""

    suffix = ".mcap"

    def __init__(self, final: Path, source: str):
        self.file = PendingFile(final, source)

    def discard(self) -> None:
        self.file.discard()

    def write(self, sim, buf: SampleBuffer, info: RunInfo, events: list[tuple[float, str, str]]) -> Path:
        ctx = foxglove.Context()
        # zstd level 1 is both faster and smaller than the default here; one compression thread
        # is faster than several for chunks of this size
        options = MCAPWriteOptions(compression=MCAPCompression.Zstd, profile="", chunk_size=CHUNK_SIZE,
                                   compression_level=1, compression_threads=0)
        writer = foxglove.open_mcap(self.file.tmp, allow_overwrite=True, context=ctx, writer_options=options)
        try:
            self._write(ctx, writer, sim, buf, info, events)
        finally:
            writer.close()
        return self.file.commit()

    @staticmethod
    def _channel(ctx, topic: str, message_class=None, *, json_schema: tuple[str, bytes] | None = None) -> foxglove.Channel:
        """A protobuf channel with the message's full descriptor set (Foxglove's schema name),
        or a JSON channel with a (name, JSON schema) schema."""
        if message_class is not None:
            fds = build_file_descriptor_set(message_class).SerializeToString()
            schema = foxglove.Schema(name=message_class.DESCRIPTOR.full_name, encoding="protobuf", data=fds)
            return foxglove.Channel(topic, schema=schema, message_encoding="protobuf", context=ctx)
        name, data = json_schema
        schema = foxglove.Schema(name=name, encoding="jsonschema", data=data)
        return foxglove.Channel(topic, schema=schema, message_encoding="json", context=ctx)

    def _write(self, ctx, writer, sim, buf: SampleBuffer, info: RunInfo, events) -> None:
        k = buf.length
        step, t = buf.column("step"), buf.column("t")
        ns = np.rint(t * 1e9).astype(np.int64).tolist()
        # static first: the scene at t = 0, so a viewer has the geometry before the first pose
        scene_ch = self._channel(ctx, TOPICS["scene"], SceneUpdate)
        scene_ch.log(scene_update(sim.model).SerializeToString(), log_time=0)
        fields = signal_fields(info)
        ch = self._channel(ctx, TOPICS["signals"], json_schema=("hsmc_mj.Signals", _json_schema("hsmc-mj signals", fields)))
        if k:
            log = _raw_log(ch)
            for i, line in enumerate(_json_lines(step, t, fields, _signal_columns(buf))):
                log(line, ns[i])
        self._transforms(ctx, buf, ns)
        log_ch = self._channel(ctx, TOPICS["events"], Log)
        level = {"INFO": Log.INFO, "WARN": Log.WARNING, "ERROR": Log.ERROR}
        for te, lvl, text in events:
            te_ns = int(round(te * 1e9))
            msg = Log(level=level.get(lvl, Log.INFO), message=text, name="hsmc-mj")
            msg.timestamp.FromNanoseconds(te_ns)
            log_ch.log(msg.SerializeToString(), log_time=te_ns)
        writer.write_metadata("hsmc-mj.run", info.fields())
        writer.write_metadata("hsmc-mj.scenario", {"yaml": info.scenario_yaml})

    @classmethod
    def _transforms(cls, ctx, buf: SampleBuffer, ns: list[int]) -> None:
        log = _raw_log(cls._channel(ctx, TOPICS["tf"], FrameTransforms))
        msg = FrameTransforms()
        tfs = [msg.transforms.add(parent_frame_id=WORLD_FRAME, child_frame_id=name) for name in buf.body_names]
        parts = [(tf.timestamp, tf.translation, tf.rotation) for tf in tfs]
        pos = buf.column("xpos").tolist()
        quat = buf.column("xquat").tolist()
        # one message object, mutated in place: building fresh messages costs twice as much
        for i in range(buf.length):
            sec, nsec = divmod(ns[i], 1_000_000_000)
            for (stamp, tr, rot), p, q in zip(parts, pos[i], quat[i]):
                stamp.seconds = sec
                stamp.nanos = nsec
                tr.x, tr.y, tr.z = p
                rot.w, rot.x, rot.y, rot.z = q
            log(msg.SerializeToString(), ns[i])
