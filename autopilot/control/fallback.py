"""A solver composed with the controller that flies the steps it cannot: ``Fallback(primary, fallback)``.

Used at either level: the position MPC with the PID cascade (``mpc``), a vehicle-level MPC with the
PID inner loop. A step whose primary returns None is flown by the fallback, which takes over
bumplessly from the last command flown (``reset(state, last)``) when it was not already flying; the
primary is told every command flown (``applied``), so it continues from it once it has an answer
again. ``fallbacks`` counts the steps the fallback flew.
"""

from __future__ import annotations

from typing import Generic

from autopilot.control.interface import Command, Controller, Solver, SolverStats, Target
from autopilot.topics import EstimatedState


class Fallback(Generic[Target, Command]):
    """``primary`` while it has an answer, ``fallback`` otherwise (implements :class:`Controller`)."""

    def __init__(self, primary: Solver[Target, Command], fallback: Controller[Target, Command]) -> None:
        self.primary = primary
        self.fallback = fallback
        self.fallbacks = 0
        """Steps the fallback flew, since this composition was built."""
        self.fallback_active = False
        """The fallback flew the last step."""
        self._last: Command | None = None

    def update(self, state: EstimatedState, target: Target) -> Command:
        """One step of the primary, or of the fallback if the primary has no answer."""
        command = self.primary.update(state, target)
        if command is None:
            self.fallbacks += 1
            if not self.fallback_active:
                self.fallback.reset(state, self._last)
                self.fallback_active = True
            command = self.fallback.update(state, target)
        else:
            self.fallback_active = False
        self.primary.applied(command)
        self._last = command
        return command

    def reset(self, state: EstimatedState, last: Command | None) -> None:
        """The primary takes over from ``last``; the fallback is reset when it next has to fly."""
        self.primary.reset(state, last)
        self._last = last
        self.fallback_active = False

    def solver_stats(self) -> SolverStats:
        """The primary's counts and last solve."""
        return self.primary.solver_stats()
