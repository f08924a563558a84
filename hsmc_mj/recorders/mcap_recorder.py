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
follow each other, so the file is in log-time order. Every message is protobuf's wire format as
the protobuf library serializes it, written into the ``mcap`` library's writer (chunked,
:data:`COMPRESSION`, chunk and data-section CRCs). The rows' messages are encoded and added a batch of
:data:`WRITE_ROWS` at a time with numpy (:mod:`.wire`, :mod:`.mcap_batch`), the same bytes as
building and adding each message in Python (``tests/test_mcap_batch.py``) at a fraction of
the cost (a few microseconds a row, compressing the chunks included, against ~25 before).
"""

from __future__ import annotations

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
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from mcap.writer import CompressionType, Writer
from mcap_protobuf.schema import build_file_descriptor_set

from ..base.versions import __version__
from ..loop.columns import COLUMNS, OPTIONAL
from .buffer import LoggedRows
from .files import PendingFile
from .geometry import PLANE_HALF_SIZE, Geom, body_names, model_geoms
from .mcap_batch import HEADER_BYTES, add_records, message_header
from .wire import LENGTH, Columns, tag, varint
from .meta import RowsDigest, RunInfo, event_ns, sealed_fields

__all__ = ["McapSink", "TOPICS", "SIGNALS_TYPE", "signals_type", "signal_fields", "field_names"]

TOPICS = {"signals": "/signals", "tf": "/tf", "scene": "/scene", "events": "/events"}
WORLD_FRAME = "world"
SIGNALS_TYPE = "hsmc_mj.Signals"
#: uncompressed bytes per chunk (mcap's default): a reader seeks to about a second of rows
CHUNK_SIZE = 1 << 20
#: the chunks' compression: LZ4 (one of MCAP's two, which Foxglove, the mcap CLI and its
#: readers all read). Measured on a 100 s run's 43 MB of chunks: LZ4 0.06 s, 28.1 MB; zstd
#: (the mcap library's level 3) 0.29 s, 23.4 MB: a fifth of the writer's time for a sixth
#: of the file (bench/RESULTS.md, 2026-12-24)
COMPRESSION = CompressionType.LZ4
#: rows encoded and written at once (a batch's fixed cost, ~1 ms, spread over them)
WRITE_ROWS = 4096
_FIELD = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")


def signals_type(names: list[str]) -> tuple[type, bytes]:
    """The ``hsmc_mj.Signals`` message class with fields ``step`` (fixed32), ``t`` and ``names``
    (doubles), built with protobuf's descriptor API, and its schema (a FileDescriptorSet)."""
    fields = ["step", "t", *names]
    bad = [f for f in fields if not _FIELD.match(f)]
    # protoc's rule: names equal up to case and underscores would share a JSON name
    folded = [f.replace("_", "").lower() for f in fields]
    if bad or len(set(folded)) != len(fields):
        raise ValueError(f"signal names must be identifiers distinct up to case and underscores, got {bad or fields}")
    F = descriptor_pb2.FieldDescriptorProto
    proto = descriptor_pb2.FileDescriptorProto(name="hsmc_mj/signals.proto", package="hsmc_mj", syntax="proto3")
    msg = proto.message_type.add(name="Signals")
    for number, name in enumerate(fields, start=1):
        msg.field.add(name=name, number=number, type=F.TYPE_FIXED32 if name == "step" else F.TYPE_DOUBLE,
                      label=F.LABEL_OPTIONAL)
    pool = descriptor_pool.DescriptorPool()
    pool.Add(proto)
    cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(SIGNALS_TYPE))
    return cls, descriptor_pb2.FileDescriptorSet(file=[proto]).SerializeToString()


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


def _string_field(number: int, text: str) -> bytes:
    """A protobuf string field's bytes: its tag, its length, its UTF-8."""
    data = text.encode()
    return tag(number, LENGTH) + varint(len(data)) + data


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

    def __init__(self, final: Path, source: str, file: PendingFile | None = None):
        self.file = file if file is not None else PendingFile(final, source)
        self.writer: Writer | None = None
        self._fh = None
        self.digest = RowsDigest()  # of the rows as appended, stored with the outcome

    def open(self, sim, info: RunInfo) -> None:
        """Channels and the scene (``sim``: anything with the stepped ``model`` and the
        ``trajectory``'s ``extras``)."""
        self._fh = open(self.file.tmp, "wb")
        self.writer = mcap = Writer(self._fh, chunk_size=CHUNK_SIZE, compression=COMPRESSION, enable_data_crcs=True)
        mcap.start(profile="", library=f"hsmc-mj {__version__}")
        self.extras = tuple(sim.trajectory.extras)
        fields = signal_fields(info, self.extras)
        self.signals, signals_schema = signals_type(fields)
        self._names = ["t", *fields]  # the columns of _signal_columns
        channels = {}
        for key, name, schema in (
            ("scene", SceneUpdate.DESCRIPTOR.full_name, build_file_descriptor_set(SceneUpdate).SerializeToString()),
            ("tf", FrameTransforms.DESCRIPTOR.full_name, build_file_descriptor_set(FrameTransforms).SerializeToString()),
            ("events", Log.DESCRIPTOR.full_name, build_file_descriptor_set(Log).SerializeToString()),
            ("signals", SIGNALS_TYPE, signals_schema),
        ):
            channels[key] = mcap.register_channel(TOPICS[key], "protobuf", mcap.register_schema(name, "protobuf", schema))
        self.channels = channels
        # static first: the scene at t = 0, so a viewer has the geometry before the first pose
        mcap.add_message(channels["scene"], 0, scene_update(sim.model).SerializeToString(), 0)
        # a /tf transform's frame fields: the same bytes in every row
        self._frames = [(_string_field(2, WORLD_FRAME), _string_field(3, name)) for name in body_names(sim.model)[1:]]
        self._pending: list[LoggedRows] = []
        self._pending_rows = 0

    def append(self, rows: LoggedRows) -> None:
        """Queue a batch; the rows are written :data:`WRITE_ROWS` at a time (and at the close)."""
        if rows.length == 0:
            return
        step = rows.column("step")
        if step[-1] >= 1 << 32:  # fixed32: 50 days of 1 kHz rows
            raise ValueError(f"/signals: step {int(step[-1])} does not fit the message's fixed32 field")
        self.digest.update_rows(rows)
        self._pending.append(rows)
        self._pending_rows += rows.length
        if self._pending_rows >= WRITE_ROWS:
            self._write_pending()

    def _write_pending(self) -> None:
        if not self._pending:
            return
        rows = LoggedRows.concatenate(self._pending)
        self._pending, self._pending_rows = [], 0
        records, starts, channels, times = self._records(rows)
        add_records(self.writer, records, starts, channels, times)

    def _records(self, rows: LoggedRows):
        """The message records of ``rows``, a row's ``/signals`` then its ``/tf``: (the records'
        bytes, where each begins, its channel, its log time [ns])."""
        k = rows.length
        ns = np.rint(rows.column("t") * 1e9).astype(np.int64)
        if ns[0] < 0:
            raise ValueError(f"/signals: a row at t = {rows.column('t')[0]!r} s, before 0")
        signals = Columns(k)
        signals.scalars([1], rows.column("step"), "fixed32")
        values = _signal_columns(rows, self.extras)
        signals.scalars(list(range(2, 2 + values.shape[1])), values, "double")
        tf = self._transforms(rows, ns)
        ch_signals, ch_tf = self.channels["signals"], self.channels["tf"]
        n_signals, n_tf = signals.lengths(), tf.lengths()
        batch = message_header(ch_signals, ns, n_signals)
        batch.extend(signals)
        batch.extend(message_header(ch_tf, ns, n_tf))
        batch.extend(tf)
        first = HEADER_BYTES + n_signals  # a row's /signals record, then its /tf record
        row_starts = np.concatenate([[0], np.cumsum(first + HEADER_BYTES + n_tf)[:-1]])
        starts = np.column_stack([row_starts, row_starts + first]).ravel()
        channels = np.tile([ch_signals, ch_tf], k)
        return batch.joined(), starts, channels, np.repeat(ns, 2)

    def _transforms(self, rows: LoggedRows, ns: np.ndarray) -> Columns:
        """``foxglove.FrameTransforms`` of each row: world -> each body at the row's time, its
        MuJoCo pose (translation x y z; rotation x y z w, from MuJoCo's w x y z)."""
        k = rows.length
        sec, nsec = np.divmod(ns, 1_000_000_000)
        xpos, xquat = rows.column("xpos"), rows.column("xquat")
        stamp = Columns(k)  # google.protobuf.Timestamp: seconds, nanos
        stamp.uint(1, sec)
        stamp.uint(2, nsec)
        stamped = Columns(k)  # every transform's first field: the same bytes (blocks are not copied)
        stamped.message(1, stamp)
        tf = Columns(k)
        for j, (parent, child) in enumerate(self._frames):
            one = Columns(k)  # foxglove.FrameTransform
            one.extend(stamped)
            one.const(parent)
            one.const(child)
            translation = Columns(k)
            translation.scalars([1, 2, 3], xpos[:, j], "double")
            one.message(4, translation)
            rotation = Columns(k)
            rotation.scalars([1, 2, 3, 4], xquat[:, j][:, [1, 2, 3, 0]], "double")
            one.message(5, rotation)
            tf.message(1, one)
        return tf

    def close(self, info: RunInfo, events: list[tuple[float, str, str]]) -> None:
        """Finish the file: events, metadata, summary and footer (OSError if a write fails)."""
        try:
            self._write_pending()  # the rows before the events (log-time order)
            level = {"INFO": Log.INFO, "WARN": Log.WARNING, "ERROR": Log.ERROR}
            for te, lvl, text in events:
                te_ns = event_ns(te)  # as the .rrd stores it (the digest seals it)
                msg = Log(level=level.get(lvl, Log.INFO), message=text, name="hsmc-mj")
                msg.timestamp.FromNanoseconds(te_ns)
                self.writer.add_message(self.channels["events"], te_ns, msg.SerializeToString(), te_ns)
            # the same digests as the .rrd's (readback verifies them, besides the CRCs)
            self.writer.add_metadata("hsmc-mj.run", sealed_fields(info, self.digest, events))
            self.writer.add_metadata("hsmc-mj.scenario", {"yaml": info.scenario_yaml})
            self.writer.finish()
            self._fh.close()
        except BaseException:
            self.discard()
            raise
        self.writer = self._fh = None

    def publish(self) -> Path:
        """Give the finished file its name (after :meth:`close`)."""
        return self.file.commit()

    def discard(self) -> None:
        self.writer = None
        if getattr(self, "_fh", None) is not None:
            try:
                self._fh.close()
            except OSError:  # the file goes anyway
                pass
            self._fh = None
        self.file.discard()
