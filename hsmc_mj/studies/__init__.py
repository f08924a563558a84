"""Studies at scale: sweeps, Monte Carlo, region-of-attraction maps and gain search.

A study file (:mod:`.schema`) names a base scenario and axes over any scenario key; its runs
(:mod:`.plan`) execute on an executor (:mod:`.executors`: this process, local processes, Ray),
stream to disk (:mod:`.results`) and are summarized (:mod:`.summary`, :mod:`.roa`).
``hsmc-mj sweep`` and ``hsmc-mj tune`` (:mod:`hsmc_mj.cli.studies`) are the commands.
"""

from .schema import Study, load_study

__all__ = ["Study", "load_study"]
