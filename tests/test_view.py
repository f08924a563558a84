"""``hsmc-mj view`` in MuJoCo's real viewer under Xvfb, driven with xdotool as a user would:
the window opens, the run goes at real time, a Ctrl+double-click on the cart and a
Ctrl+right-drag push it, and the push is in the recording (its event and its generalized
force) and in the plant's motion."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from hsmc_mj.recorders import readback

from conftest import ROOT, SCENARIOS, hsmc_mj_command, run_cli

SCENARIO = SCENARIOS / "paper_fig3.yaml"
DURATION = 60.0  # room for retried gestures and clicks on a loaded machine (the driver quits once it is done)
#: Xvfb's screen (24-bit: GLFW's OpenGL needs it); -noreset: the server stays up when its last
#: client (the viewer's window, when the run ends by itself) goes, so the driver's xdotool can
#: still connect (without it, an X server resetting at that moment refuses it)
SCREEN = "1600x1000x24"
XVFB_ARGS = f"-screen 0 {SCREEN} -noreset"
DRIVER = Path(__file__).with_name("view_driver.py")


needs_xvfb = pytest.mark.skipif(shutil.which("xvfb-run") is None or shutil.which("xdotool") is None,
                                reason="needs Debian's xvfb and xdotool (.ci/run installs them)")


def _under_xvfb(mode: str, log: Path, view: list[str]) -> tuple[subprocess.CompletedProcess, str]:
    """Run ``view`` under the driver in Xvfb: the process (the exit code is hsmc-mj's, or the
    driver's own DRIVER_FAILED) and, for every assertion's message, all that was said."""
    env = dict(os.environ, CI="1", NO_COLOR="1", COLUMNS="200")
    proc = subprocess.run(["xvfb-run", "-a", "-s", XVFB_ARGS, sys.executable, str(DRIVER), mode, str(log),
                           *view], cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    said = log.read_text() if log.exists() else "(no log)"
    return proc, f"exit {proc.returncode}\n{proc.stdout}\n{proc.stderr}\nhsmc-mj said:\n{said}"


@needs_xvfb
@pytest.mark.display
@pytest.mark.slow
def test_closing_the_viewer_ends_the_run_and_keeps_its_recording(tmp_path):
    """The viewer's own Quit (Ctrl+Q): the run ends there (interrupted, and why), its recording
    is complete, the exit code is the verdict's (not a signal's)."""
    out, report = tmp_path / "rec", tmp_path / "view.json"
    proc, said = _under_xvfb("quit", tmp_path / "view.log", [*hsmc_mj_command(), "view", str(SCENARIO), "--set",
                                                             f"timing.duration={DURATION}", "--out", str(out),
                                                             "--record", "rrd", "--json", str(report)])
    assert proc.returncode == 1 and report.exists(), said  # the run was cut short: its claims fail
    result = json.loads(report.read_text())
    assert result["status"] == "interrupted" and "the viewer window was closed" in result["reason"], said
    assert 0 < result["end_time"] < DURATION, said
    rec = readback.load(next(out.glob("*.rrd")))
    # (the .rrd keeps sim_time in whole nanoseconds)
    assert rec.meta["status"] == "interrupted" and abs(rec.t[-1] - result["end_time"]) <= 1e-9


def test_view_without_a_display_says_how_to_run_it_headless(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    proc = subprocess.run([*hsmc_mj_command(), "view", str(SCENARIO), "--out", str(tmp_path)], cwd=ROOT,
                          env=dict(env, CI="1"), capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "xvfb-run" in proc.stderr and "Traceback" not in proc.stderr, proc.stderr
    assert not any(tmp_path.iterdir())  # nothing ran, nothing recorded


@needs_xvfb
@pytest.mark.display
@pytest.mark.slow
def test_a_push_through_the_real_viewer_acts_on_the_plant_and_is_recorded(tmp_path):
    out, report = tmp_path / "rec", tmp_path / "view.json"
    view = [*hsmc_mj_command(), "view", str(SCENARIO), "--set", f"timing.duration={DURATION}", "--out", str(out),
            "--record", "rrd", "--json", str(report)]
    start = time.monotonic()
    proc, said = _under_xvfb("push", tmp_path / "view.log", view)
    wall = time.monotonic() - start
    log = (tmp_path / "view.log").read_text()
    assert proc.returncode == 1 and report.exists(), said
    result = json.loads(report.read_text())
    # the driver closed the window once the push was in (a strong push may topple it first)
    assert result["status"] in ("interrupted", "diverged"), said
    assert wall >= result["end_time"] - 0.05  # paced to real time (a slow machine only adds)
    # the click lands on the cart or the lower rod in front of it: either is a body of the plant
    m = re.search(r"push at t = ([\d.]+) s to ([\d.]+) s on (cart|lower_rod|upper_rod) \(viewer\): peak force ([\d.]+) N", log)
    assert m, said
    t0, t1, force = float(m.group(1)), float(m.group(2)), float(m.group(4))
    assert 0 < t0 < t1 <= result["end_time"] and force > 0

    rec = readback.load(next(out.glob("*.rrd")))
    # the loop itself, start to end (the recorder's wall_time), kept pace with the sim time
    assert float(rec.meta["wall_time"]) >= result["end_time"] - 0.05
    pushes = [e for e in rec.events if e[2].startswith("push at")]
    assert pushes and abs(pushes[0][0] - t0) < 1e-3  # (a loaded machine may need a second gesture)
    from rerun.chunk import RrdReader

    assert "/signals/disturbances/push" in {c.entity_path for c in RrdReader(next(out.glob("*.rrd"))).stream()}

    # the same run without the viewer: identical until the push, different after it
    plain = run_cli("run", SCENARIO, "--set", f"timing.duration={DURATION}", "--out", tmp_path / "plain", "--record", "rrd")
    assert plain.returncode in (0, 1), plain.stdout + plain.stderr
    ref = readback.load(next((tmp_path / "plain").glob("*.rrd")))
    k = len(rec.t)
    np.testing.assert_array_equal(rec.t, ref.t[:k])
    ref_x = ref.x[:k]
    # (the driver closes the window as soon as the push is reported, which on a fast machine is
    # the push's last frame: the rows from its start on, not only those after it)
    before, pushed = rec.t < t0, rec.t > t0
    np.testing.assert_array_equal(rec.x[before], ref_x[before])
    assert pushed.any() and np.max(np.abs(rec.x[pushed] - ref_x[pushed])) > 1e-3


def _pixels(png: Path) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(png).convert("RGB")).astype(int)


#: the overlay's corner of the screen (the window opens at the top left; the text box is in its
#: top left corner), and the text's pixels: near white
OVERLAY = (slice(0, 200), slice(0, 420))


def _text_pixels(img: np.ndarray) -> np.ndarray:
    return np.all(img[OVERLAY] > 200, axis=-1)


@needs_xvfb
@pytest.mark.display
@pytest.mark.slow
def test_the_window_has_an_overlay_and_keeps_its_last_frame_until_closed(tmp_path):
    """A run that ends by itself: hsmc-mj says the run is over and does not exit; the window
    keeps a still frame with the plant and the overlay, whose text has changed since the run
    was going (the status); closing the window then ends hsmc-mj with the run's verdict."""
    from view_driver import CART_RGB

    out, report, log = tmp_path / "rec", tmp_path / "view.json", tmp_path / "view.log"
    duration = 1.5
    proc, said = _under_xvfb("hold", log, [*hsmc_mj_command(), "view", str(SCENARIO), "--set",
                                          f"timing.duration={duration}", "--out", str(out), "--record", "rrd",
                                          "--json", str(report)])
    assert proc.returncode == 1 and report.exists(), said  # 1.5 s: the paper's claims (settling) fail
    result = json.loads(report.read_text())
    assert result["status"] == "completed" and result["end_time"] == pytest.approx(duration), said
    running, held = _pixels(Path(f"{log}.running.png")), _pixels(Path(f"{log}.held.png"))
    assert _text_pixels(held).sum() > 300, said  # the overlay's lines of text
    changed = np.any(running[OVERLAY] != held[OVERLAY], axis=-1)
    assert changed.sum() > 100  # its t, state and status are not those of the run's first frame
    cart = np.abs(held - CART_RGB).sum(axis=2) < 60
    assert cart.sum() > 200  # the plant is still drawn in the kept frame
    kept = os.environ.get("HSMC_MJ_KEEP_SCREENSHOT_VIEW")  # e.g. docs/figures/view_overlay.png
    if kept:
        from PIL import Image

        Image.open(f"{log}.held.png").crop((0, 0, 1066, 666)).save(kept)


@needs_xvfb
@pytest.mark.display
@pytest.mark.slow
def test_close_at_end_closes_the_window_as_soon_as_the_run_ends(tmp_path):
    """For scripts: nobody closes the window, hsmc-mj ends with the run (no driver here)."""
    out, report = tmp_path / "rec", tmp_path / "view.json"
    env = dict(os.environ, CI="1", NO_COLOR="1", COLUMNS="200")
    proc = subprocess.run(["xvfb-run", "-a", "-s", XVFB_ARGS, *hsmc_mj_command(), "view", str(SCENARIO), "--set",
                           "timing.duration=0.5", "--out", str(out), "--record", "rrd", "--json", str(report),
                           "--close-at-end"], cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 1 and report.exists(), proc.stdout + proc.stderr
    assert json.loads(report.read_text())["status"] == "completed"
    assert "the run is over" not in proc.stdout


class _Window:
    """A stand-in for MuJoCo's passive viewer, drawn frame by frame by the test (:meth:`frame`),
    as mujoco/simulate.cc does: a frame takes the last synced state, then the last text and
    figures handed over; ``set_texts`` and ``clear_figures`` wait until the window has taken
    the ones before them."""

    def __init__(self, sim):
        import threading

        import mujoco

        self.sim, self.cam, self.cond = sim, mujoco.MjvCamera(), threading.Condition()
        self.synced = None  # sim time of the last sync
        self.new_text = self.text = None
        self.figures_full = False
        self.waiting = 0  # callers blocked until a frame
        self.syncs, self.drawn = 0, []  # (state's t, text's t) of each frame

    def lock(self):
        import contextlib

        return contextlib.nullcontext()

    def is_running(self):
        return True

    def sync(self):
        self.synced, self.syncs = float(self.sim.data.time), self.syncs + 1

    def set_texts(self, texts):
        with self.cond:
            while self.new_text is not None:
                self.waiting += 1
                self.cond.wait()
                self.waiting -= 1
            self.new_text = texts[0][3]
            self.cond.notify_all()

    def clear_figures(self):
        with self.cond:
            while self.figures_full:
                self.waiting += 1
                self.cond.wait()
                self.waiting -= 1
            self.figures_full = True
            self.cond.notify_all()

    def frame(self):
        with self.cond:
            state = self.synced
            if self.new_text is not None:
                self.text, self.new_text = self.new_text, None
            self.figures_full = False
            self.cond.notify_all()
        t = None if self.text is None else float(self.text.split("\n")[0].split()[0])
        self.drawn.append((state, t))

    def close(self):
        pass


def test_a_frame_of_the_viewer_draws_the_state_and_the_text_of_the_same_sync():
    """The window draws frames far slower than the loop syncs (a software renderer): a sync
    waits until a frame has taken the text of the sync before it (the loop skips the syncs
    in between, never waiting), so every frame's overlay says the time of the state it draws."""
    import types

    from hsmc_mj.loop import interactive
    from hsmc_mj.scenario.runner import prepare

    setup, _ = prepare(SCENARIO)
    sim = setup.simulation
    window = _Window(sim)
    session = interactive.ViewerSession(sim, viewer_module=types.SimpleNamespace(launch_passive=lambda *a, **k: window))
    every = session._every

    def settled():  # both of the session's threads are idle or blocked until the next frame
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:
            texts = session._texts
            with window.cond:
                idle = window.figures_full and (texts._shown == texts._posted or window.new_text is not None)
                if idle and window.waiting == 1 + (texts._shown < texts._posted):
                    return  # both threads are blocked in the window's calls: nothing moves until a frame
                window.cond.wait(0.01)  # woken by the window's notify, or polls again
        raise AssertionError("the session's threads never settled")

    try:
        session.launch()
        settled()
        for tick in range(1, 241):  # 4 s of syncs at 60 a second, 1 frame to 7 syncs
            sim.data.time = tick * interactive.SYNC_S
            session.on_step(sim, tick * every)
            settled()
            if tick % 7 == 0:
                window.frame()
                settled()
    finally:
        session._texts.stop()
    frames = window.drawn
    assert len(frames) == 34 and window.syncs < 100  # syncs were skipped
    for state, t in frames:
        assert t is not None and abs(t - state) < 1e-3, window.drawn
    assert frames[-1][0] > 3.5  # and the frames kept up with the run


def test_the_closing_frame_draws_the_last_state_under_its_text():
    """At the run's end, hold() syncs the last state before it posts the closing text, as each
    step does: it posted first, and a frame drew "diverged: FAILED" over the pose of the sync
    before (found by an audit); the window opens on the plant at its start (its first frame
    drew the model's rest pose). The overlay gives u in the plant's own unit (it said N on
    every plant; the TORA's is a torque in N m)."""
    import types

    from hsmc_mj.loop import interactive
    from hsmc_mj.scenario.runner import prepare

    setup, _ = prepare(SCENARIOS / "class" / "tora_hsmc.yaml", ["timing.duration=0.2"])
    sim = setup.simulation
    window = _Window(sim)
    session = interactive.ViewerSession(sim, viewer_module=types.SimpleNamespace(launch_passive=lambda *a, **k: window),
                                        close_at_end=True)
    calls = []
    sync = window.sync
    window.sync = lambda: (calls.append("sync"), sync())[1]
    at_launch = []  # the pose the window's first frame draws (it drew the model's rest, qpos = 0)
    session.viewer_module.launch_passive = lambda model, data, **k: (at_launch.append(data.qpos.copy()), window)[1]
    try:
        session.launch()
        post = session._texts.post
        session._texts.post = lambda texts: (calls.append(texts), post(texts))[1]
        sim.run()
        calls.clear()
        session.hold("completed", None, "FAILED")
    finally:
        session._texts.stop()
    assert calls[0] == "sync" and calls[1][1].endswith("completed: FAILED"), calls
    start = np.zeros(sim.model.nq)
    sim.plant.write_state(types.SimpleNamespace(qpos=start, qvel=np.zeros(sim.model.nv)), sim.x0)
    assert np.any(start != 0) and np.array_equal(at_launch[0], start)
    labels, values = calls[1][0].split("\n"), calls[1][1].split("\n")
    assert values[labels.index("u applied")].endswith(" N m")
