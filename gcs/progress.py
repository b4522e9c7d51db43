"""Live progress on the terminal: one line rewritten with ``\\r`` on a tty, plain lines otherwise."""

from __future__ import annotations

import sys
import time
from typing import TextIO

TTY_PERIOD_S = 0.1
PLAIN_PERIOD_S = 1.0


class Progress:
    """Shows a status line at most every 0.1 s (tty) or 1 s (not a tty: logs, pipes, CI)."""

    def __init__(self, stream: TextIO = sys.stdout, is_tty: bool | None = None) -> None:
        self.stream = stream
        self.is_tty = stream.isatty() if is_tty is None else is_tty
        self._last_s = -1e9
        self._width = 0
        self._last_text = ""

    def due(self) -> bool:
        """True if a status line would be shown now: build it only then (it costs more than the check)."""
        return time.monotonic() - self._last_s >= (TTY_PERIOD_S if self.is_tty else PLAIN_PERIOD_S)

    def update(self, text: str, force: bool = False) -> None:
        """Show ``text`` as the current status (rate-limited unless ``force``)."""
        now_s = time.monotonic()
        if not (force or self.due()):
            return
        if not self.is_tty and text == self._last_text and not force:
            return
        self._last_s = now_s
        self._last_text = text
        if self.is_tty:
            self.stream.write("\r" + text.ljust(self._width))
            self._width = len(text)
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def note(self, text: str) -> None:
        """Print ``text`` as a line of its own (above the status line on a tty)."""
        self.finish()
        self.stream.write(text + "\n")
        self.stream.flush()

    def finish(self) -> None:
        """End the status line so that what follows starts on a fresh line."""
        if self.is_tty and self._width:
            self.stream.write("\n")
            self.stream.flush()
            self._width = 0
