"""What a recording says about its run, beside the signals: stored as static data (Rerun) and
as metadata records (MCAP), and read back by ``hsmc-mj runs`` without loading the signals."""

from __future__ import annotations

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

__all__ = ["RunInfo", "new_run_id", "events_from_metrics", "jsonable"]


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
