"""Repeats held back: a message said too often in a short time (a refusal, a dropped datagram) goes out a
few times per window, and the next one that goes out says how many were held back meanwhile.

    limiter = RepeatLimiter()
    held = limiter.admit(("refused", text))
    if held is not None:
        send(text if not held else f"{text} ({held} more held back)")

Keys are whatever identifies "the same message"; only the ``max_keys`` most recently used are kept, so
a sender that varies its input cannot grow the table. Time is the wall clock (monotonic s, injectable):
this is about what people and logs can take in, not about flight.
"""

from __future__ import annotations

import time
from collections import OrderedDict
from collections.abc import Callable, Hashable
from dataclasses import dataclass


@dataclass
class _Window:
    start_s: float
    admitted: int
    held: int


class RepeatLimiter:
    """At most ``per_window`` admissions of one key per ``window_s`` wall seconds; the rest are counted."""

    def __init__(
        self,
        per_window: int = 3,
        window_s: float = 1.0,
        max_keys: int = 64,
        wall_clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.per_window = per_window
        self.window_s = window_s
        self.max_keys = max_keys
        self.held_total = 0
        """Messages held back since start, over all keys."""
        self._wall_clock = wall_clock
        self._windows: OrderedDict[Hashable, _Window] = OrderedDict()

    def admit(self, key: Hashable) -> int | None:
        """None: hold this one back. Else let it through: the count of ``key``'s messages held back
        since the last one let through (0 usually)."""
        now_s = self._wall_clock()
        window = self._windows.get(key)
        if window is None or now_s - window.start_s >= self.window_s:
            held = window.held if window is not None else 0
            self._windows[key] = _Window(now_s, 1, 0)
            self._windows.move_to_end(key)
            if len(self._windows) > self.max_keys:
                self._windows.popitem(last=False)
            return held
        self._windows.move_to_end(key)
        if window.admitted < self.per_window:
            window.admitted += 1
            return 0
        window.held += 1
        self.held_total += 1
        return None


def with_held_count(text: str, held: int) -> str:
    """``text``, followed by how many like it were held back before it (nothing when none were)."""
    return f"{text} ({held} more held back)" if held else text
