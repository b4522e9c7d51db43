"""MAVSDK's geofence plugin uploads a fence that the autopilot enforces.

GIVEN the real stack and MAVSDK on the API link, WHEN MAVSDK uploads an inclusion polygon that leaves
home outside, THEN arming is denied; WHEN it uploads an inclusion circle of 8 m around home instead,
THEN the vehicle arms and takes off, a goto_location 15 m away is refused (its way leaves the fence),
and one 4 m away is flown.
"""

from __future__ import annotations

import asyncio
import math
from pathlib import Path

import numpy as np
import pytest
from mavsdk.action import ActionError
from mavsdk.geofence import Circle, FenceType, GeofenceData, Point, Polygon

from flightkit.frames import ned_to_geodetic
from launcher.stack import Stack
from tests.e2e.live import first, leftover_processes
from tests.interop.test_mavsdk import STEP_TIMEOUT_S, healthy_home, mavsdk_on

pytestmark = [pytest.mark.interop, pytest.mark.timeout(150)]


def point(origin: tuple[float, float, float], north_m: float, east_m: float) -> Point:
    lat, lon, _ = ned_to_geodetic(np.array([north_m, east_m, 0.0]), *origin)
    return Point(lat, lon)


def test_mavsdk_uploads_a_fence_the_autopilot_enforces(tmp_path: Path) -> None:
    async def scenario() -> dict:
        out: dict = {}
        stack = Stack(tmp_path, speed=0)
        async with stack, mavsdk_on(stack.api_port, tmp_path) as drone:
            origin = await healthy_home(drone)
            away = Polygon([point(origin, n, e) for n, e in ((30, -10), (50, -10), (50, 10), (30, 10))],
                           FenceType.INCLUSION)
            await drone.geofence.upload_geofence(GeofenceData([away], []))
            await first(drone.telemetry.health(), lambda h: not h.is_armable, STEP_TIMEOUT_S, "not armable")
            with pytest.raises(ActionError) as denied:
                await drone.action.arm()
            out["arm_denied"] = str(denied.value)
            around_home = Circle(point(origin, 0, 0), 8.0, FenceType.INCLUSION)
            await drone.geofence.upload_geofence(GeofenceData([], [around_home]))
            await first(drone.telemetry.health(), lambda h: h.is_armable, STEP_TIMEOUT_S, "armable again")
            await drone.action.arm()
            await drone.action.takeoff()
            alt_m = await drone.action.get_takeoff_altitude()
            await first(drone.telemetry.position(), lambda p: p.relative_altitude_m > alt_m - 0.25,
                        STEP_TIMEOUT_S, "takeoff altitude")
            far = ned_to_geodetic(np.array([15.0, 0.0, -alt_m]), *origin)
            with pytest.raises(ActionError) as refused:
                await drone.action.goto_location(*far, 0.0)
            out["goto_refused"] = str(refused.value)
            near = ned_to_geodetic(np.array([4.0, 0.0, -alt_m]), *origin)
            await drone.action.goto_location(*near, 0.0)
            arrived = await first(
                drone.telemetry.position_velocity_ned(),
                lambda p: math.hypot(p.position.north_m - 4.0, p.position.east_m) < 0.5,
                STEP_TIMEOUT_S, "the point inside the fence",
            )
            out["arrived_north_m"] = arrived.position.north_m
        return out

    out = asyncio.run(scenario())
    assert leftover_processes(tmp_path) == []
    assert "COMMAND_DENIED" in out["arm_denied"]
    assert "COMMAND_DENIED" in out["goto_refused"]
    assert out["arrived_north_m"] == pytest.approx(4.0, abs=0.5)
