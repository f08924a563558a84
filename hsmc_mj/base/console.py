"""Tables printed whole on a rich console (the command's output and the viewing commands share it)."""

from __future__ import annotations

from rich.console import Console
from rich.table import Table

__all__ = ["fits", "print_table"]


def _natural_width(console: Console, table: Table) -> int:
    """The width a table takes with nothing wrapped or cut (rich clamps a measurement to the
    console's width, so measure against an unbounded one)."""
    from rich.measure import Measurement

    return Measurement.get(console, console.options.update(max_width=10_000), table).maximum


def fits(console: Console, *tables: Table, width: int | None = None) -> bool:
    """Whether every one of ``tables`` prints whole (nothing wrapped or cut) within ``width``
    columns (default: the console's). The narrow layouts (a study's summary, the class table,
    ``check``, ``runs``, ``linearize``) ask this to choose between a table and their stacked
    form at 80 columns."""
    width = console.width if width is None else width
    return all(_natural_width(console, t) <= width for t in tables)


def print_table(console: Console, table: Table) -> None:
    """Print a table whole: at the console's width when it fits, else at its natural width
    uncropped (a CI log of 80 columns gets long lines, never a number cut to "0.71…")."""
    if fits(console, table):
        console.print(table)
        return
    need = _natural_width(console, table)
    width = console.width
    try:  # rich never prints wider than the console (print(width=) is capped by it)
        console.width = need
        console.print(table, crop=False)
    finally:
        console.width = width
