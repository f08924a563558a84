"""Moved to :mod:`hsmc_mj.plant.geometry` (a model's geometry is the plant's: the loop's viewer
and the recorders both read it); this path stays for old imports: it is the same module object."""

import sys

from ..plant import geometry as _moved

sys.modules[__name__] = _moved
