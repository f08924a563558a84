"""The closed loop inside MuJoCo's interactive viewer (``hsmc-mj view``).

:class:`ViewerSession` opens ``mujoco.viewer.launch_passive`` on the run's own model and data;
the run is paced to real time (:class:`hsmc_mj.loop.pacing.Pacer`) and every
:data:`SYNC_S` of sim time the session calls ``viewer.sync()``. In passive mode ``sync``
copies the state to the window and writes the user's mouse perturbation (Ctrl+double-click
selects a body, Ctrl+right-drag pushes it) into ``data.xfrc_applied``, zeroing the rest; the
session keeps the scenario's own timed pushes beside it (they use ``xfrc_applied`` too). The
perturbation then acts on the plant over the physics steps up to the next sync.

Every perturbation is recorded as a push: its interval, body and peak force go to the run's
``/events`` ("push at t = ..."), and the generalized force it applies in the paper's
coordinates (``mj_applyFT`` at the body's centre of mass, then ``tau_x = T^-T tau_q``,
since ``x = T q``) is logged as ``signals/disturbances/push`` (:attr:`samples`). Closing
the window ends the run (``interrupted``, "the viewer window was closed"), like Ctrl-C.
"""

from __future__ import annotations

import threading

import mujoco
import numpy as np

from . import stops

__all__ = ["ViewerSession", "SYNC_S", "Push"]

#: sim time between two viewer syncs [s] (60 frames a second at real time)
SYNC_S = 1.0 / 60.0
#: the camera's distance from the tracked cart [m]
FRAME_DISTANCE = 0.8
#: how long closing waits for the window's thread to end [s]
CLOSE_WAIT_S = 10.0


class Push:
    """One perturbation: from ``t0`` to ``t1`` on body ``body``, its peak force [N] and the
    peak of each generalized force in paper coordinates."""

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
        return (f"push at t = {self.t0:.4g} s to {self.t1:.4g} s on {self.body} (viewer): peak force "
                f"{np.linalg.norm(f):.4g} N ({f[0]:+.3g}, {f[1]:+.3g}, {f[2]:+.3g})")

    def event(self, coordinate_names: list[str]) -> tuple[float, str, str]:
        tau = ", ".join(f"{n} {v:+.4g}" for n, v in zip(coordinate_names, self.peak_tau))
        return (self.t0, "WARN", f"{self.summary()}; peak generalized force {tau}")


class ViewerSession:
    """MuJoCo's passive viewer on ``sim``'s model and data, synced from the loop (``on_step``)."""

    def __init__(self, sim, viewer_module=None, on_push=None):
        self.sim = sim
        self.on_push = on_push  # called with each Push as it ends (the CLI says so at once)
        self.viewer_module = viewer_module
        self.handle = None
        self.pushes: list[Push] = []
        self.samples: list[tuple[float, np.ndarray]] = []  # (t, tau_x) at each sync with or around a push
        self._push: Push | None = None
        self._mouse = np.zeros_like(sim.data.xfrc_applied)  # the viewer's part of xfrc_applied
        self._every = max(1, int(round(SYNC_S / (sim.control_every * sim.timestep))))
        self._qfrc = np.zeros(sim.model.nv)
        self.closed = False

    def launch(self) -> None:
        viewer = self.viewer_module
        if viewer is None:
            import mujoco.viewer as viewer
        before = set(threading.enumerate())
        self.handle = viewer.launch_passive(self.sim.model, self.sim.data)
        self._threads = [t for t in threading.enumerate() if t not in before]  # the window's thread
        try:
            self._frame()
        except mujoco.UnexpectedError:  # closed as soon as it opened
            pass
        if not self._sync():  # the plant at its start, not "loading", until the run's first sync
            self._window_closed()

    def _frame(self) -> None:
        """The camera follows the cart (the body of the first slide joint) from close by: the
        plant stays in view, and large enough to pick and push, wherever the cart goes."""
        m = self.sim.model
        slides = [j for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_SLIDE]
        body = int(m.jnt_bodyid[slides[0]]) if slides else 1
        with self.handle.lock():
            cam = self.handle.cam
            cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
            cam.trackbodyid = body
            cam.distance = FRAME_DISTANCE

    def on_step(self, sim, row: int) -> None:
        """After control step ``row``: every SYNC_S, sync the window and take its perturbation."""
        if row % self._every:
            return
        if self.closed:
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
            try:
                self.handle.close()
            except mujoco.UnexpectedError:  # already closed and deleted by its window
                pass
            for t in getattr(self, "_threads", []):
                t.join(CLOSE_WAIT_S)
