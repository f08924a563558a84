"""The live progress bar of a study: runs done, failures, rate and time left (rich). Where
the console is not a terminal (a CI log, a pipe) a bar cannot redraw: a plain line is printed
after the first run and then at most every ``LOG_EVERY_S`` seconds instead."""

from __future__ import annotations

import time

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

__all__ = ["StudyProgress", "LOG_EVERY_S"]

#: seconds between the progress lines printed where the console is not a terminal
LOG_EVERY_S = 5.0


class StudyProgress:
    """A context manager; ``advance(failed)`` after every run. Failures are runs that did not
    succeed (diverged, failed, invalid or missed the study's success checks)."""

    def __init__(self, total: int, done: int, label: str, console: Console | None = None):
        self.failures = 0
        self._start_done = done
        self._progress = Progress(
            TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
            TextColumn("failures {task.fields[failures]}"), TextColumn("{task.fields[rate]} runs/s"),
            TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(),
            console=console or Console(stderr=True), transient=False,
        )
        self._task = self._progress.add_task(label, total=total, completed=done, failures=0, rate="—")
        self._console, self._label, self._total = self._progress.console, label, total
        self._last_line = None  # when the last plain progress line was printed (non-terminal)

    def __enter__(self) -> "StudyProgress":
        self._progress.start()
        return self

    def __exit__(self, *exc) -> None:
        self._progress.stop()

    def advance(self, failed: bool) -> None:
        self.failures += failed
        task = self._progress.tasks[0]
        speed = task.speed  # rich's own moving estimate over this session's runs
        self._progress.update(self._task, advance=1, failures=self.failures,
                              rate=f"{speed:.1f}" if speed else "—")
        now = time.monotonic()
        if not self._console.is_terminal and (self._last_line is None or now - self._last_line >= LOG_EVERY_S):
            self._last_line = now
            self._console.print(f"{self._label}: {int(task.completed)}/{self._total} runs done, "
                                f"{self.failures} failures", highlight=False, soft_wrap=True)
