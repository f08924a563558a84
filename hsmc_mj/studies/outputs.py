"""The files a study writes in its ``--out`` folder, named once: where they are written, the
study page's list of them, and ``--figure``'s check (a copy of the map must not replace one)."""

from __future__ import annotations

from .lock import LOCK_NAME

__all__ = ["META", "SUMMARY_JSON", "SUMMARY_MD", "PAGE", "ROA_PNG", "ROA_RRD", "CLASS_FILES", "own_files"]

#: a sweep, Monte Carlo or ROA study's (:mod:`.engine`, :mod:`.page`)
META, SUMMARY_JSON, SUMMARY_MD, PAGE = "study.json", "summary.json", "summary.md", "study.html"
ROA_PNG, ROA_RRD = "roa.png", "roa.rrd"
#: a class study's (:mod:`.class_benchmark`), by role
CLASS_FILES = {"table": "table.md", "rows": "rows.json", "figure": "class_benchmark.png", "frames": "class_members.png"}


def own_files(kind: str) -> tuple[str, ...]:
    """The names of the files a study of ``kind`` ("roa": every sweep-like study; "class")
    writes directly in its ``--out`` folder."""
    if kind == "class":
        return tuple(CLASS_FILES.values())
    return META, SUMMARY_JSON, SUMMARY_MD, PAGE, ROA_PNG, ROA_RRD, LOCK_NAME
