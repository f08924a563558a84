"""Moved to :mod:`hsmc_mj.scenario.claims` (claims run scenarios: the scenario floor); this path stays for old imports: it is the same
module object, so every name (and a monkeypatch of one) is shared."""

import sys

from ..scenario import claims as _moved

sys.modules[__name__] = _moved
