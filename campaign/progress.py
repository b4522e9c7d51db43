"""The live line of a running campaign (rich): done/total, failures, flights per minute, ETA.

On a terminal one bar line is kept up to date and only failures are printed above it; elsewhere
(logs, CI) each finished flight prints the line, so a log shows the same figures.
"""

from __future__ import annotations

import time
from types import TracebackType
from typing import Any

from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, Progress, TextColumn


def _clock(seconds: float) -> str:
    minutes, s = divmod(int(round(seconds)), 60)
    hours, m = divmod(minutes, 60)
    return f"{hours}:{m:02d}:{s:02d}"


class CampaignProgress:
    """Counts the flights of one ``campaign run`` as they finish and shows them."""

    def __init__(self, name: str, total: int, console: Console | None = None) -> None:
        self.console = console or Console()
        self.total = total
        self.done = 0
        self.failed = 0
        self._started_s = time.monotonic()
        self._bar = Progress(
            TextColumn(f"[bold]{escape(name)}[/]"), BarColumn(), TextColumn("{task.fields[line]}"),
            console=self.console, disable=not self.console.is_terminal,
        )
        self._task = self._bar.add_task(name, total=total, line=self.line())

    def line(self) -> str:
        """``done/total flights, F failed, R flights/min, ETA H:MM:SS``."""
        elapsed_min = (time.monotonic() - self._started_s) / 60.0
        rate = self.done / elapsed_min if self.done and elapsed_min > 0 else None
        eta = _clock((self.total - self.done) / rate * 60.0) if rate else "-:--:--"
        per_min = f"{rate:.1f}" if rate is not None else "–"
        return f"{self.done}/{self.total} flights, {self.failed} failed, {per_min} flights/min, ETA {eta}"

    def note(self, text: str) -> None:
        """A line of its own (above the bar on a terminal)."""
        self.console.print(text, markup=False, highlight=False)

    def flight_done(self, row: dict[str, Any]) -> None:
        """Count a finished flight's row; say so if it did not succeed."""
        self.done += 1
        ok = row["status"] == "ok"
        self.failed += not ok
        what = f"{row['condition']} {row['controller']} seed {row['seed']}"
        if not ok:
            self.note(f"{row['status']}: {what}: {row['reason']}")
        self._bar.update(self._task, completed=self.done, line=self.line())
        if not self.console.is_terminal:
            self.note(f"{self.line()} ({what}: {row['status']}, {row['wall_s']:.1f} s)")

    def __enter__(self) -> CampaignProgress:
        self._started_s = time.monotonic()
        self._bar.start()
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self._bar.stop()
