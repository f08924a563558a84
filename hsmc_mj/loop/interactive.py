"""The closed loop inside MuJoCo's interactive viewer (``hsmc-mj view``).

:class:`ViewerSession` opens ``mujoco.viewer.launch_passive`` on the run's own model and data;
the run is paced to real time (:class:`hsmc_mj.loop.pacing.Pacer`) and every
:data:`SYNC_S` of sim time the session calls ``viewer.sync()``, unless the window has not yet
drawn a frame with the overlay of the sync before (a slow renderer: that sync is skipped, the
run does not wait; see :class:`_Texts`). In passive mode ``sync``
copies the state to the window and writes the user's mouse perturbation (Ctrl+double-click
selects a body, Ctrl+right-drag pushes it) into ``data.xfrc_applied``, zeroing the rest; the
session keeps the scenario's own timed pushes beside it (they use ``xfrc_applied`` too). The
perturbation then acts on the plant over the physics steps up to the next sync.

Every perturbation is recorded as a push: its interval, body and peak force go to the run's
``/events`` ("push at t = ..."), and the generalized force it applies in the paper's
coordinates (``mj_applyFT`` at the body's centre of mass, then ``tau_x = T^-T tau_q``,
since ``x = T q``) is logged as ``signals/disturbances/push`` (:attr:`samples`). Closing
the window ends the run (``interrupted``, "the viewer window was closed"), like Ctrl-C.

The window is the plant alone (MuJoCo's side panels hidden: Tab and Shift+Tab show them),
framed by the model's ``overview`` camera or else by a camera on its moving bodies
(:meth:`ViewerSession._frame`), with an overlay of t, the paper's state x_{2i-1}, the force u
(applied, and commanded with an actuator chain) and the run's status (:meth:`_overlay`, set by
a thread of its own: MuJoCo's ``set_texts`` waits for a drawn frame; each frame draws the
state and the text of the same sync). When the run ends by
itself (its duration, a divergence) the last frame stays with the status, the reason and the
verdict until the window is closed (:meth:`hold`; ``--close-at-end`` closes it at once).
"""

from __future__ import annotations

import textwrap
import threading
import time

import mujoco
import numpy as np

from ..plant.model import input_quantity
from . import stops

__all__ = ["ViewerSession", "SYNC_S", "Push"]

#: sim time between two viewer syncs [s] (60 frames a second at real time)
SYNC_S = 1.0 / 60.0
#: the camera's distance over the size of the moving bodies' box (cart and rods upright)
FRAME_DISTANCE = 2.5
#: a model's own camera that frames it, used where it has one
OVERVIEW_CAMERA = "overview"
#: how long closing waits for the window's thread to end [s]
CLOSE_WAIT_S = 10.0
#: while the last frame is held: how often the window is polled for its closing [s]
HOLD_POLL_S = 0.05


def _wrap(text: str, width: int = 60) -> str:
    """A long reason on several overlay lines (MuJoCo's overlay does not wrap)."""
    return "\n".join(textwrap.wrap(text, width)) or text


class _Texts:
    """The overlay's text, set by a thread of its own: MuJoCo's ``set_texts`` waits until the
    window has taken the text before it (on a software renderer, up to a second), which the run
    must not wait for. The loop posts its latest text (never queued: a newer one replaces it);
    the thread sets the latest whenever the window has taken the one before.

    The window takes the synced state at the start of a frame and the text at the end of its
    drawing, right after; on a software renderer the frame then takes long to reach the screen
    (its rasterization, in the swap), and a state and a text handed over in that time are
    drawn together by the next frame. A second thread knows when a frame has been drawn (the
    viewer's empty user figures, set again: that waits for a frame just as ``set_texts``
    does); :meth:`ready` says whether one has, since the last text was handed over: then the
    window has taken it, and a sync and its text now are drawn by the same frame."""

    def __init__(self, handle):
        self.handle = handle
        self._cond = threading.Condition()
        self._latest = None
        self._posted = self._shown = 0
        self._handed = self._drawn = 0.0  # time.monotonic(): the last text handed over, the last frame drawn
        self._stop = False
        self._thread = threading.Thread(target=self._run, name="hsmc-mj overlay", daemon=True)
        self._thread.start()
        self._clock = threading.Thread(target=self._frames, name="hsmc-mj frames", daemon=True)
        self._clock.start()

    def post(self, texts: tuple[str, str]) -> None:
        with self._cond:
            self._latest = texts
            self._posted += 1
            self._cond.notify_all()

    def _run(self) -> None:
        while True:
            with self._cond:
                while not self._stop and self._shown == self._posted:
                    self._cond.wait()
                if self._stop:
                    return
                texts, number = self._latest, self._posted
            try:
                self.handle.set_texts([(mujoco.mjtFontScale.mjFONTSCALE_150, mujoco.mjtGridPos.mjGRID_TOPLEFT, *texts)])
            except mujoco.UnexpectedError:  # the window has gone
                return
            with self._cond:
                self._shown = number
                self._handed = time.monotonic()
                self._cond.notify_all()

    def _frames(self) -> None:
        """Each return of ``clear_figures`` (no figures: it draws nothing) but the first (which
        only hands the first over) is a frame drawn."""
        first = True
        while True:
            with self._cond:
                if self._stop:
                    return
            try:
                self.handle.clear_figures()
            except mujoco.UnexpectedError:  # the window has gone
                return
            if first:
                first = False
                continue
            with self._cond:
                self._drawn = time.monotonic()
                self._cond.notify_all()

    def ready(self) -> bool:
        """The window has taken the last posted text (a frame has been drawn since it was
        handed over), or a thread has ended (the window is gone)."""
        with self._cond:
            if not (self._thread.is_alive() and self._clock.is_alive()):
                return True
            return self._shown == self._posted and self._drawn > self._handed

    def wait_shown(self, give_up) -> None:
        """Until the latest posted text has been drawn, or ``give_up()``."""
        with self._cond:
            while self._shown < self._posted and self._thread.is_alive() and not give_up():
                self._cond.wait(HOLD_POLL_S)

    def stop(self) -> None:
        with self._cond:
            self._stop = True
            self._cond.notify_all()


class Push:
    """One perturbation: from ``t0`` to ``t1`` on body ``body`` (the syncs that put its force
    on and took it off: it acts in between), its peak force [N] and the peak of each
    generalized force in paper coordinates."""

    def __init__(self, t0: float, body: str):
        self.t0 = self.t1 = t0
        self.body = body
        self.peak_force = np.zeros(3)
        self.peak_tau: np.ndarray | None = None

    def update(self, t: float, force: np.ndarray, tau: np.ndarray) -> None:
        self.t1 = t
        if np.linalg.norm(force) > np.linalg.norm(self.peak_force):
            self.peak_force = force.copy()
        self.peak_tau = tau.copy() if self.peak_tau is None else np.where(np.abs(tau) > np.abs(self.peak_tau), tau, self.peak_tau)

    def summary(self) -> str:
        f = self.peak_force
        return (f"push at t = {self.t0:.3f} s to {self.t1:.3f} s on {self.body} (viewer): peak force "
                f"{np.linalg.norm(f):.4g} N ({f[0]:+.3g}, {f[1]:+.3g}, {f[2]:+.3g})")

    def event(self, coordinate_names: list[str]) -> tuple[float, str, str]:
        tau = ", ".join(f"{n} {v:+.4g}" for n, v in zip(coordinate_names, self.peak_tau))
        return (self.t0, "WARN", f"{self.summary()}; peak generalized force {tau}")


class ViewerSession:
    """MuJoCo's passive viewer on ``sim``'s model and data, synced from the loop (``on_step``)."""

    def __init__(self, sim, viewer_module=None, on_push=None, close_at_end: bool = False):
        self.sim = sim
        self.on_push = on_push  # called with each Push as it ends (the CLI says so at once)
        self.viewer_module = viewer_module
        self.close_at_end = close_at_end  # False: the last frame stays until the window is closed
        self.handle = None
        self.pushes: list[Push] = []
        self.samples: list[tuple[float, np.ndarray]] = []  # (t, tau_x) at each sync with or around a push
        self._push: Push | None = None
        self._mouse = np.zeros_like(sim.data.xfrc_applied)  # the viewer's part of xfrc_applied
        self._every = max(1, int(round(SYNC_S / sim.control_period)))
        self._qfrc = np.zeros(sim.model.nv)
        self._u_unit = input_quantity(sim.model)["unit"]  # the overlay's u: N, N m or ctrl
        self.closed = False

    def launch(self) -> None:
        viewer = self.viewer_module
        if viewer is None:
            import mujoco.viewer as viewer
        before = set(threading.enumerate())
        sim = self.sim  # the window's first frame draws the plant at its start, not at the model's rest
        sim.plant.write_state(sim.data, sim.x0)  # pose (the run resets to it again: nothing else changes)
        mujoco.mj_forward(sim.model, sim.data)
        # no side panels: the whole window is the plant and the overlay (Tab / Shift+Tab show them)
        self.handle = viewer.launch_passive(sim.model, sim.data, show_left_ui=False, show_right_ui=False)
        self._threads = [t for t in threading.enumerate() if t not in before]  # the window's thread
        self._texts = _Texts(self.handle)
        try:
            self._frame()
            self._overlay(None, "running")
        except mujoco.UnexpectedError:  # closed as soon as it opened
            pass
        if not self._sync():  # the plant at its start, not "loading", until the run's first sync
            self._window_closed()

    def _frame(self) -> None:
        """The model's ``overview`` camera if it has one; else a camera on the moving bodies'
        box (:func:`hsmc_mj.recorders.geometry.plant_frame`, rods upright) from the side, at
        FRAME_DISTANCE times its size: tracking the cart (the body of the first slide joint)
        where there is one, so the plant stays in view wherever it goes; fixed on the box's
        centre for a plant without a cart (an Acrobot, a Furuta pendulum)."""
        from ..recorders.geometry import plant_frame

        m = self.sim.model
        overview = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, OVERVIEW_CAMERA)
        lo, hi = plant_frame(m)
        slides = [j for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_SLIDE]
        with self.handle.lock():
            cam = self.handle.cam
            if overview >= 0:
                cam.type, cam.fixedcamid = mujoco.mjtCamera.mjCAMERA_FIXED, overview
                return
            cam.distance = FRAME_DISTANCE * max(float(np.max(hi - lo)), 0.05)
            cam.azimuth, cam.elevation = 90.0, -10.0  # from -y: the plant swings in the x-z plane
            cam.lookat[:] = (lo + hi) / 2
            if slides:
                cam.type, cam.trackbodyid = mujoco.mjtCamera.mjCAMERA_TRACKING, int(m.jnt_bodyid[slides[0]])
            else:
                cam.type = mujoco.mjtCamera.mjCAMERA_FREE

    def _overlay(self, row: int | None, status: str) -> None:
        """The overlay, top left: t, the paper's state x_{2i-1} (each coordinate), u applied and
        commanded (the last control step's, row ``row``), and the run's status."""
        sim, tr = self.sim, self.sim.trajectory
        names = list(sim.plant.names)
        labels, values = ["t"], [f"{float(sim.data.time):.3f} s"]
        k = None if row is None else row - tr.base
        have = k is not None and 0 <= k < tr.block.shape[0]
        for i, c in enumerate(names):
            unit = "m" if sim.plant.kinds[i] == "position" else "rad"
            labels.append(f"x{2 * i + 1} {c}")
            values.append(f"{tr.x[k, 2 * i]:+.4f} {unit}" if have else "-")
        # u in its own unit (a torque's N m, a geared motor's ctrl: it said N on every plant), four
        # figures (two decimals read a 0.002 N m torque as +0.00; found by an audit)
        unit = self._u_unit
        labels.append("u applied")
        values.append(f"{float(tr.u[k]):+.4g} {unit}" if have else "-")
        if "u_cmd" in tr.extras:
            labels.append("u commanded")
            values.append(f"{float(tr.u_cmd[k]):+.4g} {unit}" if have else "-")
        labels.append("status")
        values.append(status)
        self._texts.post(("\n".join(labels), "\n".join(values)))

    def on_step(self, sim, row: int) -> None:
        """After control step ``row``: every SYNC_S, sync the window and take its perturbation,
        unless the window has not drawn a frame with the text of the last sync yet (a slow
        renderer): that sync is skipped (the run never waits for the window), so that a frame
        draws the state and the text of the same sync."""
        if row % self._every:
            return
        if self.closed:
            return
        if not self._texts.ready():
            if not self._alive():  # closed meanwhile: the sync says so
                self._window_closed()
            return
        xfrc = sim.data.xfrc_applied
        before = xfrc.copy()
        own = before - self._mouse  # the scenario's timed pushes, which sync would zero
        if not self._sync():
            xfrc[:] = before  # (a sync cut short may have zeroed it) to the stop, one step on
            self._window_closed()
            return
        self._mouse = xfrc.copy()
        xfrc += own
        self._record(sim, float(sim.data.time))
        self._overlay(row, "running")

    def _window_closed(self) -> None:
        self.closed = True
        stops.request("the viewer window was closed")

    def _sync(self) -> bool:
        """``viewer.sync()``; False if the window has been closed. The window's thread may
        close and delete the viewer between ``is_running()`` and ``sync()`` (a Quit click at
        that moment); MuJoCo then raises UnexpectedError, which means closed too."""
        h = self.handle
        try:
            if not h.is_running():
                return False
            h.sync()
        except mujoco.UnexpectedError:
            return False
        return True

    def _record(self, sim, t: float) -> None:
        bodies = np.flatnonzero(np.any(self._mouse != 0.0, axis=1))
        if bodies.size == 0:
            if self._push is not None:  # the push ended: a zero sample closes its step in the signal
                self.samples.append((t, np.zeros(sim.plant.n)))
                self._push.t1 = t  # its force acted until this sync took it off
                self._end_push()
            return
        m, d = sim.model, sim.data
        self._qfrc[:] = 0.0
        for b in bodies:
            mujoco.mj_applyFT(m, d, self._mouse[b, :3], self._mouse[b, 3:], d.xipos[b], int(b), self._qfrc)
        tau = np.linalg.solve(np.asarray(sim.plant.T, dtype=float).T, self._qfrc)  # x = T q: tau_q = T^T tau_x
        force = self._mouse[bodies].sum(axis=0)[:3]
        if self._push is None:
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(bodies[0])) or f"body {bodies[0]}"
            self._push = Push(t, name)
            self.samples.append((t, np.zeros(sim.plant.n)))
        self._push.update(t, force, tau)
        self.samples.append((t, tau))

    def _end_push(self) -> None:
        push, self._push = self._push, None
        self.pushes.append(push)
        if self.on_push is not None:
            self.on_push(push)

    def finish(self) -> None:
        """The run has ended: close any push still on."""
        if self._push is not None:
            self._end_push()

    def hold(self, status: str, reason: str | None, verdict: str) -> None:
        """The run is over: the window shows its last frame with the status, the reason and
        the verdict until it is closed (or a stop signal), unless ``close_at_end``."""
        if self.closed or self.handle is None:
            return
        tr = self.sim.trajectory
        last = tr.base + tr.length - 1 if tr.length else None
        text = f"{status}: {verdict}" + (f"\n{_wrap(reason)}" if reason else "")
        # the last pose first, then its text, as on_step does (the text first drew the closing
        # words over the pose of the sync before: found by an audit)
        synced = self._sync()
        self._overlay(last, text + ("" if self.close_at_end else "\n(close the window to exit)"))
        if not synced or self.close_at_end:
            return
        self._texts.wait_shown(lambda: not self._alive() or stops.requested())
        while not stops.requested() and self._alive():
            time.sleep(HOLD_POLL_S)

    def _alive(self) -> bool:
        try:
            return self.handle.is_running()
        except mujoco.UnexpectedError:
            return False

    def events(self) -> list[tuple[float, str, str]]:
        return [p.event(list(self.sim.plant.names)) for p in self.pushes]

    def series(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(t, tau_x) of the pushes as logged: piecewise constant between syncs."""
        if not self.samples:
            return None
        return np.array([s[0] for s in self.samples]), np.array([s[1] for s in self.samples])

    def close(self) -> None:
        """Close the window and wait for its thread: a process that exits while the thread
        still renders crashes in GLFW's teardown."""
        if self.handle is not None:
            if getattr(self, "_texts", None) is not None:
                self._texts.stop()
            try:
                self.handle.close()
            except mujoco.UnexpectedError:  # already closed and deleted by its window
                pass
            for t in getattr(self, "_threads", []):
                t.join(CLOSE_WAIT_S)
