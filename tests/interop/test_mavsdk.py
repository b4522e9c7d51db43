"""MAVSDK-Python (with the mavsdk_server of its wheel) flies the real stack on the API link.

GIVEN the plant and the autopilot running in lockstep, WHEN MAVSDK checks health, uploads a 10 m
square, arms, flies it, returns to launch and lands, THEN each step is seen through MAVSDK's own
plugins (health, mission progress, armed, landed state, flight mode, position). A second flight uses
the action plugin alone: takeoff, goto_location, land (MAVSDK switches a non-PX4 autopilot to
OFFBOARD first, our guided mode). A third streams offboard position and velocity setpoints.

MAVSDK runs on the wall clock and the stack in lockstep as fast as it can (``speed=0``): every MAVSDK
wait is for an event of the flight (ACKs, progress, landed state), none for a span of time, so the
real-time factor does not matter; the protocol timeouts on both sides are wall-clock ones.
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import AsyncIterator, Callable
from contextlib import asynccontextmanager
from pathlib import Path
from typing import Any

import mavsdk
import numpy as np
import pytest
from mavsdk import System
from mavsdk.mission import MissionItem, MissionPlan
from mavsdk.offboard import OffboardError, OffboardResult, PositionNedYaw, VelocityNedYaw
from mavsdk.telemetry import FlightMode, LandedState

from flightkit.frames import geodetic_to_ned, ned_to_geodetic
from launcher.stack import Stack
from tests.conftest import processes_mentioning
from tests.e2e.live import ExternalProcess, first, free_tcp_port, leftover_processes

pytestmark = [pytest.mark.interop, pytest.mark.timeout(150)]
MAVSDK_SERVER = Path(mavsdk.__file__).parent / "bin" / "mavsdk_server"
SIDE_M, ALT_M, SPEED_MPS = 10.0, 5.0, 2.0
CORNERS_NE_M = [(0.0, 0.0), (SIDE_M, 0.0), (SIDE_M, SIDE_M), (0.0, SIDE_M)]  # ends 10 m east of home
STEP_TIMEOUT_S = 60.0
GOTO_NE_M = (4.0, 3.0)  # 5 m from home
ACCEPTANCE_RADIUS_M = 0.5  # NAV_ACC_RAD


async def healthy_home(drone: System) -> tuple[float, float, float]:
    """Wait until MAVSDK finds the vehicle healthy and armable; its home (lat deg, lon deg, alt m AMSL)."""
    await first(
        drone.telemetry.health(),
        lambda h: h.is_global_position_ok and h.is_home_position_ok and h.is_armable,
        STEP_TIMEOUT_S, "healthy, armable vehicle",
    )
    home = await first(drone.telemetry.home(), lambda h: not math.isnan(h.latitude_deg), 10, "home")
    await no_preflight_disarm(drone)
    return home.latitude_deg, home.longitude_deg, home.absolute_altitude_m


async def no_preflight_disarm(drone: System) -> None:
    """COM_DISARM_PRFLT off: unthrottled, a second of wall time between arming and MAVSDK's next call
    is ~10 s simulated, the preflight disarm's delay (MAVSDK's pace is not simulated)."""
    await drone.param.set_param_float("COM_DISARM_PRFLT", -1.0)


@asynccontextmanager
async def mavsdk_on(api_port: int, run_dir: Path) -> AsyncIterator[System]:
    """A mavsdk_server we start on the stack's API port (and always stop), and a System connected to it."""
    grpc_port = free_tcp_port()
    argv = [str(MAVSDK_SERVER), "-p", str(grpc_port), f"udpin://127.0.0.1:{api_port}"]
    async with ExternalProcess(argv, run_dir / "mavsdk_server.log"):
        drone = System(mavsdk_server_address="127.0.0.1", port=grpc_port)
        await drone.connect()
        await first(drone.core.connection_state(), lambda s: s.is_connected, 30, "connection")
        yield drone


def waypoint(lat_deg: float, lon_deg: float) -> MissionItem:
    """A stop-at waypoint at ALT_M above home, flown at SPEED_MPS, 0.5 m acceptance radius."""
    nan = math.nan
    return MissionItem(
        lat_deg, lon_deg, ALT_M, SPEED_MPS, False, nan, nan, MissionItem.CameraAction.NONE, nan, nan,
        0.5, nan, nan, MissionItem.VehicleAction.NONE,
    )


class Track:
    """What MAVSDK reports while the test goes on: NED positions and every flight mode seen."""

    def __init__(self, drone: System) -> None:
        self.positions_ned_m: list[tuple[float, float, float]] = []
        self.modes: list[FlightMode] = []
        self._tasks = [asyncio.create_task(self._positions(drone)), asyncio.create_task(self._modes(drone))]

    async def _positions(self, drone: System) -> None:
        async for p in drone.telemetry.position_velocity_ned():
            self.positions_ned_m.append((p.position.north_m, p.position.east_m, p.position.down_m))

    async def _modes(self, drone: System) -> None:
        async for mode in drone.telemetry.flight_mode():
            if not self.modes or self.modes[-1] != mode:
                self.modes.append(mode)

    async def stop(self) -> None:
        for task in self._tasks:
            task.cancel()
        await asyncio.gather(*self._tasks, return_exceptions=True)


async def touchdown(drone: System) -> tuple[LandedState, Any]:
    """Wait for the disarm that ends a landing; MAVSDK's landed state and position then."""
    await first(drone.telemetry.armed(), lambda armed: not armed, STEP_TIMEOUT_S, "disarm")
    landed = await first(drone.telemetry.landed_state(), lambda s: True, 10, "landed state")
    position = await first(drone.telemetry.position(), lambda p: True, 10, "position")
    return landed, position


def test_mavsdk_flies_a_square_returns_to_launch_lands_and_disarms(tmp_path: Path) -> None:
    api_link = ""

    async def scenario() -> None:
        nonlocal api_link
        stack = Stack(tmp_path, controller="mpc", speed=0)
        async with stack, mavsdk_on(stack.api_port, tmp_path) as drone:
            api_link = f"udpin://127.0.0.1:{stack.api_port}"
            # GIVEN a vehicle MAVSDK finds healthy, with a home position
            health = await first(
                drone.telemetry.health(),
                lambda h: h.is_global_position_ok and h.is_home_position_ok and h.is_armable,
                STEP_TIMEOUT_S, "healthy, armable vehicle",
            )
            assert health.is_local_position_ok and health.is_accelerometer_calibration_ok
            home = await first(drone.telemetry.home(), lambda h: not math.isnan(h.latitude_deg), 10, "home")
            origin = (home.latitude_deg, home.longitude_deg, home.absolute_altitude_m)
            await no_preflight_disarm(drone)
            ekf_origin = await drone.telemetry.get_gps_global_origin()  # before arming home is the origin
            assert abs(ekf_origin.latitude_deg - home.latitude_deg) < 1e-7
            assert abs(ekf_origin.longitude_deg - home.longitude_deg) < 1e-7

            # WHEN it uploads the square, arms and starts the mission
            items = [waypoint(*ned_to_geodetic(np.array([n, e, 0.0]), *origin)[:2]) for n, e in CORNERS_NE_M]
            await drone.mission.upload_mission(MissionPlan(items))
            track = Track(drone)
            try:
                await drone.action.arm()
                await drone.mission.start_mission()
                # THEN MAVSDK sees the mission progress to its end
                progress = await first(
                    drone.mission.mission_progress(), lambda p: p.total > 0 and p.current == p.total,
                    STEP_TIMEOUT_S, "mission progress to the last item",
                )
                assert progress.total == len(CORNERS_NE_M)
                assert await drone.mission.is_mission_finished()
                end_n, end_e, end_d = track.positions_ned_m[-1]
                assert math.hypot(end_n, end_e - SIDE_M) < 1.0 and abs(-end_d - ALT_M) < 0.5

                # WHEN it commands a return to launch, THEN the vehicle comes home, lands and disarms
                await drone.action.return_to_launch()
                landed, position = await touchdown(drone)
            finally:
                await track.stop()

            assert landed == LandedState.ON_GROUND
            north_m, east_m, _ = geodetic_to_ned(position.latitude_deg, position.longitude_deg, 0.0, *origin)
            assert math.hypot(north_m, east_m) < 1.0 and abs(position.relative_altitude_m) < 0.5
            # the square was flown to its far corner, and the return climbed to RTL_RETURN_ALT (10 m)
            flown = np.array(track.positions_ned_m)
            assert flown[:, 0].max() > SIDE_M - 0.5 and flown[:, 1].max() > SIDE_M - 0.5
            assert -flown[:, 2].min() > 9.5
            assert FlightMode.MISSION in track.modes and FlightMode.RETURN_TO_LAUNCH in track.modes
            assert track.modes.index(FlightMode.MISSION) < track.modes.index(FlightMode.RETURN_TO_LAUNCH)

    asyncio.run(scenario())
    assert leftover_processes(tmp_path) == []
    assert processes_mentioning(api_link) == []  # mavsdk_server


def test_mavsdk_action_takeoff_goto_location_and_land(tmp_path: Path) -> None:
    async def scenario() -> None:
        stack = Stack(tmp_path, controller="mpc", speed=0)
        async with stack, mavsdk_on(stack.api_port, tmp_path) as drone:
            origin = await healthy_home(drone)
            takeoff_alt_m = await drone.action.get_takeoff_altitude()  # MIS_TAKEOFF_ALT, 5 m
            track = Track(drone)
            try:
                # WHEN MAVSDK arms and takes off, THEN the vehicle climbs to the takeoff altitude in OFFBOARD
                await drone.action.arm()
                await drone.action.takeoff()
                await first(
                    drone.telemetry.position(), lambda p: p.relative_altitude_m > takeoff_alt_m - 0.25,
                    STEP_TIMEOUT_S, "takeoff altitude",
                )
                mode = await first(drone.telemetry.flight_mode(), lambda m: True, 10, "flight mode")
                assert mode == FlightMode.OFFBOARD

                # WHEN it goes to a point 5 m away at the same altitude, THEN it gets within NAV_ACC_RAD
                target = np.array([*GOTO_NE_M, -takeoff_alt_m])
                lat_deg, lon_deg, alt_m = ned_to_geodetic(target, *origin)
                await drone.action.goto_location(lat_deg, lon_deg, alt_m, 0.0)
                arrived = await first(
                    drone.telemetry.position_velocity_ned(),
                    lambda p: math.hypot(p.position.north_m - target[0], p.position.east_m - target[1])
                    < ACCEPTANCE_RADIUS_M and abs(p.velocity.north_m_s) + abs(p.velocity.east_m_s) < 0.2,
                    STEP_TIMEOUT_S, "the go-to point",
                )
                assert abs(-arrived.position.down_m - takeoff_alt_m) < 0.5

                # WHEN it lands, THEN the vehicle comes down there and disarms
                await drone.action.land()
                landed, position = await touchdown(drone)
            finally:
                await track.stop()

            assert landed == LandedState.ON_GROUND
            north_m, east_m, _ = geodetic_to_ned(position.latitude_deg, position.longitude_deg, 0.0, *origin)
            assert math.hypot(north_m - target[0], east_m - target[1]) < 1.0
            assert abs(position.relative_altitude_m) < 0.5
            after_arming = track.modes[track.modes.index(FlightMode.OFFBOARD) :]
            assert after_arming == [FlightMode.OFFBOARD, FlightMode.LAND]
            assert -np.array(track.positions_ned_m)[:, 2].min() < takeoff_alt_m + 0.5  # no climb overshoot

    asyncio.run(scenario())
    assert leftover_processes(tmp_path) == []


async def start_offboard(drone: System, setpoint: PositionNedYaw) -> None:
    """Set a first setpoint and start offboard. MAVSDK forgets the setpoint if a HEARTBEAT that is not
    OFFBOARD arrives in between (its offboard plugin then stops streaming), and start() answers
    NO_SETPOINT_SET; the setpoint is then set again, as an application would."""
    for _ in range(5):
        await drone.offboard.set_position_ned(setpoint)
        try:
            await drone.offboard.start()
            return
        except OffboardError as exc:
            if exc._result.result != OffboardResult.Result.NO_SETPOINT_SET:
                raise
    raise AssertionError("offboard did not start: MAVSDK kept losing its setpoint")


def test_mavsdk_offboard_position_and_velocity_setpoints(tmp_path: Path) -> None:
    async def scenario() -> None:
        stack = Stack(tmp_path, controller="mpc", speed=0)
        async with stack, mavsdk_on(stack.api_port, tmp_path) as drone:
            await healthy_home(drone)
            track = Track(drone)

            async def reach(what: str, accept: Callable[[Any], bool]) -> Any:
                return await first(drone.telemetry.position_velocity_ned(), accept, STEP_TIMEOUT_S, what)

            try:
                # WHEN MAVSDK arms, streams a ground-level setpoint, starts offboard and asks for 5 m up
                await drone.action.arm()
                await start_offboard(drone, PositionNedYaw(0.0, 0.0, 0.0, 0.0))
                await drone.offboard.set_position_ned(PositionNedYaw(0.0, 0.0, -ALT_M, 0.0))
                # THEN the vehicle climbs there in OFFBOARD
                await reach("5 m up", lambda p: abs(-p.position.down_m - ALT_M) < 0.2)
                mode = await first(drone.telemetry.flight_mode(), lambda m: True, 10, "flight mode")
                assert mode == FlightMode.OFFBOARD

                # WHEN it streams 1 m/s north, THEN the vehicle flies north at that speed, holding altitude
                await drone.offboard.set_velocity_ned(VelocityNedYaw(1.0, 0.0, 0.0, 0.0))
                moving = await reach("3 m north", lambda p: p.position.north_m > 3.0)
                assert abs(moving.velocity.north_m_s - 1.0) < 0.2
                assert abs(-moving.position.down_m - ALT_M) < 0.3

                # WHEN it asks for a position 5 m north, 3 m east, facing east, THEN the vehicle goes there
                await drone.offboard.set_position_ned(PositionNedYaw(5.0, 3.0, -ALT_M, 90.0))
                await reach(
                    "the offboard position",
                    lambda p: math.hypot(p.position.north_m - 5.0, p.position.east_m - 3.0)
                    < ACCEPTANCE_RADIUS_M and abs(p.velocity.north_m_s) + abs(p.velocity.east_m_s) < 0.2,
                )
                await first(
                    drone.telemetry.heading(), lambda h: abs(h.heading_deg - 90.0) < 3.0, STEP_TIMEOUT_S,
                    "a heading of 90 deg",
                )

                # WHEN it lands, THEN the vehicle comes down there and disarms
                await drone.action.land()
                landed, _ = await touchdown(drone)
            finally:
                await track.stop()
            assert landed == LandedState.ON_GROUND
            assert FlightMode.OFFBOARD in track.modes and FlightMode.LAND in track.modes

    asyncio.run(scenario())
    assert leftover_processes(tmp_path) == []
