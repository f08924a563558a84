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


#: a ratio header's numerator or denominator: the column it names
NAMED = {"py": "python us", "floor": "floor us", "comp": "compiled us", "untimed": "untimed us", "C": "C floor us"}


def printed_table(text: str, first: str, names) -> tuple[list[str], list[dict[str, str]]]:
    """The table whose header starts with ``first``: its headers (two spaces or more apart) and
    its rows (those starting with one of ``names``), each a dict of header: cell; a target cell
    is its target and its verdict (``2.0x NOT met``)."""
    lines = text.splitlines()
    at = next(i for i, line in enumerate(lines) if line.startswith(first))
    heads = re.split(r"\s{2,}", lines[at].strip())
    rows = []
    for line in lines[at + 1:]:
        if not line.split() or line.split()[0] not in names:
            break
        cells = line.replace("NOT met", "NOT_met").split()
        if cells[-1] in ("met", "NOT_met", "n/a"):
            cells[-2:] = [f"{cells[-2]} {cells[-1].replace('_', ' ')}"]
        assert len(cells) == len(heads), (line, heads)
        rows.append(dict(zip(heads, cells)))
    return heads, rows


def assert_ratios_and_target(heads, row, target, compiled: bool) -> None:
    """Every ratio column of a loop table's row is the quotient of the two columns its header
    names (``py/floor``: python us / floor us); the target column names the ratio it judges and
    says whether the row meets it (at most the target as printed), n/a without the compiled engine."""
    ratios = [h for h in heads if "/" in h and not h.startswith("target")]
    assert "ratio" not in heads and ratios, heads
    for h in ratios:
        num, den = h.split("/")
        assert float(row[NAMED[num]]) > 0 and float(row[NAMED[den]]) > 0, row
        assert_printed_ratio(row[h].removesuffix("x"), row[NAMED[num]], row[NAMED[den]])
    assert heads[-1] == "target comp/untimed", heads
    cell = row[heads[-1]]
    if target is None:
        assert cell == "—", row
        return
    value, verdict = cell.split(" ", 1)
    assert value == f"{target:.1f}x", row
    if compiled:
        assert verdict == ("met" if float(row["comp/untimed"].removesuffix("x")) <= target else "NOT met"), row
    else:
        assert verdict == "n/a", row


def test_a_ratio_over_its_target_is_not_met():
    from hsmc_mj.cli.bench import target_cell

    assert target_cell(1.51, 1.5).split() == ["1.5x", "NOT", "met"]
    assert target_cell(1.504, 1.5).split() == ["1.5x", "met"]  # as printed: 1.50x
    assert target_cell(None, 2.0).split() == ["2.0x", "n/a"]
    assert target_cell(9.0, None).split() == ["—"]


def test_bench_prints_the_loop_and_recording_tables():
    done = subprocess.run([*hsmc_mj_command(), "bench", "--repeats", "1", "--seconds", "0.2", "--no-scaling"],
                          env=ENV, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    out = done.stdout
    assert "recording (both recorders" in out, out
    loop_table, rec_table = out.split("recording (both recorders")
    from hsmc_mj.cli.bench import REALISM, REALISM_TARGETS, TARGETS

    # each engine's loop against its floor; with the compiled engine, against the untimed floor
    # and the same stepping compiled bare
    heads, loop = printed_table(loop_table, "integrator ", TARGETS)
    compiled = "C floor us" in heads
    assert heads[:4] == ["integrator", "floor us", "python us", "py/floor"], heads
    if compiled:
        assert heads[4:9] == ["untimed us", "compiled us", "comp/untimed", "C floor us", "comp/C"], heads
    assert [r["integrator"] for r in loop] == ["euler", "implicitfast", "rk4"], out
    for row in loop:
        assert_ratios_and_target(heads, row, TARGETS[row["integrator"]], compiled)
    assert "py/floor = python us / floor us" in loop_table, out
    # the recording's ratios named too, and its cost per step against each engine's own floor
    rec_heads = re.split(r"\s{2,}", re.search(r"^integrator\s+python s.*$", rec_table, re.M)[0])
    assert rec_heads == ["integrator"] + ["python s", "+rec s", "+rec/s", "us/step", "us/floor"] + (
        ["compiled s", "+rec s", "+rec/s", "us/step", "us/untimed"] if compiled else []), rec_heads
    rec = re.findall(r"^(euler|implicitfast|rk4)\s+([\d.]+)\s+([\d.]+)\s+([\d.]+)x\s+([\d.]+)\s+([\d.]+)x", rec_table, re.M)
    assert [r[0] for r in rec] == ["euler", "implicitfast", "rk4"], out
    for _, bare, recorded, ratio, us, _ in rec:
        assert_printed_ratio(ratio, recorded, bare)
        assert abs(float(us) - float(recorded) / 10_000 * 1e6) < 0.01 * float(us) + 0.01  # the 10 s run: 10 000 steps
    # the realism rows: every scenario on RK4 and Euler, each engine's ratio to that row's floor
    heads, realism = printed_table(loop_table, "scenario ", REALISM)
    assert ("comp/untimed" in heads) == compiled, heads
    assert [(r["scenario"], r["integrator"]) for r in realism] == [(s, i) for s in REALISM for i in REALISM_TARGETS], out
    for row in realism:
        assert_ratios_and_target(heads, row, REALISM_TARGETS[row["integrator"]], compiled)
    # each row's own duration: --seconds, or 1 s past the scenario's last event (push_mid_run and
    # mass_change_mid_run: an event at 5 s, 6 s), as its header says, not --seconds for all
    import yaml

    from conftest import ROOT

    assert "each runs 0.2 s (--seconds), one with events to 1 s past its last event" in loop_table, out
    for row in realism:
        events = yaml.safe_load((ROOT / "scenarios" / "realism" / f"{row['scenario']}.yaml").read_text()).get("events", [])
        assert float(row["duration s"]) == max([0.2] + [ev["time"] + 1.0 for ev in events]), row
    assert {r["duration s"] for r in realism if r["scenario"] in ("push_mid_run", "mass_change_mid_run")} == {"6"}, out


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
