"""Moved to :mod:`hsmc_mj.viewing.figures` (figures read recordings: the viewing floor); this path stays for old imports: it is the same
module object, so every name (and a monkeypatch of one) is shared."""

import sys

from ..viewing import figures as _moved

sys.modules[__name__] = _moved
