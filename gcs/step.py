"""The step flight's mission (a takeoff over home) and its step: the setpoint that moves the hover
reference by the step's size along one axis at once.

The step is a SET_POSITION_TARGET_LOCAL_NED with position **and velocity** (zero) and the heading:
PX4 hands such a setpoint to its position controller as it is, and this autopilot's OFFBOARD takes it
as a step of its reference too (:mod:`autopilot.navigation.offboard`: a setpoint with a velocity is
followed from its position at once). A position alone more than 1 m away would be flown as a
jerk-limited goto, a smooth trajectory like a mission leg's, not a step.
"""

from __future__ import annotations

import math

from flightkit.home import Home
from flightkit.transport import mavlink
from gcs.client import MissionItem
from gcs.client.offboard import PositionTarget


def takeoff_mission(home: Home, alt_m: float) -> list[MissionItem]:
    """A takeoff to ``alt_m`` above home, over home; after it the vehicle holds there (AUTO.LOITER)."""
    return [MissionItem.at(mavlink.MAV_CMD_NAV_TAKEOFF, home.lat_deg, home.lon_deg, alt_m)]


def step_target(
    hover: mavlink.MAVLink_position_target_local_ned_message, axis: str, size: float
) -> PositionTarget:
    """The hover reference (POSITION_TARGET_LOCAL_NED, the vehicle's local frame) moved by ``size`` along
    ``axis`` (m north, east or down, or degrees of heading), at rest."""
    north, east, down, yaw = hover.x, hover.y, hover.z, hover.yaw
    if axis == "north":
        north += size
    elif axis == "east":
        east += size
    elif axis == "down":
        down += size
    else:
        yaw = math.remainder(yaw + math.radians(size), math.tau)
    return PositionTarget((north, east, down), (0.0, 0.0, 0.0), yaw)
