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
channels), batch by batch as the rows come, from messages encoded beforehand: ``/tf`` from
templates that ``foxglove-schemas-protobuf`` serializes (see :mod:`.tf_batch`), the other
Foxglove messages by that library, the JSON rows by ``orjson`` in one vectorized pass per
batch; chunked and zstd-compressed.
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

from . import compiled
from .buffer import LoggedRows
from .files import PendingFile
from .geometry import PLANE_HALF_SIZE, Geom, body_names, model_geoms
from .meta import RunInfo
from .tf_batch import FrameTransformsBatch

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


def _signal_columns(buf: LoggedRows) -> np.ndarray:
    return np.column_stack([buf.column("x"), buf.column("u"), buf.column("parts"), buf.column("layers"),
                            buf.column("surfaces"), buf.column("d")])


def _json_lines(step: np.ndarray, t: np.ndarray, names: list[str], values: np.ndarray) -> list[bytes]:
    """One compact JSON object per row, ``{"step":0,"t":0.0,"x1":...}``: orjson writes every
    double as its shortest round-tripping decimal (non-finite ones as ``null``) in one pass,
    then the numbers are interleaved with the constant key pieces (compiled when the compiled
    engine is loaded, else by list slicing and one join)."""
    k = len(step)
    if k == 0:
        return []
    table = np.ascontiguousarray(np.column_stack([t, values]), dtype=np.float64)
    m = table.shape[1]
    numbers = orjson.dumps(table.ravel(), option=orjson.OPT_SERIALIZE_NUMPY)
    steps = orjson.dumps(np.ascontiguousarray(step, dtype=np.int64), option=orjson.OPT_SERIALIZE_NUMPY)
    keys = [b'{"step":', b',"t":', *(f',"{name}":'.encode() for name in names), b"}"]
    if compiled.ready():
        return compiled.json_rows(numbers, steps, keys, k)
    tokens = numbers[1:-1].split(b",")
    stride = 2 * (m + 1) + 1
    parts: list = [b"}\n"] * (k * stride)
    parts[0::stride] = [keys[0]] * k
    parts[1::stride] = steps[1:-1].split(b",")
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
    """Writes ``<out>/<scenario>-<run id>.mcap``: :meth:`open` (channels, scene), then
    :meth:`append` for each batch of logged rows, then :meth:`close` (events, metadata)."""

    suffix = ".mcap"

    def __init__(self, final: Path, source: str):
        self.file = PendingFile(final, source)
        self.writer = None

    def open(self, sim, info: RunInfo) -> None:
        self.ctx = ctx = foxglove.Context()
        # zstd level 1 is both faster and smaller than the default here; one compression thread
        # is faster than several for chunks of this size
        options = MCAPWriteOptions(compression=MCAPCompression.Zstd, profile="", chunk_size=CHUNK_SIZE,
                                   compression_level=1, compression_threads=0)
        self.writer = foxglove.open_mcap(self.file.tmp, allow_overwrite=True, context=ctx, writer_options=options)
        # static first: the scene at t = 0, so a viewer has the geometry before the first pose
        self._channel(ctx, TOPICS["scene"], SceneUpdate).log(scene_update(sim.model).SerializeToString(), log_time=0)
        self.fields = signal_fields(info)
        schema = ("hsmc_mj.Signals", _json_schema("hsmc-mj signals", self.fields))
        self.log_signals = _raw_log(self._channel(ctx, TOPICS["signals"], json_schema=schema))
        self.log_tf = _raw_log(self._channel(ctx, TOPICS["tf"], FrameTransforms))
        self.tf = FrameTransformsBatch(WORLD_FRAME, body_names(sim.model)[1:])

    def append(self, rows: LoggedRows) -> None:
        if rows.length == 0:
            return
        ns = np.rint(rows.column("t") * 1e9).astype(np.int64)
        times = ns.tolist()
        log = self.log_signals
        for line, when in zip(_json_lines(rows.column("step"), rows.column("t"), self.fields, _signal_columns(rows)), times):
            log(line, when)
        log = self.log_tf
        for msg, when in zip(self.tf.encode(ns, rows.column("xpos"), rows.column("xquat")), times):
            log(msg, when)

    def close(self, info: RunInfo, events: list[tuple[float, str, str]]) -> Path:
        try:
            log_ch = self._channel(self.ctx, TOPICS["events"], Log)
            level = {"INFO": Log.INFO, "WARN": Log.WARNING, "ERROR": Log.ERROR}
            for te, lvl, text in events:
                te_ns = int(round(te * 1e9))
                msg = Log(level=level.get(lvl, Log.INFO), message=text, name="hsmc-mj")
                msg.timestamp.FromNanoseconds(te_ns)
                log_ch.log(msg.SerializeToString(), log_time=te_ns)
            self.writer.write_metadata("hsmc-mj.run", info.fields())
            self.writer.write_metadata("hsmc-mj.scenario", {"yaml": info.scenario_yaml})
        finally:
            self.writer.close()
            self.writer = None
        return self.file.commit()

    def discard(self) -> None:
        if self.writer is not None:
            try:
                self.writer.close()
            finally:
                self.writer = None
        self.file.discard()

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
