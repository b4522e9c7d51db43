"""The square mission: its items around home, the flight phase of each, and the read-back check.

Takeoff to the altitude, DO_CHANGE_SPEED, the four corners (north, then east, then back south and
west to home) and land, all in MAV_FRAME_GLOBAL_RELATIVE_ALT_INT (DO_CHANGE_SPEED in MAV_FRAME_MISSION).
"""

from __future__ import annotations

import math

import numpy as np

from flightkit.frames import ned_to_geodetic
from flightkit.home import Home
from flightkit.transport import mavlink
from gcs.client import MissionItem
from gcs.client.params import float32
from gcs.metrics import LAND_PHASE, LEG_PHASES, TAKEOFF_PHASE, square_corners_ne

PHASES = (TAKEOFF_PHASE, TAKEOFF_PHASE, *LEG_PHASES, LAND_PHASE)
"""The flight phase while each item of :func:`square_mission` is current."""


def square_mission(home: Home, side_m: float, alt_m: float, speed_mps: float) -> list[MissionItem]:
    """Takeoff, speed, the four corners (north, east, south, back to home) and land, around ``home``."""
    origin = (home.lat_deg, home.lon_deg, home.alt_amsl_m)

    def at(command: int, north_m: float, east_m: float, item_alt_m: float) -> MissionItem:
        lat, lon, _ = ned_to_geodetic(np.array([north_m, east_m, 0.0]), *origin)
        return MissionItem.at(command, lat, lon, item_alt_m)

    speed_params = (1.0, speed_mps, -1.0, 0.0)  # ground speed, m/s, throttle unchanged, absolute
    speed = MissionItem(mavlink.MAV_CMD_DO_CHANGE_SPEED, mavlink.MAV_FRAME_MISSION, speed_params)
    corners = [at(mavlink.MAV_CMD_NAV_WAYPOINT, n, e, alt_m) for n, e in square_corners_ne(side_m)[1:]]
    takeoff = at(mavlink.MAV_CMD_NAV_TAKEOFF, 0.0, 0.0, alt_m)
    return [takeoff, speed, *corners, at(mavlink.MAV_CMD_NAV_LAND, 0.0, 0.0, 0.0)]


def mission_difference(sent: list[MissionItem], got: list[MissionItem]) -> str | None:
    """What differs between the uploaded and the downloaded mission (None if they agree)."""
    if len(sent) != len(got):
        return f"{len(got)} items read back, {len(sent)} uploaded"
    for seq, (a, b) in enumerate(zip(sent, got, strict=True)):
        exact = _exact_fields(a) == _exact_fields(b)
        numbers = zip((*a.params, a.z), (*b.params, b.z), strict=True)
        if not exact or not all(_same_float32(x, y) for x, y in numbers):
            return f"item {seq} reads back as {b}, uploaded {a}"
    return None


def _exact_fields(it: MissionItem) -> tuple[int, int, int, int, bool]:
    """The fields a round trip must keep bit for bit."""
    return (it.command, it.frame, it.x, it.y, it.autocontinue)


def _same_float32(a: float, b: float) -> bool:
    """Equal once both are rounded to what a MAVLink float carries (NaN equals NaN)."""
    return float32(a) == float32(b) or (math.isnan(a) and math.isnan(b))
