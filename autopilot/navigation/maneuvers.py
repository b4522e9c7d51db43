"""Segment chains for the manoeuvres every mode and mission item is made of: takeoff, go-to, land, return.

Each function plans from a position at rest and a start time (s, simulated) and returns segments
already chained in time, each starting where and when the previous ends. Home is the NED origin.
"""

from __future__ import annotations

import math

from autopilot.navigation.config import NavigationConfig
from autopilot.navigation.reference import (
    MotionLimits,
    Segment,
    SegmentKind,
    descent_segment,
    leg_segment,
)
from flightkit.frames import Vec3


def takeoff(from_ned: Vec3, height_m: float, start_s: float, limits: MotionLimits) -> list[Segment]:
    """Vertical climb from the ground to ``height_m`` above home."""
    return [
        leg_segment(from_ned, (from_ned[0], from_ned[1], -height_m), start_s, limits, SegmentKind.TAKEOFF)
    ]


def goto(from_ned: Vec3, to_ned: Vec3, start_s: float, limits: MotionLimits) -> list[Segment]:
    """One straight leg, rest to rest."""
    return [leg_segment(from_ned, to_ned, start_s, limits)]


def land(from_ned: Vec3, start_s: float, limits: MotionLimits, config: NavigationConfig) -> list[Segment]:
    """Descend where the vehicle is until the land detector ends it."""
    return [descent_segment(from_ned, start_s, limits, config.land_speed_mps, config.land_slow_height_m)]


def return_to_launch(
    from_ned: Vec3, start_s: float, limits: MotionLimits, config: NavigationConfig
) -> list[Segment]:
    """Climb to RTL_RETURN_ALT (or stay higher), fly home, land; land in place if already over home."""
    segments: list[Segment] = []
    pos, t_s = from_ned, start_s
    if math.hypot(pos[0], pos[1]) > config.acceptance_radius_m:
        height_m = max(config.return_alt_m, -pos[2])
        for target in ((pos[0], pos[1], -height_m), (0.0, 0.0, -height_m)):
            leg = leg_segment(pos, target, t_s, limits)
            segments.append(leg)
            pos, t_s = leg.end_ned, leg.end_s
    return [*segments, *land(pos, t_s, limits, config)]
