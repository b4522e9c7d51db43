"""Simulated time: every control, estimation and telemetry schedule runs on it, never on the wall clock.

The plant stamps each HIL_SENSOR frame with ``time_usec``; the autopilot's clock is the newest such
stamp, and fixed-rate tasks ask a :class:`RateSchedule` whether they are due.
"""

from __future__ import annotations

USEC_PER_S = 1_000_000


class RateSchedule:
    """A fixed-rate schedule on simulated time (µs).

    ``due(now_us)`` is true once per period; missed periods are skipped, not bunched, so a task never
    runs twice in one frame. A rate of 0 Hz disables the task.
    """

    def __init__(self, rate_hz: float, start_us: int = 0) -> None:
        self.set_rate(rate_hz, start_us)

    @property
    def rate_hz(self) -> float:
        """The current rate (Hz); 0 means disabled."""
        return self._rate_hz

    @property
    def next_us(self) -> float:
        """The earliest simulated time (µs) at which :meth:`due` can be true; inf when disabled."""
        return self._next_us if self._period_us else float("inf")

    def set_rate(self, rate_hz: float, now_us: int = 0) -> None:
        """Change the rate; the next run is due at ``now_us``."""
        if rate_hz < 0:
            raise ValueError("rate_hz must be >= 0")
        self._rate_hz = float(rate_hz)
        self._period_us = round(USEC_PER_S / rate_hz) if rate_hz > 0 else 0
        self._next_us = now_us

    def due(self, now_us: int) -> bool:
        """True if the task should run at ``now_us``; advances the schedule when it is."""
        if self._period_us == 0 or now_us < self._next_us:
            return False
        self._next_us += self._period_us
        if self._next_us <= now_us:
            self._next_us = now_us + self._period_us
        return True
