"""What a recording says about its run, beside the signals: stored as static data (Rerun) and
as metadata records (MCAP), and read back by ``hsmc-mj runs`` without loading the signals."""

from __future__ import annotations

import hashlib
import json
import math
import os
import secrets
import time
from dataclasses import dataclass, field
from datetime import datetime, timezone
from functools import cached_property
from typing import Any

import numpy as np
import yaml

__all__ = ["RunInfo", "new_run_id", "events_from_metrics", "jsonable", "RowsDigest", "meta_digest", "sealed_fields",
           "rerun_ns", "event_ns", "event_keys", "sealed_body_names", "DIGEST_KEYS", "DIGEST_SCHEME"]


def new_run_id() -> str:
    """Unique across processes and runs: UTC timestamp, process id and 32 random bits."""
    stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%S")
    return f"{stamp}-{os.getpid()}-{secrets.token_hex(4)}"


def jsonable(obj: Any) -> Any:
    """Plain JSON types; non-finite floats become None."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        return v if math.isfinite(v) else None
    return obj


@dataclass
class RunInfo:
    """The run's identity and outcome. ``fields()`` flattens it to strings for storage."""

    scenario: str
    run_id: str
    source: str
    resolved: dict
    seed: int
    versions: dict[str, str]
    state_names: list[str]
    coordinate_names: list[str]
    layer_names: list[str]
    part_names: list[str]
    duration: float
    control_period: float
    log_every: int
    created: str = field(default_factory=lambda: datetime.now(timezone.utc).isoformat(timespec="seconds"))
    started: float = field(default_factory=time.time)
    # filled when the run ends
    status: str = "running"
    reason: str | None = None
    end_time: float = 0.0
    passed: bool | None = None
    metrics: dict = field(default_factory=dict)
    expectations: list = field(default_factory=list)
    wall_time: float = 0.0
    #: each coordinate's kind (angle, rotor, position: their units) and what u is (quantity,
    #: unit, gear; :func:`hsmc_mj.plant.model.input_quantity`); older recordings lack them
    coordinate_kinds: list = field(default_factory=list)
    input: dict = field(default_factory=dict)
    #: the run steps in MuJoCo's viewer (``hsmc-mj view``), whose pushes it records: known
    #: before it starts, so the .rrd's layout has their panel (not stored: the pushes are)
    interactive: bool = False

    @cached_property
    def scenario_yaml(self) -> str:
        """The resolved scenario as YAML (formatted once: every sink stores it); by libyaml where
        PyYAML has it (the pure-Python emitter takes ~5 ms of the run's start)."""
        dumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)
        return yaml.dump(jsonable(self.resolved), Dumper=dumper, sort_keys=False, allow_unicode=False)

    def fields(self) -> dict[str, str]:
        """Every item as a string (MCAP metadata is string to string); JSON for structures."""
        return {
            "scenario": self.scenario, "run_id": self.run_id, "source": self.source,
            "created": self.created, "status": self.status, "reason": self.reason or "",
            "passed": json.dumps(self.passed), "end_time": repr(float(self.end_time)),
            "duration": repr(float(self.duration)), "control_period": repr(float(self.control_period)),
            "log_every": str(self.log_every), "seed": str(self.seed), "wall_time": f"{self.wall_time:.3f}",
            "versions": json.dumps(self.versions), "state_names": json.dumps(self.state_names),
            "coordinate_names": json.dumps(self.coordinate_names),
            "coordinate_kinds": json.dumps(self.coordinate_kinds), "input": json.dumps(self.input),
            "layer_names": json.dumps(self.layer_names), "part_names": json.dumps(self.part_names),
            "metrics": json.dumps(jsonable(self.metrics)),
            "expectations": json.dumps(jsonable(self.expectations)),
        }


def events_from_metrics(info: RunInfo, tolerances: list[float]) -> list[tuple[float, str, str]]:
    """(time, level, text) of the run's events: each state's settling time, and how it ended."""
    events = []
    for k, name in enumerate(info.state_names):
        ts = info.metrics.get(f"settle_time.{name}")
        if ts is not None:
            events.append((float(ts), "INFO", f"{name} settled: |{name}| <= {tolerances[k]:g} from t = {ts:.4g} s on"))
    if info.status != "completed":
        events.append((float(info.end_time), "ERROR", f"run {info.status} at t = {info.end_time:.4g} s: {info.reason}"))
    else:
        events.append((float(info.end_time), "INFO", f"run completed at t = {info.end_time:.4g} s"))
    return sorted(events, key=lambda e: e[0])


# -- integrity ---------------------------------------------------------------------------------
#: the fields that seal a recording (see :func:`sealed_fields`); recordings made before them have none
DIGEST_KEYS = ("digest", "meta_digest")
#: the arrays of the rows digest, in its order, each hashed in this dtype, row-major: what
#: ``readback.load`` gives back from either format (.rrd keeps sim_time as integer nanoseconds
#: and the body poses as float32, so those are hashed as such; MCAP keeps more, which its own
#: CRCs cover)
DIGEST_ARRAYS = (("step", "<i8"), ("t_ns", "<i8"), ("x", "<f8"), ("u", "<f8"), ("parts", "<f8"), ("layers", "<f8"),
                 ("surfaces", "<f8"), ("d", "<f8"), ("body_pos", "<f4"), ("body_quat", "<f4"))
#: arrays only some runs have (the commanded force with an actuator chain, the measured state
#: with sensors): hashed after the others, and only where the run has rows of them
OPTIONAL_DIGEST_ARRAYS = (("u_cmd", "<f8"), ("y", "<f8"))
_OPTIONAL = {name for name, _ in OPTIONAL_DIGEST_ARRAYS}
_DIGEST_VERSION = "hsmc-mj rows sha256 v1"
#: what ``digest`` seals besides the rows: "4" as "3", with every time the nearest integer
#: nanosecond (:func:`rerun_ns`; before, truncated); "3" each event's time (integer ns), level and text,
#: and the moving bodies' names (the poses' entity paths and frames: a flipped bit in one loaded
#: silently under "2"); "2" the events only; recordings without the ``digest_scheme`` field
#: sealed the events' texts only (a damaged level or time loaded)
DIGEST_SCHEME = "4"
#: level names as both formats give them back (foxglove.Log's enum names)
_LEVEL_NAMES = {"WARN": "WARNING"}


def times_rounded(scheme: str | None) -> bool:
    """Whether a recording of digest ``scheme`` holds its times as the nearest nanoseconds
    ("4" on) rather than truncated (before; a row at 2.094 s was at 2.093999999 s)."""
    return scheme is not None and scheme.isdigit() and int(scheme) >= 4


def rerun_ns(t: np.ndarray, scheme: str | None) -> np.ndarray:
    """Simulation times [s] as the integer nanoseconds the .rrd's timeline stores and the
    digest seals, in a recording of digest ``scheme``: the nearest ones (the .rrd's writer hands
    them to Rerun as such: its own conversion of seconds, ``TimeColumn(duration=float array)``,
    truncates), or truncated, as recordings before scheme "4" hold them."""
    ns = np.asarray(t, dtype=float) * 1e9
    return np.rint(ns).astype(np.int64) if times_rounded(scheme) else ns.astype("timedelta64[ns]").view(np.int64)


def event_ns(t: float) -> int:
    """An event's time [s] as the integer nanoseconds both formats store (:func:`rerun_ns`)."""
    return int(rerun_ns(np.array([t]), DIGEST_SCHEME)[0])


def event_keys(events_ns: list[tuple[int, str, str]], scheme: str | None = DIGEST_SCHEME) -> list[str]:
    """What the digest seals of events given as (time [ns], level, text): all three, or with
    ``scheme`` None (recordings before :data:`DIGEST_SCHEME`) the texts only."""
    if scheme is None:
        return [text for _, _, text in events_ns]
    return [f"{int(ns)} {_LEVEL_NAMES.get(level, level)} {text}" for ns, level, text in events_ns]


def _canonical(values: np.ndarray, dtype: str) -> np.ndarray:
    """``values`` as contiguous bytes of ``dtype``; every NaN as the one quiet NaN (a NaN's
    payload is not a value, and the formats need not keep it)."""
    a = np.ascontiguousarray(values, dtype=dtype)
    if a.dtype.kind == "f":
        nan = np.isnan(a)
        if nan.any():
            a = np.where(nan, np.array(np.nan, dtype=dtype), a)
    return a


class RowsDigest:
    """SHA-256 of a run's logged rows, fed a batch at a time (the writer appends batches).

    One hasher per array of :data:`DIGEST_ARRAYS`; a batch adds its rows' bytes to each, so
    the hashed bytes of an array are its whole row-major layout whatever the batches: the
    digest of the rows streamed in batches is the digest of the same arrays at once (readback
    computes it so, from what it loaded). :meth:`hexdigest` hashes the row count, each array's
    digest and the events' texts. An optional array (:data:`OPTIONAL_DIGEST_ARRAYS`) counts only
    if the run has rows of it, so the digest of a run without one is the same as before it
    existed."""

    def __init__(self):
        self._hashers = {name: hashlib.sha256() for name, _ in DIGEST_ARRAYS + OPTIONAL_DIGEST_ARRAYS}
        self._fed: set[str] = set()  # the optional arrays that had rows
        self.rows = 0
        #: the bodies whose poses the rows hold, in their order (from the first batch of rows;
        #: none without rows, as readback then gives back none)
        self.body_names: list[str] = []

    def update(self, arrays: dict[str, np.ndarray | None]) -> None:
        """Add rows: ``arrays`` maps each name of :data:`DIGEST_ARRAYS` (and of
        :data:`OPTIONAL_DIGEST_ARRAYS` the run has; absent or None otherwise) to that many rows."""
        k = int(np.shape(arrays["step"])[0])
        for name, dtype in DIGEST_ARRAYS + OPTIONAL_DIGEST_ARRAYS:
            values = arrays.get(name)
            if values is None:  # (only an optional array may be missing)
                continue
            a = _canonical(values, dtype)
            if a.size:  # (no bytes to add, and a memoryview of an empty shape cannot be cast)
                self._hashers[name].update(memoryview(a).cast("B"))
            if k and name in _OPTIONAL:
                self._fed.add(name)
        self.rows += k

    def update_rows(self, rows) -> None:
        """Add a batch of :class:`~.buffer.LoggedRows` (as a sink receives them)."""
        if rows.length == 0:
            return
        if not self.rows:
            self.body_names = list(rows.body_names)
        arrays = {"step": rows.column("step"), "t_ns": rerun_ns(rows.column("t"), DIGEST_SCHEME), "x": rows.column("x"),
                  "u": rows.column("u"), "parts": rows.column("parts"), "layers": rows.column("layers"),
                  "surfaces": rows.column("surfaces"), "d": rows.column("d"),
                  "body_pos": rows.column("xpos"), "body_quat": rows.column("xquat")}
        for name, _ in OPTIONAL_DIGEST_ARRAYS:
            try:
                arrays[name] = rows.column(name)
            except KeyError:  # the run has no such signal
                pass
        self.update(arrays)

    def hexdigest(self, event_texts: list[str], body_names: list[str] | None = None) -> str:
        """The digest of the rows so far, of ``event_texts`` (:func:`event_keys`) and, where
        given (:data:`DIGEST_SCHEME` "3"), of the moving bodies' names in their order."""
        h = hashlib.sha256(f"{_DIGEST_VERSION}\nrows {self.rows}\n".encode())
        for name, _ in DIGEST_ARRAYS:
            h.update(f"{name} {self._hashers[name].hexdigest()}\n".encode())
        for name, _ in OPTIONAL_DIGEST_ARRAYS:
            if name in self._fed:
                h.update(f"{name} {self._hashers[name].hexdigest()}\n".encode())
        h.update(json.dumps(sorted(event_texts)).encode())
        if body_names is not None:
            h.update(b"\nbodies " + json.dumps(list(body_names)).encode())
        return h.hexdigest()


def sealed_body_names(scheme: str | None, body_names: list[str]) -> list[str] | None:
    """What ``digest`` seals of the bodies' names under a recording's ``digest_scheme``: the
    names from "3" on, nothing before."""
    return list(body_names) if scheme is not None and scheme.isdigit() and int(scheme) >= 3 else None


def meta_digest(fields: dict[str, str], scenario_yaml: str) -> str:
    """SHA-256 of the stored metadata fields (all but the digests) and the resolved scenario.
    Empty fields are left out: Rerun's AnyValues stores none for an empty string."""
    body = json.dumps({k: v for k, v in fields.items() if k not in DIGEST_KEYS and v != ""}, sort_keys=True)
    return hashlib.sha256(body.encode() + b"\0" + scenario_yaml.encode()).hexdigest()


def sealed_fields(info: RunInfo, digest: RowsDigest, events: list[tuple[float, str, str]]) -> dict[str, str]:
    """``info.fields()`` with the digests of the rows (with the events and the names of the
    bodies whose poses they hold) and of the metadata: what a sink stores as the outcome when
    it closes, and what ``readback.load`` verifies."""
    fields = info.fields()
    fields["digest_scheme"] = DIGEST_SCHEME
    keys = event_keys([(event_ns(t), level, text) for t, level, text in events])
    fields["digest"] = digest.hexdigest(keys, sealed_body_names(DIGEST_SCHEME, digest.body_names))
    fields["meta_digest"] = meta_digest(fields, info.scenario_yaml)
    return fields
