"""Moved to :mod:`hsmc_mj.base.expr` (the ground floor); this path stays for old imports: it
is the same module object, so every name (and a monkeypatch of one) is shared."""

import sys

from ..base import expr as _moved

sys.modules[__name__] = _moved
