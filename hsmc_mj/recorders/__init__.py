"""Recordings of runs: Rerun (.rrd) and MCAP files written from the same buffered rows.

:func:`make_recorder` builds one :class:`RunRecorder` observer for a prepared run; it creates
the (temporary) output files at once, so an unwritable folder is an error before the
simulation starts. The observer buffers every ``log_every``-th control step and, when the run
ends (completed, diverged, failed or interrupted), computes the run's metrics and
expectations exactly as the runner does and writes each file.
"""

from __future__ import annotations

import gc
import re
import time
from pathlib import Path

from ..controllers.base import PART_NAMES
from ..errors import ScenarioError
from ..expectations import evaluate
from ..metrics import compute_metrics
from ..plant import state_names
from ..runner import versions
from .buffer import SampleBuffer
from .files import check_out_dir
from .meta import RunInfo, events_from_metrics, new_run_id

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
    """An :class:`hsmc_mj.simulation.Observer` that records the run to one file per format."""

    def __init__(self, setup, resolved: dict, out: Path, kinds: tuple[str, ...], log_every: int = 1):
        from .mcap_recorder import McapSink
        from .rerun_recorder import RrdSink

        sim = setup.simulation
        self.setup = setup
        self.run_id = new_run_id()
        t = setup.scenario.timing
        self.info = RunInfo(
            scenario=setup.scenario.name, run_id=self.run_id, source=setup.source, resolved=resolved,
            seed=setup.scenario.seed, versions=versions(), state_names=state_names(setup.plant.n),
            coordinate_names=list(setup.plant.names), layer_names=list(sim.controller.layer_names),
            part_names=list(PART_NAMES), duration=float(t.duration),
            control_period=float(t.control_every * t.timestep), log_every=int(log_every),
        )
        out = check_out_dir(out, setup.source)
        stem = f"{_safe(self.info.scenario)}-{self.run_id}"
        sinks = {"rrd": RrdSink, "mcap": McapSink}
        self.sinks = []
        try:
            for kind in kinds:
                self.sinks.append(sinks[kind](out / f"{stem}.{kind}", setup.source))
        except BaseException:
            self.discard()
            raise
        self.buffer = SampleBuffer(sim, log_every)
        self.paths: list[Path] = []

    # -- Observer ------------------------------------------------------------------------------
    def start(self, sim) -> None:
        self._t0 = time.perf_counter()

    #: the recorder reads the trajectory when the run ends: nothing to do per step
    per_step = False

    def control_step(self, sim, row: int) -> None:
        pass

    def finish(self, sim, result) -> None:
        info, setup = self.info, self.setup
        info.wall_time = time.perf_counter() - getattr(self, "_t0", time.perf_counter())
        t = setup.scenario.timing
        # the runner computes these right after the run from the same trajectory; doing it
        # here too puts the verdict in the file even if the process dies afterwards
        info.metrics = compute_metrics(setup.plant, result, info.control_period, t.duration, setup.tolerances)
        info.expectations = evaluate(setup.checks, info.metrics)
        info.passed = all(e["passed"] for e in info.expectations)
        info.status, info.reason, info.end_time = result.status, result.reason, float(result.end_time)
        events = events_from_metrics(info, setup.tolerances)
        # writing allocates many short-lived objects (rows, messages) and no cycles: the cyclic
        # garbage collector would only walk the whole heap again and again meanwhile
        gc_was_enabled = gc.isenabled()
        gc.disable()
        try:
            self.buffer.freeze(sim, result.trajectory)
            for sink in self.sinks:
                self.paths.append(sink.write(sim, self.buffer, info, events))
        except BaseException:
            self.discard()
            raise
        finally:
            if gc_was_enabled:
                gc.enable()

    def discard(self) -> None:
        """Remove any temporary file (a run that never finished leaves nothing behind)."""
        for sink in self.sinks:
            sink.discard()


def make_recorder(setup, resolved: dict, out: Path | str = DEFAULT_OUT, kinds: tuple[str, ...] = KINDS,
                  log_every: int = 1) -> RunRecorder | None:
    """Attach a recorder to ``setup.simulation`` (None, and nothing attached, if ``kinds`` is empty)."""
    if log_every < 1:
        raise ScenarioError("--log-every", None, f"expected a whole number >= 1, got {log_every}")
    if not kinds:
        return None
    rec = RunRecorder(setup, resolved, Path(out), tuple(kinds), log_every)
    setup.simulation.observers.append(rec)
    return rec
