"""Load a recording (.rrd or .mcap) back into numpy arrays, for tests, figures and users.

    rec = load("recordings/paper_fig3-....rrd")
    rec.t, rec.x[:, 0], rec.u, rec.layers, rec.body_pos   # one row per logged step
    rec.u_cmd, rec.y                                       # commanded force, measured state (or None)
    rec.meta["passed"], rec.resolved()                     # the run's metadata and scenario

The last row is the run's end row (the state where it stopped: t = duration for a completed
run) whatever ``log_every``; its parts, surfaces and y are NaN (see
:class:`hsmc_mj.loop.simulation.Trajectory`).

.rrd files are read with ``rerun.chunk.RrdReader`` (rerun-sdk 0.41 has no ``rerun.dataframe``),
.mcap files with the ``mcap`` reader: ``/signals`` decoded by the type in the file's own schema
(mcap-protobuf-support; the JSON rows of earlier recordings too), Foxglove's messages as protobuf.

Nothing damaged loads: a file that is missing, not a regular file, empty, truncated, foreign
(not a recording of hsmc-mj) or misnamed (.rrd content named .mcap or the reverse) is a
:class:`~hsmc_mj.errors.RecordingError` naming it. An MCAP's CRCs are checked (its data
section, summary and every chunk) before anything is decoded; the outcome record of either
format holds digests of the rows and of the metadata (``recorders/meta.py``), recomputed from
what was loaded (:func:`_verify`), so a flipped bit is an error, never altered values.
Recordings from before the digests have none and load as they did.
"""

from __future__ import annotations

import contextlib
import json
import os
import stat
import struct
import warnings
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import RecordingError

__all__ = ["Recording", "load", "read_meta", "parse_meta", "list_recordings", "check_file", "blueprint_views"]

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


def load(path: str | Path) -> Recording:
    """The recording at ``path``, verified (RecordingError if it cannot be trusted or read)."""
    path = Path(path)
    kind = check_file(path)
    if kind == "rrd":
        return _isolated(path, _load_rrd)
    with _reader_errors(path, kind):
        return _load_mcap(path)


def read_meta(path: str | Path) -> dict[str, Any]:
    """Only the run's metadata (fast: no signal is decoded), verified against its digest where
    the recording has one (RecordingError if it cannot be trusted or read)."""
    path = Path(path)
    kind = check_file(path)
    if kind == "rrd":
        return _isolated(path, _read_rrd_meta)
    with _reader_errors(path, kind):
        fields, scenario_yaml = _mcap_meta(path)
        _check_fields(path, fields, scenario_yaml)
        return parse_meta(fields)


def _read_rrd_meta(path: Path) -> dict[str, Any]:
    fields, scenario_yaml = _rrd_meta(path)
    _check_fields(path, fields, scenario_yaml)
    return parse_meta(fields)


def list_recordings(folder: str | Path, errors: dict[Path, RecordingError] | None = None,
                    ) -> list[tuple[Path, dict[str, Any] | None]]:
    """Every .rrd and .mcap in ``folder`` (temporary files, and what is not a regular file such
    as a FIFO, skipped) with its metadata (None if unreadable; why, in ``errors`` if given),
    oldest first."""
    out = []
    for p in sorted(Path(folder).glob("*")):
        if p.suffix in (".rrd", ".mcap") and not p.name.startswith(".") and _is_regular(p):
            try:
                out.append((p, read_meta(p)))
            except RecordingError as exc:  # a foreign or damaged file is listed as such
                out.append((p, None))
                if errors is not None:
                    errors[p] = exc
    return sorted(out, key=lambda e: (e[1] or {}).get("created", ""))


# -- checks before and after reading -------------------------------------------------------------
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
          "layer_names", "part_names", "metrics", "expectations", "digest", "meta_digest", "digest_scheme"}


def _is_regular(path: Path) -> bool:
    try:
        return stat.S_ISREG(path.stat().st_mode)
    except OSError:
        return False


def check_file(path: str | Path) -> str:
    """The format of the recording at ``path`` ("rrd" or "mcap"), after the checks that need no
    decoding: a regular file (opened without blocking, so a FIFO cannot hang it), not empty,
    beginning as its name says. RecordingError naming the file if not."""
    path = Path(path)
    kind = path.suffix.lstrip(".")
    if kind not in _MAGIC:
        raise RecordingError(path, "not a recording: expected a .rrd or .mcap file")
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except FileNotFoundError:
        raise RecordingError(path, "no such recording file") from None
    except OSError as exc:
        raise RecordingError(path, f"cannot be opened: {exc.strerror or exc}") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise RecordingError(path, "not a regular file (a folder, FIFO, socket or device): not a recording")
        head = os.read(fd, 8)
        tail = os.pread(fd, len(_RRD_END) + 4, max(0, st.st_size - len(_RRD_END) - 4)) if kind == "rrd" else b""
    finally:
        os.close(fd)
    if not head:
        raise RecordingError(path, "empty file (0 bytes): not a recording (a run that never finished?)")
    actual = next((k for k, magic in _MAGIC.items() if head.startswith(magic)), None)
    if actual is None:
        expected = "Rerun's 'RRF2'" if kind == "rrd" else "MCAP's magic"
        raise RecordingError(path, f"not a .{kind} recording: the file does not begin with {expected} "
                                   "(a foreign or damaged file)")
    if actual != kind:
        raise RecordingError(path, f"named .{kind} but it is a .{actual} file: rename it "
                                   f"{path.with_suffix('.' + actual).name}")
    if kind == "rrd" and not tail.startswith(_RRD_END):
        # the data ends before the file does (a zero-filled tail: a preallocated or extended
        # file) or was cut short: Rerun's reader would decode up to the gap and call it whole
        raise RecordingError(path, f"truncated or damaged: the file ({st.st_size} bytes) does not end with Rerun's "
                                   "stream footer (RRF2FOOT): its data ends before the file does, or its writing "
                                   "was cut short")
    return kind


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


#: how long an .rrd's reader may take, beyond a second per MiB of file [s]
_READ_TIMEOUT_S = 120.0


def _isolated(path: Path, read):
    """``read(path)`` (an .rrd reader) in a forked child process where the platform forks
    (Linux, as the recorders' writer): on some damaged files Rerun's decoder panics in one of
    its threads, which aborts the whole process. The child sends back the result, or the
    error; if it dies, that is a RecordingError naming the file with the panic's message. The
    child's stderr (Rerun's log and panic backtrace) is kept out of the user's terminal."""
    from . import writer

    if not writer.available():
        with _reader_errors(path, "rrd"):
            return read(path)
    import faulthandler
    import signal
    import tempfile
    from multiprocessing.connection import Pipe

    import pyarrow.compute  # noqa: F401 - imported once, here (readback casts with it): every child inherits them
    import rerun.chunk  # noqa: F401

    from . import rerun_recorder  # noqa: F401

    receiver, sender = Pipe(duplex=False)
    log = tempfile.TemporaryFile()
    pid = os.fork()
    if pid == 0:  # the child: read, answer, exit without running the parent's cleanup
        try:
            signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's: it kills the child
            receiver.close()
            os.dup2(log.fileno(), 2)
            faulthandler.disable()  # an abort here is expected, not a Python bug to dump
            try:
                with _reader_errors(path, "rrd"):
                    answer = ("ok", read(path))
            except RecordingError as exc:
                answer = ("error", exc.detail)
            except BaseException as exc:  # noqa: BLE001 - anything else goes back as it is
                answer = ("error", f"cannot be read: {type(exc).__name__}: {exc}")
            sender.send(answer)
        finally:
            os._exit(0)
    sender.close()
    answer = None
    timeout = _READ_TIMEOUT_S + path.stat().st_size / 2**20  # generous: a busy machine reads 100 MiB/min
    try:
        if not receiver.poll(timeout):
            os.kill(pid, signal.SIGKILL)
            raise RecordingError(path, f"reading it took longer than {timeout:.0f} s (Rerun's reader hung on it)")
        answer = receiver.recv()
    except EOFError:  # the child died before it answered
        pass
    except BaseException:  # Ctrl-C while reading: stop the child too
        os.kill(pid, signal.SIGKILL)
        raise
    finally:
        receiver.close()
        _, status = os.waitpid(pid, 0)
    if answer is None:
        log.seek(0)
        why = next((line.strip() for line in log.read().decode(errors="replace").splitlines()[::-1]
                    if line.strip() and not line.startswith((" ", "stack backtrace", "note:"))
                    and "re_log_encoding" not in line), "")
        log.close()
        died = f"signal {signal.Signals(-os.waitstatus_to_exitcode(status)).name}" \
            if os.WIFSIGNALED(status) else f"exit {os.waitstatus_to_exitcode(status)}"
        raise RecordingError(path, f"cannot be read as an .rrd recording of hsmc-mj (damaged or truncated): Rerun's "
                                   f"reader crashed on it ({died}{': ' + why[:200] if why else ''})")
    log.close()
    kind, value = answer
    if kind == "error":
        raise RecordingError(path, value)
    return value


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


def _verify(path: Path, fields: dict[str, str], arrays: dict[str, np.ndarray], events_ns) -> None:
    """The loaded rows and events (time [ns], level, text) are what was recorded: their digest,
    computed as the recorder did (``RowsDigest``, ``event_keys``), equals the stored one
    (recordings before it have none)."""
    from .meta import RowsDigest, event_keys

    if "digest" not in fields:
        return
    digest = RowsDigest()
    digest.update(arrays)
    if digest.hexdigest(event_keys(events_ns, fields.get("digest_scheme"))) != fields["digest"]:
        raise RecordingError(path, f"corrupted: its {digest.rows} rows of signals and poses (or its events) "
                                   "differ from what was recorded (digest mismatch)")


def _events_s(events_ns) -> list[tuple[float, str, str]]:
    """Events (time [ns], level, text) as a Recording gives them: time in seconds, in time order."""
    return sorted((ns / 1e9, level, text) for ns, level, text in events_ns)


def _arrays(rec: Recording, t_ns: np.ndarray) -> dict[str, np.ndarray | None]:
    """The loaded arrays the rows digest covers (``t`` as the integer nanoseconds Rerun keeps;
    the optional signals ``u_cmd`` and ``y`` where the recording has them)."""
    return dict(step=rec.step, t_ns=t_ns, x=rec.x, u=rec.u, parts=rec.parts, layers=rec.layers,
                surfaces=rec.surfaces, d=rec.d, body_pos=rec.body_pos, body_quat=rec.body_quat,
                u_cmd=getattr(rec, "u_cmd", None), y=getattr(rec, "y", None))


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

    from .rerun_recorder import ENTITY

    by_entity: dict[str, list] = {}
    static: dict[str, Any] = {}
    events = []
    for chunk in RrdReader(path).stream().to_chunks():
        ent = chunk.entity_path.lstrip("/")
        rb = chunk.to_record_batch()
        if chunk.is_static:
            static.setdefault(ent, []).append(rb)
        elif ent == ENTITY["events"]:
            t_ns = _index(rb, "sim_time")
            texts = rb.column("TextLog:text").to_pylist()
            levels = rb.column("TextLog:level").to_pylist() if "TextLog:level" in rb.schema.names else [None] * rb.num_rows
            events += [(int(ti), (lv or [""])[0], tx[0]) for ti, lv, tx in zip(t_ns, levels, texts)]
        else:
            by_entity.setdefault(ent, []).append(rb)
    fields = _rrd_fields(path, static)
    meta = parse_meta(_any_values(*static[ENTITY["meta"]]))
    scenario_yaml = static[ENTITY["scenario"]][0].column("TextDocument:text").to_pylist()[0][0]

    n = len(meta["coordinate_names"])
    # a run stopped before its first row has no signal chunk: its columns' widths come from the metadata
    empty = {ENTITY["positions"]: n, ENTITY["rates"]: n, ENTITY["u"]: 1, ENTITY["parts"]: len(meta["part_names"]),
             ENTITY["layers"]: len(meta["layer_names"]), ENTITY["surfaces"]: n, ENTITY["d"]: n}

    def series(ent: str, column: str, width: int | None = None):
        """(step, sim_time ns, values) of an entity, merged over its chunks, in step order."""
        rbs = by_entity.get(ent, [])
        if not rbs:
            return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, width or empty.get(ent, 0)))
        step = np.concatenate([_index(rb, "step") for rb in rbs])
        ns = np.concatenate([_index(rb, "sim_time") for rb in rbs])
        vals = np.concatenate([_values(rb, column, width) for rb in rbs])
        order = np.argsort(step, kind="stable")
        return step[order], ns[order], vals[order]

    step, ns, pos = series(ENTITY["positions"], "Scalars:scalars")
    cols = {k: series(ENTITY[k], "Scalars:scalars")[2] for k in ("rates", "u", "parts", "layers", "surfaces", "d")}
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
    rec = Recording(path, "rrd", meta, scenario_yaml, step, ns / 1e9, x, cols["u"][:, 0], cols["parts"],
                    cols["layers"], cols["surfaces"], cols["d"], bodies, bpos, bquat, _events_s(events), u_cmd, y)
    _verify(path, fields, _arrays(rec, ns), events)
    return rec


def _rrd_fields(path: Path, static: dict[str, list]) -> dict[str, str]:
    """The stored metadata fields of an .rrd (from its static chunks by entity), checked
    (:func:`_check_fields`) before anything is parsed."""
    from .rerun_recorder import ENTITY

    if ENTITY["meta"] not in static:
        raise RecordingError(path, f"no /{ENTITY['meta']} entity: not a recording of hsmc-mj (or damaged)")
    fields = _any_values(*static[ENTITY["meta"]])
    scenario_yaml = _scenario_text(static.get(ENTITY["scenario"]))
    _check_fields(path, fields, scenario_yaml)
    if scenario_yaml is None:  # (a recording from before the digests has no check of it)
        raise RecordingError(path, f"no /{ENTITY['scenario']} entity: damaged or incomplete")
    return fields


def _scenario_text(rbs) -> str | None:
    """The embedded scenario's YAML from the chunks of /meta/scenario (None if there are none)."""
    if not rbs:
        return None
    return rbs[0].column("TextDocument:text").to_pylist()[0][0]


def _rrd_meta(path: Path) -> tuple[dict[str, str], str | None]:
    """The stored metadata fields and scenario of an .rrd, reading only those two entities
    (a listing of a folder of long runs reads kilobytes of each, not the whole file)."""
    from rerun.chunk import RrdReader

    from .rerun_recorder import ENTITY

    wanted = [f"/{ENTITY['meta']}", f"/{ENTITY['scenario']}"]
    by_entity: dict[str, list] = {}
    try:  # through the footer's manifest: only those entities' chunks are read, not the file
        chunks = RrdReader(path).store().stream().filter(content=wanted).to_chunks()
    except Exception:  # noqa: BLE001 - a damaged manifest: read the stream itself (the digests still decide)
        chunks = RrdReader(path).stream().filter(content=wanted).to_chunks()
    for c in chunks:
        by_entity.setdefault(c.entity_path.lstrip("/"), []).append(c.to_record_batch())
    if ENTITY["meta"] not in by_entity:
        raise RecordingError(path, f"no /{ENTITY['meta']} entity: not a recording of hsmc-mj (or damaged)")
    return _any_values(*by_entity[ENTITY["meta"]]), _scenario_text(by_entity.get(ENTITY["scenario"]))


# -- .mcap ---------------------------------------------------------------------------------------
#: Footer record: opcode, length, summary start, summary offset start, summary CRC; Data End:
#: opcode, length, data section CRC (MCAP spec)
_FOOTER = struct.Struct("<BQQQI")
_DATA_END = struct.Struct("<BQI")
_CRC_BLOCK = 1 << 20


def _mcap_tail(path: Path, fh, size: int) -> tuple[int, int]:
    """Check an MCAP's end: the closing magic, the Footer and the summary CRC (the summary and
    the footer up to the CRC). Returns where the Data End record and the Footer start."""
    from mcap.opcode import Opcode

    magic = _MAGIC["mcap"]
    if size < 2 * len(magic) + _DATA_END.size + _FOOTER.size:
        raise RecordingError(path, f"truncated: {size} bytes is too short for a whole MCAP file")
    footer_at = size - len(magic) - _FOOTER.size
    fh.seek(footer_at)
    tail = fh.read(_FOOTER.size + len(magic))
    if tail[_FOOTER.size:] != magic:
        raise RecordingError(path, "truncated or damaged: the file does not end with MCAP's magic "
                                   "(its writing was cut short?)")
    opcode, length, summary_start, offsets_start, crc = _FOOTER.unpack(tail[:_FOOTER.size])
    if opcode != Opcode.FOOTER or length != _FOOTER.size - 9:
        raise RecordingError(path, "damaged: no MCAP footer before the closing magic")
    if summary_start and not len(magic) + _DATA_END.size <= summary_start <= footer_at:
        raise RecordingError(path, f"damaged: the footer's summary start {summary_start} is outside the file")
    if offsets_start and not summary_start <= offsets_start <= footer_at:
        raise RecordingError(path, f"damaged: the footer's summary offsets start {offsets_start} is outside the file")
    start = summary_start or footer_at
    if crc:
        fh.seek(start)
        got = zlib.crc32(tail[:_FOOTER.size - 4], _crc_of(fh, footer_at - start))
        if got != crc:
            raise RecordingError(path, f"corrupted: the MCAP summary CRC does not match (stored {crc:#010x}, "
                                       f"computed {got:#010x})")
    return start - _DATA_END.size, footer_at


def _crc_of(fh, length: int, crc: int = 0) -> int:
    """CRC-32 of the next ``length`` bytes of ``fh``, read in bounded blocks."""
    while length > 0:
        block = fh.read(min(length, _CRC_BLOCK))
        if not block:
            break
        crc = zlib.crc32(block, crc)
        length -= len(block)
    return crc


def _mcap_integrity(path: Path, fh, size: int) -> None:
    """Every byte of an MCAP checked before anything is decoded: the summary and footer
    (:func:`_mcap_tail`), the Data End record and the data section CRC it holds (everything
    before it: header, chunks, indexes, metadata). The chunks' own CRCs are checked as they are
    read; files whose writer stored no data section CRC (0: earlier hsmc-mj recordings) rely on
    those and on the digests."""
    from mcap.opcode import Opcode

    data_end_at, _ = _mcap_tail(path, fh, size)
    fh.seek(data_end_at)
    opcode, length, data_crc = _DATA_END.unpack(fh.read(_DATA_END.size))
    if opcode != Opcode.DATA_END or length != 4:
        raise RecordingError(path, "damaged: no MCAP Data End record before the summary")
    if data_crc:
        fh.seek(0)
        got = _crc_of(fh, data_end_at)
        if got != data_crc:
            raise RecordingError(path, f"corrupted: the MCAP data section CRC does not match (stored {data_crc:#010x}, "
                                       f"computed {got:#010x})")
    fh.seek(0)


def _mcap_records(path: Path, fh, size: int):
    """Schemas, channels, (channel id, log time, data) of every message and the metadata
    records, read in file order by the ``mcap`` library's stream reader with its CRC checks
    (chunks and data section); no record may be larger than the file, and no chunk may claim
    to inflate beyond 1024 times its size (bounded memory on a damaged file)."""
    from mcap.records import Channel, Chunk, Message, Metadata, Schema
    from mcap.stream_reader import StreamReader, breakup_chunk

    schemas, channels, messages, metadata = {}, {}, [], {}

    def take(record) -> None:
        if isinstance(record, Message):
            messages.append((record.channel_id, record.log_time, record.data))
        elif isinstance(record, Schema):
            schemas[record.id] = record
        elif isinstance(record, Channel):
            channels[record.id] = record
        elif isinstance(record, Metadata):
            metadata[record.name] = dict(record.metadata)

    for record in StreamReader(fh, validate_crcs=True, emit_chunks=True, record_size_limit=size).records:
        if isinstance(record, Chunk):
            if record.uncompressed_size > 1024 * len(record.data) + _CRC_BLOCK:
                raise RecordingError(path, f"damaged: a chunk of {len(record.data)} bytes claims to hold "
                                           f"{record.uncompressed_size}")
            for inner in breakup_chunk(record, validate_crc=True):
                take(inner)
        else:
            take(record)
    return schemas, channels, messages, metadata


def _mcap_meta(path: Path) -> tuple[dict[str, str], str | None]:
    """The stored metadata fields and scenario of an MCAP, from its summary's metadata index
    (its footer and summary CRC checked; the fields by their digest): no chunk is read."""
    from mcap.reader import make_reader

    with open(path, "rb") as fh:
        _mcap_tail(path, fh, os.fstat(fh.fileno()).st_size)
        fh.seek(0)
        found = {r.name: dict(r.metadata) for r in make_reader(fh).iter_metadata()}
    return _run_metadata(path, found)


def _run_metadata(path: Path, metadata: dict[str, dict]) -> tuple[dict[str, str], str | None]:
    if "hsmc-mj.run" not in metadata:
        raise RecordingError(path, "no hsmc-mj.run metadata record: not a recording of hsmc-mj (or damaged)")
    scenario = metadata.get("hsmc-mj.scenario", {}).get("yaml")
    return metadata["hsmc-mj.run"], scenario


def _load_mcap(path: Path) -> Recording:
    from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
    from foxglove_schemas_protobuf.Log_pb2 import Log
    from mcap_protobuf.decoder import DecoderFactory

    from .mcap_recorder import TOPICS, field_names
    from .meta import rerun_ns

    with open(path, "rb") as fh:
        size = os.fstat(fh.fileno()).st_size
        _mcap_integrity(path, fh, size)
        schemas, channels, messages, metadata = _mcap_records(path, fh, size)
    fields, scenario_yaml = _run_metadata(path, metadata)
    _check_fields(path, fields, scenario_yaml)
    meta = parse_meta(fields)

    rows = []
    topic_key = {v: k for k, v in TOPICS.items()}
    tf_msgs = []
    events = []
    decode_signals, legacy = None, False
    signals_schema = None
    messages.sort(key=lambda m: m[1])  # log-time order (stable: a row's /signals before its /tf)
    for channel_id, _, data in messages:
        channel = channels.get(channel_id)
        if channel is None:
            raise RecordingError(path, f"damaged: a message on channel {channel_id}, which the file does not define")
        key = topic_key.get(channel.topic)
        if key == "signals":
            if decode_signals is None:
                signals_schema = schemas.get(channel.schema_id)
                # protobuf hsmc_mj.Signals; recordings before it have JSON rows
                legacy = channel.message_encoding == "json"
                decode_signals = json.loads if legacy else DecoderFactory().decoder_for(channel.message_encoding, signals_schema)
                if decode_signals is None:
                    raise RecordingError(path, f"/signals has an unknown encoding {channel.message_encoding!r}")
            rows.append(decode_signals(data))
        elif key == "tf":
            tf_msgs.append(FrameTransforms.FromString(data))
        elif key == "events":
            log = Log.FromString(data)
            events.append((log.timestamp.ToNanoseconds(), Log.Level.Name(log.level), log.message))
    if signals_schema is None:  # no row: the channel's schema is the one the file defines for /signals
        for channel in channels.values():
            if channel.topic == TOPICS["signals"]:
                signals_schema = schemas.get(channel.schema_id)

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
    rec = Recording(path, "mcap", meta, scenario_yaml or "", step, t, x, u[:, 0], parts, layers, surfaces, d,
                    bodies, bpos, bquat, _events_s(events), u_cmd, y)
    # the same digest as the .rrd's: sim_time as Rerun's nanoseconds, the poses as float32
    _verify(path, fields, _arrays(rec, rerun_ns(t)), events)
    return rec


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
