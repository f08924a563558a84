"""Results on disk: one row per run, streamed as numbered part files in ``OUT/runs/``.

Parquet (pyarrow) when it is installed, else CSV; both readers accept both. Rows are written
in parts of up to ``flush_rows`` rows, or ``flush_seconds`` apart, so a study that is stopped
(Ctrl-C, or killed) keeps everything up to its last part, and memory stays flat. Every part has
the same columns and types, fixed before the study starts (``OUT/study.json``), so the folder
reads as one table: ``pyarrow.parquet.read_table("OUT/runs")`` or :func:`read_rows`.

A part is written whole or not at all (:func:`write_atomic`: a hidden temporary file, fsync,
rename), so a crash or a full disk never leaves a partial part under its final name. A part
damaged anyway (cut short or emptied by a copy, a disk error) is found on reading: an error
naming it, or, when a study resumes, a part whose runs are missing and run again.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..errors import ScenarioError
from ..loop import stops

__all__ = ["ResultWriter", "ResultsWriteError", "DamagedPart", "read_rows", "read_part", "scan_parts", "set_aside",
           "done_indices", "have_pyarrow", "write_meta", "write_text", "write_atomic", "read_meta", "clear",
           "clear_temporary"]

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
        self.dropped = 0  # rows a failed write could not keep

    def write(self, row: dict[str, Any]) -> None:
        self._rows.append(row)
        if len(self._rows) >= self.flush_rows or time.monotonic() - self._last >= self.flush_seconds:
            self.flush()

    def flush(self) -> None:
        """Write the buffered rows as the next part, atomically (see :func:`write_atomic`). If
        the disk is full (or any write fails), the part is not written, its rows are dropped
        (their runs are not on disk, so ``--resume`` runs them again) and
        :class:`ResultsWriteError` says so; the parts written before stay as they are."""
        if not self._rows:
            return
        path = self.folder / f"part-{self._next:06d}.{self.format}"
        # columnar: one list per column, as Parquet stores them (and CSV writes them row by row)
        rows = {c: [_clean(r.get(c), kind) for r in self._rows] for c, kind in self.columns.items()}
        count = len(self._rows)
        self._rows = []
        try:
            # a part is written whole, and a stop signal waits for its end (milliseconds): a
            # KeyboardInterrupt inside pyarrow's writer left it to close in its finalizer, on the
            # closed file, which printed a traceback under the stop's message
            with stops.held():
                write_atomic(path, lambda fh: self._encode(rows, fh))
                self.written += count
                self._next += 1
                self._last = time.monotonic()
        except OSError as exc:
            self.dropped += count
            raise ResultsWriteError(self.folder, path, exc, self.written, count) from None

    def _encode(self, columns: dict[str, list[Any]], fh) -> None:
        if self.format == "parquet":
            import pyarrow as pa
            import pyarrow.parquet as pq

            pq.write_table(pa.Table.from_pydict(columns, schema=_arrow_schema(self.columns)), fh)
        else:
            text = io.StringIO(newline="")
            w = csv.writer(text)
            w.writerow(list(self.columns))
            w.writerows(zip(*columns.values()))
            fh.write(text.getvalue().encode())

    def close(self) -> None:
        self.flush()

    def __enter__(self) -> "ResultWriter":
        return self

    def __exit__(self, kind, value, tb) -> None:
        if kind is None:
            self.close()
        else:  # already failing (Ctrl-C, a full disk): keep what can be kept, without masking it
            try:
                self.close()
            except ResultsWriteError:
                if kind is KeyboardInterrupt:
                    raise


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
    """The finished part files (temporary files start with a dot, so readers skip them)."""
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
        if text not in ("True", "False"):
            raise ValueError(f"expected True or False, got {text!r}")
        return text == "True"
    return text


class DamagedPart(Exception):
    """A part file that cannot be read whole: ``reason`` says why."""

    def __init__(self, path: Path, reason: str):
        self.path, self.reason = path, reason
        super().__init__(f"{path}: {reason}")


def read_part(part: Path, columns: dict[str, str], planned: int | None = None) -> list[dict[str, Any]]:
    """The rows of one part file; raises :class:`DamagedPart` if it is empty, truncated, not
    of its format, or has rows without a run index (or, given the study's ``planned`` runs,
    an index it does not have). A Parquet file ends with its footer, so a part cut short
    anywhere is detected; a CSV part must end with a complete line."""
    try:
        size = part.stat().st_size
    except OSError as exc:
        raise DamagedPart(part, f"cannot be read ({exc.strerror or exc})") from None
    if size == 0:
        raise DamagedPart(part, "is empty (0 bytes)")
    try:
        if part.suffix == ".parquet":
            rows = _read_parquet(part)
        else:
            rows = _read_csv(part, columns)
    except DamagedPart:
        raise
    except Exception as exc:  # pyarrow raises ArrowInvalid, OSError, ...: all say "unreadable"
        raise DamagedPart(part, f"is not a readable {part.suffix[1:]} file, truncated or damaged "
                                f"({type(exc).__name__}: {str(exc).strip()[:200]})") from None
    for r in rows:
        if not isinstance(r.get("index"), int):
            raise DamagedPart(part, "has a row without a run index (not a results part of a study)")
        if planned is not None and not 0 <= r["index"] < planned:
            raise DamagedPart(part, f"has a row of run {r['index']}, which this study of {planned} runs does not have "
                                    "(not a results part of it)")
    return rows


def _read_parquet(part: Path) -> list[dict[str, Any]]:
    import pyarrow.parquet as pq

    return pq.read_table(part).to_pylist()


def _read_csv(part: Path, columns: dict[str, str]) -> list[dict[str, Any]]:
    data = part.read_bytes()
    if not data.endswith(b"\n"):
        raise DamagedPart(part, "is truncated (its last line is incomplete)")
    reader = csv.DictReader(io.StringIO(data.decode(), newline=""))
    rows = []
    for r in reader:
        if None in r or None in r.values():
            raise DamagedPart(part, f"is damaged: line {reader.line_num} has {'more' if None in r else 'fewer'} "
                                    f"fields than its header")
        rows.append({k: _parse(v, columns.get(k, "str")) for k, v in r.items()})
    if reader.fieldnames is None:
        raise DamagedPart(part, "has no header line")
    return rows


def scan_parts(folder: Path, columns: dict[str, str], planned: int | None = None) -> tuple[list[dict[str, Any]], list[DamagedPart]]:
    """The rows of every readable part in ``folder`` (sorted by index) and the damaged parts
    (with ``planned``, a part holding an index outside the study's runs is one)."""
    rows: list[dict[str, Any]] = []
    damaged: list[DamagedPart] = []
    for part in _parts(Path(folder)):
        try:
            rows += read_part(part, columns, planned)
        except DamagedPart as exc:
            damaged.append(exc)
    rows.sort(key=lambda r: r["index"])
    for a, b in zip(rows, rows[1:]):
        if a["index"] == b["index"]:
            raise ScenarioError(str(folder), None, f"run {a['index']} is in two result parts: the folder holds the "
                                "rows of two studies (written before studies locked their folder?); start again "
                                "with --overwrite")
    return rows, damaged


def read_rows(folder: Path, columns: dict[str, str]) -> list[dict[str, Any]]:
    """Every row in ``folder``'s parts (Parquet and CSV alike), sorted by index; a damaged part
    (empty, truncated) is a ScenarioError naming it (``--resume`` runs its runs again)."""
    rows, damaged = scan_parts(folder, columns)
    if damaged:
        bad = damaged[0]
        more = f" ({len(damaged) - 1} more damaged parts)" if len(damaged) > 1 else ""
        raise ScenarioError(str(bad.path), None, f"this results part {bad.reason}{more}; its runs are not on disk: "
                            "continue the study with --resume, which runs them again")
    return rows


def set_aside(damaged: list[DamagedPart], folder: Path) -> list[Path]:
    """Move damaged parts into ``folder`` (kept for inspection, out of the results), by unique
    names; returns where each went."""
    folder.mkdir(parents=True, exist_ok=True)
    moved = []
    for bad in damaged:
        target = folder / bad.path.name
        n = 1
        while target.exists():
            target = folder / f"{bad.path.stem}.{n}{bad.path.suffix}"
            n += 1
        os.replace(bad.path, target)
        moved.append(target)
    return moved


def done_indices(folder: Path, columns: dict[str, str]) -> set[int]:
    return {r["index"] for r in read_rows(folder, columns)}


class ResultsWriteError(ScenarioError):
    """A results part could not be written (a full disk, a quota, a file-size limit)."""

    def __init__(self, folder: Path, path: Path, exc: OSError, written: int, dropped: int):
        self.folder, self.path, self.written, self.dropped = folder, path, written, dropped
        self.reason = exc.strerror or str(exc)
        super().__init__(str(folder), None, f"cannot write the results part {path.name} ({self.reason}); the "
                         f"{written} rows written before it are kept, the {dropped} rows it held are not")


def fsync_folder(folder: Path) -> None:
    """Make a rename in ``folder`` durable (best effort: not every platform can)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def write_atomic(path: Path, write: Callable[[Any], None]) -> None:
    """Write a file whole or not at all: ``write(fh)`` into a hidden temporary file beside it
    (``.NAME.tmp``: the readers skip it), flushed and fsync'ed to disk, then renamed over
    ``path`` (atomic), and the folder fsync'ed. A crash, a kill or a full disk leaves the old
    ``path`` (or none), never a partial file under its final name. Raises OSError (the
    temporary file is removed)."""
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        with open(tmp, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            tmp.unlink()
        except OSError:
            pass
        raise
    fsync_folder(path.parent)


def write_meta(path: Path, meta: dict[str, Any]) -> None:
    """Write a study's metadata atomically; a failed write is a ScenarioError naming the file."""
    write_text(path, json.dumps(meta, indent=2) + "\n")


def write_text(path: Path, text: str) -> None:
    """Write a small text file of a study's folder atomically (exit 2 naming it if it fails)."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        write_atomic(path, lambda fh: fh.write(text.encode()))
    except OSError as exc:
        raise ScenarioError(str(path), None, f"cannot write the file ({exc.strerror or exc}; is the disk full?)") from None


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
    clear_temporary(folder)


def clear_temporary(folder: Path) -> None:
    """Remove the temporary files a killed writer left (never a finished part)."""
    if folder.is_dir():
        for p in [*folder.glob("part-*.tmp"), *folder.glob(".part-*.tmp")]:
            p.unlink()
