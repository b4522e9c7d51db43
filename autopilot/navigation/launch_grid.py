"""Grids of vehicle time: MIS_LAUNCH_GRID for a mission started on the ground, COM_MODE_GRID for a
mode change commanded in the air.

So that a ground station sending the command anywhere in a grid cell gets the same flight: the
launch (planned from where the vehicle stands at the launch instant, not at the command) or the mode
change (braking from where the reference is then) happens at the next instant of the grid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from autopilot.navigation.modes import FlightMode

_TOLERANCE_S = 1e-9
"""Rounding allowance on simulated time (s): an instant reached within it counts as reached."""


def next_instant_s(t_s: float, grid_s: float) -> float:
    """The first multiple of ``grid_s`` (s, > 0) after ``t_s`` (s); from an instant, the next one."""
    return (math.floor(t_s / grid_s + _TOLERANCE_S) + 1) * grid_s


def reached(t_s: float, instant_s: float) -> bool:
    """True once ``t_s`` (s) has reached ``instant_s`` (s), within rounding."""
    return t_s >= instant_s - _TOLERANCE_S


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
        return cls(index, next_instant_s(t_s, grid_s))

    def due(self, t_s: float) -> bool:
        """True once ``t_s`` (s) has reached the launch instant."""
        return reached(t_s, self.launch_s)


@dataclass(frozen=True)
class PendingModeChange:
    """A mode change commanded in the air, waiting for its COM_MODE_GRID instant."""

    mode: FlightMode
    at_s: float
    """When to change (simulated time, s)."""

    @classmethod
    def on_grid(cls, mode: FlightMode, t_s: float, grid_s: float) -> PendingModeChange:
        """Change at the first multiple of ``grid_s`` (s, > 0) after ``t_s`` (s)."""
        return cls(mode, next_instant_s(t_s, grid_s))

    def due(self, t_s: float) -> bool:
        """True once ``t_s`` (s) has reached the instant of the change."""
        return reached(t_s, self.at_s)
