"""OFFBOARD as a guided mode (ArduPilot's GUIDED), flown by the ideal vehicle: it holds like AUTO.LOITER,
takes off and repositions without leaving OFFBOARD; NAV_TAKEOFF in OFFBOARD reads param7 as MAVSDK's
``action.takeoff`` sends it (height above home)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from autopilot.command_handlers import FlightCommands
from autopilot.navigation import modes
from autopilot.navigation.events import ModeChanged
from autopilot.services.commands import CommandRequest
from flightkit.frames import ned_to_geodetic

from .conftest import HOME, IdealVehicle

NAN = math.nan


def takeoff_long(param7: float) -> CommandRequest:
    """NAV_TAKEOFF as MAVSDK's ``action.takeoff`` sends it to an autopilot that is not PX4."""
    params = (NAN, NAN, NAN, NAN, NAN, NAN, param7)
    return CommandRequest(mavlink.MAV_CMD_NAV_TAKEOFF, params, None, 245, 190, None)  # type: ignore[arg-type]


def modes_seen(vehicle: IdealVehicle) -> set[int]:
    return {custom for *_, custom in vehicle.log}


def test_offboard_is_selected_on_the_ground_and_arming_keeps_it_idle(vehicle: IdealVehicle) -> None:
    c = vehicle.commander
    # GIVEN a disarmed vehicle WHEN OFFBOARD is selected and the vehicle armed
    assert c.set_mode(*modes.OFFBOARD).accepted
    assert c.pop_events() == [ModeChanged(6, 0, 6 << 16)]
    assert c.arm().accepted
    vehicle.run_for(1.0)
    # THEN it stays on the ground in OFFBOARD, waiting for a takeoff
    assert c.mode == modes.OFFBOARD and c.custom_mode == 6 << 16
    assert c.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND and vehicle.height_m == 0.0


def test_takeoff_in_offboard_climbs_and_holds_without_leaving_offboard(vehicle: IdealVehicle) -> None:
    c = vehicle.commander
    c.set_mode(*modes.OFFBOARD)
    c.arm()
    vehicle.log.clear()
    # WHEN a NAV_TAKEOFF COMMAND_LONG with param7 = 5 arrives in OFFBOARD (MAVSDK's action.takeoff)
    ack = FlightCommands(c).takeoff(takeoff_long(5.0))
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    assert c.motors_engaged
    vehicle.run_for(5.0)
    # THEN it climbs to 5 m above home, announces the end of the climb once and holds, all in OFFBOARD
    assert vehicle.height_m == pytest.approx(5.0)
    assert np.linalg.norm(vehicle.vel_ned_mps) == pytest.approx(0.0, abs=1e-9)
    assert modes_seen(vehicle) == {modes.OFFBOARD.custom_mode}
    assert vehicle.texts().count("Takeoff complete") == 1
    assert c.landed_state == mavlink.MAV_LANDED_STATE_IN_AIR


def test_takeoff_outside_offboard_keeps_px4s_amsl_param7(vehicle: IdealVehicle) -> None:
    c = vehicle.commander
    c.arm()
    handlers = FlightCommands(c)
    assert handlers.takeoff(takeoff_long(5.0)).result == mavlink.MAV_RESULT_DENIED  # 5 m AMSL: underground
    assert handlers.takeoff(takeoff_long(HOME[2] + 4.0)).result == mavlink.MAV_RESULT_ACCEPTED
    assert c.mode == modes.TAKEOFF
    vehicle.run_until(lambda: c.mode == modes.LOITER, timeout_s=5.0)
    assert vehicle.height_m == pytest.approx(4.0)


def test_reposition_in_offboard_flies_there_and_stays_in_offboard(hovering: IdealVehicle) -> None:
    c = hovering.commander
    assert c.set_mode(*modes.OFFBOARD).accepted
    lat, lon, alt = ned_to_geodetic(np.array([5.0, 0.0, -5.0]), *HOME)
    hovering.log.clear()
    assert c.reposition(lat, lon, alt).accepted
    hovering.run_for(6.0)
    assert hovering.pos_ned_m == pytest.approx([5.0, 0.0, -5.0])
    assert modes_seen(hovering) == {modes.OFFBOARD.custom_mode}


def test_reposition_during_an_offboard_climb_replaces_it(vehicle: IdealVehicle) -> None:
    c = vehicle.commander
    c.set_mode(*modes.OFFBOARD)
    c.arm()
    c.takeoff(10.0)
    vehicle.run_for(1.0)  # climbing
    lat, lon, alt = ned_to_geodetic(np.array([3.0, 4.0, -6.0]), *HOME)
    assert c.reposition(lat, lon, alt).accepted
    vehicle.run_for(10.0)
    # THEN the climb ends where the reposition goes, without a "Takeoff complete" for the lost climb
    assert vehicle.pos_ned_m == pytest.approx([3.0, 4.0, -6.0])
    assert c.mode == modes.OFFBOARD and "Takeoff complete" not in vehicle.texts()


def test_offboard_selected_in_flight_brakes_and_holds(hovering: IdealVehicle) -> None:
    c = hovering.commander
    lat, lon, alt = ned_to_geodetic(np.array([30.0, 0.0, -5.0]), *HOME)
    c.reposition(lat, lon, alt)
    hovering.run_for(5.0)  # cruising north in AUTO.LOITER
    assert c.set_mode(*modes.OFFBOARD).accepted
    hovering.run_for(4.0)
    assert np.linalg.norm(hovering.vel_ned_mps) == pytest.approx(0.0, abs=1e-9)
    assert 5.0 < hovering.pos_ned_m[0] < 30.0 and c.mode == modes.OFFBOARD


def test_land_from_offboard_lands_and_disarms(hovering: IdealVehicle) -> None:
    c = hovering.commander
    c.set_mode(*modes.OFFBOARD)
    # WHEN the operator lands from OFFBOARD THEN the vehicle lands and disarms as from any mode
    assert c.land().accepted and c.mode == modes.LAND
    hovering.run_until(lambda: not c.armed, timeout_s=15.0)
    assert hovering.height_m == pytest.approx(0.0, abs=1e-6)


@pytest.mark.parametrize("main", [1, 2, 5, 7])  # MANUAL, ALTCTL, ACRO, STABILIZED
def test_modes_that_need_sticks_stay_denied(vehicle: IdealVehicle, main: int) -> None:
    assert vehicle.commander.set_mode(main, 0).result == "DENIED"
