"""Results on disk: one row per run, streamed as numbered part files in ``OUT/runs/``.

Parquet (pyarrow) when it is installed, else CSV; both readers accept both. Rows are written
in parts of up to ``flush_rows`` rows, or ``flush_seconds`` apart, so a study that is stopped
(Ctrl-C, or killed) keeps everything up to its last part, and memory stays flat. Every part has
the same columns and types, fixed before the study starts (``OUT/study.json``), so the folder
reads as one table: ``pyarrow.parquet.read_table("OUT/runs")`` or :func:`read_rows`.
"""

from __future__ import annotations

import csv
import json
import math
import time
from pathlib import Path
from typing import Any

from ..errors import ScenarioError

__all__ = ["ResultWriter", "read_rows", "done_indices", "have_pyarrow", "write_meta", "read_meta", "clear"]

_TYPES = {"int": "int64", "float": "float64", "bool": "bool_", "str": "string"}


def have_pyarrow() -> bool:
    try:
        import pyarrow  # noqa: F401
        import pyarrow.parquet  # noqa: F401
    except ImportError:
        return False
    return True


def _arrow_schema(columns: dict[str, str]):
    import pyarrow as pa

    return pa.schema([(name, getattr(pa, _TYPES[kind])()) for name, kind in columns.items()])


class ResultWriter:
    """Appends rows to ``folder`` as part files; call :meth:`close` (or use ``with``) to write the
    last part."""

    def __init__(self, folder: Path, columns: dict[str, str], fmt: str = "auto",
                 flush_rows: int = 256, flush_seconds: float = 10.0):
        if fmt == "auto":
            fmt = "parquet" if have_pyarrow() else "csv"
        if fmt == "parquet" and not have_pyarrow():
            raise ScenarioError("--format", None, "parquet needs pyarrow (hsmc-mj's studies extra, or pip install pyarrow); or use --format csv")
        if fmt not in ("parquet", "csv"):
            raise ScenarioError("--format", None, f"expected auto, parquet or csv, got {fmt!r}")
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.columns = columns
        self.format = fmt
        self.flush_rows = flush_rows
        self.flush_seconds = flush_seconds
        self._rows: list[dict[str, Any]] = []
        self._last = time.monotonic()
        existing = [int(p.stem.split("-")[1]) for p in _parts(self.folder)]
        self._next = max(existing, default=-1) + 1
        self.written = 0

    def write(self, row: dict[str, Any]) -> None:
        self._rows.append(row)
        if len(self._rows) >= self.flush_rows or time.monotonic() - self._last >= self.flush_seconds:
            self.flush()

    def flush(self) -> None:
        if not self._rows:
            return
        path = self.folder / f"part-{self._next:06d}.{self.format}"
        tmp = path.with_name(path.name + ".tmp")  # a part appears whole or not at all
        rows = [{c: _clean(r.get(c), kind) for c, kind in self.columns.items()} for r in self._rows]
        if self.format == "parquet":
            import pyarrow as pa
            import pyarrow.parquet as pq

            table = pa.Table.from_pylist(rows, schema=_arrow_schema(self.columns))
            pq.write_table(table, tmp)
        else:
            with tmp.open("w", newline="") as fh:
                w = csv.DictWriter(fh, fieldnames=list(self.columns))
                w.writeheader()
                w.writerows(rows)
        tmp.replace(path)
        self.written += len(rows)
        self._next += 1
        self._rows = []
        self._last = time.monotonic()

    def close(self) -> None:
        self.flush()

    def __enter__(self) -> "ResultWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _clean(value: Any, kind: str) -> Any:
    if value is None:
        return None
    if kind == "float":
        value = float(value)
        return value if math.isfinite(value) else None
    if kind == "int":
        return int(value)
    if kind == "bool":
        return bool(value)
    return value if isinstance(value, str) else json.dumps(value)


def _parts(folder: Path) -> list[Path]:
    if not folder.is_dir():
        return []
    return sorted(p for p in folder.iterdir() if p.name.startswith("part-") and p.suffix in (".parquet", ".csv"))


def _parse(text: str, kind: str) -> Any:
    if text == "":
        return None
    if kind == "int":
        return int(text)
    if kind == "float":
        return float(text)
    if kind == "bool":
        return text == "True"
    return text


def read_rows(folder: Path, columns: dict[str, str]) -> list[dict[str, Any]]:
    """Every row in ``folder``'s parts (Parquet and CSV alike), sorted by index."""
    rows: list[dict[str, Any]] = []
    for part in _parts(Path(folder)):
        if part.suffix == ".parquet":
            import pyarrow.parquet as pq

            rows += pq.read_table(part).to_pylist()
        else:
            with part.open(newline="") as fh:
                rows += [{k: _parse(v, columns.get(k, "str")) for k, v in r.items()} for r in csv.DictReader(fh)]
    rows.sort(key=lambda r: r["index"])
    return rows


def done_indices(folder: Path, columns: dict[str, str]) -> set[int]:
    return {r["index"] for r in read_rows(folder, columns)}


def write_meta(path: Path, meta: dict[str, Any]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(meta, indent=2) + "\n")


def read_meta(path: Path) -> dict[str, Any] | None:
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        return None
    except (OSError, json.JSONDecodeError) as exc:
        raise ScenarioError(str(path), None, f"cannot read the study's metadata: {exc}") from None


def clear(folder: Path) -> None:
    """Remove the part files (and only those) of a previous study in ``folder``."""
    for p in _parts(folder):
        p.unlink()
    if folder.is_dir():
        for p in folder.glob("part-*.tmp"):
            p.unlink()
