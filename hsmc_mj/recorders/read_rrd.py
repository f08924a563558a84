"""Reading an .rrd recording (``rerun.chunk.RrdReader``: rerun-sdk 0.41 has no
``rerun.dataframe``), in a forked child where the platform forks (:func:`isolated`: Rerun's
decoder may abort the process on a damaged file), and its default blueprint's views."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import RecordingError
from .recording import Recording, _arrays, _check_fields, _events_s, _reader_errors, _verify, parse_meta

__all__ = ["load_rrd", "read_rrd_meta", "blueprint_views"]


def load_rrd(path: Path) -> Recording:
    """The .rrd at ``path`` (checked by :func:`hsmc_mj.recorders.readback.check_file`), verified."""
    return _isolated(path, _load_rrd)


def read_rrd_meta(path: Path) -> dict[str, Any]:
    """Only the .rrd's metadata, checked against its digest."""
    return _isolated(path, _read_rrd_meta)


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
        _answer(path, read, receiver, sender, log)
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
        raise _crashed(path, log, status)
    log.close()
    kind, value = answer
    if kind == "error":
        raise RecordingError(path, value)
    return value


def _answer(path: Path, read, receiver, sender, log) -> None:
    """In the forked child: read, send back ("ok", result) or ("error", detail), and exit
    without running the parent's cleanup."""
    import faulthandler
    import signal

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


def _crashed(path: Path, log, status: int) -> RecordingError:
    """The error for a child that died before it answered: its signal or exit code, and the
    last line Rerun's panic left on its stderr (``log``)."""
    import signal

    log.seek(0)
    why = next((line.strip() for line in log.read().decode(errors="replace").splitlines()[::-1]
                if line.strip() and not line.startswith((" ", "stack backtrace", "note:"))
                and "re_log_encoding" not in line), "")
    log.close()
    died = f"signal {signal.Signals(-os.waitstatus_to_exitcode(status)).name}" \
        if os.WIFSIGNALED(status) else f"exit {os.waitstatus_to_exitcode(status)}"
    return RecordingError(path, f"cannot be read as an .rrd recording of hsmc-mj (damaged or truncated): Rerun's "
                                f"reader crashed on it ({died}{': ' + why[:200] if why else ''})")


def _read_rrd_meta(path: Path) -> dict[str, Any]:
    fields, scenario_yaml = _rrd_meta(path)
    _check_fields(path, fields, scenario_yaml)
    return parse_meta(fields)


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


def _chunks(path: Path) -> tuple[dict[str, list], dict[str, list], list]:
    """The .rrd's chunks as record batches: the temporal ones by entity, the static ones by
    entity, and the /events as (time [ns], level, text)."""
    from rerun.chunk import RrdReader

    from .rerun_entities import ENTITY

    by_entity: dict[str, list] = {}
    static: dict[str, list] = {}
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
    return by_entity, static, events


def _load_rrd(path: Path) -> Recording:
    from .rerun_entities import ENTITY, coordinate_entity

    by_entity, static, events = _chunks(path)
    fields = _rrd_fields(path, static)
    meta = parse_meta(_any_values(*static[ENTITY["meta"]]))
    scenario_yaml = static[ENTITY["scenario"]][0].column("TextDocument:text").to_pylist()[0][0]

    n = len(meta["coordinate_names"])
    # a run stopped before its first row has no signal chunk: its columns' widths come from the metadata
    empty = {ENTITY["u"]: 1, ENTITY["parts"]: len(meta["part_names"]),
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

    def coordinates(key: str):
        """:func:`series` of a state entity: its child per coordinate side by side (a recording
        from before :data:`.rerun_entities.PER_COORDINATE`: the one entity of n columns)."""
        if ENTITY[key] in by_entity:
            return series(ENTITY[key], "Scalars:scalars", n)
        each = [series(coordinate_entity(key, i), "Scalars:scalars", 1) for i in range(n)]
        return each[0][0], each[0][1], np.hstack([values for _, _, values in each])

    step, ns, pos = coordinates("positions")
    cols = {k: series(ENTITY[k], "Scalars:scalars")[2] for k in ("u", "parts", "layers", "surfaces", "d")}
    x = np.zeros((step.size, 2 * n))
    x[:, 0::2], x[:, 1::2] = pos, coordinates("rates")[2]
    # a run with an actuator chain / sensors has these entities (their series names are static)
    present = lambda ent: ent in static or ent in by_entity  # noqa: E731
    u_cmd = series(ENTITY["u_cmd"], "Scalars:scalars", 1)[2][:, 0] if present(ENTITY["u_cmd"]) else None
    y = None
    if present(ENTITY["y_positions"]) or present(coordinate_entity("y_positions", 0)):
        y = np.zeros((step.size, 2 * n))
        y[:, 0::2] = coordinates("y_positions")[2]
        y[:, 1::2] = coordinates("y_rates")[2]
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
    _verify(path, fields, _arrays(rec, ns), events, rec.body_names)
    return rec


def _rrd_fields(path: Path, static: dict[str, list]) -> dict[str, str]:
    """The stored metadata fields of an .rrd (from its static chunks by entity), checked
    (:func:`_check_fields`) before anything is parsed."""
    from .rerun_entities import ENTITY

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

    from .rerun_entities import ENTITY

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
