"""The one interface both position controllers (PID cascade and MPC) present to the app.

A position controller runs at a fixed 50 Hz on simulated time. Each call gets the estimate and the
time-parametrised reference (row 0 = now, rows spaced ``ref.dt_s``) and returns the attitude and
collective thrust the inner loop should track. ``reset`` prepares a controller to take over: given
the last command the vehicle flew (from either controller), its first output continues from it
without a jump; ``last=None`` starts from scratch (e.g. before takeoff).
"""

from __future__ import annotations

from typing import Protocol

from autopilot.topics import AttitudeThrustSetpoint, EstimatedState, ReferenceHorizon


class PositionController(Protocol):
    """A 50 Hz position controller: estimate + reference horizon → attitude/thrust setpoint."""

    def update(self, state: EstimatedState, ref: ReferenceHorizon) -> AttitudeThrustSetpoint:
        """One control step at ``state.time_us``; never returns NaN."""
        ...

    def reset(self, state: EstimatedState, last: AttitudeThrustSetpoint | None) -> None:
        """Bumpless take-over from ``last`` (the command flown so far), or a fresh start if ``None``."""
        ...
