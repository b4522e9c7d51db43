"""Motors: normalised command to rotor speed through saturation and a first-order lag.

``ω_cmd = clip(c, 0, 1) · ω_max`` and ``dω/dt = (ω_cmd − ω) / τ``. The lag is linear, so it is
integrated exactly: ``ω(t) = ω_cmd + (ω0 − ω_cmd) · exp(−t / τ)``; speeds stay in [0, ω_max].
"""

from __future__ import annotations

import math

from numba import njit

from flightkit.airframe import Airframe

RotorSpeeds = tuple[float, float, float, float]
"""Rotor speeds of motors 1–4 (rad/s)."""


@njit(cache=True)
def commanded_speed(command: float, speed_max_radps: float) -> float:
    """The speed command (rad/s) of one normalised command clipped to [0, 1]; NaN gives 0 (compiled:
    the physics step calls it)."""
    clipped = command if command > 0.0 else 0.0
    return (clipped if clipped < 1.0 else 1.0) * speed_max_radps


@njit(cache=True)
def speeds_after(speeds: RotorSpeeds, commanded: RotorSpeeds, decay: float) -> RotorSpeeds:
    """Rotor speeds (rad/s) after a time whose :meth:`Motors.decay` factor is ``decay`` (compiled)."""
    s1, s2, s3, s4 = speeds
    c1, c2, c3, c4 = commanded
    return (c1 + (s1 - c1) * decay, c2 + (s2 - c2) * decay, c3 + (s3 - c3) * decay, c4 + (s4 - c4) * decay)


class Motors:
    """The four motors of one airframe."""

    def __init__(self, airframe: Airframe) -> None:
        self.speed_max_radps = airframe.rotor_speed_max_radps
        self.time_constant_s = airframe.motor_time_constant_s

    def commanded_speeds(self, commands: tuple[float, float, float, float]) -> RotorSpeeds:
        """Speed commands (rad/s) of normalised commands, each clipped to [0, 1] (NaN gives 0)."""
        w_max = self.speed_max_radps
        c1, c2, c3, c4 = commands
        return (
            commanded_speed(c1, w_max), commanded_speed(c2, w_max), commanded_speed(c3, w_max),
            commanded_speed(c4, w_max),
        )

    def decay(self, dt_s: float) -> float:
        """``exp(-dt / τ)``: the part of the speed error left after ``dt_s`` seconds."""
        return math.exp(-dt_s / self.time_constant_s) if self.time_constant_s > 0.0 else 0.0

    speeds_after = staticmethod(speeds_after)
