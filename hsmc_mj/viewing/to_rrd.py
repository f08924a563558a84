"""A recording rewritten as an .rrd, so that Rerun shows an MCAP as it shows the run's own .rrd.

Rerun's MCAP import draws only the ``/events`` log (``/signals`` and ``/scene`` arrive as raw
protobuf messages on a 1970 timeline). ``hsmc-mj replay RUN.mcap`` therefore loads the MCAP with
:func:`hsmc_mj.recorders.readback.load` (verified) and writes its rows through :class:`RrdSink`,
the writer of every .rrd: the same entities, timelines, blueprint and metadata. The bodies'
shapes come from the MJCF model the run stepped, rebuilt from the scenario embedded in the
recording (as :func:`hsmc_mj.scenario.build.stepped_plant` builds it).
"""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

from ..errors import HsmcError
from ..recorders.buffer import LoggedRows
from ..recorders.meta import RunInfo
from ..recorders.readback import Recording

__all__ = ["rrd_from", "stepped_model"]


def stepped_model(rec: Recording):
    """The MuJoCo model the recorded run stepped (its ``plant`` section: the model file, found
    as a run finds it, and ``plant.perturb``), or None with the reason if it cannot be rebuilt
    here (a model file that is not on this machine)."""
    from ..scenario.build import compile_perturbed, load_plant
    from ..scenario.schema import PerturbConfig, PlantConfig

    try:
        cfg = PlantConfig.model_validate(rec.resolved().get("plant") or {})
        source = str(rec.meta.get("source") or rec.path)
        # load_plant reads only the scenario's plant section
        nominal = load_plant(SimpleNamespace(plant=cfg), source, Path(source).parent)
        if cfg.perturb != PerturbConfig():
            return compile_perturbed(nominal, cfg.perturb, source, "plant.perturb").model, None
        return nominal.model, None
    except (HsmcError, ValueError) as exc:
        return None, str(exc)


def _info(rec: Recording) -> RunInfo:
    m = rec.meta
    info = RunInfo(
        scenario=m["scenario"], run_id=m["run_id"], source=m.get("source", ""), resolved=rec.resolved(),
        seed=m["seed"], versions=m.get("versions", {}), state_names=m["state_names"],
        coordinate_names=m["coordinate_names"], layer_names=m["layer_names"], part_names=m["part_names"],
        duration=m["duration"], control_period=m["control_period"], log_every=m["log_every"],
        created=m.get("created", ""), status=m["status"], reason=m.get("reason"), end_time=m["end_time"],
        passed=m.get("passed"), metrics=m.get("metrics", {}), expectations=m.get("expectations", []),
        wall_time=float(m.get("wall_time", 0.0)), coordinate_kinds=m.get("coordinate_kinds", []),
        input=m.get("input", {}),
    )
    info.scenario_yaml = rec.scenario_yaml  # the recording's text, not a re-formatting of it
    return info


def rrd_from(rec: Recording, out: Path, model=None) -> Path:
    """Write ``rec`` to the .rrd ``out`` (complete or absent) with :class:`RrdSink`; ``model``
    gives the bodies' shapes (None: the poses are drawn as frames only)."""
    from ..recorders.rerun_recorder import RrdSink

    extras = tuple(name for name in ("u_cmd", "y") if getattr(rec, name) is not None)
    columns = {"step": rec.step, "t": rec.t, "x": rec.x, "u": rec.u, "parts": rec.parts, "layers": rec.layers,
               "surfaces": rec.surfaces, "d": rec.d, "xpos": rec.body_pos, "xquat": rec.body_quat}
    columns.update({name: getattr(rec, name) for name in extras})
    info = _info(rec)
    sink = RrdSink(Path(out), str(rec.path))
    sim = SimpleNamespace(model=model, trajectory=SimpleNamespace(extras=extras))  # what RrdSink reads of a run
    try:
        sink.open(sim, info)
        sink.append(LoggedRows(list(rec.body_names), columns))
        sink.close(info, list(rec.events))
        return sink.publish()
    except BaseException:
        sink.discard()
        raise
