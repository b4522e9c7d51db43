"""The geofence on the real stack: a mission leaving it is refused at MISSION_START, a fence shrunk
under the vehicle returns it home (GF_ACTION 3) at the next position-control step, an offboard
velocity stream pushing outwards is held inside the line (the predicted breach), shown on truth; and
fence items uploaded as QGroundControl uploads them (mission protocol, mission_type FENCE) are
enforced: arming outside them, and a mission crossing an exclusion zone, are refused with the reason.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
from pathlib import Path

import numpy as np
import pytest

from flightkit.addresses import parse_link
from flightkit.frames import ned_to_geodetic
from flightkit.transport import mavlink
from gcs.client import MissionItem, Vehicle, connect
from gcs.client.errors import CommandDeniedError
from gcs.client.modes import FlightMode
from gcs.client.statustext import joined_texts
from gcs.client.telemetry import Home
from launcher.stack import Stack
from tests.e2e.live import PLANT_HOME, first, leftover_processes, truth_ned_m
from tests.protocol.services.harness import GroundStation, fence_item

pytestmark = [pytest.mark.e2e, pytest.mark.timeout(180)]
STEP_S = 60.0
BREACH_WITHIN_MS = 500  # vehicle ms from the new limit to the breach, the set's round trip included
RTL_MODE = 4 << 16 | 5 << 24
LOITER_MODE = 4 << 16 | 3 << 24
PREARM_BIT = mavlink.MAV_SYS_STATUS_PREARM_CHECK
VELOCITY_ONLY = (  # SET_POSITION_TARGET type_mask: velocities set, everything else ignored
    mavlink.POSITION_TARGET_TYPEMASK_X_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_Y_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_Z_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_AX_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AY_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_AZ_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_YAW_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
)


def waypoint(home: Home, north_m: float) -> MissionItem:
    """A waypoint ``north_m`` north of home, 5 m up."""
    lat, lon, _ = ned_to_geodetic(np.array([north_m, 0.0, 0.0]), home.lat_deg, home.lon_deg, home.alt_amsl_m)
    return MissionItem.at(mavlink.MAV_CMD_NAV_WAYPOINT, lat, lon, 5.0)


def takeoff(home: Home) -> MissionItem:
    return MissionItem.at(mavlink.MAV_CMD_NAV_TAKEOFF, home.lat_deg, home.lon_deg, 5.0)


async def ready(vehicle: Vehicle) -> tuple[Home, np.ndarray]:
    home: Home = await first(vehicle.telemetry.home(), lambda h: True, STEP_S, "home")
    await first(vehicle.telemetry.health(), lambda h: h.prearm_ok, STEP_S, "pre-arm checks passed")
    return home, truth_ned_m(vehicle.connection.latest["HIL_STATE_QUATERNION"])


async def fly_mission(vehicle: Vehicle, items: list[MissionItem]) -> None:
    await vehicle.mission.upload(items)
    await vehicle.commands.arm()
    await vehicle.commands.start_mission()
    await first(
        vehicle.telemetry.mission_progress(), lambda p: p.state == mavlink.MISSION_STATE_COMPLETE,
        STEP_S, "the mission to complete",
    )


def test_fence_refuses_a_mission_and_a_breach_returns_home(tmp_path: Path) -> None:
    async def scenario() -> dict:
        out: dict = {}
        async with Stack(tmp_path, speed=0) as stack, connect(stack.gcs_url, timeout_s=30) as vehicle:
            home, ground = await ready(vehicle)
            # GIVEN a 20 m limit WHEN a mission goes 30 m out THEN MISSION_START is refused with the reason
            await vehicle.params.set("GF_MAX_HOR_DIST", 20.0)
            await vehicle.mission.upload([takeoff(home), waypoint(home, 30.0)])
            with pytest.raises(CommandDeniedError) as refused:
                await vehicle.commands.start_mission()
            out["refused"] = refused.value
            status = await first(vehicle.telemetry.status(), lambda s: True, 5, "status")
            out["armed_after_refusal"] = status.armed
            # GIVEN the vehicle holding 15 m north inside the limit
            await fly_mission(vehicle, [takeoff(home), waypoint(home, 15.0)])
            await vehicle.params.set("GF_ACTION", 3)
            # WHEN the limit shrinks to 10 m under it
            with vehicle.connection.subscribe("ATTITUDE", "FENCE_STATUS", "STATUSTEXT", "HEARTBEAT",
                                              "HIL_STATE_QUATERNION") as inbox:
                await vehicle.params.set("GF_MAX_HOR_DIST", 10.0)
                out["texts"], out["fence"], out["modes"], out["truth"] = [], [], [], []
                set_at_ms = None
                armed = True
                while armed:
                    msg = await inbox.get(STEP_S)
                    kind = msg.get_type()
                    if kind == "ATTITUDE" and set_at_ms is None:
                        set_at_ms = msg.time_boot_ms  # vehicle time just after the parameter was taken
                    elif kind == "FENCE_STATUS":
                        out["fence"].append(msg)
                    elif kind == "STATUSTEXT":
                        out["texts"].append(msg)
                    elif kind == "HIL_STATE_QUATERNION":
                        out["truth"].append(truth_ned_m(msg) - ground)
                    elif kind == "HEARTBEAT" and msg.get_srcComponent() == 1:
                        out["modes"].append(msg.custom_mode)
                        armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
                out["set_at_ms"] = set_at_ms
        return out

    out = asyncio.run(scenario())
    assert leftover_processes(tmp_path) == []
    # the mission was refused before arming, with the leg and the limit named
    assert out["refused"].result == mavlink.MAV_RESULT_DENIED
    assert out["refused"].reason.endswith(
        "Mission refused: the way to item 1 leaves the geofence (maximum distance 20 m)")
    assert not out["armed_after_refusal"]
    # the breach: said, returned (RTL), shown in FENCE_STATUS, within one 50 Hz step of vehicle time
    texts = [text for _, text in joined_texts(out["texts"])]
    assert "Failsafe: geofence breached (maximum distance 10 m), returning" in texts
    assert RTL_MODE in out["modes"]
    breached = [m for m in out["fence"] if m.breach_status == 1]
    assert breached and breached[0].breach_count == 1
    assert breached[0].breach_type == mavlink.FENCE_BREACH_BOUNDARY
    # set_at_ms is the first ATTITUDE queued after the subscription, which can precede the parameter by
    # the PARAM_SET's round trip in vehicle time (0.22 s seen); the 50 Hz check itself is the
    # commander's unit tests'
    assert breached[0].breach_time <= out["set_at_ms"] + BREACH_WITHIN_MS
    assert out["fence"][-1].breach_status == 0  # inside again by the end
    # truth: home, on the ground, disarmed (the loop ended on the disarm)
    end = out["truth"][-1]
    assert math.hypot(end[0], end[1]) < 1.5 and abs(end[2]) < 0.1, end


def test_an_offboard_stream_pushing_outwards_is_held_inside(tmp_path: Path) -> None:
    limit_m, speed_mps = 15.0, 2.0

    async def scenario() -> tuple[list[np.ndarray], list[mavlink.MAVLink_message], int]:
        async with Stack(tmp_path, speed=0) as stack, connect(stack.gcs_url, timeout_s=30) as vehicle:
            home, ground = await ready(vehicle)
            await fly_mission(vehicle, [takeoff(home)])
            await vehicle.params.set("GF_MAX_HOR_DIST", limit_m)
            await vehicle.commands.set_mode(FlightMode(6, 0))  # OFFBOARD
            system, component = vehicle.connection.target

            async def stream() -> None:
                while True:
                    vehicle.connection.mav.set_position_target_local_ned_send(
                        0, system, component, mavlink.MAV_FRAME_LOCAL_NED, VELOCITY_ONLY,
                        0, 0, 0, speed_mps, 0, 0, 0, 0, 0, 0, 0)
                    await asyncio.sleep(0.05)

            truth, texts = [], []
            streamer = asyncio.create_task(stream())
            try:
                with vehicle.connection.subscribe("HIL_STATE_QUATERNION", "STATUSTEXT", "HEARTBEAT") as inbox:
                    held_at_s = None
                    loop = asyncio.get_running_loop()
                    while held_at_s is None or loop.time() < held_at_s + 3.0:  # 3 wall s of the hold
                        msg = await inbox.get(STEP_S)
                        kind = msg.get_type()
                        if kind == "HIL_STATE_QUATERNION":
                            truth.append(truth_ned_m(msg) - ground)
                        elif kind == "STATUSTEXT":
                            texts.append(msg)
                        elif kind == "HEARTBEAT" and msg.custom_mode == LOITER_MODE and held_at_s is None:
                            held_at_s = loop.time()
            finally:
                streamer.cancel()
                with contextlib.suppress(asyncio.CancelledError):
                    await streamer
            return truth, texts, vehicle.connection.latest["FENCE_STATUS"].breach_count

    truth, texts, breaches = asyncio.run(scenario())
    assert leftover_processes(tmp_path) == []
    said = [text for _, text in joined_texts(texts)]
    assert f"Failsafe: geofence breached (maximum distance {limit_m:g} m ahead), holding" in said
    farthest = max(math.hypot(p[0], p[1]) for p in truth)
    assert 10.0 < farthest < limit_m, farthest  # it went out at 2 m/s and stopped inside the line
    assert breaches == 1


def fence_polygon(corners_ne_m: list[tuple[float, float]], command: int) -> list[dict]:
    """Fence items of one polygon around the plant's home (NE m)."""
    items = []
    for seq, (n, e) in enumerate(corners_ne_m):
        lat, lon, _ = ned_to_geodetic(np.array([n, e, 0.0]), *PLANT_HOME)
        items.append(fence_item(seq, command, float(len(corners_ne_m)), lat, lon))
    return items


def test_uploaded_fence_items_are_enforced(tmp_path: Path) -> None:
    fence_type = mavlink.MAV_MISSION_TYPE_FENCE
    inclusion = mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION

    async def scenario() -> dict:
        out: dict = {}
        async with Stack(tmp_path, speed=0) as stack, connect(stack.api_url, timeout_s=30) as vehicle:
            home, _ = await ready(vehicle)
            station = await GroundStation.open(parse_link(stack.gcs_url).port)
            try:
                await station.wait_connected(30.0)
                # GIVEN an inclusion polygon 30-50 m north: home is outside it
                away = fence_polygon([(30.0, -10.0), (50.0, -10.0), (50.0, 10.0), (30.0, 10.0)], inclusion)
                out["upload_away"] = await station.upload(away, mission_type=fence_type)
                station.drain()
                await station.expect("SYS_STATUS", 5.0)  # may have been built before the upload
                status = await station.expect("SYS_STATUS", 5.0)
                assert status is not None
                out["prearm_bit"] = status.onboard_control_sensors_health & PREARM_BIT
                with pytest.raises(CommandDeniedError) as arm_refused:
                    await vehicle.commands.arm()
                out["arm_refused"] = arm_refused.value
                # GIVEN a 40 m square around home with an exclusion circle 10 m north of it
                lat, lon, _ = ned_to_geodetic(np.array([10.0, 0.0, 0.0]), *PLANT_HOME)
                corners = [(-20.0, -20.0), (20.0, -20.0), (20.0, 20.0), (-20.0, 20.0)]
                square = fence_polygon(corners, inclusion)
                circle = fence_item(4, mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, 3.0, lat, lon)
                out["upload_square"] = await station.upload([*square, circle], mission_type=fence_type)
                # WHEN a mission would fly through the circle THEN MISSION_START is refused, naming it
                await vehicle.mission.upload([takeoff(home), waypoint(home, 18.0)])
                with pytest.raises(CommandDeniedError) as start_refused:
                    await vehicle.commands.start_mission()
                out["start_refused"] = start_refused.value
                # AND FENCE_STATUS shows the active fence, not breached
                out["fence_status"] = await station.expect("FENCE_STATUS", 5.0)
            finally:
                station.close()
        return out

    out = asyncio.run(scenario())
    assert leftover_processes(tmp_path) == []
    assert out["upload_away"] == out["upload_square"] == mavlink.MAV_MISSION_ACCEPTED
    assert not out["prearm_bit"]
    assert out["arm_refused"].reason.endswith("Arming denied: outside the geofence (outside the fence)")
    assert out["start_refused"].reason.endswith(
        "Mission refused: the way to item 1 leaves the geofence (crosses an exclusion zone)")
    status = out["fence_status"]
    assert status is not None and status.breach_status == 0 and status.breach_count == 0
