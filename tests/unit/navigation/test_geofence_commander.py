"""The geofence in the commander, flown by the ideal vehicle: GF_ACTION on a breach at the next 50 Hz
update, the predicted breach stopping the vehicle inside, FENCE_STATUS's numbers, pre-arm, MISSION_START
and DO_REPOSITION refused with the reason, offboard targets outside dropped, DO_FENCE_ENABLE."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from autopilot.navigation import modes
from autopilot.navigation.config import SafetyConfig
from autopilot.navigation.geofence import FenceAction, GeofenceConfig
from autopilot.navigation.offboard import OffboardSetpoint
from autopilot.topics import MissionItem
from flightkit.frames import ned_to_geodetic

from .conftest import HOME, IdealVehicle, mission_item

SQUARE_NE = [(-20.0, -20.0), (20.0, -20.0), (20.0, 20.0), (-20.0, 20.0)]


def fence_items(corners: list[tuple[float, float]], command: int) -> list[MissionItem]:
    items = []
    for seq, (n, e) in enumerate(corners):
        lat, lon, _ = ned_to_geodetic(np.array([n, e, 0.0]), *HOME)
        items.append(MissionItem(seq, command, mavlink.MAV_FRAME_GLOBAL_INT, (len(corners), 0.0, 0.0, 0.0),
                                 lat, lon, 0.0, False))
    return items


def configure(vehicle: IdealVehicle, **fence: float) -> None:
    vehicle.commander.set_safety_config(SafetyConfig(geofence=dataclasses.replace(GeofenceConfig(), **fence)))


def fly_to(vehicle: IdealVehicle, ned: tuple[float, float, float]) -> None:
    assert vehicle.commander.reposition(*ned_to_geodetic(np.array(ned), *HOME)).accepted
    vehicle.run_for(15.0)
    vehicle.events.clear()


def test_shrinking_the_fence_under_the_vehicle_holds_at_the_next_update(hovering: IdealVehicle) -> None:
    c = hovering.commander
    fly_to(hovering, (15.0, 0.0, -5.0))
    assert c.fence_status is None  # no fence active: no FENCE_STATUS
    # WHEN GF_MAX_HOR_DIST becomes 10 m with the vehicle 15 m out
    configure(hovering, max_hor_dist_m=10.0)
    c.set_mode(*modes.POSCTL)  # any mode but AUTO.LOITER, to see the hold
    hovering.step()
    # THEN at that very update: hold (GF_ACTION 2), said, and FENCE_STATUS shows the breach
    assert c.mode == modes.LOITER
    assert "Failsafe: geofence breached (maximum distance 10 m), holding" in hovering.texts()
    status = c.fence_status
    assert status is not None and status.breached and status.breach_count == 1
    assert status.breach_type == mavlink.FENCE_BREACH_BOUNDARY
    assert status.breach_time_us == hovering.time_us - 20_000
    # AND holding outside it is not asked again
    hovering.run_for(2.0)
    assert hovering.texts().count("Failsafe: geofence breached (maximum distance 10 m), holding") == 1


def test_with_return_the_vehicle_comes_home_lands_and_disarms(hovering: IdealVehicle) -> None:
    c = hovering.commander
    fly_to(hovering, (15.0, 5.0, -5.0))
    configure(hovering, max_hor_dist_m=10.0, action=FenceAction.RETURN)
    hovering.step()
    assert c.mode == modes.RTL
    hovering.run_until(lambda: not c.armed, timeout_s=60.0)
    assert np.linalg.norm(hovering.pos_ned_m) == pytest.approx(0.0, abs=1e-6)
    assert c.fence_status is not None and not c.fence_status.breached


def test_terminate_stops_the_motors_in_the_air(hovering: IdealVehicle) -> None:
    configure(hovering, max_ver_dist_m=3.0, action=FenceAction.TERMINATE)
    hovering.step()
    assert not hovering.commander.armed
    assert "Failsafe: geofence breached (maximum altitude 3 m), terminating" in hovering.texts()


def test_an_offboard_velocity_stream_outwards_is_stopped_inside_the_line(hovering: IdealVehicle) -> None:
    # GIVEN a 20 m limit and the vehicle streaming 2 m/s north in OFFBOARD
    c = hovering.commander
    configure(hovering, max_hor_dist_m=20.0)
    c.set_mode(*modes.OFFBOARD)
    hovering.health = dataclasses.replace(hovering.health, offboard_signal_ok=True)
    c.offboard_setpoint(OffboardSetpoint(vel_ned_mps=(2.0, 0.0, 0.0)))
    # WHEN it flies on until something stops it
    hovering.run_until(lambda: c.mode == modes.LOITER, timeout_s=30.0)
    hovering.run_for(5.0)
    # THEN the predicted breach held it before the line: it stopped inside, and never crossed
    assert "Failsafe: geofence breached (maximum distance 20 m ahead), holding" in hovering.texts()
    north = [pos[0] for _, pos, *_ in hovering.log]
    assert max(north) < 20.0 and hovering.pos_ned_m[0] > 17.0
    assert c.fence_status is not None and c.fence_status.breach_count == 1 and not c.fence_status.breached


def test_without_prediction_the_breach_comes_at_the_line(hovering: IdealVehicle) -> None:
    c = hovering.commander
    configure(hovering, max_hor_dist_m=20.0, predict=0)
    c.set_mode(*modes.OFFBOARD)
    hovering.health = dataclasses.replace(hovering.health, offboard_signal_ok=True)
    c.offboard_setpoint(OffboardSetpoint(vel_ned_mps=(2.0, 0.0, 0.0)))
    hovering.run_until(lambda: c.mode == modes.LOITER, timeout_s=30.0)
    assert 20.0 < hovering.pos_ned_m[0] < 20.1


def test_arming_outside_the_fence_is_refused(vehicle: IdealVehicle) -> None:
    c = vehicle.commander
    c.set_fence(fence_items([(30.0, -10.0), (50.0, -10.0), (50.0, 10.0), (30.0, 10.0)],
                            mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION))
    vehicle.step()
    outcome = c.arm()
    assert not outcome.accepted
    assert outcome.reason == "Arming denied: outside the geofence (outside the fence)"
    assert not c.prearm_ok
    assert c.enable_fence(False).accepted  # DO_FENCE_ENABLE 0
    vehicle.step()
    assert c.arm().accepted and c.fence_status is None


def test_a_mission_leaving_the_fence_is_refused_before_it_starts(vehicle: IdealVehicle) -> None:
    c = vehicle.commander
    c.set_fence(fence_items(SQUARE_NE, mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION))
    c.set_mission([
        mission_item(0, mavlink.MAV_CMD_NAV_TAKEOFF, (0.0, 0.0, -5.0)),
        mission_item(1, mavlink.MAV_CMD_NAV_WAYPOINT, (15.0, 0.0, -5.0)),
        mission_item(2, mavlink.MAV_CMD_NAV_WAYPOINT, (15.0, 30.0, -5.0)),
        mission_item(3, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH),
    ])
    vehicle.step()
    outcome = c.start_mission()
    assert not outcome.accepted and outcome.result == "DENIED"
    assert outcome.reason == "Mission refused: the way to item 2 leaves the geofence (leaves the fence)"
    assert not c.armed
    # a mission inside it flies
    c.set_mission([
        mission_item(0, mavlink.MAV_CMD_NAV_TAKEOFF, (0.0, 0.0, -5.0)),
        mission_item(1, mavlink.MAV_CMD_NAV_WAYPOINT, (15.0, 15.0, -5.0)),
    ])
    assert c.start_mission().accepted and c.armed


def test_a_return_above_the_ceiling_refuses_the_mission(vehicle: IdealVehicle) -> None:
    c = vehicle.commander
    configure(vehicle, max_ver_dist_m=8.0)  # RTL_RETURN_ALT is 10 m
    c.set_mission([mission_item(0, mavlink.MAV_CMD_NAV_TAKEOFF, (0.0, 0.0, -5.0)),
                   mission_item(1, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH)])
    outcome = c.start_mission()
    assert not outcome.accepted and "item 1" in outcome.reason and "maximum altitude 8 m" in outcome.reason


def test_a_reposition_across_an_exclusion_zone_is_refused(hovering: IdealVehicle) -> None:
    c = hovering.commander
    c.set_fence(fence_items([(5.0, -5.0), (10.0, -5.0), (10.0, 5.0), (5.0, 5.0)],
                            mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION))
    across = ned_to_geodetic(np.array([20.0, 0.0, -5.0]), *HOME)
    outcome = c.reposition(*across)
    assert not outcome.accepted
    why = "crosses an exclusion zone"
    assert outcome.reason == f"Reposition refused: the way there leaves the geofence ({why})"
    assert c.reposition(*ned_to_geodetic(np.array([0.0, 20.0, -5.0]), *HOME)).accepted


def test_offboard_targets_outside_are_dropped_counted_and_told_once(hovering: IdealVehicle) -> None:
    c = hovering.commander
    configure(hovering, max_hor_dist_m=20.0)
    c.set_mode(*modes.OFFBOARD)
    hovering.health = dataclasses.replace(hovering.health, offboard_signal_ok=True)
    for _ in range(5):
        c.offboard_setpoint(OffboardSetpoint(pos_ned_m=(30.0, 0.0, -5.0)))
        hovering.step()
    assert c.offboard_fence_drops == 5
    assert hovering.texts() == ["Offboard: setpoints outside the geofence dropped (maximum distance 20 m)"]
    assert np.linalg.norm(hovering.pos_ned_m[:2]) == pytest.approx(0.0, abs=1e-6)  # it did not move
    c.offboard_setpoint(OffboardSetpoint(pos_ned_m=(10.0, 0.0, -5.0)))
    hovering.run_for(10.0)
    assert hovering.pos_ned_m[0] == pytest.approx(10.0)
