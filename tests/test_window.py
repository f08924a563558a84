"""Runs that keep only a window of their rows (timing.keep_rows): same run, flat memory.

References: the same scenario run with every row kept (the trajectory, its metrics and its
recordings), and tracemalloc's peak for runs ten times as long.
"""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

from conftest import SCENARIOS, hsmc_mj_command  # noqa: F401
from hsmc_mj.recorders.readback import load
from hsmc_mj.recorders import make_recorder
from hsmc_mj.scenario.runner import prepare, run_setup

FIG3 = SCENARIOS / "paper_fig3.yaml"


def _run(overrides, engine="python", record=None, log_every=1):
    setup, resolved = prepare(FIG3, overrides)
    setup.simulation.engine = engine
    rec = make_recorder(setup, resolved, record, ("rrd", "mcap"), log_every) if record is not None else None
    report = run_setup(setup, resolved)
    return report, rec


@pytest.mark.parametrize("keep", [1, 257, 700, 2999, 3000])  # 3000: the end row alone refills the block
def test_a_window_run_is_the_same_run(engine, keep):
    full, _ = _run(["timing.duration=3"], engine)
    win, _ = _run(["timing.duration=3", f"timing.keep_rows={keep}"], engine)
    ft, wt = full.result.trajectory, win.result.trajectory
    # the block holds keep rows and refills from its top: the last base is a multiple of keep
    # 3000 control steps and the end row
    assert 0 < wt.length <= keep and wt.base % keep == 0 and wt.base + wt.length == ft.length == 3001
    assert wt.closed and ft.closed
    np.testing.assert_array_equal(wt.block[: wt.length], ft.block[wt.base :])
    np.testing.assert_array_equal(win.result.final_state, full.result.final_state)
    for key, value in full.metrics.items():
        got = win.metrics[key]
        if isinstance(value, float) and key.startswith(("ise.", "chattering")):
            # sums taken window by window: the same sum in another order
            assert got == pytest.approx(value, rel=1e-12, abs=1e-300), key
        else:
            assert got == value, key


@pytest.mark.parametrize("keep", [1, 100, 257, 999, 1000, 2999, 3000, 3001, 5000])
def test_a_window_run_gives_its_last_rows(engine, keep):
    """The result's last rows are the run's last ``keep`` rows (the end row included), however
    the run's rows fall into windows: 1000 and 3000 divide its 3000 control steps, so its block
    has just refilled with the end row alone (a block of one row, the audit's case)."""
    import hsmc_mj

    full, _ = _run(["timing.duration=3"], engine)
    win, _ = _run(["timing.duration=3", f"timing.keep_rows={keep}"], engine)
    ft, last = full.result.trajectory, win.result.last_rows()
    kept = min(keep, ft.length)
    assert last.length == kept and last.base == ft.length - kept and last.closed
    np.testing.assert_array_equal(last.block[: last.length], ft.block[ft.length - kept :])
    if keep in (1000, 3000):
        assert win.result.trajectory.length == 1  # the end row alone: the case the rows complete
    # what a researcher reads: the API's DataFrame, indexed by the run's row number
    frame = hsmc_mj.run(FIG3, ["timing.duration=3", f"timing.keep_rows={keep}"]).trajectory
    whole = hsmc_mj.run(FIG3, ["timing.duration=3"]).trajectory
    assert len(frame) == kept
    assert frame.equals(whole.iloc[len(whole) - kept :])


def test_a_run_that_stops_right_after_its_window_filled_ends_on_its_end_row(engine):
    """The window is full when the run diverges: the end row holds the force of the row that
    the window just handed over (the compiled loop hands the block over before the step that
    diverges, the Python loop when the end row comes)."""
    path = SCENARIOS / "paper_single_layer_large.yaml"
    setup, resolved = prepare(path, [])
    setup.simulation.engine = engine
    full = run_setup(setup, resolved)
    ft = full.result.trajectory
    assert full.result.status == "diverged" and ft.closed
    keep = ft.length - 1  # the control steps' rows fill the window exactly
    setup, resolved = prepare(path, [f"timing.keep_rows={keep}"])
    setup.simulation.engine = engine
    win = run_setup(setup, resolved)
    wt = win.result.trajectory
    assert (win.result.status, win.result.reason, win.result.end_time) == (full.result.status, full.result.reason, full.result.end_time)
    assert wt.closed and wt.base == keep and wt.length == 1
    np.testing.assert_array_equal(wt.block[0], ft.block[-1])
    assert wt.u[0] == ft.u[-2]  # the force held
    assert win.metrics == full.metrics


def test_settling_at_a_window_edge_is_found():
    """A band exit on the last row of a window: the settling time is the next window's first row."""
    full, _ = _run(["timing.duration=3"])
    x1 = full.result.trajectory.x[:, 0]
    band = full.setup.tolerances[0]  # the scenario's settling band of x1
    last_out = int(np.flatnonzero(~(np.abs(x1) <= band))[-1])
    win, _ = _run(["timing.duration=3", f"timing.keep_rows={last_out + 1}"])
    assert win.metrics["settle_time.x1"] == full.metrics["settle_time.x1"] == pytest.approx((last_out + 1) * 1e-3)


@pytest.mark.parametrize("writer", ["0", "1"])
def test_a_window_run_records_every_row(tmp_path, engine, writer, monkeypatch):
    monkeypatch.setenv("HSMC_MJ_RECORD_IN_PROCESS", writer)
    full, _ = _run(["timing.duration=2.5"], engine)
    _, rec = _run(["timing.duration=2.5", "timing.keep_rows=300"], engine, tmp_path, log_every=7)
    ft = full.result.trajectory
    rows = np.array(sorted(set(range(0, ft.length, 7)) | {ft.length - 1}))  # and the end row
    for path in rec.paths:
        r = load(path)
        np.testing.assert_array_equal(r.step, rows)
        np.testing.assert_array_equal(r.x, ft.x[rows])
        np.testing.assert_array_equal(r.u, ft.u[rows])
        np.testing.assert_array_equal(r.d, ft.d[rows])
        assert r.meta["metrics"]["settle_time.x1"] == full.metrics["settle_time.x1"]


def _peak_mib(overrides) -> tuple[float, int]:
    """The traced peak [MiB] of building and running the scenario, and its trajectory's row
    width [doubles]."""
    setup, resolved = prepare(FIG3, overrides)  # warm: imports and caches outside the trace
    tracemalloc.start()
    try:
        setup, resolved = prepare(FIG3, overrides)
        run_setup(setup, resolved)
        return tracemalloc.get_traced_memory()[1] / 2**20, setup.simulation.trajectory.width
    finally:
        tracemalloc.stop()


def test_memory_stays_flat_with_a_window_and_grows_without():
    """Ten times as long a run: with a window the peak stays where it was; without, it grows by
    the extra rows' doubles (the block is the only thing that grows with the run)."""
    short, long_ = ["timing.duration=1"], ["timing.duration=10"]
    window = ["timing.keep_rows=1000"]
    flat = _peak_mib(short + window)[0], _peak_mib(long_ + window)[0]
    (small, width), (big, _) = _peak_mib(short), _peak_mib(long_)
    assert flat[1] < 1.2 * flat[0] + 0.1, flat
    extra = 9000 * width * 8 / 2**20  # 9000 more rows kept without a window (1.4 MiB)
    assert 0.9 * extra < big - small < 1.5 * extra + 0.5, (small, big, extra)


def test_trajectory_output_needs_every_row(tmp_path):
    import subprocess

    done = subprocess.run([*hsmc_mj_command(), "run", str(FIG3), "--set", "timing.duration=1", "--set", "timing.keep_rows=100",
                           "--record", "none", "--trajectory", str(tmp_path / "t.csv")], capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert "timing.keep_rows" in done.stderr and "--trajectory" in done.stderr
    assert not (tmp_path / "t.csv").exists()
