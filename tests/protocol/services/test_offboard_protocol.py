"""SET_POSITION_TARGET_LOCAL_NED / _GLOBAL_INT: frames and type_mask decoded into local setpoints, bad
setpoints dropped, counted and named once, and the stream's freshness (COM_OF_LOSS_T, wall clock)."""

from __future__ import annotations

import asyncio
import math

import numpy as np
import pytest

from autopilot.navigation.commander import Commander
from autopilot.navigation.config import NavigationConfig
from autopilot.navigation.offboard import OffboardSetpoint
from autopilot.services.offboard import OffboardServer, global_setpoint, local_setpoint
from autopilot.topics import EstimatedState
from flightkit.frames import ned_to_geodetic, quat_from_euler
from flightkit.home import GeodeticPoint, Home
from flightkit.transport import mavlink
from tests.protocol.services.harness import connected, run

HOME = (47.397742, 8.545594, 488.0)
NAN = math.nan
POS_ONLY = 0b1111_1111_1000  # velocities, accelerations, yaw and yaw rate ignored
VEL_ONLY = 0b1111_1100_0111
M = mavlink


def local(frame: int, mask: int, pos=(0.0, 0.0, 0.0), vel=(0.0, 0.0, 0.0), yaw=0.0, yaw_rate=0.0):
    return M.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, frame, mask, *pos, *vel, 0.0, 0.0, 0.0, yaw, yaw_rate
    )


def state_at(pos, yaw_rad: float) -> EstimatedState:
    return EstimatedState(0, np.array(pos, dtype=float), np.zeros(3), quat_from_euler(0.0, 0.0, yaw_rad))


HERE = state_at((1.0, 2.0, -5.0), math.pi / 2)  # 5 m up, facing east


def test_local_ned_position_and_velocity_setpoints() -> None:
    sp = local_setpoint(local(M.MAV_FRAME_LOCAL_NED, POS_ONLY, pos=(3.0, 4.0, -6.0)), HERE)
    assert sp == OffboardSetpoint(pos_ned_m=(3.0, 4.0, -6.0))
    sp = local_setpoint(local(M.MAV_FRAME_LOCAL_NED, VEL_ONLY, vel=(1.0, 0.0, -0.5)), HERE)
    assert sp == OffboardSetpoint(vel_ned_mps=(1.0, 0.0, -0.5))
    # MAVSDK's set_position_ned: positions and yaw, the rest ignored
    sp = local_setpoint(local(M.MAV_FRAME_LOCAL_NED, 0b1001_1111_1000, pos=(0, 0, -5), yaw=0.7), HERE)
    assert sp == OffboardSetpoint(pos_ned_m=(0.0, 0.0, -5.0), yaw_rad=0.7)


def test_offset_and_body_frames_are_around_the_vehicle_and_turned_by_its_heading() -> None:
    sp = local_setpoint(local(M.MAV_FRAME_LOCAL_OFFSET_NED, POS_ONLY, pos=(1.0, 0.0, -1.0)), HERE)
    assert sp.pos_ned_m == pytest.approx((2.0, 2.0, -6.0))
    # facing east, forward is east and right is south
    sp = local_setpoint(local(M.MAV_FRAME_BODY_NED, VEL_ONLY, vel=(1.0, 0.5, 0.2)), HERE)
    assert sp.vel_ned_mps == pytest.approx((-0.5, 1.0, 0.2))
    sp = local_setpoint(local(M.MAV_FRAME_BODY_OFFSET_NED, POS_ONLY, pos=(2.0, 0.0, 0.0)), HERE)
    assert sp.pos_ned_m == pytest.approx((1.0, 4.0, -5.0))
    # forward alone (sideways ignored) means no sideways motion: east, not north
    forward_only = VEL_ONLY | M.POSITION_TARGET_TYPEMASK_VY_IGNORE
    sp = local_setpoint(local(M.MAV_FRAME_BODY_NED, forward_only, vel=(1.0, 0.0, 0.0)), HERE)
    assert sp.vel_ned_mps == pytest.approx((0.0, 1.0, 0.0))


def test_ignored_nan_and_infinite_fields_are_left_free() -> None:
    mask = POS_ONLY | M.POSITION_TARGET_TYPEMASK_X_IGNORE
    sp = local_setpoint(local(M.MAV_FRAME_LOCAL_NED, mask, pos=(9.0, NAN, -4.0)), HERE)
    assert sp.pos_ned_m == (None, None, -4.0) and sp.vel_ned_mps == (None, None, None)
    sp = local_setpoint(local(M.MAV_FRAME_LOCAL_NED, VEL_ONLY, vel=(math.inf, 1.0, 0.0), yaw=math.inf), HERE)
    assert sp.vel_ned_mps == (None, 1.0, 0.0) and sp.yaw_rad is None


def test_global_setpoints_relative_and_amsl() -> None:
    # GIVEN the local origin at HOME and home 0.3 m below it (where the vehicle armed)
    origin = GeodeticPoint(*HOME)
    home = Home.at(origin, (1.0, 1.0, 0.3))
    lat, lon, _ = ned_to_geodetic(np.array([10.0, -5.0, 0.0]), *HOME)
    # THEN latitude/longitude are placed around the origin, a relative altitude above home, AMSL around
    # the origin's altitude
    for frame, alt, down in (
        (M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 7.0, -6.7), (M.MAV_FRAME_GLOBAL_INT, HOME[2] + 7.0, -7.0),
        (M.MAV_FRAME_GLOBAL_RELATIVE_ALT, 7.0, -6.7), (M.MAV_FRAME_GLOBAL, HOME[2] + 7.0, -7.0),
    ):
        msg = M.MAVLink_set_position_target_global_int_message(
            0, 1, 1, frame, POS_ONLY, round(lat * 1e7), round(lon * 1e7), alt, 0, 0, 0, 0, 0, 0, 0, 0
        )
        sp = global_setpoint(msg, origin, home)
        assert sp.pos_ned_m == pytest.approx((10.0, -5.0, down), abs=0.02)
    assert global_setpoint(msg, None, None) == "no home position"


def test_bad_setpoints_are_dropped_counted_and_named_once_and_the_stream_times_out() -> None:
    async def scenario() -> None:
        async with connected() as (vehicle, gcs):
            clock = [100.0]
            commander = Commander(NavigationConfig())
            server = OffboardServer(
                vehicle.links, vehicle.statustext, commander, estimate=lambda: HERE,
                loss_timeout_s=lambda: 1.0, wall_clock=lambda: clock[0],
            )
            assert not server.signal_ok()
            accel_only = 0b1100_0011_1111
            for _ in range(3):
                gcs.link.send(local(M.MAV_FRAME_LOCAL_NED, accel_only))
                gcs.link.send(local(M.MAV_FRAME_GLOBAL, POS_ONLY))  # a global frame in a local message
            text = await gcs.expect("STATUSTEXT", where=lambda m: "acceleration" in m.text)
            assert text is not None and "Offboard setpoint ignored" in text.text
            assert await gcs.expect("STATUSTEXT", where=lambda m: "frame 0 not supported" in m.text)
            await asyncio.sleep(0.1)
            assert (server.dropped, server.followed) == (6, 0) and not server.signal_ok()
            assert gcs.count("STATUSTEXT") == 2  # each reason once
            gcs.link.send(local(M.MAV_FRAME_LOCAL_NED, POS_ONLY, pos=(1.0, 2.0, -3.0)))
            await asyncio.sleep(0.1)
            assert server.followed == 1 and server.signal_ok()
            clock[0] += 1.01
            assert not server.signal_ok()

    run(scenario)
