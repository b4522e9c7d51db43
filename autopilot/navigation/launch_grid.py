"""MIS_LAUNCH_GRID: a mission started on the ground waits for the next instant of a grid of vehicle time.

So that a ground station starting the mission anywhere in a grid cell gets the same flight: the
mission is planned from where the vehicle stands at the launch instant, not at the command.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

_TOLERANCE_S = 1e-9
"""Rounding allowance on simulated time (s): an instant reached within it counts as reached."""


@dataclass(frozen=True)
class PendingLaunch:
    """A mission start from the ground waiting for its launch instant."""

    index: int
    """The mission item to fly from."""
    launch_s: float
    """When to launch (simulated time, s)."""

    @classmethod
    def on_grid(cls, index: int, t_s: float, grid_s: float) -> PendingLaunch:
        """Launch at the first multiple of ``grid_s`` (s, > 0) after ``t_s`` (s); a start on an
        instant waits a whole cell."""
        return cls(index, (math.floor(t_s / grid_s + _TOLERANCE_S) + 1) * grid_s)

    def due(self, t_s: float) -> bool:
        """True once ``t_s`` (s) has reached the launch instant."""
        return t_s >= self.launch_s - _TOLERANCE_S
