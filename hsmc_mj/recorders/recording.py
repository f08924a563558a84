"""A recording as loaded (format-neutral): the :class:`Recording` arrays and metadata, and the
checks every format's reader makes of what it read (complete, unaltered metadata; rows and
events equal to their digest; the libraries' own errors as a RecordingError naming the file).
The readers are :mod:`.read_rrd` and :mod:`.read_mcap`; :mod:`.readback` loads either."""

from __future__ import annotations

import contextlib
import json
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import RecordingError

__all__ = ["Recording", "parse_meta"]

_JSON_KEYS = ("passed", "versions", "state_names", "coordinate_names", "coordinate_kinds", "input", "layer_names",
              "part_names", "metrics", "expectations")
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
        """The resolved scenario the run was built from (read within the same alias, size and
        depth limits as a scenario file: a recording is input too)."""
        from ..base.safe_input import InputError, load_yaml

        try:
            return load_yaml(self.scenario_yaml)
        except InputError as exc:
            raise RecordingError(self.path, f"its embedded scenario is {exc}") from None

    def to_pandas(self):
        """The signals as a pandas DataFrame, the columns of ``hsmc_mj.run(...).trajectory``
        (:func:`hsmc_mj.api.recording_frame`), indexed by the control step."""
        from ..analysis.frames import recording_frame

        return recording_frame(self)


#: how each format's files begin (Rerun's RRF2 stream header; MCAP's magic)
_MAGIC = {"rrd": b"RRF2", "mcap": b"\x89MCAP0\r\n"}
#: how a whole .rrd ends (rerun-sdk 0.41): its stream footer's marker, then 4 version bytes
_RRD_END = b"RRF2FOOT"
#: the metadata every hsmc-mj recording has (the rest may be missing from older ones)
_REQUIRED = ("scenario", "run_id", "status", "passed", "end_time", "duration", "control_period", "log_every",
             "state_names", "coordinate_names", "layer_names", "part_names")
#: the fields hsmc-mj writes (RunInfo.fields and the digests)
_KNOWN = {"scenario", "run_id", "source", "created", "status", "reason", "passed", "end_time", "duration",
          "control_period", "log_every", "seed", "wall_time", "versions", "state_names", "coordinate_names",
          "coordinate_kinds", "input", "layer_names", "part_names", "metrics", "expectations", "digest", "meta_digest", "digest_scheme"}


@contextlib.contextmanager
def _reader_errors(path: Path, kind: str):
    """The format libraries' own errors on a damaged file (truncated records, bad frames,
    protobuf or zstd errors...) as a RecordingError naming the file; Rerun's warnings on such
    files are not printed (the error says it)."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            yield
    except RecordingError:
        raise
    except Exception as exc:  # noqa: BLE001 - hostile input: any failure to decode is a bad file
        text = " ".join(str(exc).split())
        text = text if len(text) <= 300 else text[:300] + "..."
        raise RecordingError(path, f"cannot be read as an .{kind} recording of hsmc-mj (damaged, truncated or "
                                   f"not written by it): {type(exc).__name__}: {text}") from None


def _check_fields(path: Path, fields: dict[str, str], scenario_yaml: str | None) -> None:
    """The run's stored metadata is complete and, where the recording has a digest of it
    (every recording since the digests), unaltered."""
    from .meta import DIGEST_KEYS, meta_digest  # (the recorders package is imported when used)

    missing = [k for k in _REQUIRED if k not in fields]
    if "scenario" in missing or "run_id" in missing:
        raise RecordingError(path, "its run metadata has no scenario and run id: not a recording of hsmc-mj "
                                   "(or damaged)")
    if missing:
        where = "no outcome (the run's end was never written: a truncated file?)" if "status" in missing else \
            "incomplete metadata"
        raise RecordingError(path, f"{where}: missing {', '.join(missing)}")
    sealed = [k for k in DIGEST_KEYS if k in fields]
    if not sealed:  # a recording from before the digests: nothing to check against
        unknown = sorted(set(fields) - _KNOWN)
        if unknown:
            raise RecordingError(path, f"unknown metadata field(s) {', '.join(unknown)} and no digest: damaged")
        return
    if len(sealed) != len(DIGEST_KEYS):
        raise RecordingError(path, f"damaged: its metadata has {sealed[0]} but not "
                                   f"{', '.join(k for k in DIGEST_KEYS if k not in sealed)}")
    if scenario_yaml is None:
        raise RecordingError(path, "no embedded scenario (meta/scenario): damaged or incomplete")
    if meta_digest(fields, scenario_yaml) != fields["meta_digest"]:
        raise RecordingError(path, "corrupted: its metadata or embedded scenario differ from what was recorded "
                                   "(meta_digest mismatch)")


def _verify(path: Path, fields: dict[str, str], arrays: dict[str, np.ndarray], events_ns,
            body_names: list[str]) -> None:
    """The loaded rows, events (time [ns], level, text) and bodies' names are what was
    recorded: their digest, computed as the recorder did (``RowsDigest``, ``event_keys``,
    ``sealed_body_names`` by the recording's ``digest_scheme``), equals the stored one
    (recordings before it have none)."""
    from .meta import RowsDigest, event_keys, sealed_body_names

    if "digest" not in fields:
        return
    digest = RowsDigest()
    digest.update(arrays)
    scheme = fields.get("digest_scheme")
    if digest.hexdigest(event_keys(events_ns, scheme), sealed_body_names(scheme, body_names)) != fields["digest"]:
        raise RecordingError(path, f"corrupted: its {digest.rows} rows of signals and poses (or its events, or "
                                   "its bodies' names) differ from what was recorded (digest mismatch)")


def _events_s(events_ns) -> list[tuple[float, str, str]]:
    """Events (time [ns], level, text) as a Recording gives them: time in seconds, in time order."""
    return sorted((ns / 1e9, level, text) for ns, level, text in events_ns)


def _arrays(rec: Recording, t_ns: np.ndarray) -> dict[str, np.ndarray | None]:
    """The loaded arrays the rows digest covers (``t`` as the integer nanoseconds Rerun keeps;
    the optional signals ``u_cmd`` and ``y`` where the recording has them)."""
    return dict(step=rec.step, t_ns=t_ns, x=rec.x, u=rec.u, parts=rec.parts, layers=rec.layers,
                surfaces=rec.surfaces, d=rec.d, body_pos=rec.body_pos, body_quat=rec.body_quat,
                u_cmd=getattr(rec, "u_cmd", None), y=getattr(rec, "y", None))
