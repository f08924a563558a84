"""Moved to :mod:`hsmc_mj.viewing.html_report` (pages read recordings: the viewing floor); this path stays for old imports: it is the same
module object, so every name (and a monkeypatch of one) is shared."""

import sys

from ..viewing import html_report as _moved

sys.modules[__name__] = _moved
