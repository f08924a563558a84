"""One sink per format: the .rrd's (:class:`hsmc_mj.recorders.rerun_recorder.RrdSink`) and the
.mcap's (:class:`hsmc_mj.recorders.mcap_recorder.McapSink`), made by name (their modules import
Rerun, mcap and protobuf: only where a sink is made), and closed together, all complete or none
published."""

from __future__ import annotations

__all__ = ["sink_class", "make_sink", "make_sinks", "close_sinks"]


def sink_class(kind: str):
    if kind == "rrd":
        from .rerun_recorder import RrdSink

        return RrdSink
    from .mcap_recorder import McapSink

    return McapSink


def make_sink(kind: str, pending, source: str, live=None):
    """The .rrd's or the .mcap's sink writing to ``pending`` (a PendingFile); the .rrd's also
    streamed to ``live`` (:class:`.live.Live`), or only streamed if ``pending`` is None."""
    if kind == "rrd":
        return sink_class(kind)(None if pending is None else pending.final, source, file=pending, live=live)
    return sink_class(kind)(pending.final, source, file=pending)


def make_sinks(files, source: str, live=None) -> list:
    """One sink per ``(kind, PendingFile)`` (:func:`make_sink`)."""
    return [make_sink(kind, pending, source, live) for kind, pending in files]


def close_sinks(sinks: list, info, events, rows=None) -> list:
    """Append the last ``rows`` (if any), close every sink, then publish every file; the paths
    in the sinks' order. Nothing is published until every file is complete, so a failed write
    in one leaves no file of the run under a final name. A sink that can hand its last work to
    threads of its own (Rerun's encoder) gets it first and finishes last, so that the others
    append and close meanwhile (the run is over: its core is free)."""
    early = [s for s in sinks if hasattr(s, "begin_close")]
    late = [s for s in sinks if s not in early]
    for sink in early:
        if rows is not None:
            sink.append(rows)
        sink.begin_close(info, events)
    for sink in late:
        if rows is not None:
            sink.append(rows)
        sink.close(info, events)
    for sink in early:
        sink.close(info, events)
    return [path for path in (sink.publish() for sink in sinks) if path is not None]
