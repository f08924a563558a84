"""`hsmc-mj bench` runs end to end and prints its tables: every row, each figure a positive
number of microseconds, each ratio the quotient of the figures it names. Speed itself is the
benchmark's business, not the tests': no test compares two timings (on a busy machine a
Python loop once measured faster than its own floor)."""

from __future__ import annotations

import os
import re
import subprocess

from conftest import hsmc_mj_command

ENV = dict(os.environ, CI="1")


def assert_printed_ratio(ratio, num, den) -> None:
    """``ratio`` is ``num / den``, all three as printed: within what their rounding to the
    printed digits allows (1.08 / 0.32 may print as 3.32: 1.084 / 0.3265)."""
    def value(s):
        s = str(s)
        digits = len(s.split(".")[1]) if "." in s else 0
        return float(s), 0.5 * 10.0 ** -digits
    (r, dr), (n, dn), (d, dd) = value(ratio), value(num), value(den)
    assert d > dd, (ratio, num, den)
    bounds = [(n + a) / (d + b) for a in (-dn, dn) for b in (-dd, dd)]  # either sign of num
    assert min(bounds) - dr - 1e-12 <= r <= max(bounds) + dr + 1e-12, (ratio, num, den)


def test_bench_prints_the_loop_and_recording_tables():
    done = subprocess.run([*hsmc_mj_command(), "bench", "--repeats", "1", "--seconds", "0.2", "--no-scaling"],
                          env=ENV, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    out = done.stdout
    assert "recording (both recorders" in out, out
    loop_table, rec_table = out.split("recording (both recorders")
    loop = {m[0]: list(m[1:]) for m in re.findall(
        r"^(euler|implicitfast|rk4)\s+([\d.]+)\s+([\d.]+)\s+([\d.]+)x", loop_table, re.M)}
    assert set(loop) == {"euler", "implicitfast", "rk4"}, out
    for integ, (floor, python, ratio) in loop.items():
        assert float(python) > 0 and float(floor) > 0, (integ, out)
        assert_printed_ratio(ratio, python, floor)
    # with the compiled engine: its loop against the untimed floor and the same stepping compiled bare
    compiled = re.findall(r"^(euler|implicitfast|rk4)\s+[\d.]+\s+[\d.]+\s+[\d.]+x\s+([\d.]+)\s+([\d.]+)\s+([\d.]+)x"
                          r"\s+([\d.]+)\s+([\d.]+)x", loop_table, re.M)
    assert len(compiled) == (3 if "C floor us" in loop_table else 0), out
    for integ, untimed, loop_us, ratio, bare_us, c_ratio in compiled:
        assert float(loop_us) > 0 and float(bare_us) > 0 and float(untimed) > 0, (integ, out)
        assert_printed_ratio(ratio, loop_us, untimed)
        assert_printed_ratio(c_ratio, loop_us, bare_us)
    rec = re.findall(r"^(euler|implicitfast|rk4)\s+([\d.]+)\s+([\d.]+)\s+([\d.]+)x\s+([\d.]+)\s+([\d.]+)x", rec_table, re.M)
    assert [r[0] for r in rec] == ["euler", "implicitfast", "rk4"], out
    for _, bare, recorded, ratio, us, _ in rec:
        assert_printed_ratio(ratio, recorded, bare)
        assert abs(float(us) - float(recorded) / 10_000 * 1e6) < 0.01 * float(us) + 0.01  # the 10 s run: 10 000 steps
    # the realism rows: every scenario on RK4 and Euler, each engine's ratio to that row's floor
    from hsmc_mj.cli.bench import REALISM, REALISM_TARGETS

    realism = re.findall(r"^(\w+)\s+(rk4|euler)\s+([\d.]+)\s+([\d.]+)\s+([\d.]+)x"
                         r"(?:\s+([\d.]+)\s+([\d.]+)\s+([\d.]+)x)?\s+([\d.]+)x$", loop_table, re.M)
    assert [(r[0], r[1]) for r in realism] == [(s, i) for s in REALISM for i in REALISM_TARGETS], out
    for name, integ, floor, python, ratio, untimed, compiled_us, compiled_ratio, target in realism:
        assert float(python) > 0 and float(floor) > 0, (name, integ, out)
        assert_printed_ratio(ratio, python, floor)
        assert bool(compiled_us) == ("C floor us" in loop_table), (name, integ, out)
        if compiled_us:
            assert_printed_ratio(compiled_ratio, compiled_us, untimed)
        assert float(target) == REALISM_TARGETS[integ]


def test_the_record_overhead_bench_times_every_configuration(tmp_path):
    """bench/record_overhead.py runs the real command for each --record and prints medians and
    ratios against --record none measured in the same session (two repeats: it works, no
    timing is asserted)."""
    import sys

    from conftest import ROOT

    done = subprocess.run([sys.executable, str(ROOT / "bench" / "record_overhead.py"), "--repeats", "1",
                           "--set", "timing.duration=0.5"], env=ENV, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    rows = {m[0]: (float(m[1]), float(m[2])) for m in re.findall(
        r"^(rrd,mcap in process|rrd,mcap|rrd|mcap|none)\s+([\d.]+)\s+[\d.]+\s+([\d.]+)x$", done.stdout, re.M)}
    assert set(rows) == {"rrd,mcap", "rrd", "mcap", "none", "rrd,mcap in process"}, done.stdout
    base = rows["none"][0]
    for median, ratio in rows.values():
        assert median > 0 and abs(ratio - median / base) < 0.01 + 0.01 * ratio, done.stdout
    sim = re.search(r"^the simulation itself .*: ([\d.]+) s; rrd,mcap adds (-?[\d.]+) s: (-?[\d.]+)x the simulation "
                    r"\(target: less than it, (met|NOT met)\)$", done.stdout, re.M)
    assert sim, done.stdout
    sim_s, added, ratio, verdict = float(sim[1]), float(sim[2]), float(sim[3]), sim[4]
    assert 0 < sim_s < base, done.stdout  # the run alone is part of the whole command
    assert_printed_ratio(sim[3], sim[2], sim[1])
    assert verdict == ("met" if added < sim_s else "NOT met"), done.stdout


def test_the_study_floor_bench_prints_each_study_against_its_floor():
    """bench/study_floor.py runs a few of a study's runs through a pool and prints the steps
    they simulated, the floor per step, the floor, the wall time and their quotient (no timing
    is asserted); the steps are those of the runs' end times (10 s at 1 ms, each completes)."""
    import sys

    from conftest import ROOT

    done = subprocess.run([sys.executable, str(ROOT / "bench" / "study_floor.py"), "--runs", "4", "--jobs", "2",
                           "--study", "paper_section4", "--no-roa"], env=ENV, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert re.search(r"^load average [\d.]+/[\d.]+/[\d.]+ ", done.stdout, re.M), done.stdout
    rows = re.findall(r"^paper_section4\s+paper_section4\s+(\d+) of (\d+)\s+(\d+)\s+([\d.]+)\s+([\d.]+)\s+([\d.]+)\s+([\d.]+)x",
                      done.stdout, re.M)
    assert len(rows) == 1, done.stdout
    runs, of, steps, us, floor, wall, ratio = rows[0]
    assert (int(runs), int(of)) == (4, 120)
    assert int(steps) == 4 * 10_000  # the study's runs complete their 10 s (paper_section4 varies seeds)
    assert abs(float(floor) - int(steps) * float(us) * 1e-6 / 2) < 0.01 + 0.01 * float(floor)
    assert_printed_ratio(ratio, wall, floor)


def test_bench_help_lists_every_option_with_its_meaning_and_default():
    """``hsmc-mj bench --help`` and ``-h`` print one help (bench's own parser's, which typer passes
    them to): every option with a help text, and the default of each one that takes a value."""
    helps = [subprocess.run([*hsmc_mj_command(), "bench", flag], env=ENV, capture_output=True, text=True, timeout=120)
             for flag in ("--help", "-h")]
    for done in helps:
        assert done.returncode == 0, done.stderr
    assert helps[0].stdout == helps[1].stdout
    text = helps[0].stdout
    options = dict(re.findall(r"^  (--[\w-]+(?: [A-Z]+)?)\s+(\S.*(?:\n {5,}\S.*)*)", text, re.M))
    names = {o.split()[0]: " ".join(meaning.split()) for o, meaning in options.items()}
    assert set(names) == {"--repeats", "--seconds", "--no-scaling"}, text
    assert "(default: 5)" in names["--repeats"] and "(default: 2.0)" in names["--seconds"], text
    for name, meaning in names.items():
        assert len(meaning) > 20, (name, text)
