"""A dm_env interface to a scenario's plant: drop any dm_env agent or outside controller in.

``make_env(scenario)`` returns dm_control's ``control.Environment`` over the run that
``hsmc-mj run`` builds from the scenario (:func:`hsmc_mj.scenario.runner.prepare`, i.e.
:func:`hsmc_mj.scenario.build.build`): its stepped plant (with its PyMJCF perturbation), initial state,
disturbance, actuator chain, sensor, timed events and limits are those of the
:class:`~hsmc_mj.loop.simulation.Simulation` it holds, not a second wiring. The action is the
commanded cart force u_cmd (shape (1,)); the actuator chain turns it into the applied force.
The observation ``state`` is the measured state y in the paper's coordinates (the exact
x = (T q, T qdot) interleaved, without sensors). Reward: -(x^T x) with the true state (a
placeholder cost; agents usually bring their own; see docs/python-api.md). An episode ends
when the state leaves the scenario's limits (discount 0) or after ``timing.duration`` seconds.

One environment step is one control period (``timing.control_period``; the physics runs
``control_every`` steps with the action held; the last one ends at ``timing.duration``, shorter
when the duration is not a whole number of periods, as the run's last control step), run by
the closed loop's own stepper (:func:`hsmc_mj.loop.stepper.closed_loop`, the sequence
``hsmc-mj run`` steps) with the action as its law: the actuator chain, the disturbance d
(sampled once per control step and held over it; for ``acceleration`` injection applied as
M(q) T^-1 d with M(q) of every physics step), the timed events (pushes, parameter changes) at their own physics steps and the limits
at every physics step are the closed loop's, not a second copy of it.

Seeding follows dm_control's suite (``dm_control.suite.base.Task``): the task's ``random``, an
``np.random.RandomState`` built from ``make_env(..., seed=)`` (an int >= 0, a RandomState, or
None for the scenario's own ``seed``), draws one *episode seed* per episode, and that seed drives
the episode's random disturbance terms and sensor noise exactly as the scenario's ``seed``
drives them in ``hsmc-mj run``: episode k of ``make_env(scenario, seed=S)`` is the run
``hsmc-mj run scenario --set seed=<env.task.episode_seed>``. Consecutive episodes draw fresh
disturbances; the same ``seed`` gives the same sequence of episodes; Gymnasium's
``reset(seed=...)`` through shimmy's ``DmControlCompatibilityV0`` replaces ``task.random``
and so reproduces an episode as well.

``env.task.policy(observation)`` is the scenario's own controller acting through the
environment (the force ``hsmc-mj run`` would command at that state); see docs/python-api.md.
"""

from __future__ import annotations

import copy
import math
import numbers
import os
import warnings
import weakref
from pathlib import Path
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from .errors import ScenarioError
from .loop import driver
from .loop.disturbances import UniformStream
from .loop.events import ParameterChange, schedule
from .loop.limits import HUGE, MAX_FORCE, first_beyond
from .loop.outcomes import COMPLETED, FORCE
from .loop.stepper import python_stepper
from .loop.trajectory import Trajectory
from .plant.perturbation import copy_parameters

if TYPE_CHECKING:
    from .recorders.episode import EpisodeRecorder

__all__ = ["make_env", "scenario_policy", "EPISODE_SEEDS"]

#: episode seeds are drawn from the task's RandomState in [0, EPISODE_SEEDS)
EPISODE_SEEDS = 2**32


def _dm_control():
    with warnings.catch_warnings():  # dm_control's GLFW probe warns without a display
        warnings.simplefilter("ignore")
        from dm_control.rl import control
        from dm_control import mujoco as dm_mujoco
    return control, dm_mujoco


def make_env(scenario, overrides: str | list[str] | None = None, record: str | list[str] | None = "none",
             out: str | Path = "recordings", log_every: int | None = None, seed=None):
    """A ``dm_env.Environment`` for a scenario: a scenario file or a mapping of scenario keys,
    with ``overrides``, as :func:`hsmc_mj.run` takes them (a mapping's relative paths resolve
    from the working folder at this call). ScenarioError on invalid input, TypeError for an
    argument of the wrong type, as :func:`hsmc_mj.run`.

    ``seed`` (an int >= 0, an ``np.random.RandomState`` or None) becomes the task's ``random``,
    as in ``dm_control.suite``; None uses the scenario's own ``seed`` (so that by default the
    environment is as reproducible as ``hsmc-mj run``); any other type is a TypeError naming
    ``seed``. Each episode draws its episode seed (``env.task.episode_seed``) from it: see the
    module's docstring and :func:`_task_random`.

    ``record`` (``rrd,mcap`` | ``rrd`` | ``mcap`` | ``none`` or None, or a list of formats)
    records every episode like a run of ``hsmc-mj run``: one file per episode and format in
    ``out``, every ``log_every`` control steps (None: the scenario's ``recording.log_every``,
    as ``hsmc-mj run``), read by the same readers; u is the applied force, and the parts and
    surfaces of a controller are NaN (the agent's own are unknown). An episode's files are
    written when it ends (its time limit, or leaving the limits); an episode stopped early is
    written as interrupted by ``env.task.finish_recording()``, the next ``reset()``,
    ``env.close()``, or when the environment is garbage-collected or the interpreter exits. A
    recording's scenario carries the episode's seed."""
    from .api import log_every_arg, overrides_arg, path_arg, record_arg

    where = "hsmc_mj.make_env"
    random = _task_random(seed, where)
    overrides = overrides_arg(overrides, where)
    kinds = record_arg(record, where)
    log_every = log_every_arg(log_every, where)
    out = path_arg(out, "out", where)
    base = Path.cwd()  # a mapping's relative paths: from here, for every episode's recording too
    control, _ = _dm_control()
    # the run hsmc-mj run builds (a ScenarioError names the file or --set); it is never run,
    # so its trajectory block keeps one row (the recorder builds its own, see EpisodeRecorder)
    setup, _ = _prepare(scenario, overrides, ["timing.keep_rows=1"], base, where)
    sim, t = setup.simulation, setup.scenario.timing
    from dm_control.mujoco import wrapper

    physics = _physics_class().from_model(wrapper.MjModel(sim.model))  # shares the compiled model
    task = _ScenarioTask(sim, _task_random(setup.scenario.seed, where) if random is None else random)
    if kinds:
        from .recorders.episode import EpisodeRecorder

        if not isinstance(scenario, (str, os.PathLike)):
            scenario = copy.deepcopy(dict(scenario))  # as it is now, for every episode

        def prepare(extra: list[str]):
            return _prepare(scenario, overrides, extra, base, where)

        if log_every is None:
            log_every = setup.scenario.recording.log_every
        task.recorder = EpisodeRecorder(prepare, kinds, out, log_every)
    env = _Environment(physics, task, time_limit=t.duration, n_sub_steps=sim.control_every)
    if kinds:
        # an episode still open when the environment goes (collected, or the interpreter exits)
        # is finished as interrupted, as hsmc-mj run writes an interrupted run: its rows are kept
        # in complete files, never left as empty temporary ones (close() does it at once)
        _closers.append(weakref.finalize(env, task.finish_recording))
        _finish_at_exit()
    return env


#: the finalizers (:class:`weakref.finalize`) of the environments that record: each writes its
#: environment's open episode, if there is one, once
_closers: list = []
_at_exit_registered = False


def _finish_at_exit() -> None:
    """Have the open episodes written at the interpreter's exit before its threads are shut
    down (``threading``'s exit hooks; plain ``atexit`` elsewhere). At ``atexit`` time, later, the
    writers could no longer load what they use: ``concurrent.futures.thread`` (Rerun's batches
    reach for it) cannot register itself once threading has shut down, and a recording written
    then was missing parts of its .rrd layout. It is imported here for the same reason (in a
    writer forked at exit, importing it would fail), and its own exit hook, registered before
    this one, runs after it."""
    global _at_exit_registered
    _closers[:] = [c for c in _closers if c.alive]
    if _at_exit_registered:
        return
    import atexit
    import importlib
    import threading

    importlib.import_module("concurrent.futures.thread")  # see above

    def finish_open_episodes():
        for closer in list(_closers):
            closer()

    getattr(threading, "_register_atexit", atexit.register)(finish_open_episodes)
    _at_exit_registered = True


def _task_random(seed, where: str) -> np.random.RandomState | None:
    """``seed`` (``make_env``'s, or a scenario's) as the task's RandomState; None stays None.
    An int below 2**32 gives ``RandomState(seed)``, what ``dm_control.suite`` makes of it (the
    episodes of these seeds are what they always were); a larger one, which the scenario
    schema allows and which a run takes (``np.random.default_rng(seed)``, i.e. its
    ``SeedSequence``), gives the RandomState of ``MT19937(SeedSequence(seed))``, which
    ``RandomState(seed)`` refuses. A TypeError naming ``seed`` for another type (a bool, a
    float, a str), a ScenarioError for a negative int."""
    from .api import shown_value

    if seed is None or isinstance(seed, np.random.RandomState):
        return seed
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral):
        raise TypeError(f"{where}: seed: expected a whole number >= 0 (an int), an np.random.RandomState, or None "
                        f"for the scenario's seed; got {shown_value(seed)}")
    seed = int(seed)
    if seed < 0:
        raise ScenarioError(where, "seed", f"expected a whole number >= 0, got {seed}")
    if seed < EPISODE_SEEDS:
        return np.random.RandomState(seed)
    return np.random.RandomState(np.random.MT19937(np.random.SeedSequence(seed)))


def _prepare(scenario, overrides: list[str], settings: list[str], base: Path, where: str):
    """:func:`hsmc_mj.api.prepare_any` of the user's ``scenario`` and ``overrides`` with the
    environment's own ``settings`` (``key=value``, after them). The settings are not the
    user's to answer for: on invalid input the error is the one of the user's input alone (an
    error at a key that a setting also touches would otherwise be blamed on a ``--set`` the
    user never wrote); only an error that the settings alone cause is theirs."""
    from .api import prepare_any

    try:
        return prepare_any(scenario, [*overrides, *settings], base, where)
    except ScenarioError:
        prepare_any(scenario, overrides, base, where)  # raises the user's own error, if it is theirs
        raise


def scenario_policy(env):
    """The scenario's own controller as a policy ``observation -> action`` for ``env``: a
    :func:`make_env` environment or a Gymnasium wrapper of one (shimmy's
    ``DmControlCompatibilityV0``, and wrappers around that). It is ``env.task.policy``: see
    :meth:`_ScenarioTask.policy`."""
    inner = getattr(env, "unwrapped", env)  # the innermost Gymnasium environment (or env itself)
    task = getattr(getattr(inner, "_env", inner), "task", None)  # shimmy keeps the dm_env in _env
    if not isinstance(task, _ScenarioTask):
        raise TypeError(f"{type(env).__name__} is no hsmc_mj.make_env environment (nor a Gymnasium wrapper of one)")
    return task.policy


_PHYSICS = None


def _physics_class():
    """dm_control's Physics whose ``step(nstep)`` runs ``drive(physics, nstep)`` when one is
    set (the task's control period on the loop's own stepper), inside dm_control's check of
    the state; plain dm_control stepping otherwise."""
    global _PHYSICS
    if _PHYSICS is None:
        _, dm_mujoco = _dm_control()

        class StepperPhysics(dm_mujoco.Physics):
            drive = None

            def step(self, nstep: int = 1) -> None:
                if self.drive is None:
                    return super().step(nstep)
                with self.check_invalid_state():
                    self.drive(self, nstep)

        _PHYSICS = StepperPhysics
    return _PHYSICS


def action_law(x, f, b, params, state, parts, layers, surfaces):
    """The environment's law for :func:`hsmc_mj.loop.stepper.closed_loop`: the agent's action
    ``params[0]`` (its parts, layers and surfaces are unknown: NaN)."""
    for row in (parts, layers, surfaces):
        row[:] = math.nan
    return 0, params[0]


def _force(action) -> float:
    """The action as the one finite force it must be: a real number (an int or float, numpy's
    included) or an array of one of shape (1,), as the action spec says; a ValueError naming
    what it is otherwise (None, a bool, a str, another shape such as (1, 1): a (1, 1) from a
    batched policy is as likely a mistake as a (2,), so neither is guessed at)."""
    what = "the action must be one number, the commanded force u_cmd (a number or shape (1,))"
    try:
        a = np.asarray(action) if not isinstance(action, (str, bytes)) else None
    except ValueError:  # a ragged sequence
        a = None
    if a is None or a.dtype.kind not in "iuf":  # None, bools, strings, objects: not a force
        raise ValueError(f"{what}; got {type(action).__name__} {action!r:.80}")
    if a.shape not in ((), (1,)):
        raise ValueError(f"{what}; got an array of shape {a.shape}")
    u = float(a.reshape(-1)[0])
    if not math.isfinite(u):
        raise ValueError(f"the action must be a finite force (u_cmd, shape (1,)); got {u}")
    return u


def _task_base():
    control, _ = _dm_control()
    return control.Task


#: a recorded episode's reason when its state left the limits
LEFT_LIMITS = "the state left the scenario's limits"


class _Environment(_dm_control()[0].Environment):
    """dm_control's ``control.Environment`` whose episode has the run's control steps (when
    ``timing.duration`` is not a multiple of the control period the last is shorter, see
    :meth:`_ScenarioTask._drive`) and whose ``close()`` finishes an open episode's recording
    (status interrupted: its rows so far, the state where it stopped)."""

    def __init__(self, physics, task, **kwargs):
        super().__init__(physics, task, **kwargs)
        # the run's control steps, counted, not dm_control's time_limit / control_timestep in
        # floating point (which a duration that is a multiple of the period can round past)
        self._step_limit = task.simulation.rows

    def step(self, action):
        """dm_control's step, but a state that leaves the limits on the episode's last step ends
        it as a termination (discount 0), as the run calls it diverged: dm_control judges its
        step limit first and never asked the task (it was a truncation, discount 1)."""
        ts = super().step(action)
        if ts.last() and ts.discount == 1.0 and self.task.left_limits(self._physics):
            ts = ts._replace(discount=0.0)
        return ts

    def close(self) -> None:
        self.task.finish_recording()
        super().close()


class _ScenarioTask(_task_base()):
    """The scenario's run as a dm_control task. Everything it steps is the
    :class:`~hsmc_mj.loop.simulation.Simulation` ``simulation``'s (built by ``hsmc-mj run``'s
    build): ``plant`` (stepped), ``nominal``, ``controller``, ``disturbance``, ``actuator``,
    ``sensor``, ``events``, ``limits``, ``x0``. ``random`` (dm_control's) draws each episode's
    ``episode_seed``."""

    def __init__(self, simulation, random=None):
        # dm_control.suite.base.Task's convention, restated (importing dm_control.suite loads
        # every suite domain, over a second): ``random`` is an int seed, a RandomState or None
        if not isinstance(random, np.random.RandomState):
            random = np.random.RandomState(random)
        self._random = random  # the attribute shimmy's reset(seed=) replaces
        sim = self.simulation = simulation
        self.plant, self.nominal, self.x0 = sim.plant, sim.nominal, sim.x0
        self.controller, self.disturbance = sim.controller, sim.disturbance
        self.actuator, self.sensor, self.limits = sim.actuator, sim.sensor, sim.limits
        self.events, self.every = sim.events, sim.control_every
        self.dynamics = sim.dynamics  # the nominal model's f, b (what the controller knows)
        # f, b from the stepped plant's own stage results, as the closed loop reads them when
        # the nominal model is the stepped one and the state is measured exactly
        self._shared_fb = sim.shared_dynamics and self.sensor is None
        # a parameter change rewrites the stepped model: keep its start so every episode starts alike
        changes = any(isinstance(ev, ParameterChange) for ev in self.events)
        self._pristine = copy.copy(self.plant.model) if changes else None
        self._plan: list = []
        self.recorder: EpisodeRecorder | None = None
        self.n = self.plant.n
        self.episode_seed: int | None = None
        self._physics = None
        self._x = np.zeros(2 * self.n)
        self._d = [0.0] * self.n  # the disturbance held over this control step
        self._draws = None
        self._fb = None
        self._action = [0.0]  # the law's params: the action of this control step
        self._steps = 0  # the physics steps the episode has taken (its time: _steps * h, as a run's)
        self._y = None  # the last observation's y: what the agent saw for this control step's action
        # the rows the stepper writes: one at a time (the recorder keeps its own)
        self._row = Trajectory(1, self.n, 1, extras=("u_cmd",))
        self._args = None
        self._lim = sim.limit_vector().tolist()

    @property
    def random(self) -> np.random.RandomState:
        """The task's RandomState (dm_control's ``Task.random``): it draws the episode seeds."""
        return self._random

    def initialize_episode(self, physics):
        data = physics.data.ptr
        # the episode's seed, from dm_control's random (shimmy's reset(seed=) replaces it)
        self.episode_seed = int(self.random.randint(EPISODE_SEEDS, dtype=np.int64))
        self._draws = UniformStream(np.random.default_rng(self.episode_seed))  # as Simulation's draws
        if self.sensor is not None:
            self.sensor.seed = self.episode_seed
            self.sensor.reset()
        if self.actuator is not None:
            self.actuator.reset()
        reset = getattr(self.controller, "reset", None)
        if reset is not None:
            reset()
        self.plant.write_state(data, self.x0)
        data.qfrc_applied[:] = 0.0
        data.ctrl[:] = 0.0
        self._step = 0
        model = physics.model.ptr
        if self._pristine is not None:
            copy_parameters(model, self._pristine)
        data.xfrc_applied[:] = 0.0
        self._plan = schedule(self.events, model, data, model.opt.timestep)
        self._next_event = 0
        self._physics = physics
        self._fb = self.dynamics.bind(data) if self._shared_fb else None
        self._args = self._stepper_args(physics)
        physics.drive = self._drive
        if self.recorder is not None:
            # an episode left unfinished ends as interrupted (the reset has replaced its state)
            self.finish_recording(end_row=False)
            self.recorder.begin(self.episode_seed)
        self._steps = 0

    def policy(self, observation) -> np.ndarray:
        """The scenario's controller's command u_cmd (shape (1,), the action) for an observation
        (``timestep.observation``, its ``"state"`` array, or a dm_env TimeStep): exactly what
        ``hsmc-mj run`` computes at that state, u = controller.compute(y, f(y), b(y)) with f, b
        of the nominal model at the measured y (None for a controller with
        ``needs_dynamics = False``). When the nominal model is the stepped plant, there is no
        sensor and y is the environment's current state, f and b come from the plant's own
        MuJoCo data, as in the closed loop. Raises ControlUndefined where the law is
        undefined (a run then ends ``failed``)."""
        obs = getattr(observation, "observation", observation)
        y = np.asarray(obs["state"] if isinstance(obs, dict) else obs, dtype=float)
        f = b = None
        if self.controller.needs_dynamics:
            if self._fb is not None and np.array_equal(y, self._true_state(self._physics)):
                m, data = self._physics.model.ptr, self._physics.data.ptr
                mujoco.mj_fwdPosition(m, data)  # the stages mj_step1 computes (already current
                mujoco.mj_fwdVelocity(m, data)  # after dm_control's step: the same values)
                f, b = self._fb()
            else:
                f, b = self.dynamics.at_state(y.tolist())
        return np.array([float(self.controller.compute(y.tolist(), f, b))])

    def finish_recording(self, status: str = "interrupted", reason: str | None = "the episode was not finished",
                         end_row: bool = True) -> list[Path]:
        """Write the current episode's recordings (if one is being recorded); their paths. The
        state where the episode stopped is its last row (``end_row``), unless a reset has
        already replaced it."""
        if self.recorder is None or not self.recorder.active:
            return []
        return self.recorder.end(status, reason, self._true_state_of(self.recorder.last_data), self._steps, end_row)

    def action_spec(self, physics):
        from dm_env import specs

        # in u's units, the range the chain's clamps (a saturation stage, the model's own
        # ctrlrange or forcerange, asymmetric or one-sided) let through; without one u is
        # unbounded (a finite stand-in such as 1e10 N would have agents sample forces that blow
        # MuJoCo up)
        lo, hi = self.actuator.u_range if self.actuator else (-np.inf, np.inf)
        if not (np.isfinite(lo) and np.isfinite(hi)):
            return specs.Array(shape=(1,), dtype=np.float64, name="u")
        return specs.BoundedArray(shape=(1,), dtype=np.float64, minimum=lo, maximum=hi, name="u")

    def observation_spec(self, physics):
        """``state``: the measured y, 2n floats in the paper's coordinates (unbounded: the
        rates have no limit, and the last observation of an episode is past its limit)."""
        from dm_env import specs

        return {"state": specs.Array(shape=(2 * self.n,), dtype=np.float64, name="state")}

    def _stepper_args(self, physics) -> tuple:
        """The stepper's arguments over the environment's own MjData (the model is the run's):
        the run's plant, limits, integrator, disturbance map and actuator chain (a fresh
        memory per episode), the action as the law, no sensor in the loop (the observation
        measures y) and no nominal model (the agent brings its own)."""
        sim, engine = self.simulation, driver.PYTHON
        model, data = physics.model.ptr, physics.data.ptr
        mj, plant = driver.plant_args(sim, engine, model, data)
        nominal = self.dynamics.kernel_args(data, False, False, engine)
        disturbance = driver.disturbance_args(sim, engine, np.zeros((1, self.n)), data)
        chain, fixed = driver.stage_args(sim, engine, sensed=False)
        sensor = (*fixed, np.zeros((1, 2 * self.n)), 0, [0.0] * (2 * self.n))
        return mj, plant, nominal, disturbance, driver.row_args(self._row, data), chain, sensor

    def before_step(self, action, physics):
        """This control step's action (the force u_cmd) and disturbance d, for :meth:`_drive`."""
        self._action[0] = _force(action)
        dist = self.disturbance
        if dist.active:
            D = self._args[3][3]
            D[0] = dist.sample(self.simulation.row_times(self._step), self._draws, self._d)

    def _drive(self, physics, nstep: int) -> None:
        """Control step ``_step``'s physics steps on the loop's stepper
        (:func:`hsmc_mj.loop.stepper.closed_loop`, the closed loop's own sequence): the action
        through the actuator chain, d, the events at their physics steps; it ends early at the
        physics step whose state leaves the limits (as a run does; :meth:`get_termination`
        then sees that state). When ``timing.duration`` is not a multiple of the control period
        the last control step is shorter: it ends at the run's last physics step (t = duration),
        as the run's does. The stages of the state it ends on are computed (``mj_step1``, as
        dm_control's own step leaves them)."""
        mj, plant, nominal, disturbance, rows, chain, sensor = self._args
        row, every, plan = self._step, self.every, self._plan
        step, end = row * every, min(row * every + nstep, self.simulation.steps)
        code = COMPLETED
        while step < end and code == COMPLETED:
            while self._next_event < len(plan) and plan[self._next_event][0] <= step:
                plan[self._next_event][1]()
                self._next_event += 1
            stop = min(end, plan[self._next_event][0]) if self._next_event < len(plan) else end
            code, written, step, _, value = python_stepper(action_law)(
                (step, stop, row, row, every), mj, plant, nominal, disturbance, rows, self._action,
                None, chain, sensor, [0])
            if written > row:
                self._record(physics)
        self._steps = step
        if code == FORCE:
            raise ValueError(f"the action is not a force below {MAX_FORCE:g} N: u = {value}")
        mujoco.mj_step1(physics.model.ptr, physics.data.ptr)

    def _record(self, physics) -> None:
        """The control step's row (the state before its action, the forces, d, and the y the
        agent observed before it, as a run's row holds its controller's y) to the recorder."""
        if self.recorder is not None and self.recorder.active:
            tr = self._row
            d = self._d if self.disturbance.active else None
            self.recorder.add(self._step, tr.x[0].copy(), float(tr.u[0]), float(tr.u_cmd[0]), d, physics.data.ptr,
                              self._y)

    def _outside(self, x: np.ndarray) -> bool:
        """The loop's divergence test (:mod:`hsmc_mj.loop.limits`) on the state x."""
        return not float(np.sum(np.abs(x))) < HUGE or first_beyond(x.tolist(), self._lim) >= 0

    def left_limits(self, physics) -> bool:
        """Whether the true state is outside the scenario's limits now (the run's divergence)."""
        return self._outside(self._true_state(physics))

    def after_step(self, physics):
        self._step += 1  # control steps
        rec = self.recorder
        if rec is not None and rec.active and rec.full:  # the last row: diverged on it, as the run says
            x = self._true_state(physics).copy()
            if self._outside(x):
                rec.end("diverged", LEFT_LIMITS, x, self._steps)
            else:
                rec.end("completed", None, x, self._steps)

    def state(self) -> np.ndarray:
        """The true state x (paper coordinates) at the environment's current physics step, a
        fresh array (the observation is the measured y, which differs with sensors)."""
        return self._true_state(self._physics).copy()

    def _true_state(self, physics):
        return self.plant.read_state(physics.data.ptr, self._x)

    def _true_state_of(self, data):
        return self.plant.read_state(data, np.zeros(2 * self.n)) if data is not None else np.full(2 * self.n, np.nan)

    def get_observation(self, physics):
        data = physics.data.ptr
        if self.sensor is None:
            y = self._true_state(physics).copy()
        else:
            y = np.array(self.sensor.measure(data.qpos.tolist(), data.qvel.tolist()))
            self._y = y.copy()  # the next control step's row records it (see _record)
        return {"state": y}

    def get_reward(self, physics):
        x = self._true_state(physics)
        return float(-(x @ x))

    def get_termination(self, physics):
        x = self._true_state(physics)
        if self._outside(x):
            if self.recorder is not None and self.recorder.active:
                self.recorder.end("diverged", LEFT_LIMITS, x.copy(), self._steps)
            return 0.0
        return None
