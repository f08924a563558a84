"""`hsmc-mj replay RUN --web` in a real browser: headless Debian Chromium (software WebGL)
driven by puppeteer-core loads the URL the command prints and must show the run: the cart's
and rods' materials in the 3D view and the disturbance series in their colours, which the
welcome page (what the bare viewer URL shows) has none of.

Needs ``chromium`` (Debian's package; ``.ci/run`` installs it) and ``npm``: puppeteer-core is
installed once into a cache folder (``$HSMC_MJ_NODE_CACHE``, default ``~/.cache/hsmc-mj/node``).
"""

from __future__ import annotations

import fcntl
import os
import queue
import re
import shutil
import signal
import subprocess
import threading
import time
from pathlib import Path

import mujoco
import numpy as np
import pytest

from conftest import ROOT, hsmc_mj_command, recorded_paper_run, wait_until
from hsmc_mj.recorders.geometry import model_geoms
from hsmc_mj import palette
from hsmc_mj.recorders.readback import load
from hsmc_mj.recorders.rerun_blueprint import D_COLORS

PUPPETEER = "puppeteer-core@26.1.0"
DRIVER = Path(__file__).parent / "web" / "screenshots.cjs"
ENV = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
ENV.update(CI="1", NO_COLOR="1", COLUMNS="400")
#: what a page may take to load the wasm viewer and the recording (on a loaded 2-core machine)
PAGE_DEADLINE_S = 420  # an upper bound only: the test goes on as soon as the page shows the run (Chromium's software renderer needed over 150 s beside two suites at load 12)
URL = re.compile(r"^http://127\.0\.0\.1:(\d+)/\?url=rerun%2Bhttp%3A%2F%2F127\.0\.0\.1%3A(\d+)%2Fproxy$")


@pytest.fixture(scope="session")
def puppeteer_dir() -> Path:
    """A folder whose node_modules holds puppeteer-core (npm-installed on first use)."""
    missing = [tool for tool in ("npm", "node") if shutil.which(tool) is None]
    chromium = os.environ.get("CHROMIUM", "/usr/bin/chromium")
    if not Path(chromium).exists():
        missing.append(chromium)
    assert not missing, f"the browser test needs {', '.join(missing)} (apt-get install chromium nodejs npm; see .ci/run)"
    cache = Path(os.environ.get("HSMC_MJ_NODE_CACHE", Path.home() / ".cache" / "hsmc-mj" / "node"))
    folder = cache / PUPPETEER.replace("@", "-")
    folder.mkdir(parents=True, exist_ok=True)
    with open(cache / ".install.lock", "w") as lock:  # one install at a time (parallel workers, two checkouts)
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not (folder / "node_modules" / "puppeteer-core" / "package.json").is_file():
            done = subprocess.run(["npm", "install", "--prefix", str(folder), "--no-audit", "--no-fund", "--silent", PUPPETEER],
                                  capture_output=True, text=True, timeout=600)
            assert done.returncode == 0, done.stderr
    return folder


@pytest.fixture(scope="module")
def short_run(tmp_path_factory) -> dict[str, Path]:
    """A 2 s paper_fig3 run recorded by the real CLI: its .rrd and .mcap."""
    return recorded_paper_run(tmp_path_factory.mktemp("web"), 2, ENV)


def _lines(stream) -> queue.Queue:
    """The stream's lines, read by a thread (so a test can wait on them with a deadline)."""
    q: queue.Queue = queue.Queue()

    def pump():
        for line in iter(stream.readline, ""):
            q.put(line.rstrip("\n"))
        q.put(None)

    threading.Thread(target=pump, daemon=True).start()
    return q


def _next(q: queue.Queue, want, deadline: float, what: str) -> str:
    while time.monotonic() < deadline:
        try:
            line = q.get(timeout=max(0.01, min(1.0, deadline - time.monotonic())))
        except queue.Empty:
            continue
        if line is None:
            break
        if want(line):
            return line
    raise AssertionError(f"no {what} before the deadline (or the stream ended)")


def listening(port: int) -> set[str]:
    """The local addresses (hex, as in /proc/net/tcp*) of the sockets listening on ``port``."""
    found = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            rows = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for row in rows:
            local, state = row.split()[1], row.split()[3]
            addr, hexport = local.split(":")
            if state == "0A" and int(hexport, 16) == port:  # 0A: LISTEN
                found.add(addr)
    return found


def _material_colours() -> dict[str, np.ndarray]:
    """The materials of the moving bodies' geoms (cart and rods) of the run's model, 0..255."""
    model = mujoco.MjModel.from_xml_path(str(ROOT / "models" / "cart_double_pendulum.xml"))
    return {g.name: 255 * g.rgba[:3] for g in model_geoms(model) if g.body != 0}


def _hue_pixels(img: np.ndarray, rgb: np.ndarray) -> int:
    """Pixels of a shaded surface of colour ``rgb``: same chromaticity (direction in RGB), saturated."""
    px = img[..., :3].reshape(-1, 3).astype(float)
    norm = np.linalg.norm(px, axis=1) + 1e-9
    cos = px @ (rgb / np.linalg.norm(rgb)) / norm
    saturated = px.max(axis=1) - px.min(axis=1) > 40
    return int(np.count_nonzero((cos > 0.995) & saturated))


def _exact_pixels(img: np.ndarray, rgb, tol: int = 10) -> int:
    return int(np.count_nonzero(np.all(np.abs(img[..., :3].astype(int) - np.asarray(rgb)) <= tol, axis=-1)))


def _pixels(png: Path) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(png).convert("RGB"))


#: the blueprint's layout (hsmc_mj.recorders.rerun_blueprint.blueprint): the 3D view takes the
#: top half of the left 3.5/10 of the width, the disturbances' tabs (d1 shown) below it, above
#: the events table (the bottom sixth); the plots the rest
VIEW3D_W, VIEW3D_H, PLOTS_H = 0.35, 0.42, 0.8


def what_it_shows(img: np.ndarray) -> dict[str, int]:
    """Pixel counts: each body material in the 3D view (top left, above the disturbances'
    tabs), and the d1 series colour in its tab (d2 and d3 are the next tabs)."""
    h, w = img.shape[:2]
    view3d = img[int(0.04 * h): int(VIEW3D_H * h), : int(VIEW3D_W * w)]
    plots = img[int(VIEW3D_H * h): int(PLOTS_H * h), : int(VIEW3D_W * w)]
    counts = {f"3D {name}": _hue_pixels(view3d, rgb) for name, rgb in _material_colours().items()}
    counts["plot d1"] = _exact_pixels(plots, D_COLORS[0])
    return counts


def _colour_mask(img: np.ndarray, color: str, tol: int = 8) -> np.ndarray:
    return np.all(np.abs(img[..., :3].astype(int) - np.asarray(palette.rgb(color))) <= tol, axis=-1)


def _tint_mask(img: np.ndarray, color: str) -> np.ndarray:
    """Pixels of ``color`` blended with the white page in any proportion (a thin line's
    anti-aliased edge, a one-pixel spike): ``white - pixel`` points the way ``white - color`` does."""
    d = 255.0 - img[..., :3].astype(float)
    ref = 255.0 - np.asarray(palette.rgb(color), dtype=float)
    norm = np.linalg.norm(d, axis=-1)
    return (norm > 60) & (d @ (ref / np.linalg.norm(ref)) > 0.995 * norm)


#: the plot panels of the blueprint as fractions of the page (x0, x1, y0, y1), inside their
#: borders and below their titles: the disturbances' tabs under the 3D view (0 to 3.5/10 of the
#: width), the middle column's angles and cart (row shares 3.2, 2: a run without pushes has no
#: pushes panel), the right
#: column's three (6.75/10 to 1), over the plots' height (below the top bar, above the events)
_TOP, _BOTTOM = 0.04, 0.81


def _rows(x0: float, x1: float, names, shares) -> dict:
    edges = np.concatenate([[0], np.cumsum(shares)]) / sum(shares)
    return {name: (x0, x1, _TOP + (_BOTTOM - _TOP) * a + 0.03, _TOP + (_BOTTOM - _TOP) * b - 0.01)
            for name, a, b in zip(names, edges[:-1], edges[1:])}


PANELS = {**_rows(0.01, 0.34, ("3D", "disturbances"), (1, 1)),
          **_rows(0.36, 0.665, ("angles", "cart"), (3.2, 2)),
          **_rows(0.685, 0.99, ("force", "layers", "surfaces"), (1, 1, 1))}
del PANELS["3D"]


#: each panel's colour set (hsmc_mj.palette.PANEL_SETS)
PANEL_SET = {"angles": "states", "cart": "states", "force": "force", "layers": "layers", "surfaces": "surfaces",
             "disturbances": "disturbances"}


def _panel(img: np.ndarray, name: str) -> np.ndarray:
    h, w = img.shape[:2]
    x0, x1, y0, y1 = PANELS[name]
    return img[int(y0 * h): int(y1 * h), int(x0 * w): int(x1 * w)]


def u_drawn(img: np.ndarray) -> int:
    """How many of the force panel's pixels have u's colour (a drawn run: hundreds)."""
    return int(np.count_nonzero(_colour_mask(_panel(img, "force"), palette.force_color("u"))))


def peak_ratio(img: np.ndarray) -> float:
    """From the force panel's pixels: how far the first step's peak rises above the settled
    zero line, over how far the dip at 0.2 s goes below it (u's line at its top over the first
    steps, its lowest point, its most common row)."""
    force = _panel(img, "force")
    ys, xs = np.nonzero(_colour_mask(force, palette.force_color("u")))
    assert xs.size > 100, f"u's colour covers {xs.size} pixels"
    zero, bottom = np.bincount(ys).argmax(), ys.max()  # the settled line, drawn along most of the run
    ty, tx = np.nonzero(_tint_mask(force, palette.force_color("u")))  # the spike: one pixel wide, blended
    first = tx <= xs.min() + 3
    return (zero - ty[first].min()) / max(bottom - zero, 1)


def panel_colours(img: np.ndarray, least: int = 20) -> dict[str, dict[str, tuple[str, int]]]:
    """Each plot panel's palette colours (at least ``least`` pixels): colour -> (its set, pixels)."""
    out = {}
    for name in PANELS:
        region = _panel(img, name)
        out[name] = {c: (panel, n) for panel, colors in palette.PANEL_SETS.items() for c in colors
                     if (n := int(_colour_mask(region, c).sum())) >= least}
    return out


def shows_the_run(counts: dict[str, int]) -> bool:
    # a rod 12 mm thick and 0.1 m long framed by the default camera covers hundreds of pixels;
    # a series line across the plot hundreds (its legend dot alone, a few dozen)
    return all(v >= 150 for v in counts.values())


def _stop(proc: subprocess.Popen) -> int:
    os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C in a terminal reaches the whole process group
    try:
        return proc.wait(timeout=60)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        raise


def test_replay_web_of_an_mcap_serves_its_rows_as_the_runs_rrd(short_run, tmp_path):
    """`replay RUN.mcap --web` serves a temporary .rrd of the MCAP's rows, on the ports it
    prints, on 127.0.0.1 only; Ctrl-C stops both servers and removes the file. What it serves
    is read while it is served: the same arrays as the run's own .rrd, which the browser test
    below draws (the page and its pixels are the same; test_replay.py compares the two files'
    blueprints and geometry)."""
    err = tmp_path / "replay.err"
    with err.open("w") as fh:
        proc = subprocess.Popen([*hsmc_mj_command(), "replay", str(short_run["mcap"]), "--web", "--web-port", "0"],
                                env=ENV, stdout=subprocess.PIPE, stderr=fh, text=True, start_new_session=True)
    served = None
    try:
        url = _next(_lines(proc.stdout), URL.match, time.monotonic() + 120, "viewer URL on stdout: " + err.read_text())
        web, grpc = (int(p) for p in URL.match(url).groups())
        assert web and grpc and web != grpc
        for port in (web, grpc):  # bound to the loopback address only (127.0.0.1 is 0100007F)
            assert listening(port) == {"0100007F"}, (port, listening(port))
        served = Path(wait_until(lambda: re.search(r'Loading "([^"]+\.rrd)"', err.read_text()),
                                 "Rerun to load the temporary .rrd", proc=proc).group(1))
        assert served != short_run["mcap"] and served.parent != short_run["mcap"].parent
        shown, run = load(served), load(short_run["rrd"])
        for name in ("t", "x", "u", "d", "body_pos", "body_quat"):
            np.testing.assert_array_equal(getattr(shown, name), getattr(run, name), err_msg=name)
    finally:
        code = _stop(proc)
    assert code == 130, err.read_text()  # Ctrl-C: 128 + SIGINT, as every command that stops
    assert not served.exists() and not served.parent.exists()
    wait_until(lambda: not listening(web) and not listening(grpc), "both servers to stop", timeout=30)


@pytest.mark.browser
@pytest.mark.slow
def test_replay_web_opens_the_recording_in_a_browser(short_run, puppeteer_dir, tmp_path):
    """The printed URL opens the recording itself, on the ports really used, served on
    127.0.0.1 only; Ctrl-C stops both servers. From the screenshot's pixels: the force panel
    reaches the first step's 292.7 N peak, and no two panels share a colour. (An MCAP's page is
    this page of the same arrays: the test above.)"""
    recording = short_run["rrd"]
    err = tmp_path / "replay.err"
    with err.open("w") as fh:
        proc = subprocess.Popen([*hsmc_mj_command(), "replay", str(recording), "--web", "--web-port", "0"],
                                env=ENV, stdout=subprocess.PIPE, stderr=fh, text=True, start_new_session=True)
    browser = None
    try:
        out = _lines(proc.stdout)
        url = _next(out, URL.match, time.monotonic() + 120, "viewer URL on stdout: " + err.read_text())
        web, grpc = (int(p) for p in URL.match(url).groups())
        assert web and grpc and web != grpc
        for port in (web, grpc):  # bound to the loopback address only (127.0.0.1 is 0100007F)
            assert listening(port) == {"0100007F"}, (port, listening(port))
        shots = tmp_path / "shots"
        shots.mkdir()
        browser = subprocess.Popen(["node", str(DRIVER), url, str(shots), str(PAGE_DEADLINE_S)],
                                   env={**ENV, "PUPPETEER_DIR": str(puppeteer_dir)}, stdin=subprocess.PIPE,
                                   stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        pages = _lines(browser.stdout)
        deadline, counts, shown, last = time.monotonic() + PAGE_DEADLINE_S + 60, {}, None, None
        while shown is None:  # until a screenshot shows the run and the next one is alike (all loaded)
            line = _next(pages, lambda ln: ln.startswith("shot "), deadline,
                         f"screenshot showing the run, twice alike (last pixel counts {counts})")
            png = Path(line[5:])
            pixels = _pixels(png)
            counts = what_it_shows(pixels)
            # all loaded: the next shot alike (but for a blinking cursor or a playback marker)
            if shows_the_run(counts) and last is not None and np.mean(np.any(pixels != last[1], axis=-1)) < 0.002:
                shown = png
            if last is not None and last[0].stem != "shot-0":  # keep the first and the last (for a failure)
                last[0].unlink()
            last = (png, pixels)
        try:
            browser.stdin.write("done\n")
            browser.stdin.close()
        except BrokenPipeError:  # it had reached its own deadline just after the shot used here
            pass
        assert browser.wait(timeout=120) == 0, browser.stderr.read()
        pixels = _pixels(shown)
        # the force panel shows the first step's force at full height (min-max aggregation):
        # the peak over the dip as the recording has them (292.7 N over -94.6 N), not halved
        rec = load(short_run["rrd"])
        expected = rec.u.max() / -rec.u.min()
        assert peak_ratio(pixels) >= 0.9 * expected, (peak_ratio(pixels), expected)
        # each panel its own colour set: its curves are drawn in its set's colours (another set's
        # colour only where a blend of a curve's edge with the page happens to come near it)
        seen = panel_colours(pixels)
        assert all(seen[name] for name in PANELS), seen
        for name, colours in seen.items():
            most = max(n for _, n in colours.values())
            own = {c for c, (p, n) in colours.items() if n > 0.25 * most}
            assert {colours[c][0] for c in own} == {PANEL_SET[name]}, (name, colours)
        kept = os.environ.get("HSMC_MJ_KEEP_SCREENSHOT")  # e.g. docs/figures/replay_web.png
        if kept:
            shutil.copyfile(shown, kept)
    finally:
        if browser is not None and browser.poll() is None:
            browser.kill()
        code = _stop(proc)
    assert code == 130, err.read_text()  # Ctrl-C: 128 + SIGINT, as every command that stops
    log = err.read_text()
    loaded = re.search(r'Loading "([^"]+\.rrd)"', log)
    assert loaded, log
    assert Path(loaded.group(1)) == recording
    wait_until(lambda: not listening(web) and not listening(grpc), "both servers to stop", timeout=30)


def _shots_until(url: str, shots: Path, puppeteer: Path, done, what: str, deadline_s: float):
    """Screenshot ``url`` until ``done(pixels, png)`` holds: that screenshot (the browser stopped)."""
    shots.mkdir()
    browser = subprocess.Popen(["node", str(DRIVER), url, str(shots), str(deadline_s)],
                               env={**ENV, "PUPPETEER_DIR": str(puppeteer)}, stdin=subprocess.PIPE,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        pages, deadline, last = _lines(browser.stdout), time.monotonic() + deadline_s + 60, None
        while True:
            line = _next(pages, lambda ln: ln.startswith("shot "), deadline, what)
            png = Path(line[5:])
            if done(_pixels(png), png):
                return png
            if last is not None and last.stem != "shot-0":
                last.unlink()
            last = png
    finally:
        try:
            browser.stdin.write("done\n")
            browser.stdin.close()
        except BrokenPipeError:
            pass
        try:
            browser.wait(timeout=120)
        except subprocess.TimeoutExpired:
            browser.kill()


@pytest.mark.browser
@pytest.mark.slow
def test_a_live_run_is_drawn_by_a_viewer_that_keeps_up_and_by_one_that_comes_late(tmp_path, puppeteer_dir):
    """`run --serve-web --realtime`: a page opened as the run starts draws it (on a loaded
    machine its software renderer may fall behind; it catches up), and a page opened after the
    end (a viewer that comes late, or reconnects) gets the whole run from the server: each
    shows the run with the force panel's first-step peak at full height, as the run's own .rrd
    has it."""
    cmd = [*hsmc_mj_command(), "run", str(ROOT / "scenarios" / "paper_fig3.yaml"), "--set", "timing.duration=8",
           "--realtime", "--record", "rrd", "--out", str(tmp_path / "rec"), "--serve-web"]
    run = subprocess.Popen(cmd, cwd=ROOT, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                           start_new_session=True)
    try:
        out = _lines(run.stdout)
        url = _next(out, lambda ln: ln.startswith("serving the live run"), time.monotonic() + 120, "the live URL").split()[-1]
        said: list[str] = []

        def over() -> bool:
            while True:
                try:
                    line = out.get_nowait()
                except queue.Empty:
                    return any("still serving" in s for s in said)
                if line is None:
                    return True
                said.append(line)

        mid_run: list[Path] = []

        def whole(pixels, png) -> bool:
            if not shows_the_run(what_it_shows(pixels)):
                return False
            if not over():  # drawn while the run goes on (kept for the docs)
                mid_run.append(Path(shutil.copyfile(png, tmp_path / f"mid-{len(mid_run)}.png")))
                return False
            if u_drawn(pixels) <= 100:  # the page is still laying out the force panel: the next shot
                return False
            rec = load(next((tmp_path / "rec").glob("*.rrd")))  # complete once the run is over
            return peak_ratio(pixels) >= 0.9 * rec.u.max() / -rec.u.min()

        _shots_until(url, tmp_path / "live", puppeteer_dir, whole, "the whole run in the page opened at its start", 300)
        kept = os.environ.get("HSMC_MJ_KEEP_SCREENSHOT_LIVE")  # e.g. docs/figures/live_web.png
        if kept and mid_run:
            shutil.copyfile(mid_run[-1], kept)
        _shots_until(url, tmp_path / "late", puppeteer_dir, whole, "the whole run in a page opened after it", 200)
    finally:
        if run.poll() is None:
            os.killpg(run.pid, signal.SIGINT)
            try:
                run.wait(60)
            except subprocess.TimeoutExpired:
                os.killpg(run.pid, signal.SIGKILL)
