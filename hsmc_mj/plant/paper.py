"""The paper's plant (Qian, Liu & Yi 2009: a cart with two serially hinged inverted
pendulums, Figs 3-5 are its figures): its coordinates and their kinds, in eq. (1)'s order.

What is drawn or named only for the paper's plant (figure numbers, "the paper's start", its
axes' defaults) asks :func:`is_paper`; nothing here imports MuJoCo, so a reader of
recordings or a study's page can ask too."""

from __future__ import annotations

__all__ = ["PAPER_COORDINATES", "PAPER_KINDS", "is_paper"]

#: x1, x3 the lower and upper rods' angles, x5 the cart's position
PAPER_COORDINATES = ("lower", "upper", "cart")
#: their kinds (:data:`hsmc_mj.plant.model.KINDS`)
PAPER_KINDS = ("angle", "angle", "position")


def is_paper(names) -> bool:
    """Whether a plant's coordinate ``names`` are the paper's plant's."""
    return tuple(names) == PAPER_COORDINATES
