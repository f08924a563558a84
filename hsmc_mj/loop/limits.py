"""The divergence tests of the loop, written once for both engines (:mod:`hsmc_mj.compilable`).

A run has diverged when its state is not finite or huge (sum_i |x_i| beyond :data:`HUGE`, as
:func:`hsmc_mj.plant.model.paper_state` returns it) or when a paper coordinate leaves its limit
(|x_i| > lim_i; ``lim`` holds inf where a coordinate has none). At a control step the whole
state is tested (:func:`first_beyond`); between control steps only the limited coordinates are
computed (:func:`within_limits`).
"""

from __future__ import annotations

from ..compilable import compilable

__all__ = ["first_beyond", "within_limits", "MAX_FORCE", "HUGE"]

#: A control force beyond this is treated as non-finite (MuJoCo itself rejects ctrl > 1e10).
MAX_FORCE = 1e10
#: A state whose entries sum in magnitude beyond this has blown up (MuJoCo's mjMAXVAL).
HUGE = 1e10


@compilable
def first_beyond(x, lim) -> int:
    """The first index i with not |x_i| <= lim_i (NaN included), or -1."""
    for i in range(len(x)):
        if not -lim[i] <= x[i] <= lim[i]:
            return i
    return -1


@compilable
def within_limits(T, limited, lim, qpos, qvel) -> bool:
    """Whether the coordinates ``limited`` (indices into x, ascending) of x = T(q, v) are all
    within their limits (T :class:`~hsmc_mj.plant.model.Sparse`; the sums of
    :func:`~hsmc_mj.plant.model.paper_state`, so it agrees with :func:`first_beyond` on them)."""
    for k in range(len(limited)):
        i = limited[k]
        r = i // 2
        acc = 0.0
        for row, j, c in T:
            if row == r:
                acc += c * (qpos[j] if i % 2 == 0 else qvel[j])
        if not -lim[i] <= acc <= lim[i]:
            return False
    return True
