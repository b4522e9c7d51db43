"""MAVSDK 3 (its own mavsdk_server) as the ground station: missions, geofences and parameters as MAVSDK
does them.

MAVSDK decides the parameter encoding from HEARTBEAT.autopilot, not from the capability bits: for
anything but ArduPilot it decodes INT32 values bytewise. These tests pin what works with each
encoding (see docs/mavlink.md, "Parameter encoding").
"""

from __future__ import annotations

import math
import socket
import subprocess
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from pathlib import Path

import mavsdk
import pytest
from mavsdk import System
from mavsdk.geofence import Circle, FenceType, GeofenceData, Point, Polygon
from mavsdk.mission import MissionItem, MissionPlan

from autopilot.services.mission_items import MissionType
from autopilot.services.params import ParamEncoding
from flightkit.transport import mavlink
from tests.protocol.services.harness import Vehicle, run

pytestmark = pytest.mark.interop
MAVSDK_SERVER = Path(mavsdk.__file__).parent / "bin" / "mavsdk_server"


def _free_port(kind: int) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@asynccontextmanager
async def mavsdk_connected(encoding: ParamEncoding) -> AsyncIterator[tuple[Vehicle, System]]:
    """A vehicle whose one link goes to a mavsdk_server we start (and stop) ourselves."""
    udp, grpc = _free_port(socket.SOCK_DGRAM), _free_port(socket.SOCK_STREAM)
    server = subprocess.Popen(
        [str(MAVSDK_SERVER), "-p", str(grpc), f"udpin://127.0.0.1:{udp}"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    vehicle: Vehicle | None = None
    try:
        vehicle = await Vehicle.start([udp])
        vehicle.param_server.encoding = encoding
        drone = System(mavsdk_server_address="127.0.0.1", port=grpc)
        await drone.connect()
        async for state in drone.core.connection_state():
            if state.is_connected:
                break
        yield vehicle, drone
    finally:
        if vehicle is not None:
            await vehicle.stop()
        server.terminate()
        server.wait(timeout=5)


def _waypoint(lat_deg: float, lon_deg: float) -> MissionItem:
    nan = math.nan
    return MissionItem(
        lat_deg,
        lon_deg,
        5.0,
        2.0,
        True,
        nan,
        nan,
        MissionItem.CameraAction.NONE,
        nan,
        nan,
        1.0,
        nan,
        nan,
        MissionItem.VehicleAction.NONE,
    )


def test_mavsdk_uploads_downloads_and_clears_a_mission_and_sets_a_float_parameter() -> None:
    async def scenario() -> None:
        async with mavsdk_connected(ParamEncoding.C_CAST) as (vehicle, drone):
            plan = MissionPlan([_waypoint(47.3977, 8.5456), _waypoint(47.3978, 8.5457)])
            await drone.mission.upload_mission(plan)
            commands = [it.command for it in vehicle.missions.items(MissionType.MISSION)]
            assert (
                commands.count(mavlink.MAV_CMD_NAV_WAYPOINT) == 2
            )  # each with a DO_CHANGE_SPEED in MISSION frame

            downloaded = await drone.mission.download_mission()
            assert [
                (round(i.latitude_deg, 7), round(i.longitude_deg, 7)) for i in downloaded.mission_items
            ] == [
                (47.3977, 8.5456),
                (47.3978, 8.5457),
            ]
            assert [i.speed_m_s for i in downloaded.mission_items] == [2.0, 2.0]

            await drone.mission.clear_mission()
            assert vehicle.missions.items(MissionType.MISSION) == ()

            await drone.param.set_param_float("NAV_ACC_RAD", 2.0)
            assert vehicle.params.get("NAV_ACC_RAD") == 2.0
            assert await drone.param.get_param_float("NAV_ACC_RAD") == 2.0

    run(scenario, timeout_s=20.0)


def test_mavsdk_reads_and_sets_int_parameters_with_bytewise_encoding() -> None:
    async def scenario() -> None:
        async with mavsdk_connected(ParamEncoding.BYTEWISE) as (vehicle, drone):
            assert await drone.param.get_param_int("CTRL_TYPE") == 1
            await drone.param.set_param_int("CTRL_TYPE", 0)
            assert vehicle.params.get("CTRL_TYPE") == 0
            assert await drone.param.get_param_int("CTRL_TYPE") == 0

    run(scenario, timeout_s=20.0)


def test_mavsdk_uploads_and_clears_a_geofence_beside_the_mission() -> None:
    async def scenario() -> None:
        async with mavsdk_connected(ParamEncoding.C_CAST) as (vehicle, drone):
            await drone.mission.upload_mission(MissionPlan([_waypoint(47.3977, 8.5456)]))
            corners = [Point(47.3970, 8.5450), Point(47.3985, 8.5450), Point(47.3985, 8.5465)]
            keep_out = Circle(Point(47.39775, 8.54575), 8.0, FenceType.EXCLUSION)

            await drone.geofence.upload_geofence(
                GeofenceData([Polygon(corners, FenceType.INCLUSION)], [keep_out])
            )

            fence = vehicle.missions.items(MissionType.FENCE)
            vertex, circle = (
                mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION
            )
            assert [it.command for it in fence] == [vertex, vertex, vertex, circle]
            assert [round(it.lat_deg, 7) for it in fence[:3]] == [p.latitude_deg for p in corners]
            assert fence[3].params[0] == 8.0
            assert len(vehicle.missions.items(MissionType.MISSION)) >= 1

            await drone.geofence.clear_geofence()
            assert vehicle.missions.items(MissionType.FENCE) == ()
            assert len(vehicle.missions.items(MissionType.MISSION)) >= 1

    run(scenario, timeout_s=20.0)
