"""The pieces of a self-contained HTML page (one style, images embedded as data URIs, no
script, nothing fetched, every text escaped), written whole: a run's page and Figs 3-6'
(:mod:`hsmc_mj.viewing.html_report`) and a study's (:mod:`hsmc_mj.studies.page`) share them."""

from __future__ import annotations

import base64
import html
import os
from pathlib import Path

from ..errors import ScenarioError
from .fileio import write_atomic

__all__ = ["page", "figure", "figure_data_uri", "escape", "href", "write_page"]

_STYLE = """
body { font-family: system-ui, sans-serif; margin: 1.5em auto; max-width: 75em; color: #222; }
h1 { font-size: 1.5em; } h2 { font-size: 1.2em; margin-top: 1.6em; border-bottom: 1px solid #ccc; }
table { border-collapse: collapse; margin: 0.5em 0; } td, th { border: 1px solid #ccc; padding: 0.2em 0.6em; text-align: left; }
th { background: #f3f3f3; } .pass { color: #1a7f37; font-weight: 600; } .fail { color: #c62828; font-weight: 600; }
code, pre { background: #f6f6f6; padding: 0.1em 0.3em; } pre { padding: 0.6em; overflow-x: auto; }
img { max-width: 100%; border: 1px solid #ddd; } .muted { color: #777; }
"""


def figure_data_uri(png: Path) -> str:
    """A PNG file as an embedded image (``data:image/png;base64,...``)."""
    return "data:image/png;base64," + base64.b64encode(Path(png).read_bytes()).decode("ascii")


def escape(value) -> str:
    """``value`` as HTML text (quotes too: safe in an attribute)."""
    return html.escape(str(value), quote=True)


def href(target: Path, page_dir: Path) -> str:
    """A link from the page's folder to ``target`` (relative where it can be)."""
    try:
        return Path(os.path.relpath(target.resolve(), page_dir.resolve())).as_posix()
    except ValueError:  # another drive (Windows)
        return target.resolve().as_uri()


def page(title: str, body: str) -> str:
    """A whole page: ``title`` as its title and heading, ``body`` (HTML) below it."""
    return (f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>{escape(title)}</title>'
            f"<style>{_STYLE}</style></head><body>\n<h1>{escape(title)}</h1>\n{body}\n</body></html>\n")


def figure(caption: str, png: Path) -> str:
    """A PNG embedded with its caption."""
    return f'<figure><img alt="{escape(caption)}" src="{figure_data_uri(png)}"><figcaption>{escape(caption)}</figcaption></figure>'


def write_page(text: str, path: Path) -> Path:
    """Write the page atomically (a ScenarioError naming ``--out`` if the write fails)."""
    try:
        return write_atomic(Path(path), lambda fh: fh.write(text.encode("utf-8")), binary=True)
    except OSError as exc:
        raise ScenarioError("--out", None, f"writing {path} failed: {exc.strerror or exc}") from None
