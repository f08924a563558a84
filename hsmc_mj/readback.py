"""Load a recording (.rrd or .mcap) back into numpy arrays, for tests, figures and users.

    rec = load("recordings/paper_fig3-....rrd")
    rec.t, rec.x[:, 0], rec.u, rec.layers, rec.body_pos   # one row per logged step
    rec.u_cmd, rec.y                                       # commanded force, measured state (or None)
    rec.meta["passed"], rec.resolved()                     # the run's metadata and scenario

The last row is the run's end row (the state where it stopped: t = duration for a completed
run) whatever ``log_every``; its parts, surfaces and y are NaN (see
:class:`hsmc_mj.simulation.Trajectory`).

.rrd files are read with ``rerun.chunk.RrdReader`` (rerun-sdk 0.41 has no ``rerun.dataframe``),
.mcap files with the ``mcap`` reader: ``/signals`` decoded by the type in the file's own schema
(mcap-protobuf-support; the JSON rows of earlier recordings too), Foxglove's messages as protobuf.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

__all__ = ["Recording", "load", "read_meta", "parse_meta", "list_recordings", "blueprint_views"]

_JSON_KEYS = ("passed", "versions", "state_names", "coordinate_names", "layer_names", "part_names",
              "metrics", "expectations")
_FLOAT_KEYS = ("end_time", "duration", "control_period", "wall_time")
_INT_KEYS = ("log_every", "seed")


def parse_meta(fields: dict[str, str]) -> dict[str, Any]:
    """The stored string fields back to typed values (see ``RunInfo.fields``)."""
    meta: dict[str, Any] = dict(fields)
    for k in _JSON_KEYS:
        if k in meta:
            meta[k] = json.loads(meta[k])
    for k in _FLOAT_KEYS:
        if k in meta:
            meta[k] = float(meta[k])
    for k in _INT_KEYS:
        if k in meta:
            meta[k] = int(meta[k])
    if meta.get("reason") == "":
        meta["reason"] = None
    return meta


@dataclass
class Recording:
    """A recorded run: metadata, signals (one row per logged step) and world-frame body poses.
    ``u`` is the force applied to the plant; ``u_cmd`` the controller's commanded force (before
    the actuator chain) and ``y`` (rows, 2n) the measured state the controller saw, each None
    when the run had no actuator chain / no sensors (then they equal ``u`` / ``x``)."""

    path: Path
    format: str
    meta: dict[str, Any]
    scenario_yaml: str
    step: np.ndarray
    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    parts: np.ndarray
    layers: np.ndarray
    surfaces: np.ndarray
    d: np.ndarray
    body_names: list[str]
    body_pos: np.ndarray  # (rows, bodies, 3)
    body_quat: np.ndarray  # (rows, bodies, 4), w x y z
    events: list[tuple[float, str, str]] = field(default_factory=list)
    u_cmd: np.ndarray | None = None
    y: np.ndarray | None = None

    @property
    def scenario(self) -> str:
        return self.meta["scenario"]

    def resolved(self) -> dict:
        """The resolved scenario the run was built from."""
        return yaml.safe_load(self.scenario_yaml)


def load(path: str | Path) -> Recording:
    path = Path(path)
    if path.suffix == ".rrd":
        return _load_rrd(path)
    if path.suffix == ".mcap":
        return _load_mcap(path)
    raise ValueError(f"{path}: not a recording (expected .rrd or .mcap)")


def read_meta(path: str | Path) -> dict[str, Any]:
    """Only the run's metadata (fast: no signal is decoded)."""
    path = Path(path)
    if path.suffix == ".mcap":
        from mcap.reader import make_reader

        with open(path, "rb") as fh:
            for record in make_reader(fh).iter_metadata():
                if record.name == "hsmc-mj.run":
                    return parse_meta(dict(record.metadata))
        raise ValueError(f"{path}: no hsmc-mj.run metadata record")
    from rerun.chunk import RrdReader

    from .recorders.rerun_recorder import ENTITY

    chunks = [c.to_record_batch() for c in RrdReader(path).stream().filter(content=f"/{ENTITY['meta']}").to_chunks()]
    if not chunks:
        raise ValueError(f"{path}: no /{ENTITY['meta']} entity")
    return parse_meta(_any_values(*chunks))


def list_recordings(folder: str | Path) -> list[tuple[Path, dict[str, Any] | None]]:
    """Every .rrd and .mcap in ``folder`` (temporary files skipped) with its metadata (None if
    unreadable), oldest first."""
    out = []
    for p in sorted(Path(folder).glob("*")):
        if p.suffix in (".rrd", ".mcap") and not p.name.startswith("."):
            try:
                out.append((p, read_meta(p)))
            except Exception:  # noqa: BLE001 - a foreign or damaged file is listed as such
                out.append((p, None))
    return sorted(out, key=lambda e: (e[1] or {}).get("created", ""))


# -- .rrd ----------------------------------------------------------------------------------------
def _any_values(*rbs) -> dict[str, str]:
    """The fields of AnyValues chunks (the recorder logs a run's identity at once and its
    outcome at the end), merged."""
    out = {}
    for rb in rbs:
        row = rb.to_pylist()[0]
        out.update({k: (v[0] if isinstance(v, list) else v) for k, v in row.items() if not k.startswith("rerun.")})
    return out


def _index(rb, name: str) -> np.ndarray:
    import pyarrow as pa

    return np.asarray(rb.column(name).cast(pa.int64()))


def _values(rb, column: str, width: int | None = None) -> np.ndarray:
    flat = rb.column(column).flatten()
    while hasattr(flat, "flatten") and not isinstance(flat.type, type(None)) and str(flat.type).startswith(("list", "fixed_size_list")):
        flat = flat.flatten()
    arr = np.asarray(flat, dtype=float)
    return arr.reshape(rb.num_rows, -1) if width is None else arr.reshape(rb.num_rows, width)


def _load_rrd(path: Path) -> Recording:
    from rerun.chunk import RrdReader

    from .recorders.rerun_recorder import ENTITY

    by_entity: dict[str, list] = {}
    static: dict[str, Any] = {}
    events = []
    for chunk in RrdReader(path).stream().to_chunks():
        ent = chunk.entity_path.lstrip("/")
        rb = chunk.to_record_batch()
        if chunk.is_static:
            static.setdefault(ent, []).append(rb)
        elif ent == ENTITY["events"]:
            t = _index(rb, "sim_time") / 1e9
            texts = rb.column("TextLog:text").to_pylist()
            levels = rb.column("TextLog:level").to_pylist() if "TextLog:level" in rb.schema.names else [None] * rb.num_rows
            events += [(float(ti), (lv or [""])[0], tx[0]) for ti, lv, tx in zip(t, levels, texts)]
        else:
            by_entity.setdefault(ent, []).append(rb)
    meta = parse_meta(_any_values(*static[ENTITY["meta"]]))
    scenario_yaml = static[ENTITY["scenario"]][0].column("TextDocument:text").to_pylist()[0][0]

    def series(ent: str, column: str, width: int | None = None):
        """(step, sim_time ns, values) of an entity, merged over its chunks, in step order."""
        rbs = by_entity.get(ent, [])
        if not rbs:
            return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, width or 0))
        step = np.concatenate([_index(rb, "step") for rb in rbs])
        ns = np.concatenate([_index(rb, "sim_time") for rb in rbs])
        vals = np.concatenate([_values(rb, column, width) for rb in rbs])
        order = np.argsort(step, kind="stable")
        return step[order], ns[order], vals[order]

    step, ns, pos = series(ENTITY["positions"], "Scalars:scalars")
    cols = {k: series(ENTITY[k], "Scalars:scalars")[2] for k in ("rates", "u", "parts", "layers", "surfaces", "d")}
    n = pos.shape[1]
    x = np.zeros((step.size, 2 * n))
    x[:, 0::2], x[:, 1::2] = pos, cols["rates"]
    # a run with an actuator chain / sensors has these entities (their series names are static)
    present = lambda key: ENTITY[key] in static or ENTITY[key] in by_entity  # noqa: E731
    u_cmd = series(ENTITY["u_cmd"], "Scalars:scalars", 1)[2][:, 0] if present("u_cmd") else None
    y = None
    if present("y_positions"):
        y = np.zeros((step.size, 2 * n))
        y[:, 0::2] = series(ENTITY["y_positions"], "Scalars:scalars", n)[2]
        y[:, 1::2] = series(ENTITY["y_rates"], "Scalars:scalars", n)[2]
    bodies = [e.split("/", 1)[1] for e in by_entity if e.startswith("world/") and e.count("/") == 1]
    # keep MuJoCo's body order (the order the recorder logged them: body ids)
    bodies.sort(key=lambda b: list(by_entity).index(f"world/{b}"))
    bpos = np.zeros((step.size, len(bodies), 3))
    bquat = np.zeros((step.size, len(bodies), 4))
    for j, b in enumerate(bodies):
        bpos[:, j] = series(f"world/{b}", "Transform3D:translation", 3)[2]
        bquat[:, j] = series(f"world/{b}", "Transform3D:quaternion", 4)[2][:, [3, 0, 1, 2]]  # xyzw -> wxyz
    return Recording(path, "rrd", meta, scenario_yaml, step, ns / 1e9, x, cols["u"][:, 0], cols["parts"],
                     cols["layers"], cols["surfaces"], cols["d"], bodies, bpos, bquat, sorted(events), u_cmd, y)


# -- .mcap ---------------------------------------------------------------------------------------
def _load_mcap(path: Path) -> Recording:
    from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
    from foxglove_schemas_protobuf.Log_pb2 import Log
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    from .recorders.mcap_recorder import TOPICS, field_names

    rows = []
    topic_key = {v: k for k, v in TOPICS.items()}
    tf_msgs = []
    events = []
    meta = scenario_yaml = None
    decode_signals, legacy = None, False
    signals_schema = None
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            key = topic_key.get(channel.topic)
            if key == "signals":
                if decode_signals is None:
                    signals_schema = schema
                    # protobuf hsmc_mj.Signals; recordings before it have JSON rows
                    legacy = channel.message_encoding == "json"
                    decode_signals = json.loads if legacy else DecoderFactory().decoder_for(channel.message_encoding, schema)
                    if decode_signals is None:
                        raise ValueError(f"{path}: /signals has an unknown encoding {channel.message_encoding!r}")
                rows.append(decode_signals(message.data))
            elif key == "tf":
                tf_msgs.append(FrameTransforms.FromString(message.data))
            elif key == "events":
                log = Log.FromString(message.data)
                events.append((log.timestamp.ToNanoseconds() / 1e9, Log.Level.Name(log.level), log.message))
        if signals_schema is None:  # no row: the channel's schema is in the summary
            summary = reader.get_summary()
            for channel in (summary.channels.values() if summary is not None else ()):
                if channel.topic == TOPICS["signals"]:
                    signals_schema = summary.schemas.get(channel.schema_id)
        for record in reader.iter_metadata():
            if record.name == "hsmc-mj.run":
                meta = parse_meta(dict(record.metadata))
            elif record.name == "hsmc-mj.scenario":
                scenario_yaml = record.metadata["yaml"]
    if meta is None:
        raise ValueError(f"{path}: no hsmc-mj.run metadata record")

    n = len(meta["coordinate_names"])
    nl = len(meta["layer_names"])
    extras = () if legacy else _signal_extras(signals_schema)
    # JSON rows are objects (null for a non-finite value: NaN here), with unprefixed layer names
    names = field_names(meta["state_names"], meta["part_names"], meta["layer_names"], n, "" if legacy else "layer_",
                        extras=extras)
    get = dict.__getitem__ if legacy else getattr
    table = np.array([[get(r, nm) for nm in names] for r in rows], dtype=float).reshape(len(rows), len(names))
    step = np.array([get(r, "step") for r in rows], dtype=np.int64)
    t = np.array([get(r, "t") for r in rows], dtype=float)
    cols = np.cumsum([0, 2 * n, 1, len(meta["part_names"]), nl, n, n])
    x, u, parts, layers, surfaces, d = (table[:, a:b] for a, b in zip(cols[:-1], cols[1:]))
    at = int(cols[-1])
    u_cmd = y = None
    if "u_cmd" in extras:
        u_cmd, at = table[:, at], at + 1
    if "y" in extras:
        y = table[:, at : at + 2 * n]
    bodies = [tf.child_frame_id for tf in tf_msgs[0].transforms] if tf_msgs else []
    bpos = np.array([[[tf.translation.x, tf.translation.y, tf.translation.z] for tf in m.transforms] for m in tf_msgs]).reshape(len(tf_msgs), len(bodies), 3)
    bquat = np.array([[[tf.rotation.w, tf.rotation.x, tf.rotation.y, tf.rotation.z] for tf in m.transforms] for m in tf_msgs]).reshape(len(tf_msgs), len(bodies), 4)
    return Recording(path, "mcap", meta, scenario_yaml or "", step, t, x, u[:, 0], parts, layers, surfaces, d,
                     bodies, bpos, bquat, sorted(events), u_cmd, y)


def _signal_extras(schema) -> tuple[str, ...]:
    """Which optional signals (``u_cmd``, ``y``) the ``/signals`` message type of a recording
    has, from its schema (the FileDescriptorSet written with the channel)."""
    if schema is None or schema.encoding != "protobuf":
        return ()
    from google.protobuf import descriptor_pb2

    fds = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
    fields = {f.name for file in fds.file for m in file.message_type for f in m.field}
    return tuple(name for name, field_name in (("u_cmd", "u_cmd"), ("y", "y1")) if field_name in fields)


def blueprint_views(path: str | Path) -> list[tuple[str, str, str]]:
    """(view class, space origin, display name) of each view in an .rrd's default blueprint."""
    from rerun.chunk import RrdReader

    reader = RrdReader(Path(path))
    views = []
    for store in reader.blueprints():
        for chunk in reader.stream(store=store).to_chunks():
            rb = chunk.to_record_batch()
            if "ViewBlueprint:class_identifier" not in rb.schema.names:
                continue
            cols = [rb.column(c).to_pylist() if c in rb.schema.names else [None] * rb.num_rows
                    for c in ("ViewBlueprint:class_identifier", "ViewBlueprint:space_origin", "ViewBlueprint:display_name")]
            first = lambda v: v[0] if isinstance(v, list) and v else v  # noqa: E731
            views += [tuple(first(v) for v in row) for row in zip(*cols)]
    return views
