"""The HTML pages (`hsmc-mj plot RUN --html`, `hsmc-mj report`) opened in headless Chromium:
what the browser shows (its DOM: tables, decoded images, links; its screenshot's pixels) is
what the recording holds, and the page loads nothing but itself (self-contained, offline)."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path
from urllib.parse import unquote, urlparse

import numpy as np
import pytest

from conftest import ROOT, SCENARIOS, hsmc_mj_command
from hsmc_mj import palette
from hsmc_mj.recorders.readback import load
from test_roa_refine import reduced_roa
from test_web_viewer import ENV, puppeteer_dir  # noqa: F401 - the fixture

PAGE = Path(__file__).parent / "web" / "page.cjs"


def _cli(*args, timeout=600) -> subprocess.CompletedProcess:
    return subprocess.run([*hsmc_mj_command(), *map(str, args)], cwd=ROOT, env=ENV, capture_output=True, text=True,
                          timeout=timeout)


def _open(page: Path, shot: Path, puppeteer: Path) -> dict:
    done = subprocess.run(["node", str(PAGE), page.resolve().as_uri(), str(shot)], env={**ENV, "PUPPETEER_DIR": str(puppeteer)},
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def _pixels(png: Path) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(png).convert("RGB")).astype(int)


def _colour_pixels(img: np.ndarray, color: str, tol: int = 12) -> int:
    return int(np.count_nonzero(np.all(np.abs(img - np.asarray(palette.rgb(color))) <= tol, axis=-1)))


def _verdict(passed) -> str:
    return "PASSED" if passed else "FAILED"


@pytest.fixture(scope="module")
def pushed_run(tmp_path_factory) -> Path:
    """A 0.6 s paper_fig3 run with a timed push, recorded in both formats by the real CLI."""
    out = tmp_path_factory.mktemp("page")
    push = "events=[{type: push, time: 0.3, body: cart, force: [30, 0, 40], duration: 0.1}]"
    done = _cli("run", SCENARIOS / "paper_fig3.yaml", "--set", "timing.duration=0.6", "--set", push, "--out", out, "-q")
    assert done.returncode in (0, 1), done.stderr
    return next(out.glob("*.rrd"))


def test_plot_html_writes_one_self_contained_page(pushed_run, tmp_path):
    done = _cli("plot", pushed_run, "--out", tmp_path, "--html", timeout=120)
    assert done.returncode == 0, done.stderr
    page = tmp_path / f"{pushed_run.stem}.html"
    assert str(page) in done.stdout
    text = page.read_text()
    # nothing to fetch: no src or stylesheet pointing anywhere but an embedded data URI
    assert 'src="http' not in text and "<link" not in text and "<script" not in text


@pytest.mark.browser
@pytest.mark.slow
def test_the_run_page_in_a_browser_shows_the_recording(pushed_run, tmp_path, puppeteer_dir):
    """Summary, checks (each expected and actual value, each verdict), the figure decoded and
    drawn in the palette's colours, the events in full, working links to both recordings and
    their replay commands; the browser fetches nothing else."""
    assert _cli("plot", pushed_run, "--out", tmp_path, "--html", timeout=120).returncode == 0
    page = tmp_path / f"{pushed_run.stem}.html"
    shown = _open(page, tmp_path / "page.png", puppeteer_dir)
    rec = load(pushed_run)
    m = rec.meta
    assert m["scenario"] in shown["title"] and _verdict(m["passed"]) in shown["title"]
    summary, checks, events = shown["tables"]
    status = m["status"] + (f" — {m['reason']}" if m.get("reason") else "")  # (the push topples it: diverged, why)
    assert dict(summary)["status"] == status and dict(summary)["verdict"] == _verdict(m["passed"])
    assert [row[0] for row in checks[1:]] == [c["check"] for c in m["expectations"]]
    assert [row[3] for row in checks[1:]] == [_verdict(c["passed"]) for c in m["expectations"]]
    for row, c in zip(checks[1:], m["expectations"]):
        if isinstance(c["actual"], float):
            assert float(row[2]) == pytest.approx(c["actual"], rel=1e-5)
    assert [row[2] for row in events[1:]] == [text for _, _, text in rec.events]  # the full messages
    (image,) = shown["images"]
    assert image["complete"] and image["width"] > 800 and image["height"] > 1500
    files = {Path(unquote(urlparse(href).path)) for href in shown["links"]}
    assert files == {pushed_run.resolve(), pushed_run.with_suffix(".mcap").resolve()}
    assert all(f.is_file() for f in files)
    assert all(r.startswith(("file:", "data:")) for r in shown["requests"]), shown["requests"]
    img = _pixels(tmp_path / "page.png")
    # the figure as the browser drew it: u in its colour, the push's step in its own
    assert _colour_pixels(img, palette.force_color("u"), tol=30) > 50
    assert _colour_pixels(img, palette.push_color(None), tol=30) > 50
    assert _colour_pixels(img, palette.disturbance_color(0), tol=30) > 200


@pytest.mark.browser
@pytest.mark.slow
def test_report_writes_the_papers_study_as_one_page(tmp_path, puppeteer_dir):
    """`hsmc-mj report`: report.html beside Figs 3-6, with a row per paper scenario (its
    verdict as recorded), the four figures embedded and decoded, and each run's section."""
    done = _cli("report", "--out", tmp_path / "fig", "--recordings", tmp_path / "rec", "--scenarios", SCENARIOS)
    assert done.returncode == 0, done.stderr
    page = tmp_path / "fig" / "report.html"
    assert page.is_file() and str(page) in done.stdout
    shown = _open(page, tmp_path / "report.png", puppeteer_dir)
    runs = shown["tables"][0]
    recs = {load(p).meta["scenario"]: load(p) for p in (tmp_path / "rec").glob("*.rrd")}
    assert {row[0] for row in runs[1:]} == set(recs) and len(recs) == 4
    for row in runs[1:]:
        assert row[1] == _verdict(recs[row[0]].meta["passed"]) and row[2] == recs[row[0]].meta["status"]
    assert len(shown["images"]) == 4 and all(i["complete"] and i["width"] > 400 for i in shown["images"])
    assert all(r.startswith(("file:", "data:")) for r in shown["requests"]), shown["requests"]
    kept = os.environ.get("HSMC_MJ_KEEP_SCREENSHOT_REPORT")
    if kept:
        from PIL import Image

        Image.open(tmp_path / "report.png").crop((0, 0, 1400, 1800)).save(kept)


@pytest.mark.browser
@pytest.mark.slow
def test_a_sweep_studys_page_in_a_browser_shows_its_summary(tmp_path, puppeteer_dir):
    """`hsmc-mj sweep` writes OUT/study.html: its success table is summary.json's (rate and
    Wilson interval per controller, as summary.md prints them), its metrics table has a row per
    group and metric, the map is embedded and decoded, every link is a file of the study, and
    the browser fetches nothing else."""
    out = tmp_path / "out"
    done = _cli("sweep", reduced_roa(tmp_path, None, num=4, duration=1), "--jobs", "1", "--out", out, "--no-progress", timeout=600)
    assert done.returncode == 0, done.stderr
    page = out / "study.html"
    assert f"page: {page}" in done.stdout
    shown = _open(page, tmp_path / "study.png", puppeteer_dir)
    summary = json.loads((out / "summary.json").read_text())
    assert f"{summary['runs']} of {summary['planned']} runs" in shown["title"] and summary["runs"] == 32
    success, metrics = shown["tables"]
    assert success[0][:4] == ["group", "runs", "success", "95% CI"]
    assert {row[0] for row in success[1:]} == set(summary["groups"]) == {"hsmc_compensator", "single_layer"}
    for row in success[1:]:
        g = summary["groups"][row[0]]
        assert int(row[1]) == g["runs"] == 16
        assert row[2] == f"{g['success']['rate']:.1%}"
        low, high = g["success"]["ci95"]
        assert row[3] == f"[{low:.1%}, {high:.1%}]"
        assert int(row[4]) + int(row[5]) + int(row[6]) + int(row[7]) == 16
    n_metrics = sum(len(g["metrics"]) for g in summary["groups"].values())
    assert len(metrics) - 1 == n_metrics > 0
    (image,) = shown["images"]
    assert image["complete"] and image["width"] > 400
    files = {Path(unquote(urlparse(href).path)) for href in shown["links"]}
    assert {f.name for f in files} >= {"study.json", "summary.json", "summary.md", "roa.png", "roa.rrd", "runs"}
    assert all(f.exists() and out.resolve() in (f, *f.parents) for f in files)
    assert all(r.startswith(("file:", "data:")) for r in shown["requests"]), shown["requests"]


@pytest.mark.browser
@pytest.mark.slow
def test_a_study_pages_commands_run_from_another_folder(tmp_path, puppeteer_dir):
    """study.html's re-run and resume commands kept the study's path and --out as typed
    (``sweep small.yaml --out out``), so they worked only in the folder the sweep started in.
    Copied from the page as the browser shows them, they run from any other folder."""
    import shlex

    start, elsewhere = tmp_path / "start", tmp_path / "elsewhere"
    start.mkdir(), elsewhere.mkdir()
    (start / "small.yaml").write_text(f"name: small\nbase: {SCENARIOS / 'paper_fig3.yaml'}\n"
                                      "set: {timing.duration: 0.05, expect: {}}\naxes: [{key: controller.k, values: [1.5]}]\n")

    def cli(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
        return subprocess.run([*hsmc_mj_command(), *args], cwd=cwd, env=ENV, capture_output=True, text=True, timeout=300)

    done = cli(["sweep", "small.yaml", "--out", "out", "--jobs", "1", "--no-progress"], start)
    assert done.returncode == 0, done.stderr
    shown = _open(start / "out" / "study.html", tmp_path / "study.png", puppeteer_dir)
    commands = [c for c in shown["code"] if c.startswith("hsmc-mj sweep ")]
    assert [c.rsplit(" ", 1)[1] for c in commands] == ["--overwrite", "--resume"], shown["code"]
    for command in commands:
        words = shlex.split(command)
        assert Path(words[2]) == (start / "small.yaml").resolve() and Path(words[4]) == (start / "out").resolve()
    # resume first: the overwrite then runs the study again, whole
    again = cli([*shlex.split(commands[1])[1:], "--jobs", "1", "--no-progress"], elsewhere)
    assert again.returncode == 0, again.stderr
    again = cli([*shlex.split(commands[0])[1:], "--jobs", "1", "--no-progress"], elsewhere)
    assert again.returncode == 0, again.stderr
    assert not any(elsewhere.iterdir())  # nothing was written where they ran



@pytest.mark.parametrize("option", ["--out", "--recordings"])
def test_report_with_a_file_for_a_folder_names_the_option(tmp_path, option):
    """`report --out FILE` (or --recordings FILE) said 'scenarios: --out: cannot write the
    figures to FILE: File exists': the scenarios folder named as the source, a raw errno. It
    names the option and says the path is a file, not a folder, before any run."""
    afile = tmp_path / "afile"
    afile.touch()
    folders = {"--out": tmp_path / "fig", "--recordings": tmp_path / "rec", option: afile}
    done = _cli("report", *(str(a) for kv in folders.items() for a in kv), "--scenarios", SCENARIOS, timeout=120)
    err = " ".join(done.stderr.split())
    assert done.returncode == 2 and f"error: {option}: {afile} is a file, not a folder" in err, done.stderr
    assert "scenarios" not in err and "File exists" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile"]


def test_report_outside_the_repository_names_scenarios_and_the_working_folder(tmp_path):
    """Run from another folder, `report` said 'scenarios: missing paper scenario(s): ...': it
    names --scenarios now and says the relative folder is read from the working folder."""
    done = subprocess.run([*hsmc_mj_command(), "report"], cwd=tmp_path, env=ENV, capture_output=True, text=True, timeout=120)
    err = " ".join(done.stderr.split())
    assert done.returncode == 2 and err.startswith("error: --scenarios: "), done.stderr
    assert "scenarios/paper_fig3.yaml" in err and f"relative to the working folder {tmp_path}" in err, err
    assert list(tmp_path.iterdir()) == []


@pytest.fixture(scope="module")
def short_report(tmp_path_factory) -> Path:
    """`hsmc-mj report` on the paper's four scenarios cut to 0.2 s (each extends the shipped
    one): its figures' folder, report.html inside."""
    base = tmp_path_factory.mktemp("short-report")
    (base / "sc").mkdir()
    for name in ("paper_fig3", "paper_fig3_no_compensator", "paper_fig6_hsmc", "paper_fig6_single_layer"):
        (base / "sc" / f"{name}.yaml").write_text(f"extends: {SCENARIOS / name}.yaml\ntiming: {{duration: 0.2}}\n")
    done = _cli("report", "--out", base / "fig", "--recordings", base / "rec", "--scenarios", base / "sc", timeout=300)
    assert done.returncode == 0, done.stderr
    return base / "fig"


def test_the_report_page_does_not_call_a_runs_plot_page_this_page(short_report, pushed_run, tmp_path):
    """report.html listed `hsmc-mj plot RUN.rrd --html (this page)` under each run: that command
    writes another page (RUN.html). The run's own page keeps '(this page)'."""
    text = (short_report / "report.html").read_text()
    plots = [line for line in text.split("<li>") if " --html</code>" in line]
    assert len(plots) == 4 and all("(this page)" not in p for p in plots), plots
    for rrd in (short_report.parent / "rec").glob("*.rrd"):
        assert sum(f"{rrd} --html</code> (the run's own page, {rrd.stem}.html beside it)" in p for p in plots) == 1
    done = _cli("plot", pushed_run, "--out", tmp_path, "--html", timeout=120)
    assert done.returncode == 0 and "--html</code> (this page)" in (tmp_path / f"{pushed_run.stem}.html").read_text()
