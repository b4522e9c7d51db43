"""Land detector on simulated time (after PX4's MulticopterLandDetector).

Inputs each update: estimated vertical and horizontal speed, height above home (NaN when the
estimate is not trusted: the height check is then skipped) and the collective thrust the position
controller commands as a fraction of the maximum (hover is about 0.5 at thrust-to-weight 2).

- ground contact: thrust low, vertical speed small and height low, held for
  :data:`GROUND_CONTACT_TIME_S` (the vehicle pushes down but does not move);
- maybe landed: ground contact and horizontal speed small;
- landed: maybe landed held for LNDMC_TRIG_TIME.

A landed vehicle is flying again as soon as thrust is above the low threshold and it climbs faster
than LNDMC_Z_VEL_MAX.

Apart from the phases, :attr:`LandDetector.touchdown` marks the moment a landing meets the ground,
without waiting for the thrust to fall or for any hysteresis: in a landing descent, at a low height,
the vertical speed drops from above LNDMC_Z_VEL_MAX to below it (PX4's "hit ground": told to descend,
no vertical movement). It holds until the landing is confirmed or the landing descent ends.
"""

from __future__ import annotations

import math
from enum import IntEnum

from autopilot.navigation.config import LandDetectorConfig

GROUND_CONTACT_TIME_S = 0.35
"""How long the ground-contact conditions must hold (PX4's ground-contact hysteresis)."""


class LandPhase(IntEnum):
    """The detector's state, from flying to landed."""

    FLYING = 0
    GROUND_CONTACT = 1
    MAYBE_LANDED = 2
    LANDED = 3


class LandDetector:
    """Tracks :class:`LandPhase` from speed, height and thrust."""

    def __init__(self, config: LandDetectorConfig) -> None:
        self.config = config
        self.phase = LandPhase.LANDED
        self._contact_since_s: float | None = None
        self._maybe_since_s: float | None = None
        self._descending = False  # the last update's vertical speed was above LNDMC_Z_VEL_MAX, downwards
        self.touchdown = False
        """A landing descent has met the ground (see the module docstring)."""

    def reset(self) -> None:
        """Declare the vehicle landed (at arming: it stands on the ground)."""
        self.phase = LandPhase.LANDED
        self._contact_since_s = self._maybe_since_s = None
        self._descending = self.touchdown = False

    @property
    def landed(self) -> bool:
        """True once landing is confirmed (and until lift-off)."""
        return self.phase == LandPhase.LANDED

    def update(
        self,
        time_us: int,
        vel_down_mps: float,
        speed_xy_mps: float,
        height_m: float,
        thrust_fraction: float,
        landing: bool = False,
    ) -> LandPhase:
        """Advance the detector to ``time_us``; return the phase. ``landing``: a landing descent is flown."""
        c = self.config
        t_s = time_us * 1e-6
        low_thrust = thrust_fraction <= c.low_thrust_frac
        low = math.isnan(height_m) or height_m <= c.height_max_m
        descending = vel_down_mps > c.z_vel_max_mps
        if not landing or self.phase == LandPhase.LANDED:
            self.touchdown = False
        elif self._descending and not descending and low:
            self.touchdown = True
        self._descending = descending
        if self.phase == LandPhase.LANDED:
            if not low_thrust and -vel_down_mps > c.z_vel_max_mps:
                self.phase = LandPhase.FLYING
                self._contact_since_s = self._maybe_since_s = None
            return self.phase
        if not (low_thrust and abs(vel_down_mps) <= c.z_vel_max_mps and low):
            self._contact_since_s = self._maybe_since_s = None
            self.phase = LandPhase.FLYING
            return self.phase
        if self._contact_since_s is None:
            self._contact_since_s = t_s
        if t_s - self._contact_since_s < GROUND_CONTACT_TIME_S:
            self.phase = LandPhase.FLYING
            return self.phase
        if speed_xy_mps > c.xy_vel_max_mps:
            self._maybe_since_s = None
            self.phase = LandPhase.GROUND_CONTACT
            return self.phase
        if self._maybe_since_s is None:
            self._maybe_since_s = t_s
        held_s = t_s - self._maybe_since_s
        self.phase = LandPhase.LANDED if held_s >= c.trigger_time_s else LandPhase.MAYBE_LANDED
        return self.phase
