"""The compiled loop (hsmc_mj.loop.kernel) gives the very same runs as the Python loop."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hsmc_mj.loop import kernel
from hsmc_mj.scenario.runner import prepare, run_setup

from conftest import SCENARIOS


@pytest.fixture(autouse=True)
def _needs_the_kernel():
    if (why := kernel.available()) is not None:  # asked at run time: collecting loads nothing
        pytest.skip(f"the compiled engine is not available: {why}")

CASES = [
    ("paper_fig3.yaml", []),
    ("paper_fig3.yaml", ["timing.integrator=euler", "seed=3"]),
    ("paper_fig3.yaml", ["timing.integrator=implicitfast", "controller.compensator=none"]),
    ("paper_fig3.yaml", ["controller.compensator=as_printed", "controller.switching={function: sat, phi: 0.05}"]),
    ("paper_fig3.yaml", ["controller.switching={function: tanh, phi: 0.02}", "controller.ordering=[upper, lower, cart]"]),
    ("paper_fig3.yaml", ["timing.control_period=2e-3", "disturbance.injection=force",
                         "disturbance.terms=[{type: sine, amplitude: [0.001, 0.001, 0.2], frequency: 1.5}]"]),
    ("paper_fig3.yaml", ["disturbance.enabled=false"]),
    ("paper_fig6_single_layer.yaml", []),
    ("single_layer_from_poles.yaml", ["controller.compensator=robust"]),
    ("paper_single_layer_large.yaml", []),  # diverges
    ("realism/mass_plus_20.yaml", []),  # a perturbed plant: the nominal model on its own data
    ("realism/longer_rods_friction.yaml", ["timing.integrator=euler"]),
    ("realism/lqr_small.yaml", []),
    ("realism/lqr_large.yaml", []),  # diverges
    # the limits between control steps: a force held 0.5 s (the pendulums fall), a rate limit
    ("paper_fig3.yaml", ["timing.control_period=0.5"]),
    ("paper_fig3.yaml", ["timing.control_period=7e-3", "limits={angle: pi/2, position: 10, x6: 0.4}"]),
]


def _controllers(n: int) -> dict[str, str]:
    """Every controller kind for a model of n subsystems, as a --set override."""
    poles = ", ".join(str(-2.0 - k) for k in range(2 * n - 1))
    Q = ", ".join(["100, 1"] * n)
    return {"hsmc": "controller.compensator=robust",
            "single_layer": f"controller={{type: single_layer, poles: [{poles}], k: 5, eta: 1}}",
            "lqr": f"controller={{type: lqr, Q: [{Q}], R: 0.01}}"}


GRID = [(name, integrator, kind, override)
        for name, n in (("cart_pendulum_hsmc.yaml", 2), ("paper_fig3.yaml", 3), ("cart_triple_pendulum_hsmc.yaml", 4))
        for integrator in ("euler", "rk4", "implicit", "implicitfast")
        for kind, override in _controllers(n).items()]


@pytest.mark.parametrize("name, integrator, kind, override", GRID, ids=[f"{g[0][:-5]}-{g[1]}-{g[2]}" for g in GRID])
def test_both_engines_agree_for_n_2_3_4_every_integrator_and_controller(name, integrator, kind, override):
    ov = [f"timing.integrator={integrator}", override, "timing.duration=1"]
    py_report = run(SCENARIOS / name, ov, "python")
    built = type(py_report.setup.simulation.controller).__name__
    assert built == {"hsmc": "HierarchicalSMC", "single_layer": "SingleLayerSMC", "lqr": "LQR"}[kind]
    py, co = py_report.result, run(SCENARIOS / name, ov, "compiled").result
    assert (co.status, co.reason, co.steps) == (py.status, py.reason, py.steps)
    assert co.trajectory.length == py.trajectory.length > 0
    assert np.array_equal(co.trajectory.block, py.trajectory.block, equal_nan=True)
    assert np.array_equal(co.final_state, py.final_state, equal_nan=True)


def run(path, overrides, engine):
    durations = [o for o in overrides if o.startswith("timing.duration=")]
    setup, resolved = prepare(path, overrides + ([] if durations else ["timing.duration=3"]))
    setup.simulation.engine = engine
    assert setup.simulation.engine_for_run() == engine
    return run_setup(setup, resolved)


@pytest.mark.parametrize("name, overrides", CASES, ids=[f"{c[0]}{c[1]}" for c in CASES])
def test_compiled_run_is_bit_identical_to_the_python_run(name, overrides):
    py = run(SCENARIOS / name, overrides, "python")
    co = run(SCENARIOS / name, overrides, "compiled")
    assert (co.result.status, co.result.reason, co.result.steps) == (py.result.status, py.result.reason, py.result.steps)
    assert co.result.trajectory.length == py.result.trajectory.length > 0
    np.testing.assert_array_equal(co.result.trajectory.block, py.result.trajectory.block)
    np.testing.assert_array_equal(co.result.final_state, py.result.final_state)
    assert co.metrics == py.metrics


def test_the_report_names_the_engine_and_why_not_compiled():
    co = run(SCENARIOS / "paper_fig3.yaml", [], "compiled").to_json()
    py = run(SCENARIOS / "paper_fig3.yaml", [], "python").to_json()
    assert (co["engine"], co["engine_reason"]) == ("compiled", None)
    assert (py["engine"], py["engine_reason"]) == ("python", "engine: python was asked for")
    setup, resolved = prepare(SCENARIOS / "paper_fig3.yaml", ["timing.duration=0.1"])
    setup.simulation.engine = "compiled"
    class PerStep:  # a per-step observer needs the Python loop
        def start(self, sim): pass
        def control_step(self, sim, row): pass
        def finish(self, sim, result): pass

    setup.simulation.observers.append(PerStep())
    report = run_setup(setup, resolved).to_json()
    assert (report["engine"], report["engine_reason"]) == ("python", "a per-step observer is attached")


def test_an_undefined_control_law_fails_alike():
    # a singular tolerance this large declares the law undefined where |b_i| is small
    ov = ["controller.singular_tol=0.05", "initial_state=[0.44, 0, 0.17, 0, 0, 0]"]  # |b2| / |b1| = 0.014
    py = run(SCENARIOS / "paper_fig3.yaml", ov, "python")
    co = run(SCENARIOS / "paper_fig3.yaml", ov, "compiled")
    assert py.result.status == co.result.status == "failed"
    assert co.result.reason == py.result.reason and "b_i" in co.result.reason
    assert co.result.end_time == py.result.end_time
    # both end on the end row: the state at which the law was undefined, the force held
    np.testing.assert_array_equal(co.result.trajectory.block, py.result.trajectory.block)
    tr = py.result.trajectory
    assert tr.closed and tr.t[-1] == py.result.end_time and np.array_equal(tr.x[-1], py.result.final_state)


def test_runs_the_kernel_cannot_take_fall_back_to_python():
    setup, _ = prepare(SCENARIOS / "paper_fig3.yaml", ["timing.duration=0.1"])
    sim = setup.simulation
    sim.engine = "compiled"
    sim.observers.append(object())  # a per-step observer needs the Python loop
    assert kernel.eligible(sim) == "a per-step observer is attached"
    assert sim.engine_for_run() == "python"


@pytest.mark.parametrize("overrides", [["timing.control_period=0.5"], ["timing.control_period=7e-3", "limits={x6: 0.4}"]])
def test_both_engines_stop_at_the_physics_step_that_leaves_the_limits(overrides):
    py = run(SCENARIOS / "paper_fig3.yaml", overrides, "python").result
    co = run(SCENARIOS / "paper_fig3.yaml", overrides, "compiled").result
    every = round(float(overrides[0].split("=")[1]) / 1e-3)
    assert py.status == co.status == "diverged" and py.reason == co.reason and "exceeds the limit" in py.reason
    assert py.steps == co.steps and py.steps % every != 0 and co.end_time == py.end_time == py.steps * 1e-3
    # both end on the end row: the state beyond the limit, at that physics step's time
    for res in (py, co):
        assert res.trajectory.closed and res.trajectory.t[-1] == res.end_time
        np.testing.assert_array_equal(res.trajectory.x[-1], res.final_state)


def test_a_second_process_loads_the_compiled_loop_from_numbas_cache(tmp_path):
    """The kernel is compiled once per machine, not once per process: a second process finds
    it in numba's on-disk cache (no new cache file, no compilation). A cached closure, or a
    law passed as a dispatcher argument, would miss every time (their keys differ per
    process). Runs against an isolated NUMBA_CACHE_DIR, so the first process compiles."""
    import os
    import subprocess
    import sys

    probe = ("from hsmc_mj.scenario.runner import prepare, run_setup\n"
             "from hsmc_mj.loop import _compiled_loop as c\n"
             "s, r = prepare(%r, ['timing.duration=0.01']); s.simulation.engine = 'compiled'\n"
             "assert s.simulation.engine_for_run() == 'compiled'; run_setup(s, r)\n"
             "loop = c.kernel_for(c.compiled(s.simulation.controller.compiled_law().law))\n"
             "st = loop.stats; print(sum(st.cache_hits.values()), sum(st.cache_misses.values()))\n"
             % str(SCENARIOS / "paper_fig3.yaml"))
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    counts, files = [], []
    for _ in range(2):
        done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=600, env=env)
        assert done.returncode == 0, done.stderr
        counts.append(tuple(map(int, done.stdout.split())))
        files.append(sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*") if p.is_file()))
    assert counts[0] == (0, 1)  # compiled in the first process
    hits, misses = counts[1]
    assert hits >= 1 and misses == 0, counts
    assert files[0] and files[1] == files[0]  # the cache did not grow


def _with_plugin(engine):
    """paper_fig3 with the plug-in controller of tests/plugin_laws.py (LQR-like gains)."""
    from plugin_laws import ClippedFeedback

    from hsmc_mj.loop.simulation import Trajectory

    setup, resolved = prepare(SCENARIOS / "paper_fig3.yaml", ["timing.duration=2"])
    sim = setup.simulation
    sim.controller = ClippedFeedback(run(SCENARIOS / "realism/lqr_small.yaml", ["timing.duration=0.01"],
                                         "python").setup.simulation.controller.K, u_max=40.0)
    sim.trajectory = Trajectory(sim.trajectory.block.shape[0], setup.stepped_plant.n, 1)
    sim.engine = engine
    assert sim.engine_for_run() == engine
    return sim.run()


def test_a_plugin_law_runs_compiled_bit_for_bit_as_in_python():
    py, co = _with_plugin("python"), _with_plugin("compiled")
    assert (co.status, co.reason, co.steps, co.engine) == (py.status, py.reason, py.steps, "compiled")
    assert np.array_equal(co.trajectory.block, py.trajectory.block, equal_nan=True)
    assert co.trajectory.layers[co.trajectory.length - 2, 0] == co.trajectory.length - 1  # its state counted


def test_a_plugin_law_hits_numbas_cache_in_every_process(tmp_path):
    """A law given to the kernel (not one it knows) is cached on disk too: over three fresh
    processes, the first compiles, the others load, and the cache's files stay the same."""
    import os
    import subprocess
    import sys

    probe = ("import sys; sys.path.insert(0, %r)\n"
             "from test_kernel import _with_plugin\n"
             "from hsmc_mj.loop import _compiled_loop as c\n"
             "from plugin_laws import clipped_feedback_law\n"
             "_with_plugin('compiled')\n"
             "st = c.kernel_for(c.compiled(clipped_feedback_law)).stats\n"
             "print(sum(st.cache_hits.values()), sum(st.cache_misses.values()))\n" % str(Path(__file__).parent))
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    counts, files = [], []
    for _ in range(3):
        done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=600, env=env)
        assert done.returncode == 0, done.stderr
        counts.append(tuple(map(int, done.stdout.split()[-2:])))
        files.append(sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*") if p.is_file()))
    assert counts == [(0, 1), (1, 0), (1, 0)], counts
    assert files[0] and files[0] == files[1] == files[2]


def test_importing_the_package_and_its_laws_does_not_import_numba():
    import subprocess
    import sys

    probe = ("import sys\n"
             "import hsmc_mj, hsmc_mj.loop.simulation, hsmc_mj.loop.kernel, hsmc_mj.scenario.runner, hsmc_mj.compilable\n"
             "import hsmc_mj.controllers.hsmc, hsmc_mj.controllers.lqr, hsmc_mj.controllers.single_layer\n"
             "print('numba' in sys.modules)\n")
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["False"]
