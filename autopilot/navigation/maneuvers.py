"""Segment chains for the manoeuvres every mode and mission item is made of: takeoff, go-to, land, return.

Each function plans from a position at rest and a start time (s, simulated) and returns segments
already chained in time, each starting where and when the previous ends. Positions are local NED (m);
home is where HOME_POSITION puts it in that frame, not necessarily its origin.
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


def takeoff(from_ned: Vec3, to_down_m: float, start_s: float, limits: MotionLimits) -> list[Segment]:
    """Vertical climb from the ground to the local down coordinate ``to_down_m``."""
    return [
        leg_segment(from_ned, (from_ned[0], from_ned[1], to_down_m), start_s, limits, SegmentKind.TAKEOFF)
    ]


def goto(from_ned: Vec3, to_ned: Vec3, start_s: float, limits: MotionLimits) -> list[Segment]:
    """One straight leg, rest to rest."""
    return [leg_segment(from_ned, to_ned, start_s, limits)]


def land(
    from_ned: Vec3, start_s: float, limits: MotionLimits, config: NavigationConfig, home_down_m: float
) -> list[Segment]:
    """Descend where the vehicle is until the land detector ends it (slowing at MPC_LAND_ALT1 above home)."""
    slow_down_m = home_down_m - config.land_slow_height_m
    return [descent_segment(from_ned, start_s, limits, config.land_speed_mps, slow_down_m)]


def return_to_launch(
    from_ned: Vec3, start_s: float, limits: MotionLimits, config: NavigationConfig, home_ned: Vec3
) -> list[Segment]:
    """Climb to RTL_RETURN_ALT above home (or stay higher), fly over home, land; land in place if
    already over home."""
    segments: list[Segment] = []
    pos, t_s = from_ned, start_s
    if math.hypot(pos[0] - home_ned[0], pos[1] - home_ned[1]) > config.acceptance_radius_m:
        down_m = min(home_ned[2] - config.return_alt_m, pos[2])
        for target in ((pos[0], pos[1], down_m), (home_ned[0], home_ned[1], down_m)):
            leg = leg_segment(pos, target, t_s, limits)
            segments.append(leg)
            pos, t_s = leg.end_ned, leg.end_s
    return [*segments, *land(pos, t_s, limits, config, home_ned[2])]
