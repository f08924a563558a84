"""The class table's figure: one panel per member, its grid of starts coloured by which of
its controllers stabilize each start (HSMC, LQR, both, neither), the scenario's start marked."""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["draw"]

#: cell colours by outcome (colour-blind safe: Okabe-Ito)
COLOURS = {"neither": "#f2f2f2", "hsmc": "#0072B2", "lqr": "#E69F00", "both": "#009E73"}


def short_reason(reason: str) -> str:
    """The refusal's first clause (the table cell); rows.json keeps it whole."""
    head = reason.split(": the ", 1)[0]
    return head.split(".xml: ", 1)[-1]


def _outcome_grid(rows, member: str) -> tuple[np.ndarray, tuple, tuple] | None:
    by = {r.controller: r for r in rows if r.member == member and r.in_class and r.grid}
    if "hsmc" not in by:
        return None
    ref = by["hsmc"]
    n = len(ref.axes[0])
    hsmc = np.array([c["success"] for c in ref.grid]).reshape(n, n)
    lqr = np.array([c["success"] for c in by["lqr"].grid]).reshape(n, n) if "lqr" in by else np.zeros_like(hsmc)
    code = np.where(hsmc & lqr, 3, np.where(hsmc, 1, np.where(lqr, 2, 0)))
    return code, ref.axes, ref.start, ref.names


def draw(rows, path: Path) -> None:
    """Write the figure to ``path`` (PNG), headless."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    members = list(dict.fromkeys(r.member for r in rows))
    cols = min(4, max(1, len(members)))
    lines = -(-len(members) // cols)
    fig, axes = plt.subplots(lines, cols, figsize=(3.4 * cols, 3.3 * lines + 0.6), squeeze=False)
    cmap = ListedColormap([COLOURS["neither"], COLOURS["hsmc"], COLOURS["lqr"], COLOURS["both"]])
    for ax, member in zip(axes.flat, members):
        found = _outcome_grid(rows, member)
        ax.set_title(member, fontsize=10)
        if found is None:
            import textwrap

            reason = next((short_reason(r.reason) for r in rows if r.member == member and r.reason), "no grid")
            ax.text(0.5, 0.5, "outside eq. (1)'s class:\n" + textwrap.fill(reason, 30),
                    ha="center", va="center", fontsize=8, transform=ax.transAxes)
            ax.set_xticks([]), ax.set_yticks([])
            continue
        code, (xs, ys), start, names = found
        dx = (xs[1] - xs[0]) / 2 if len(xs) > 1 else 0.5
        dy = (ys[1] - ys[0]) / 2 if len(ys) > 1 else 0.5
        ax.imshow(code, origin="lower", cmap=cmap, vmin=0, vmax=3, interpolation="nearest", aspect="auto",
                  extent=(xs[0] - dx, xs[-1] + dx, ys[0] - dy, ys[-1] + dy))
        ax.plot(*start, marker="x", color="black", markersize=8, mew=2)
        ax.set_xlabel(f"x1(0): {names[0]}", fontsize=8)
        ax.set_ylabel(f"x3(0): {names[1]}", fontsize=8)
        ax.tick_params(labelsize=7)
    for ax in list(axes.flat)[len(members):]:
        ax.axis("off")
    handles = [Patch(color=COLOURS[k], label=label) for k, label in
               (("both", "both stabilize"), ("hsmc", "HSMC only"), ("lqr", "LQR only"), ("neither", "neither"))]
    fig.legend(handles=handles, loc="lower center", ncol=4, fontsize=8, frameon=False)
    fig.suptitle("The paper's class in MuJoCo: starts each controller stabilizes (x: the scenario's start)", fontsize=10)
    fig.tight_layout(rect=(0, 0.05, 1, 0.95))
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
