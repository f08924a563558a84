"""Moved to :mod:`hsmc_mj.base.fileio` (files written whole are every floor's: the command line,
the figures, the studies, the recorders); this path stays for old imports: it is the same module
object, so every name (and a monkeypatch of one) is shared."""

import sys

from ..base import fileio as _moved

sys.modules[__name__] = _moved
