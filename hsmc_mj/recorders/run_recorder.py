"""The recorder of one run: an observer that writes one file per format from the run's rows
(by a writer process reading shared memory where the platform forks, else in this process) and
seals the run's report in them when it ends."""

from __future__ import annotations

import gc
import re
import time
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import ScenarioError
from . import writer

if TYPE_CHECKING:
    from .meta import RunInfo

__all__ = ["RunRecorder", "make_recorder", "parse_kinds", "KINDS", "DEFAULT_OUT"]

KINDS = ("rrd", "mcap")
DEFAULT_OUT = Path("recordings")


def parse_kinds(spec: str) -> tuple[str, ...]:
    """``rrd,mcap`` | ``rrd`` | ``mcap`` | ``none`` -> the formats to write (ScenarioError if bad)."""
    parts = [p.strip().lower() for p in spec.split(",") if p.strip()]
    if parts == ["none"]:
        return ()
    bad = [p for p in parts if p not in KINDS]
    if bad or not parts:
        raise ScenarioError("--record", None, f"expected rrd,mcap, rrd, mcap or none; got {spec!r}")
    return tuple(k for k in KINDS if k in parts)


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name) or "run"


class RunRecorder:
    """An :class:`hsmc_mj.loop.simulation.Observer` that records the run to one file per format."""

    def __init__(self, setup, resolved: dict, out: Path, kinds: tuple[str, ...], log_every: int = 1, live=None):
        from ..base.versions import versions
        from ..controllers.base import PART_NAMES
        from ..plant.model import input_quantity, state_names
        from .buffer import SampleBuffer
        from .files import PendingFile, check_out_dir
        from .meta import RunInfo, new_run_id

        sim = setup.simulation
        self.setup = setup
        self.resolved = resolved
        self._writers: list = []  # one writer process per format, or none (written here)
        self._tried_writer = False
        self._opened = False  # in this process: the sinks are open
        self._discarded = False
        self.run_id = new_run_id()
        t = setup.scenario.timing
        self.info = RunInfo(
            scenario=setup.scenario.name, run_id=self.run_id, source=setup.source, resolved=resolved,
            seed=setup.scenario.seed, versions=versions(), state_names=state_names(setup.nominal_plant.n),
            coordinate_names=list(setup.nominal_plant.names), layer_names=list(sim.controller.layer_names),
            part_names=list(PART_NAMES), duration=float(t.duration),
            control_period=float(t.period), log_every=int(log_every),
            coordinate_kinds=list(setup.nominal_plant.kinds), input=input_quantity(sim.model),
        )
        out = check_out_dir(out, setup.source) if kinds else out  # a stream alone writes no file
        stem = f"{_safe(self.info.scenario)}-{self.run_id}"
        # the temporary files, now (the sinks that write them are made where they write); live,
        # the .rrd's stream is teed to the viewer (hsmc_mj.viewing.live), with --record none
        # an .rrd sink without a file (None) streams alone
        self.live = live
        self.files: list[tuple[str, PendingFile | None]] = []
        self.sinks: list = []
        #: (t, level, text) entries added to the run's /events when it ends (the viewer's pushes)
        self.extra_events: list[tuple[float, str, str]] = []
        try:
            for kind in kinds:
                self.files.append((kind, PendingFile(out / f"{stem}.{kind}", setup.source)))
            if live is not None and "rrd" not in kinds:
                self.files.append(("rrd", None))
        except BaseException:
            self.discard()
            raise
        self.buffer = SampleBuffer.of(sim, log_every)
        self.paths: list[Path] = []
        self.info.scenario_yaml  # formatted once, here, before any writer process copies it
        # the loop copies the body poses into the rows (the writers read them there), and the
        # run's rows go to shared memory, read by the writers
        bodies, shared = _pose_bodies(sim), None
        if writer.available():
            try:
                shared = writer.shared_trajectory(sim.trajectory, bodies)
            except OSError:  # no shared memory file of that size (a file-size limit): written here
                pass
        if shared is not None:
            sim.trajectory = shared
        elif bodies:
            sim.trajectory = sim.trajectory.with_poses(bodies)

    # -- Observer ------------------------------------------------------------------------------
    def start(self, sim) -> None:
        self._t0 = time.perf_counter()
        self._start_writer(sim, sim.trajectory)

    def _start_writer(self, sim, trajectory) -> None:
        if (not self._writers and not self._tried_writer and writer.available()
                and getattr(trajectory, "_fd", None) is not None):
            self._tried_writer = True
            try:
                for kind, pending in self.files:
                    job = {"buffer": self.buffer, "info": self.info, "file": pending, "source": self.setup.source,
                           "live": self.live if kind == "rrd" else None}
                    self._writers.append(writer.Writer(kind, job, trajectory))
            except OSError:  # no process to spare: write in this process when the run ends
                for w in self._writers:
                    w.abort()
                self._writers = []

    #: the recorder reads the trajectory as it fills or when the run ends: nothing per step
    per_step = False

    def control_step(self, sim, row: int) -> None:
        pass

    def window_full(self, sim, start: int, stop: int) -> None:
        """A run that keeps a window: rows start..stop-1 leave the block; record them now."""
        if self._discarded:
            return
        if self._writers:
            try:
                for w in self._writers:  # side by side
                    w.take(stop)
                for w in self._writers:
                    w.taken()
            except RuntimeError as exc:
                self.discard()
                raise ScenarioError(self.setup.source, "--out", str(exc)) from None
            return
        try:
            self._append_here(sim, sim.trajectory, start, stop)
        except BaseException as exc:
            self.discard()
            if isinstance(exc, OSError):
                raise ScenarioError(self.setup.source, "--out", f"writing the recordings failed: {exc}") from None
            raise

    def finish(self, sim, result) -> None:
        """The run ended: seal its report (judged once, :func:`hsmc_mj.scenario.runner.judge`:
        the report the run returns is this one) in the files, so the verdict is in them even
        if the process dies afterwards."""
        if self._discarded:  # a failed write already ended this recording
            return
        from ..scenario.runner import judge

        self.seal(sim, judge(self.setup, self.resolved, result))

    def seal(self, sim, report) -> None:
        """Write the last rows and ``report``'s outcome, metrics and expectations, then give
        every file its name (a failed write discards them all: a ScenarioError naming --out)."""
        if self._discarded:
            return
        from .meta import events_from_metrics

        info, setup, result = self.info, self.setup, report.result
        info.wall_time = time.perf_counter() - getattr(self, "_t0", time.perf_counter())
        info.metrics, info.expectations, info.passed = report.metrics, report.expectations, report.passed
        info.status, info.reason, info.end_time = result.status, result.reason, float(result.end_time)
        events = events_from_metrics(info, setup.tolerances) + self.extra_events
        trajectory = result.trajectory
        length = trajectory.base + trajectory.length  # rows of the whole run
        try:
            # rows that came without a run (an environment's episode) are written by a writer
            # all the same, so this process never opens a recording stream itself
            self._start_writer(sim, trajectory)
            if self._writers:
                try:
                    for w in self._writers:  # every writer closes its file, side by side
                        w.end(length, info, events)
                    for w in self._writers:
                        w.closed()
                except RuntimeError as exc:
                    raise ScenarioError(setup.source, "--out", str(exc)) from None
                self._writers = []
                try:  # every file is complete: now they get their names
                    self.paths.extend(pending.commit() for _, pending in self.files if pending is not None)
                except OSError as exc:
                    raise ScenarioError(setup.source, "--out", f"writing the recordings failed: {exc}") from None
            else:
                try:
                    self._write_here(sim, trajectory, length, info, events)
                except OSError as exc:
                    raise ScenarioError(setup.source, "--out", f"writing the recordings failed: {exc}") from None
        except BaseException:
            self.discard()
            raise
        finally:
            writer.release(sim.trajectory)

    def _append_here(self, sim, trajectory, start: int, stop: int, end_time: float | None = None) -> None:
        # writing allocates many short-lived objects (rows, messages) and no cycles: the cyclic
        # garbage collector would only walk the whole heap again and again meanwhile
        gc_was_enabled = gc.isenabled()
        gc.disable()
        try:
            if not self._opened:
                self.sinks = writer.make_sinks(self.files, self.setup.source, self.live)
                for sink in self.sinks:
                    sink.open(sim, self.info)
                self._opened = True
            for rows in self.buffer.batches(trajectory, start, stop, trajectory.base, end_time):
                for sink in self.sinks:
                    sink.append(rows)
        finally:
            if gc_was_enabled:
                gc.enable()

    def _write_here(self, sim, trajectory, length: int, info: RunInfo, events) -> None:
        self._append_here(sim, trajectory, trajectory.base, length, info.end_time)
        self.paths.extend(writer.close_sinks(self.sinks, info, events))

    def discard(self) -> None:
        """Remove any temporary file (a run that never finished leaves nothing behind)."""
        self._discarded = True
        for w in self._writers:
            w.abort()
        self._writers = []
        if getattr(self, "setup", None) is not None:
            writer.release(self.setup.simulation.trajectory)
        for sink in self.sinks:
            sink.discard()
        for _, pending in getattr(self, "files", ()):
            if pending is not None:
                pending.discard()


def _pose_bodies(sim) -> int:
    """The moving bodies whose poses the run's rows hold: all of them, or none where the
    wider rows would take more memory than a run may hold (then the writers compute them)."""
    from ..loop.columns import Layout
    from ..scenario.build import trajectory_limit

    traj, bodies = sim.trajectory, sim.model.nbody - 1
    width = Layout(traj.n, traj.n_layers, traj.extras, bodies).width
    return bodies if traj.block.shape[0] * width * 8 <= trajectory_limit() else 0


def make_recorder(setup, resolved: dict, out: Path | str = DEFAULT_OUT, kinds: tuple[str, ...] = KINDS,
                  log_every: int = 1, live=None) -> RunRecorder | None:
    """Attach a recorder to ``setup.simulation`` (None, and nothing attached, if ``kinds`` is
    empty and nothing is streamed). ``live``: a :class:`.live.Live` the .rrd is streamed to."""
    if log_every < 1:
        raise ScenarioError("--log-every", None, f"expected a whole number >= 1, got {log_every}")
    if not kinds and live is None:
        return None
    rec = RunRecorder(setup, resolved, Path(out), tuple(kinds), log_every, live)
    setup.simulation.observers.append(rec)
    return rec
