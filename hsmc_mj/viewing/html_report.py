"""One self-contained HTML page per run (``hsmc-mj plot RUN --html``) or per study of runs
(``hsmc-mj report``, the paper's scenarios): the summary, every check with its expected and
actual value, the figures (PNG embedded as data URIs: the page needs no other file and no
network), the events, links to the recordings and the commands that replay them.

Everything comes from the recordings (:class:`hsmc_mj.recorders.readback.Recording`), never
from memory; every text from them is escaped.
"""

from __future__ import annotations

import shlex
from pathlib import Path

from ..base.html import escape, figure, figure_data_uri, href, page, write_page  # noqa: F401  (public here too)
from ..recorders.readback import Recording

__all__ = ["run_page", "study_page", "write_page", "figure_data_uri", "page", "figure", "escape", "href"]

def _verdict(passed) -> str:
    return '<span class="pass">PASSED</span>' if passed else '<span class="fail">FAILED</span>'


def _value(v) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    return "—" if v is None else escape(v)


def _summary(rec: Recording) -> str:
    m = rec.meta
    rows = [("scenario", escape(m["scenario"])), ("run id", escape(m["run_id"])), ("verdict", _verdict(m.get("passed"))),
            ("status", escape(m["status"]) + (f" — {escape(m['reason'])}" if m.get("reason") else "")),
            ("simulated", f"{float(m['end_time']):.6g} s of {float(m['duration']):.6g} s"),
            ("seed", escape(m["seed"])), ("control period", f"{float(m['control_period']):.6g} s"),
            ("wall time", f"{escape(m.get('wall_time', '?'))} s"), ("created (UTC)", escape(m.get("created", "?"))),
            ("versions", escape(", ".join(f"{k} {v}" for k, v in (m.get("versions") or {}).items())))]
    return "<table>" + "".join(f"<tr><th>{k}</th><td>{v}</td></tr>" for k, v in rows) + "</table>"


def _checks(rec: Recording) -> str:
    checks = rec.meta.get("expectations") or []
    if not checks:
        return '<p class="muted">no checks (the scenario has no <code>expect:</code>)</p>'
    head = "<tr><th>check</th><th>expected</th><th>actual</th><th>result</th></tr>"
    body = "".join(f"<tr><td><code>{escape(c.get('check', c.get('key')))}</code></td><td>{_value(c.get('expected'))}</td>"
                   f"<td>{_value(c.get('actual'))}</td><td>{_verdict(c.get('passed'))}</td></tr>" for c in checks)
    return f"<table>{head}{body}</table>"


def _events(rec: Recording) -> str:
    if not rec.events:
        return '<p class="muted">no events</p>'
    head = "<tr><th>t [s]</th><th>level</th><th>message</th></tr>"
    body = "".join(f"<tr><td>{t:.4f}</td><td>{escape(level)}</td><td>{escape(text)}</td></tr>" for t, level, text in rec.events)
    return f"<table>{head}{body}</table>"


def _recordings(rec: Recording, page_dir: Path, own_page: bool = True) -> str:
    """Links to the run's recordings (the loaded one and its siblings of the other format) and
    the commands that replay them; ``own_page``: this is the page ``plot --html`` writes (not a
    study's, where that command makes another page)."""
    files = [p for p in (rec.path.with_suffix(".rrd"), rec.path.with_suffix(".mcap")) if p.exists()] or [rec.path]
    items = []
    for p in files:
        plotted = "this page" if own_page else f"the run's own page, {escape(p.stem)}.html beside it"
        shown = shlex.quote(str(p))
        items.append(f'<li><a href="{escape(href(p, page_dir))}">{escape(p.name)}</a> ({p.stat().st_size / 1e6:.2f} MB): '
                     f"<code>hsmc-mj replay {escape(shown)}</code> (Rerun's viewer), "
                     f"<code>hsmc-mj replay {escape(shown)} --web</code> (its web viewer), "
                     f"<code>hsmc-mj plot {escape(shown)} --html</code> ({plotted})</li>")
    return "<ul>" + "".join(items) + "</ul>"


def _run_section(rec: Recording, page_dir: Path, level: int = 2, drawn: str = "", own_page: bool = True) -> str:
    h = f"h{level}"
    return (f"<{h}>Summary</{h}>{_summary(rec)}<{h}>Checks</{h}>{_checks(rec)}{drawn}"
            f"<{h}>Recordings</{h}>{_recordings(rec, page_dir, own_page)}<{h}>Events</{h}>{_events(rec)}")


def run_page(rec: Recording, page_dir: Path, png: Path) -> str:
    """The page of one run: its summary, checks, figure (``plot``'s PNG), events, recordings."""
    m = rec.meta
    drawn = "<h2>Figure</h2>" + figure("the run's signals (hsmc-mj plot)", png)
    return page(f"{m['scenario']} ({m['run_id']}): {'PASSED' if m.get('passed') else 'FAILED'}",
                 _run_section(rec, page_dir, drawn=drawn))


def study_page(title: str, recs: dict[str, Recording], figures: list[tuple[str, Path]], page_dir: Path,
               command: str) -> str:
    """The page of a study: one row per run (verdict, status, checks passed), the study's
    ``figures`` (caption, PNG), then each run's own section; ``command`` re-makes the page."""
    rows = []
    for role, rec in recs.items():
        checks = rec.meta.get("expectations") or []
        ok = sum(1 for c in checks if c.get("passed"))
        rows.append(f'<tr><td><a href="#{escape(role)}">{escape(rec.meta["scenario"])}</a></td><td>{_verdict(rec.meta.get("passed"))}</td>'
                    f"<td>{escape(rec.meta['status'])}</td><td>{ok} / {len(checks)}</td></tr>")
    body = [f"<p>Made by <code>{escape(command)}</code>.</p>",
            "<h2>Runs</h2><table><tr><th>scenario</th><th>verdict</th><th>status</th><th>checks passed</th></tr>"
            + "".join(rows) + "</table>", "<h2>Figures</h2>"]
    body += [figure(caption, png) for caption, png in figures]
    for role, rec in recs.items():
        body.append(f'<h2 id="{escape(role)}">{escape(rec.meta["scenario"])} ({escape(rec.meta["run_id"])})</h2>')
        body.append(_run_section(rec, page_dir, level=3, own_page=False))
    return page(title, "\n".join(body))
