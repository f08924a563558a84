"""The Rerun (.rrd) recording of a run: 3D bodies, time series, events, blueprint, metadata.

Everything time-varying is sent with ``send_columns`` from the run's buffers in one call per
entity (logging one ``rr.log`` per step is about 100x slower). A dedicated
:class:`rerun.RecordingStream` writes to a temporary file that is published once complete.
Rerun's file sink only logs a failed write, so it writes into a pipe whose bytes this sink
copies to the file (:mod:`.pipe_file`): a failed write (a full disk, a file-size limit) is an
OSError like any other, and the recording fails instead of leaving a truncated file.
"""

from __future__ import annotations

import atexit
import threading
import time
from datetime import timedelta
from pathlib import Path

import numpy as np
import rerun as rr

from .buffer import LoggedRows
from . import pipe_file
from .files import PendingFile
from .geometry import Geom, PLANE_HALF_SIZE, body_names, model_geoms
from .. import palette
from ..base.net import reachable
from . import meta
from .meta import DIGEST_KEYS, RowsDigest, RunInfo, sealed_fields
from .rerun_blueprint import blueprint
from .rerun_entities import ENTITY, PER_COORDINATE, coordinate_entity


__all__ = ["RrdSink", "APPLICATION_ID", "ENTITY"]

APPLICATION_ID = "hsmc-mj"
#: rows are sent in few large send_columns calls: each costs 0.2-0.5 ms whatever its length
#: (about 0.1 us per row on top), so rows wait until SEND_ROWS have come, or until the writer
#: is idle with at least IDLE_SEND_ROWS waiting, or the end
SEND_ROWS = 16384
IDLE_SEND_ROWS = 1024
#: streamed live (hsmc_mj.viewing.live), the viewer's rows go in batches: every LIVE_SEND_S of
#: wall time once LIVE_MIN_ROWS wait, at the latest every LIVE_MAX_WAIT_S, and at once when
#: LIVE_SEND_ROWS wait (faster than real time). Each batch is a chunk per entity (~1 kB of its
#: own beyond the rows'), so the cadence is what the streamed size costs beyond the file's; the
#: latency a viewer sees is about the cadence plus FLUSH_TICK (bench/live_latency.py, docs/viewing.md)
LIVE_SEND_S = 0.1
LIVE_MIN_ROWS = 64
LIVE_MAX_WAIT_S = 0.25
LIVE_SEND_ROWS = 4096
#: how often Rerun's batcher passes what was sent to the file's encoder
FLUSH_TICK = timedelta(milliseconds=20)
#: how long closing waits for the last bytes to reach the file [s]
CLOSE_WAIT_S = 600.0
#: how an .rrd stream ends (rerun-sdk 0.41): the footer's magic and version
FOOTER_END = b"RRF2FOOT\x01\x00\x00\x00"
#: how long the end of the process waits for streams dropped unreachable to let go [s]: Rerun
#: 0.41 gives an unreachable gRPC target 5 s at connect and 5 s more at disconnect
DROPPED_WAIT_S = 12.0
#: the fields of ``meta/run`` known only when the run has ended (logged then; the rest at once)
OUTCOME_FIELDS = ("status", "reason", "passed", "end_time", "wall_time", "metrics", "expectations", "digest_scheme")



def _sim_time(t: np.ndarray) -> rr.TimeColumn:
    """The ``sim_time`` timeline at the times ``t`` [s], as the nanoseconds the digest seals
    (:func:`.meta.rerun_ns`: the nearest ones; Rerun's own conversion of seconds truncates)."""
    return rr.TimeColumn("sim_time", duration=meta.rerun_ns(t, meta.DIGEST_SCHEME).astype("timedelta64[ns]"))


def _rgba8(rgba: np.ndarray) -> list[int]:
    return [int(round(255 * float(c))) for c in np.clip(rgba, 0, 1)]


def _xyzw(wxyz: np.ndarray) -> np.ndarray:
    return np.asarray(wxyz)[..., [1, 2, 3, 0]]


def _log_geom(rec: rr.RecordingStream, path: str, g: Geom) -> None:
    """One geom as a static entity under its body, placed by its own static local transform."""
    rec.log(path, rr.Transform3D(translation=g.pos, quaternion=_xyzw(g.quat)), static=True)
    color = [_rgba8(g.rgba)]
    s = g.size
    if g.kind == "box":
        shape = rr.Boxes3D(half_sizes=[s[:3]], colors=color, fill_mode="solid")
    elif g.kind == "plane":
        hx, hy = (s[0] or PLANE_HALF_SIZE), (s[1] or PLANE_HALF_SIZE)
        shape = rr.Boxes3D(half_sizes=[[hx, hy, 1e-4]], colors=color, fill_mode="solid")
    elif g.kind == "capsule":  # Rerun's capsule runs from the origin along +z; MuJoCo's is centred
        shape = rr.Capsules3D(lengths=[2 * s[1]], radii=[s[0]], translations=[[0, 0, -s[1]]], colors=color,
                              fill_mode="solid")
    elif g.kind == "cylinder":
        shape = rr.Cylinders3D(lengths=[2 * s[1]], radii=[s[0]], colors=color, fill_mode="solid")
    elif g.kind == "sphere":
        shape = rr.Ellipsoids3D(half_sizes=[[s[0]] * 3], colors=color, fill_mode="solid")
    elif g.kind == "ellipsoid":
        shape = rr.Ellipsoids3D(half_sizes=[s[:3]], colors=color, fill_mode="solid")
    else:  # mesh
        shape = rr.Mesh3D(vertex_positions=g.vertices, triangle_indices=g.faces, albedo_factor=color[0])
    rec.log(path, shape, static=True)


def _check_footer(path: Path) -> None:
    """OSError unless the file ends as a whole .rrd stream does (Rerun's file sink wrote it)."""
    with open(path, "rb") as fh:
        fh.seek(0, 2)
        size = fh.tell()
        fh.seek(max(0, size - len(FOOTER_END)))
        if fh.read() != FOOTER_END:
            raise OSError(f"Rerun's file sink left {path} incomplete ({size} bytes, no footer): a write failed")


def has_pushes(info: RunInfo) -> bool:
    """Whether the run may have pushes to show: the scenario's timed ones, or the viewer's of a
    run in MuJoCo's viewer. The .rrd's layout is written before the run, so a run without
    either gets no pushes panel (it was an empty one on every such run, as the plot's was)."""
    from ..analysis.pushes import scenario_pushes

    return info.interactive or bool(scenario_pushes(info.resolved, float(info.duration)))


def _colors(key: str, info: RunInfo) -> list[str]:
    """Each series' colour in the one palette (:mod:`hsmc_mj.palette`), by entity key."""
    n = len(info.coordinate_names)
    if key in ("positions", "rates", "y_positions", "y_rates"):
        return [palette.state_color(i) for i in range(n)]
    if key in ("u", "u_cmd"):
        return [palette.force_color(key)]
    if key == "parts":
        return [palette.force_color(p, j) for j, p in enumerate(info.part_names)]
    if key == "layers":
        return [palette.layer_color(i) for i in range(len(info.layer_names))]
    if key == "surfaces":
        return [palette.surface_color(i) for i in range(n)]
    if key == "d":
        return [palette.disturbance_color(i) for i in range(n)]
    return [palette.push_color(i) for i in range(n)]


def _entities(key: str, width: int) -> list[tuple[str, slice]]:
    """Where the ``width`` series of ``ENTITY[key]`` go, with their columns (a slice: each
    batch's values are sent as views, not copies): a child entity per coordinate for the state
    and the measured state (:data:`.rerun_entities.PER_COORDINATE`), the one entity otherwise."""
    if key in PER_COORDINATE:
        return [(coordinate_entity(key, i), slice(i, i + 1)) for i in range(width)]
    return [(ENTITY[key], slice(0, width))]


#: live streams let go in the background (:func:`_let_go`), and their connects still trying
_letting_go: list[threading.Thread] = []


def _in_background(target, name: str) -> threading.Thread:
    """Run ``target`` (a call into Rerun that may wait seconds on a viewer) on a daemon thread."""
    thread = threading.Thread(target=target, name=name, daemon=True)
    thread.start()
    _letting_go.append(thread)
    return thread


def _let_go(rec: rr.RecordingStream) -> None:
    """Drop a live stream whose viewer cannot be reached: Rerun's ``disconnect`` would wait 5 s
    for a last connection attempt, which the user would wait for after the run (the file is
    finished without it). A writer process ends with ``os._exit``, which ends the thread; a
    recording written in the run's own process waits for it at exit (:func:`_wait_let_go`)."""
    _in_background(rec.disconnect, "hsmc-mj: dropping an unreachable live stream")


@atexit.register  # registered after Rerun's own shutdown (imported above): runs before it
def _wait_let_go() -> None:
    # an interpreter that ends while Rerun's threads wait on a connection aborts (SIGABRT)
    deadline = time.monotonic() + DROPPED_WAIT_S
    for thread in _letting_go:
        thread.join(max(0.0, deadline - time.monotonic()))


class _Channel:
    """One recording stream (the file's, or the live viewer's) and the rows waiting for it:
    sent once ``rows`` have come, or (live) once ``every`` seconds have passed since the last
    send with ``min_rows`` waiting, or ``max_wait`` seconds with any."""

    def __init__(self, rec: rr.RecordingStream, rows: int, every: float | None, min_rows: int = 1,
                 max_wait: float | None = None):
        self.rec, self.rows, self.every, self.min_rows, self.max_wait = rec, rows, every, min_rows, max_wait
        self.pending: list[LoggedRows] = []
        self.pending_rows = 0
        self.sent_at = time.monotonic()

    def add(self, rows: LoggedRows) -> None:
        if rows.length:
            self.pending.append(rows)
            self.pending_rows += rows.length

    def due(self, now: float) -> bool:
        if self.pending_rows >= self.rows:
            return True
        if self.every is None or self.pending_rows == 0:
            return False
        waited = now - self.sent_at
        return (waited >= self.every and self.pending_rows >= self.min_rows) or waited >= self.max_wait

    def idle_due(self, now: float) -> bool:
        return self.due(now) or (self.every is None and self.pending_rows >= IDLE_SEND_ROWS)

    def send(self, signals, now: float) -> None:
        if self.pending:
            signals(self.rec, LoggedRows.concatenate(self.pending))
        self.pending, self.pending_rows, self.sent_at = [], 0, now


class RrdSink:
    """Writes ``<out>/<scenario>-<run id>.rrd``: :meth:`open` (static data, blueprint), then
    :meth:`append` for each batch of logged rows, then :meth:`close` (the outcome)."""

    suffix = ".rrd"
    #: rows a writer process takes at once when it is behind: a file's send (no batches joined)
    take_rows = SEND_ROWS

    def __init__(self, final: Path | None, source: str, file: PendingFile | None = None, live=None):
        # live: a :class:`.live.Live` target the recording is streamed to as well; neither a
        # final path nor a file: only the stream (``--record none``)
        self.file = file if file is not None else PendingFile(final, source) if final is not None else None
        self.live = live
        if live is not None:
            self.batch_rows = 1  # the writer process hands over rows as soon as they come
        self.rec: rr.RecordingStream | None = None  # the file's stream (or the live one, without a file)
        self._channels: list[_Channel] = []
        self._pipe: pipe_file.PipeFile | None = None
        self._closing = False
        self._connecting: threading.Thread | None = None  # a connect to a viewer not there yet
        self.digest = RowsDigest()  # of the rows as appended, stored with the outcome

    def open(self, sim, info: RunInfo) -> None:
        """Static data and blueprint (``sim``: anything with the stepped ``model`` and the
        ``trajectory``'s ``extras``). Live, the viewer gets a recording stream of its own (same
        recording id, same data, rows every LIVE_SEND_S): the file's stream sends its rows in
        chunks of thousands as a plain run's does, so the file is the same as without a viewer."""
        self.extras = tuple(sim.trajectory.extras)
        kinds = palette.kinds_of(info.coordinate_names, info.coordinate_kinds)
        default = blueprint(info.layer_names, self.extras, model=sim.model, coordinate_names=info.coordinate_names,
                            d_units=palette.disturbance_units(info.resolved, kinds), coordinate_kinds=kinds,
                            u=info.input, pushes=has_pushes(info))
        if self.file is not None:
            rec = self._stream(info)
            if pipe_file.available():
                self._pipe = pipe_file.PipeFile(self.file.tmp)
                rec.save(self._pipe.path, default_blueprint=default)
                self._pipe.opened()
            else:  # no pipe by name: Rerun writes the file itself (close checks that it ends whole)
                rec.save(self.file.tmp, default_blueprint=default)
            self._channels.append(_Channel(rec, SEND_ROWS, None))
        if self.live is not None:  # hsmc_mj.viewing.live
            rec = self._stream(info)
            if reachable(self.live.url):
                rec.connect_grpc(self.live.url, default_blueprint=default)
            else:  # Rerun's connect waits up to 5 s for a viewer: meanwhile the stream buffers what is logged
                self._connecting = _in_background(lambda: rec.connect_grpc(self.live.url, default_blueprint=default),
                                                  "hsmc-mj: connecting the live stream")
            self._channels.append(_Channel(rec, LIVE_SEND_ROWS, LIVE_SEND_S, LIVE_MIN_ROWS, LIVE_MAX_WAIT_S))
        self.rec = self._channels[0].rec
        for ch in self._channels:
            ch.rec.send_recording_name(f"{info.scenario} {info.run_id}")
            self._static(ch.rec, sim, info, self.extras)

    @staticmethod
    def _stream(info: RunInfo) -> rr.RecordingStream:
        # the batcher hands chunks to the sink's encoder every FLUSH_TICK rather than every
        # 200 ms (its default), so that little is left to encode when the run ends
        batcher = rr.ChunkBatcherConfig(flush_tick=FLUSH_TICK)
        return rr.RecordingStream(APPLICATION_ID, recording_id=info.run_id, send_properties=True,
                                  batcher_config=batcher)

    def append(self, rows: LoggedRows) -> None:
        if self._pipe is not None and self._pipe.error is not None:  # the file failed: stop now
            raise self._pipe.error
        self.digest.update_rows(rows)  # the rows in order: batched or not, the one-shot digest
        now = time.monotonic()
        for ch in self._channels:
            ch.add(rows)
            if ch.due(now):
                ch.send(self._signals, now)

    def begin_close(self, info: RunInfo, events: list[tuple[float, str, str]]) -> None:
        """Send the last rows and the outcome; Rerun's own threads encode them while the
        caller does other work (the other sinks' closing) before :meth:`close`."""
        if self._closing:
            return
        self._closing = True
        # the outcome, sealed: .rrd has no checksum of its own, readback verifies these digests
        fields = sealed_fields(info, self.digest, events)
        for ch in self._channels:
            rec = ch.rec
            ch.send(self._signals, time.monotonic())
            rec.log(ENTITY["meta"], rr.AnyValues(**{k: fields[k] for k in OUTCOME_FIELDS + DIGEST_KEYS if k in fields}),
                    static=True)
            rec.send_property("run", rr.AnyValues(scenario=info.scenario, run_id=info.run_id, status=info.status,
                                                  passed=str(info.passed), seed=str(info.seed)))
            self._events(rec, info, events)
            self._pushes(rec, info)

    def close(self, info: RunInfo, events: list[tuple[float, str, str]]) -> None:
        """Finish the file: the outcome, every pending chunk, the footer (OSError if a write fails)."""
        try:
            self.begin_close(info, events)
        finally:  # disconnecting flushes every pending chunk and ends the stream with its footer
            self._disconnect()
        if self._pipe is not None:
            pipe, self._pipe = self._pipe, None
            pipe.finish(CLOSE_WAIT_S)
        elif self.file is not None:
            _check_footer(self.file.tmp)

    def _disconnect(self) -> None:
        # the live stream last: the file's footer does not wait for a slow viewer's connection.
        # A viewer that is there gets every pending chunk; one that is not (it never came, or
        # went away) is not waited for (_let_go)
        live = self._channels[-1].rec if self.live is not None and self._channels else None  # the viewer's: last
        for ch in self._channels:
            if ch.rec is not live:
                ch.rec.disconnect()
            elif reachable(self.live.url):
                if self._connecting is not None:  # it came while Rerun was still trying: connected soon
                    self._connecting.join()
                ch.rec.disconnect()
            else:
                _let_go(ch.rec)
        self._channels, self.rec, self._connecting = [], None, None

    def publish(self) -> Path | None:
        """Give the finished file its name (after :meth:`close`); None for a stream alone."""
        return self.file.commit() if self.file is not None else None

    def idle(self) -> None:
        """The writer has nothing else to do: send what is pending now rather than at the end
        (the file's rows once IDLE_SEND_ROWS wait, the stream's at its cadence)."""
        now = time.monotonic()
        for ch in self._channels:
            if ch.idle_due(now):
                ch.send(self._signals, now)

    def discard(self) -> None:
        self._disconnect()
        if self._pipe is not None:
            pipe, self._pipe = self._pipe, None
            pipe.abort()
        if self.file is not None:
            self.file.discard()

    # -- parts of the file -------------------------------------------------------------------
    @staticmethod
    def _static(rec: rr.RecordingStream, sim, info: RunInfo, extras: tuple[str, ...] = ()) -> None:
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        if sim.model is not None:  # None: a recording rewritten without its model (poses only)
            names = body_names(sim.model)
            for g in model_geoms(sim.model):
                base = "world" if g.body == 0 else f"world/{names[g.body]}"
                _log_geom(rec, f"{base}/geoms/{g.name}", g)
        rec.log(ENTITY["scenario"], rr.TextDocument(info.scenario_yaml, media_type="text/plain"), static=True)
        fields = info.fields()
        rec.log(ENTITY["meta"], rr.AnyValues(**{k: v for k, v in fields.items() if k not in OUTCOME_FIELDS}), static=True)
        n = len(info.coordinate_names)
        series = {
            "positions": [f"{info.state_names[2 * i]} {info.coordinate_names[i]}" for i in range(n)],
            "rates": [f"{info.state_names[2 * i + 1]} {info.coordinate_names[i]} rate" for i in range(n)],
            "u": ["u"],
            "parts": [f"u_{p}" for p in info.part_names],
            "layers": list(info.layer_names),
            "surfaces": [f"s{i + 1} ({info.coordinate_names[i]})" for i in range(n)],
            "d": [f"d{i + 1}" for i in range(n)],
        }
        if "u_cmd" in extras:
            series["u_cmd"] = ["u_cmd (commanded)"]
        if "y" in extras:
            series["y_positions"] = [f"y{2 * i + 1} {info.coordinate_names[i]} (measured)" for i in range(n)]
            series["y_rates"] = [f"y{2 * i + 2} {info.coordinate_names[i]} rate (measured)" for i in range(n)]
        for key, labels in series.items():
            colors = [palette.rgb(c) for c in _colors(key, info)]
            # zoomed out, the envelope (min and max under each pixel) rather than the average: the
            # one-step 292.7 N first force (Fig. 4) and a surface's or state's peak show at full height
            for entity, cols in _entities(key, len(labels)):
                rec.log(entity, rr.SeriesLines(names=labels[cols], colors=colors[cols], aggregation_policy="MinMax"),
                        static=True)

    @staticmethod
    def _signals(rec: rr.RecordingStream, buf: LoggedRows) -> None:
        k = buf.length
        if k == 0:
            return
        times = [
            rr.TimeColumn("step", sequence=buf.column("step")),
            _sim_time(buf.column("t")),
        ]
        x = buf.column("x")
        columns = {
            "positions": x[:, 0::2], "rates": x[:, 1::2], "u": buf.column("u")[:, None],
            "parts": buf.column("parts"), "layers": buf.column("layers"),
            "surfaces": buf.column("surfaces"), "d": buf.column("d"),
        }
        if buf.has("u_cmd"):
            columns["u_cmd"] = buf.column("u_cmd")[:, None]
        if buf.has("y"):
            y = buf.column("y")
            columns["y_positions"], columns["y_rates"] = y[:, 0::2], y[:, 1::2]
        for key, values in columns.items():
            for entity, cols in _entities(key, values.shape[1]):
                rec.send_columns(entity, indexes=times, columns=rr.Scalars.columns(scalars=values[:, cols]))
        # world-frame body poses: each body entity is a child of "world", not of its parent body
        for j, name in enumerate(buf.body_names):
            rec.send_columns(
                f"world/{name}", indexes=times,
                columns=rr.Transform3D.columns(translation=buf.column("xpos")[:, j], quaternion=_xyzw(buf.column("xquat")[:, j])),
            )

    @staticmethod
    def _pushes(rec: rr.RecordingStream, info: RunInfo) -> None:
        """The interactive viewer's pushes (``info.push_series``: times, generalized forces in
        the paper's coordinates), if the run had any (:mod:`hsmc_mj.loop.interactive`), and the
        scenario's timed pushes (|F| [N], a step each: :mod:`hsmc_mj.analysis.pushes`)."""
        from ..analysis.pushes import scenario_pushes

        def send(entity, t, values):
            times = [_sim_time(t),
                     rr.TimeColumn("step", sequence=np.rint(t / info.control_period).astype(np.int64))]
            rec.send_columns(entity, indexes=times, columns=rr.Scalars.columns(scalars=values))

        series = getattr(info, "push_series", None)
        if series is not None:
            t, tau = series
            rec.log(ENTITY["push"], rr.SeriesLines(names=[f"viewer push on {c}" for c in info.coordinate_names],
                                                   colors=[palette.rgb(c) for c in _colors("push", info)],
                                                   aggregation_policy="MinMax", interpolation_mode="StepAfter"),
                    static=True)
            send(ENTITY["push"], t, tau)
        timed = scenario_pushes(info.resolved, float(info.end_time))
        if timed:
            rec.log(ENTITY["push_scenario"], rr.SeriesLines(names=["scenario push |F|"], colors=[palette.rgb(palette.push_color(None))],
                                                            aggregation_policy="MinMax", interpolation_mode="StepAfter"),
                    static=True)
            t = np.array([0.0] + [v for p in timed for v in (p.t0, p.t1)])
            f = np.array([0.0] + [v for p in timed for v in (p.force, 0.0)])
            order = np.argsort(t, kind="stable")
            send(ENTITY["push_scenario"], t[order], f[order][:, None])

    @staticmethod
    def _events(rec: rr.RecordingStream, info: RunInfo, events: list[tuple[float, str, str]]) -> None:
        if not events:
            return
        t = np.array([e[0] for e in events])
        times = [_sim_time(t),
                 rr.TimeColumn("step", sequence=np.rint(t / info.control_period).astype(np.int64))]
        rec.send_columns(ENTITY["events"], indexes=times,
                         columns=rr.TextLog.columns(text=[e[2] for e in events], level=[e[1] for e in events]))
