"""The class table's figure (hsmc_mj.studies.class_figure): every in-class row of a member is a
map of its own, the right way up, titled with its share; a refused member says why."""

from __future__ import annotations

import numpy as np

from hsmc_mj.studies.class_benchmark import Row
from hsmc_mj.studies.class_figure import figure


def _row(member, controller, success, xs, ys):
    """A row whose grid cells are sorted by y, then x, as a class study writes them."""
    grid = [{"x": x, "y": y, "success": bool(success[j][i])} for j, y in enumerate(ys) for i, x in enumerate(xs)]
    return Row(member, controller, "s.yaml", names=("link1", "cart"), kinds=("angle", "position"), grid=grid, axes=(xs, ys), start=(0.0, 0.1),
               seeds=[{"success": True, "settle": 1.0, "max_abs_u": 1.0, "chattering_late": 0.0}])


def test_each_controller_of_a_member_has_its_own_map_the_right_way_up():
    xs, ys = [-1.0, 0.0, 1.0], [-2.0, 2.0]
    # not symmetric: a transposed or flipped map would differ
    patterns = {"hsmc": [[1, 1, 0], [0, 0, 0]], "lqr": [[0, 0, 0], [0, 1, 1]], "super_twisting": [[1, 0, 0], [1, 1, 1]]}
    rows = [_row("acrobot", c, p, xs, ys) for c, p in patterns.items()]
    rows.append(Row("pivot", "hsmc", "p.yaml", in_class=False,
                    reason="models/ball_beam_pivot.xml: b_i vanishes at the origin for ['ball'] (b(0) = [23.99, 0.0]): the rest"))
    fig = figure(rows)
    groups = {sub._suptitle.get_text(): sub for sub in fig.subfigs if sub._suptitle is not None}
    assert set(groups) == {"acrobot", "pivot"}
    axes = groups["acrobot"].axes
    assert [ax.get_title() for ax in axes] == ["HSMC 33%", "LQR 33%", "super-twisting 67%"]
    assert axes[0].get_ylabel() == "x3(0): cart [m]" and axes[1].get_xlabel() == "x1(0): link1 [rad]"
    for ax, pattern in zip(axes, patterns.values()):
        image = ax.images[0]
        assert np.array_equal(np.asarray(image.get_array()), np.array(pattern))  # row j is y_j
        assert image.origin == "lower"
        left, right, bottom, top = image.get_extent()
        assert (left, right, bottom, top) == (-1.5, 1.5, -4.0, 4.0)  # cells centred on the starts
    text = " ".join(" ".join(t.get_text().split()) for ax in groups["pivot"].axes for t in ax.texts)
    assert "outside eq. (1)'s class: b_i vanishes at the origin for ['ball'] (b(0) = [23.99, 0.0])" in text
    assert "the rest" not in text and ".xml" not in text
    import matplotlib.pyplot as plt

    plt.close(fig)
