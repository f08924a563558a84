"""A sweep, Monte Carlo or ROA study's own page, ``OUT/study.html``: self-contained (the map
embedded as a data URI, no script, nothing fetched), written with the summary whenever a study
finishes or is resumed.

It shows what the summary holds (success by group with its 95% Wilson interval, the metrics'
percentiles and CVaR), the success rule the rates count, the region-of-attraction map, links to
the study's files and the commands that re-run, resume and replay it. Everything comes from the
study's files (:func:`hsmc_mj.studies.summary.summarize` of the rows on disk), every text is
escaped.
"""

from __future__ import annotations

import shlex
from pathlib import Path
from typing import Any

from ..base.html import escape, figure, href, page, write_page
from .outputs import META, PAGE, ROA_PNG, SUMMARY_JSON, SUMMARY_MD
from .schema import Study
from .summary import counted, early_line, grouping_line, metric_rows, success_rows, units_line

__all__ = ["study_page", "write_study_page"]


def _table(header: list[str], rows: list[list[str]]) -> str:
    head = "".join(f"<th>{escape(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{escape(c)}</td>" for c in row) + "</tr>" for row in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


def _shown(value) -> str:
    """A check's condition as the YAML wrote it (flow style: ``{lt: 4}``)."""
    import yaml

    return value if isinstance(value, str) else yaml.safe_dump(value, default_flow_style=True).strip()


def _rule(study: Study) -> str:
    """The success rule a rate counts (the study's ``success:`` checks, else completion)."""
    if not study.success:
        return "<p>A run is a success when it completes (no divergence, no failure).</p>"
    items = "".join(f"<li><code>{escape(key)}</code>: <code>{escape(_shown(value))}</code></li>"
                    for key, value in study.success.items())
    return f"<p>A run is a success when every check holds:</p><ul>{items}</ul>"


def _shell_path(path: str | Path) -> str:
    """``path`` absolute and quoted for a shell: the page's commands are copied and run from any
    folder (as typed, ``sweep studies/x.yaml --out x`` worked only where the sweep was started)."""
    return shlex.quote(str(Path(path).resolve()))


def _files(out: Path, rrd: Path | None) -> str:
    names = [META, SUMMARY_JSON, SUMMARY_MD, ROA_PNG]
    items = [f'<li><a href="{escape(href(out / n, out))}">{escape(n)}</a></li>' for n in names if (out / n).is_file()]
    parts = sorted((out / "runs").glob("part-*"))
    if parts:
        items.append(f'<li><a href="{escape(href(out / "runs", out))}">runs/</a>: every run\'s row, {len(parts)} part(s) '
                     f"(<code>hsmc_mj.load_study({escape(repr(str(out.resolve())))})</code> reads them as a DataFrame)</li>")
    if rrd is not None and rrd.is_file():
        shown = escape(_shell_path(rrd))
        items.append(f'<li><a href="{escape(href(rrd, out))}">{escape(rrd.name)}</a>: the map in Rerun, '
                     f"<code>hsmc-mj replay {shown}</code> or <code>hsmc-mj replay {shown} --web</code></li>")
    return "<ul>" + "".join(items) + "</ul>"


def study_page(study: Study, source: str, out: Path, summary: dict[str, Any], roa_png: Path | None = None,
               rrd: Path | None = None) -> str:
    """The page of the study ``study`` (read from ``source``) whose results are in ``out``."""
    name = study.name or "study"
    command = f"hsmc-mj sweep {_shell_path(source)} --out {_shell_path(out)}"
    grouped, units = grouping_line(summary), units_line(summary)
    body = [f"<p>{escape(study.description)}</p>" if study.description else "",
            f"<p>On disk: {escape(counted(summary))} planned ({escape(study.type)} study). Re-run with "
            f"<code>{escape(command)} --overwrite</code>; continue a stopped one with "
            f"<code>{escape(command)} --resume</code> (which rewrites this page).</p>",
            "<h2>Success</h2>", _rule(study), _table(*success_rows(summary)),
            f"<p>{escape(grouped[0].upper() + grouped[1:])}.</p>" if grouped else "",
            "<h2>Metrics of the completed runs</h2>", _table(*metric_rows(summary)),
            f"<p>{escape(early_line(summary))}.</p>" if early_line(summary) else "",
            f"<p>Units: {escape(units)}.</p>" if units else ""]
    if roa_png is not None and roa_png.is_file():
        body += ["<h2>Region of attraction</h2>", figure("the region of attraction (hsmc-mj sweep)", roa_png)]
    body += ["<h2>Files</h2>", _files(out, rrd)]
    return page(f"{name}: {counted(summary)}", "\n".join(b for b in body if b))


def write_study_page(study: Study, source: str, out: Path, summary: dict[str, Any], roa_png: Path | None = None,
                     rrd: Path | None = None) -> Path:
    """Write ``out/study.html`` atomically; its path."""
    return write_page(study_page(study, source, out, summary, roa_png, rrd), out / PAGE)
