"""Watching runs: streamed live to Rerun as they happen (:mod:`.live`), recordings replayed in
Rerun's viewer or its web viewer (:mod:`.web_viewer`; an MCAP through an .rrd of its rows,
:mod:`.to_rrd`), the figures and pages drawn from recordings (:mod:`.figures`,
:mod:`.html_report`), and what the ``replay``, ``runs``, ``plot`` and ``report`` commands do
(:mod:`.commands`). The recordings themselves are written by :mod:`hsmc_mj.recorders`."""
