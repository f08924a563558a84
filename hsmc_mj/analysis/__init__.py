"""What a run means, as pure functions of it: metrics, expectations, statistics, DataFrames.

A floor below the scenario: claims that run scenarios are :mod:`hsmc_mj.scenario.claims`,
figures and pages that read recordings :mod:`hsmc_mj.viewing` (their old paths here still work)."""
