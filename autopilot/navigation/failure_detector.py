"""The attitude failure detector (PX4's FD_FAIL_R / FD_FAIL_P): roll or pitch beyond its limit for
longer than its trigger time means the vehicle is not under control (a lost motor, a flip), and the
failsafe terminates: motors off, so a vehicle on its back does not keep spinning its rotors (pure).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from autopilot.paramspec import param


@dataclass
class FailureDetectorConfig:
    """Tilt limits and how long each must be exceeded (PX4's names and defaults; 0 turns a limit off)."""

    roll_max_deg: float = param(
        "FD_FAIL_R", 60.0, 0.0, 180.0, "deg", "Roll beyond which the attitude has failed"
    )
    pitch_max_deg: float = param(
        "FD_FAIL_P", 60.0, 0.0, 180.0, "deg", "Pitch beyond which the attitude has failed"
    )
    roll_time_s: float = param(
        "FD_FAIL_R_TTRI", 0.3, 0.02, 5.0, "s", "How long the roll must stay beyond FD_FAIL_R"
    )
    pitch_time_s: float = param(
        "FD_FAIL_P_TTRI", 0.3, 0.02, 5.0, "s", "How long the pitch must stay beyond FD_FAIL_P"
    )


@dataclass(frozen=True)
class AttitudeFailure:
    """What the detector saw: the axis and the angle (deg) when it triggered."""

    axis: str
    angle_deg: float

    def __str__(self) -> str:
        return f"{self.axis} {self.angle_deg:.0f} deg"


class FailureDetector:
    """Roll and pitch against their limits over simulated time; :meth:`reset` at arming."""

    def __init__(self) -> None:
        self._roll_since_s: float | None = None
        self._pitch_since_s: float | None = None
        self.failure: AttitudeFailure | None = None
        """The failure detected since the last reset, or None."""

    def reset(self) -> None:
        """Forget what was seen (the vehicle armed)."""
        self._roll_since_s = self._pitch_since_s = None
        self.failure = None

    def update(
        self, t_s: float, roll_rad: float, pitch_rad: float, config: FailureDetectorConfig
    ) -> AttitudeFailure | None:
        """The failure once roll or pitch (rad) has been beyond its limit for its trigger time at
        ``t_s`` (s); it stays until :meth:`reset`."""
        if self.failure is not None:
            return self.failure
        roll_deg, pitch_deg = math.degrees(roll_rad), math.degrees(pitch_rad)
        self._roll_since_s = _since(self._roll_since_s, t_s, abs(roll_deg), config.roll_max_deg)
        self._pitch_since_s = _since(self._pitch_since_s, t_s, abs(pitch_deg), config.pitch_max_deg)
        if self._roll_since_s is not None and t_s - self._roll_since_s >= config.roll_time_s:
            self.failure = AttitudeFailure("roll", roll_deg)
        elif self._pitch_since_s is not None and t_s - self._pitch_since_s >= config.pitch_time_s:
            self.failure = AttitudeFailure("pitch", pitch_deg)
        return self.failure


def _since(since_s: float | None, t_s: float, angle_deg: float, limit_deg: float) -> float | None:
    """When the angle went beyond the limit (kept while it stays beyond), or None."""
    if limit_deg <= 0.0 or angle_deg <= limit_deg:
        return None
    return t_s if since_s is None else since_s
