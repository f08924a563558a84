"""Recordings of runs: Rerun (.rrd) and MCAP files written from the same buffered rows.

:func:`make_recorder` builds one :class:`RunRecorder` observer for a prepared run; it creates
the (temporary) output files at once, so an unwritable folder is an error before the
simulation starts. Every ``log_every``-th control step is recorded. Where the platform can
fork, a writer process (:mod:`.writer`) writes the files from the trajectory in shared
memory while the run goes on; this process never imports Rerun, mcap nor protobuf. When the
run ends (completed, diverged, failed or interrupted) the recorder seals the run's report (its
metrics and expectations, judged once: :func:`hsmc_mj.scenario.runner.judge`) in the files and
the writer appends the last rows and the outcome. Elsewhere the files are written when the run
ends, in this process. The recorder itself is :mod:`.run_recorder`.

Importing this package is cheap (``hsmc-mj run`` forks the writer, :func:`.writer.prestart`,
before it imports MuJoCo).
"""

from __future__ import annotations

from .run_recorder import DEFAULT_OUT, KINDS, RunRecorder, make_recorder, parse_kinds

__all__ = ["RunRecorder", "make_recorder", "parse_kinds", "KINDS", "DEFAULT_OUT"]
