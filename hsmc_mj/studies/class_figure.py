"""The class table's figure: one group of panels per member, one small map per controller
(each of its in-class rows), its grid of starts coloured stabilized / not, the controller's ROA
share in the panel's title and the scenario's start marked."""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["draw", "figure"]

#: cell colours (colour-blind safe: Okabe-Ito's bluish green against a light grey)
COLOURS = {"stabilized": "#009E73", "not": "#f2f2f2"}
#: how the built-in controllers' row keys read in a title; any other key reads as written
LABELS = {"hsmc": "HSMC", "lqr": "LQR", "smc": "SMC", "super_twisting": "super-twisting"}


def short_reason(reason: str) -> str:
    """The refusal's first clause (the table cell); rows.json keeps it whole."""
    head = reason.split(": the ", 1)[0]
    return head.split(".xml: ", 1)[-1]


def _grids(rows, member: str) -> list:
    """The member's in-class rows with a grid, in the study's order of controllers."""
    return [r for r in rows if r.member == member and r.in_class and r.grid]


def _success_map(row) -> np.ndarray:
    """The row's grid as a (y, x) array of stabilized starts (its cells are sorted by y, then x)."""
    n = len(row.axes[0])
    return np.array([c["success"] for c in row.grid], dtype=bool).reshape(len(row.axes[1]), n)


def _unit(row, i: int) -> str:
    """The unit of the row's i-th coordinate (rad or m)."""
    from ..palette import position_unit

    return position_unit(row.kinds[i]) if i < len(row.kinds) else "rad"


def _refused(sub, rows, member: str) -> None:
    import textwrap

    ax = sub.subplots()
    reason = next((short_reason(r.reason) for r in rows if r.member == member and r.reason), "no grid")
    ax.text(0.5, 0.5, "outside eq. (1)'s class:\n" + textwrap.fill(reason, 40),
            ha="center", va="center", fontsize=8, transform=ax.transAxes)
    ax.set_xticks([]), ax.set_yticks([])


def _maps(sub, grids) -> None:
    """One small map per row of the member, sharing its axes."""
    from matplotlib.colors import ListedColormap

    cmap = ListedColormap([COLOURS["not"], COLOURS["stabilized"]])
    axes = sub.subplots(1, len(grids), sharex=True, sharey=True, squeeze=False)[0]
    for i, (ax, row) in enumerate(zip(axes, grids)):
        (xs, ys), names = row.axes, row.names
        dx = (xs[1] - xs[0]) / 2 if len(xs) > 1 else 0.5
        dy = (ys[1] - ys[0]) / 2 if len(ys) > 1 else 0.5
        ax.imshow(_success_map(row).astype(int), origin="lower", cmap=cmap, vmin=0, vmax=1,
                  interpolation="nearest", aspect="auto", extent=(xs[0] - dx, xs[-1] + dx, ys[0] - dy, ys[-1] + dy))
        ax.plot(*row.start, marker="x", color="black", markersize=7, mew=2)
        share = row.summary()["roa_share"]
        ax.set_title(f"{LABELS.get(row.controller, row.controller)} {100 * share:.0f}%", fontsize=8)
        ax.tick_params(labelsize=6)
        ax.locator_params(axis="x", nbins=3)
        if i == 0:
            ax.set_ylabel(f"x3(0): {names[1]} [{_unit(row, 1)}]", fontsize=7)
        if i == len(grids) // 2:
            ax.set_xlabel(f"x1(0): {names[0]} [{_unit(row, 0)}]", fontsize=7)


def figure(rows, members_per_line: int = 3):
    """The figure (a matplotlib Figure, Agg): a group per member, one map per controller."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    members = list(dict.fromkeys(r.member for r in rows))
    cols = min(members_per_line, max(1, len(members)))
    lines = -(-len(members) // cols)
    width = max(len(_grids(rows, m)) for m in members) or 1
    fig = plt.figure(figsize=(1.75 * width * cols + 0.4, 2.3 * lines + 0.9), layout="constrained")
    subs = np.atleast_1d(fig.subfigures(lines, cols, squeeze=False).ravel())
    for sub, member in zip(subs, members):
        sub.suptitle(member, fontsize=10)
        grids = _grids(rows, member)
        _maps(sub, grids) if grids else _refused(sub, rows, member)
    handles = [Patch(color=COLOURS["stabilized"], label="stabilized"),
               Patch(facecolor=COLOURS["not"], edgecolor="#999999", label="not stabilized"),
               Line2D([], [], marker="x", color="black", linestyle="none", mew=2, label="the scenario's start")]
    fig.legend(handles=handles, loc="outside lower center", ncol=3, fontsize=8, frameon=False)
    fig.suptitle("The paper's class in MuJoCo: the starts each controller stabilizes (title: its share of "
                 "the grid)", fontsize=11)
    return fig


def draw(rows, path: Path) -> None:
    """Write :func:`figure` to ``path`` (PNG), headless."""
    import matplotlib.pyplot as plt

    fig = figure(rows)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _camera(model, points: np.ndarray, reach: np.ndarray):
    """The model's ``overview`` camera if it has one, else a free camera from the side (-y,
    where the paper's rods lean) framing ``points`` (the moving geoms' centres over the frames,
    ``reach`` their bounding radii), not a floor's plane as MuJoCo's own default framing would."""
    import mujoco

    if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "overview") >= 0:
        return "overview"
    center = (points.min(axis=0) + points.max(axis=0)) / 2
    extent = float(np.max(np.linalg.norm(points - center, axis=1) + reach)) if len(points) else 1.0
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = center
    cam.distance = 2.6 * max(extent, 0.05)
    cam.elevation, cam.azimuth = -10.0, 90.0
    return cam


def frames(scenario: str, times: list[float], size: tuple[int, int] = (240, 320)) -> list:
    """RGB frames (MuJoCo's offscreen renderer) of the scenario's seed-0 run at ``times`` [s]
    (the row nearest each), with the plant as MuJoCo steps it."""
    import mujoco

    from ..scenario.runner import prepare, run_setup

    setup, resolved = prepare(scenario, ["expect={}"])
    result = run_setup(setup, resolved).result
    plant = setup.stepped_plant
    data = mujoco.MjData(plant.model)
    traj = result.trajectory
    t, x = np.asarray(traj.t), np.asarray(traj.x)
    out = []
    rows = [int(np.argmin(np.abs(t - min(when, t[-1])))) for when in times]
    moving = [g for g in range(plant.model.ngeom) if plant.model.geom_bodyid[g] > 0]
    points, reach = [], []
    for k in rows:  # frame what the frames show: every moving geom at every shown instant
        plant.write_state(data, x[k])
        mujoco.mj_forward(plant.model, data)
        points.append(data.geom_xpos[moving].copy())
        reach.append(plant.model.geom_rbound[moving])
    camera = _camera(plant.model, np.concatenate(points), np.concatenate(reach))
    with mujoco.Renderer(plant.model, *size) as renderer:
        for k in rows:
            plant.write_state(data, x[k])
            mujoco.mj_forward(plant.model, data)
            renderer.update_scene(data, camera=camera)
            out.append((float(t[k]), renderer.render().copy()))
    return out


def draw_members(rows, path: Path, shots: int = 4) -> bool:
    """A strip of frames per member (its HSMC row's seed-0 run from the start to the end), or
    False when no offscreen OpenGL is available (set MUJOCO_GL=egl on a headless machine)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    picks = {}
    for r in rows:
        if r.in_class and (r.member not in picks or r.controller == "hsmc"):
            picks[r.member] = r.scenario
    if not picks:
        return False
    try:
        strips = _render_elsewhere(picks, shots)
    except Exception:  # no OpenGL context here (mujoco.FatalError, or GL's own errors)
        return False
    fig, axes = plt.subplots(len(strips), shots, figsize=(2.2 * shots, 1.75 * len(strips) + 0.4), squeeze=False)
    for line, (member, strip) in zip(axes, strips.items()):
        for ax, (when, image) in zip(line, strip):
            ax.imshow(image)
            ax.set_xticks([]), ax.set_yticks([])
            ax.set_title(f"t = {when:.2f} s", fontsize=7)
        line[0].set_ylabel(member, fontsize=8)
    fig.suptitle("Each member under its HSMC (seed 0), as MuJoCo renders it", fontsize=9)
    fig.tight_layout(rect=(0, 0, 1, 0.98))
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return True


def _render_elsewhere(picks: dict[str, str], shots: int) -> dict[str, list]:
    """:func:`frames` of each member in a fresh process, whose MuJoCo picks its OpenGL backend
    when it is imported: EGL (headless) unless a display or MUJOCO_GL says otherwise."""
    import os
    from concurrent.futures import ProcessPoolExecutor
    from multiprocessing import get_context

    from .executors import HeldPool

    env = {} if os.environ.get("DISPLAY") or os.environ.get("MUJOCO_GL") else {"MUJOCO_GL": "egl"}
    saved = {k: os.environ.get(k) for k in env}
    os.environ.update(env)  # inherited by the spawned process, which imports MuJoCo anew
    calls = HeldPool(ProcessPoolExecutor(1, mp_context=get_context("spawn")))
    try:
        # the transient first: the start, then 5%, 20% and all of the run
        jobs = {calls.submit(frames, s, [f * _duration(s) for f in (0.0, 0.05, 0.2, 1.0)][:shots]): m
                for m, s in picks.items()}
        out = {}
        for _ in range(len(jobs)):
            job = calls.next(timeout=600)
            out[jobs[job]] = calls.result(job)
        calls.shutdown()
        return {m: out[m] for m in picks}
    except BaseException:
        calls.end()
        raise
    finally:
        for k, v in saved.items():
            os.environ.pop(k) if v is None else os.environ.__setitem__(k, v)


def _duration(scenario: str) -> float:
    from ..scenario.schema import load_scenario

    return float(load_scenario(scenario)[0].timing.duration)
