"""Mission execution flown by the ideal vehicle: items reached in order, corners, holds, acceptance,
speed changes, ground start without a takeoff item, hold after the last item, landing and disarm."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from autopilot.command_handlers import FlightCommands
from autopilot.navigation import modes
from autopilot.navigation.events import ItemReached, MissionCurrentChanged
from autopilot.navigation.mission_executor import MissionState, item_position_ned
from autopilot.services.commands import CommandRequest
from flightkit.home import GeodeticPoint, Home

from .conftest import HOME, IdealVehicle, mission_item

WP = mavlink.MAV_CMD_NAV_WAYPOINT
TAKEOFF = mavlink.MAV_CMD_NAV_TAKEOFF
LAND = mavlink.MAV_CMD_NAV_LAND
RTL = mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH
LOITER_TIME = mavlink.MAV_CMD_NAV_LOITER_TIME
SPEED = mavlink.MAV_CMD_DO_CHANGE_SPEED

CORNERS = [(10.0, 0.0, -5.0), (10.0, 10.0, -5.0), (0.0, 10.0, -5.0), (0.0, 0.0, -5.0)]


def square_mission(final: int = LAND) -> list:
    items = [mission_item(0, TAKEOFF, (0.0, 0.0, -5.0))]
    items += [mission_item(i + 1, WP, corner) for i, corner in enumerate(CORNERS)]
    items.append(mission_item(len(items), final, None))
    return items


@pytest.fixture
def tracked(vehicle: IdealVehicle) -> IdealVehicle:
    """The vehicle, recording when each item was reached and where the vehicle was then."""
    vehicle.reach_log = {}
    original = vehicle.step

    def step() -> None:
        n = len(vehicle.events)
        original()
        for e in vehicle.events[n:]:
            if isinstance(e, ItemReached):
                vehicle.reach_log[e.seq] = (
                    vehicle.t_s - 0.02,
                    vehicle.log[-1][1].copy(),
                    vehicle.log[-1][2].copy(),
                )

    vehicle.step = step
    return vehicle


def test_square_mission_reaches_every_item_in_order_stopping_at_corners_then_lands_and_disarms(
    tracked: IdealVehicle,
) -> None:
    c = tracked.commander
    c.set_mission(square_mission())
    assert c.mission_state == MissionState.NOT_STARTED
    c.arm()
    # WHEN the mission is started on the ground
    assert c.start_mission().accepted
    assert c.mode == modes.MISSION and c.mission_state == MissionState.ACTIVE
    tracked.run_until(lambda: not c.armed, timeout_s=80.0)
    # THEN every item is reached, in order
    assert tracked.reached() == [0, 1, 2, 3, 4, 5]
    # AND at each corner the vehicle was there, at rest (the next leg starts within one 20 ms step)
    for seq, corner in enumerate(CORNERS, start=1):
        _, pos, ref_vel = tracked.reach_log[seq]
        assert pos == pytest.approx(corner, abs=1e-4) and np.linalg.norm(ref_vel) < 0.01
    # AND MISSION_CURRENT followed the items, ending COMPLETE; the vehicle landed at home and disarmed
    currents = [e.seq for e in tracked.events if isinstance(e, MissionCurrentChanged)]
    assert currents == sorted(currents) and currents[-1] == 5
    assert c.mission_state == MissionState.COMPLETE and "Mission complete" in tracked.texts()
    assert np.linalg.norm(tracked.pos_ned_m) == pytest.approx(0.0, abs=1e-6)
    assert "Disarmed (landed)" in tracked.texts()


def test_preview_looks_across_a_corner_the_mission_continues_through(tracked: IdealVehicle) -> None:
    c = tracked.commander
    c.set_mission(square_mission())
    c.start_mission()
    tracked.run_until(lambda: c.mission_current_seq == 1, timeout_s=10.0)
    tracked.run_until(lambda: tracked.pos_ned_m[0] > 9.5, timeout_s=10.0)  # approaching corner 1
    horizon = c.reference(tracked.time_us, 0.05, 20)
    assert horizon.vel_ned_mps[-1][1] > 0.0  # the last rows already fly east on the next leg


def test_ground_start_without_takeoff_item_climbs_to_the_first_altitude_first(tracked: IdealVehicle) -> None:
    # GIVEN a mission whose first item is a waypoint 8 m up, 10 m north
    c = tracked.commander
    c.set_mission([mission_item(0, WP, (10.0, 0.0, -8.0)), mission_item(1, WP, (10.0, 10.0, -8.0))])
    c.arm()
    c.start_mission()
    assert c.motors_engaged
    tracked.run_until(lambda: 0 in tracked.reached(), timeout_s=20.0)
    path = np.array([p for _, p, _, _ in tracked.log])
    # THEN it climbs vertically to 8 m before it moves north
    climbing = -path[:, 2] < 8.0 - 1e-3
    assert climbing.sum() > 50 and np.abs(path[climbing, :2]).max() == 0.0
    assert tracked.pos_ned_m == pytest.approx([10.0, 0.0, -8.0], abs=1e-4)


def test_takeoff_climbs_where_the_vehicle_stands_then_flies_over_the_takeoff_item(
    tracked: IdealVehicle,
) -> None:
    # GIVEN a vehicle standing 8 cm off the takeoff item's position (as the estimate at arming is)
    c = tracked.commander
    tracked.pos_ned_m = np.array([0.05, -0.06, 0.0])
    first_row = len(tracked.log)
    c.set_mission(square_mission())
    tracked.run_for(0.1)
    c.start_mission()
    tracked.run_until(lambda: 0 in tracked.reached(), timeout_s=20.0)
    path = np.array([p for _, p, _, _ in tracked.log[first_row:]])
    # THEN it climbs vertically where it stands
    climbing = -path[:, 2] < 5.0 - 1e-3
    assert climbing.sum() > 50 and np.all(path[climbing, :2] == [0.05, -0.06])
    # AND the takeoff is reached over the item's position, so leg 1 starts on the mission's line
    _, pos, _ = tracked.reach_log[0]
    assert pos == pytest.approx([0.0, 0.0, -5.0], abs=1e-4)
    tracked.run_until(lambda: 1 in tracked.reached(), timeout_s=20.0)
    (took_off_s, _, _), (corner_s, _, _) = tracked.reach_log[0], tracked.reach_log[1]
    leg1 = np.array([p for t, p, _, _ in tracked.log if took_off_s < t < corner_s])
    assert np.abs(leg1[:, 1]).max() < 1e-6  # east of the line north: none


def test_with_a_launch_grid_a_start_anywhere_in_the_cell_flies_the_same_mission(
    make_vehicle: Callable[..., IdealVehicle],
) -> None:
    # GIVEN MIS_LAUNCH_GRID 1 s and two vehicles whose missions start at 3.1 s and 3.9 s
    paths = []
    for start_s in (3.1, 3.9):
        vehicle = make_vehicle(launch_grid_s=1.0)
        c = vehicle.commander
        c.set_mission(square_mission())
        c.arm()
        vehicle.run_for(start_s - vehicle.t_s)
        assert c.start_mission().accepted
        # THEN each idles on the ground until 4 s of vehicle time
        vehicle.run_for(4.0 - vehicle.t_s)
        assert c.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND and not vehicle.pos_ned_m.any()
        vehicle.run_for(6.0)
        paths.append(np.array([p for t, p, _, _ in vehicle.log if t >= 4.0]))
    # AND both fly the same path at the same instants
    assert paths[0][-1][2] < -4.0 and np.array_equal(paths[0], paths[1])


def test_a_takeoff_item_flown_in_the_air_goes_to_its_position_and_altitude(hovering: IdealVehicle) -> None:
    # GIVEN a vehicle hovering at 5 m over home WHEN a mission starts with a takeoff item 3 m north, 8 m up
    c = hovering.commander
    c.set_mission([mission_item(0, TAKEOFF, (3.0, 0.0, -8.0)), mission_item(1, WP, (3.0, 4.0, -8.0))])
    assert c.start_mission().accepted
    hovering.run_until(lambda: 0 in hovering.reached(), timeout_s=20.0)
    # THEN the takeoff item is reached over its own position, at its altitude
    assert hovering.pos_ned_m == pytest.approx([3.0, 0.0, -8.0], abs=0.05)


def test_after_the_last_item_the_vehicle_holds_position(tracked: IdealVehicle) -> None:
    c = tracked.commander
    c.set_mission([mission_item(0, TAKEOFF, (0, 0, -5.0)), mission_item(1, WP, (8.0, 4.0, -6.0))])
    c.start_mission()
    tracked.run_until(lambda: c.mission_state == MissionState.COMPLETE, timeout_s=30.0)
    assert c.mode == modes.LOITER and c.mission_current_seq == 1
    tracked.run_for(10.0)
    assert tracked.pos_ned_m == pytest.approx([8.0, 4.0, -6.0]) and c.armed


def test_hold_time_keeps_the_vehicle_at_the_waypoint(tracked: IdealVehicle) -> None:
    c = tracked.commander
    c.set_mission(
        [
            mission_item(0, TAKEOFF, (0, 0, -5.0)),
            mission_item(1, WP, (5.0, 0.0, -5.0), params=(3.0, 0.0, 0.0, 0.0)),
            mission_item(2, LOITER_TIME, (5.0, 5.0, -5.0), params=(2.0, 0.0, 0.0, 0.0)),
            mission_item(3, WP, (0.0, 5.0, -5.0)),
        ]
    )
    c.start_mission()
    tracked.run_until(lambda: c.mission_state == MissionState.COMPLETE, timeout_s=40.0)
    t_wp, pos_wp, _ = tracked.reach_log[1]
    leaves_wp = next(t for t, p, _, _ in tracked.log if t > t_wp and abs(p[1] - pos_wp[1]) > 1e-9)
    assert leaves_wp - t_wp == pytest.approx(3.0, abs=0.05)
    t_loiter, pos_loiter, _ = tracked.reach_log[2]
    leaves_loiter = next(t for t, p, _, _ in tracked.log if t > t_loiter and abs(p[0] - pos_loiter[0]) > 1e-9)
    assert leaves_loiter - t_loiter == pytest.approx(2.0, abs=0.05)


def test_a_late_vehicle_is_waited_for_at_the_corner(tracked: IdealVehicle) -> None:
    c = tracked.commander
    c.set_mission(
        [
            mission_item(0, TAKEOFF, (0, 0, -5.0)),
            mission_item(1, WP, (6.0, 0.0, -5.0)),
            mission_item(2, WP, (6.0, 6.0, -5.0)),
        ]
    )
    c.start_mission()
    tracked.run_until(lambda: c.mission_current_seq == 1, timeout_s=10.0)
    # GIVEN the vehicle stops following halfway along leg 1
    tracked.run_for(2.0)
    tracked.stuck = True
    tracked.run_for(8.0)  # long after the reference arrived at the corner
    # THEN item 1 is not reached and the reference waits at the corner instead of flying on
    assert 1 not in tracked.reached()
    ref_pos = c.reference(tracked.time_us - 20_000, 0.05, 20).pos_ned_m  # at the last update
    assert ref_pos[0] == pytest.approx((6.0, 0.0, -5.0))
    # WHEN the vehicle gets there
    tracked.stuck = False
    tracked.pos_ned_m = np.array([5.7, 0.1, -5.3])  # inside the 0.5 m radius and 0.8 m height
    tracked.step()
    # THEN the item is reached and the next leg starts from the corner
    assert 1 in tracked.reached()
    tracked.run_until(lambda: c.mission_state == MissionState.COMPLETE, timeout_s=15.0)


def test_acceptance_radius_from_param2_overrides_nav_acc_rad(tracked: IdealVehicle) -> None:
    c = tracked.commander
    c.set_mission(
        [
            mission_item(0, TAKEOFF, (0, 0, -5.0)),
            mission_item(1, WP, (6.0, 0.0, -5.0), params=(0.0, 3.0, 0.0, 0.0)),
        ]
    )
    c.start_mission()
    tracked.run_until(lambda: c.mission_current_seq == 1, timeout_s=10.0)
    tracked.run_until(lambda: tracked.pos_ned_m[0] > 3.5, timeout_s=10.0)
    tracked.stuck = True  # 2.5 m short: inside the item's 3 m radius
    tracked.run_for(6.0)
    assert 1 in tracked.reached()


def test_do_change_speed_applies_to_the_following_legs(tracked: IdealVehicle) -> None:
    c = tracked.commander
    c.set_mission(
        [
            mission_item(0, TAKEOFF, (0, 0, -5.0)),
            mission_item(1, WP, (20.0, 0.0, -5.0)),
            mission_item(2, SPEED, None, params=(1.0, 4.0, -1.0, 0.0)),
            mission_item(3, WP, (20.0, 30.0, -5.0)),
        ]
    )
    c.start_mission()
    tracked.run_until(lambda: c.mission_state == MissionState.COMPLETE, timeout_s=60.0)
    vel = np.array([v for _, _, v, _ in tracked.log])
    assert np.abs(vel[:, 0]).max() == pytest.approx(2.0)  # north leg at MPC_XY_CRUISE
    assert np.abs(vel[:, 1]).max() == pytest.approx(4.0)  # east leg after the speed change
    assert tracked.reached() == [0, 1, 2, 3]


def test_change_speed_command_replans_the_rest_of_a_running_mission(tracked: IdealVehicle) -> None:
    c = tracked.commander
    c.set_mission(
        [
            mission_item(0, TAKEOFF, (0, 0, -5.0)),
            mission_item(1, WP, (20.0, 0.0, -5.0)),
            mission_item(2, WP, (20.0, 30.0, -5.0)),
        ]
    )
    c.start_mission()
    tracked.run_until(lambda: c.mission_current_seq == 1, timeout_s=10.0)
    tracked.run_for(2.0)
    assert c.change_speed(5.0).accepted
    tracked.run_until(lambda: c.mission_state == MissionState.COMPLETE, timeout_s=60.0)
    vel = np.array([v for _, _, v, _ in tracked.log])
    assert np.abs(vel[:, 0]).max() == pytest.approx(2.0)  # the leg flying at the time keeps its speed
    assert np.abs(vel[:, 1]).max() == pytest.approx(5.0)


def test_rtl_item_returns_home_and_lands(tracked: IdealVehicle) -> None:
    c = tracked.commander
    c.set_mission(square_mission(final=RTL)[:3] + [mission_item(3, RTL, None)])
    c.start_mission()
    tracked.run_until(lambda: not c.armed, timeout_s=80.0)
    assert tracked.reached() == [0, 1, 2, 3]
    heights = [-p[2] for _, p, _, _ in tracked.log]
    assert max(heights) == pytest.approx(c.config.return_alt_m)
    assert np.linalg.norm(tracked.pos_ned_m) == pytest.approx(0.0, abs=1e-6)


def test_land_item_flies_to_its_position_then_descends(tracked: IdealVehicle) -> None:
    c = tracked.commander
    c.set_mission([mission_item(0, TAKEOFF, (0, 0, -5.0)), mission_item(1, LAND, (4.0, -3.0, 0.0))])
    c.start_mission()
    tracked.run_until(lambda: not c.armed, timeout_s=40.0)
    assert tracked.reached() == [0, 1] and tracked.pos_ned_m == pytest.approx([4.0, -3.0, 0.0])


def test_pause_and_resume(tracked: IdealVehicle) -> None:
    c = tracked.commander
    c.set_mission(square_mission())
    c.start_mission()
    tracked.run_until(lambda: c.mission_current_seq == 2, timeout_s=20.0)
    tracked.run_for(2.0)
    # WHEN the operator switches to Hold mid-leg
    c.set_mode(*modes.LOITER)
    assert c.mission_state == MissionState.PAUSED
    tracked.run_for(5.0)
    held = tracked.pos_ned_m.copy()
    assert 0.0 < held[1] < 10.0 and np.linalg.norm(tracked.vel_ned_mps) == 0.0
    # THEN switching back to mission continues with the current item
    assert c.set_mode(*modes.MISSION).accepted and c.mission_state == MissionState.ACTIVE
    tracked.run_until(lambda: not c.armed, timeout_s=80.0)
    assert tracked.reached() == [0, 1, 2, 3, 4, 5]


def test_set_mission_current_jumps_in_flight(tracked: IdealVehicle) -> None:
    c = tracked.commander
    c.set_mission(square_mission())
    c.start_mission()
    tracked.run_until(lambda: c.mission_current_seq == 1, timeout_s=10.0)
    assert c.set_mission_current(4).accepted
    assert c.mission_current_seq == 4
    tracked.run_until(lambda: 4 in tracked.reached(), timeout_s=20.0)
    assert 1 not in tracked.reached() and tracked.pos_ned_m == pytest.approx(CORNERS[3], abs=1e-4)
    assert c.set_mission_current(99).result == "DENIED"


def set_mission_current_command(seq: float) -> CommandRequest:
    """DO_SET_MISSION_CURRENT (224) as a ground station sends it: param1 = seq."""
    params = (seq, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    return CommandRequest(mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, params, None, 255, 190, None)  # type: ignore[arg-type]


def test_do_set_mission_current_sets_the_commanders_current_item(vehicle: IdealVehicle) -> None:
    # GIVEN a mission on a vehicle on the ground
    c = vehicle.commander
    c.set_mission(square_mission())
    handlers = FlightCommands(c)
    # WHEN a ground station sets item 3, then sends -1 (no change), 42 (no such item) and 1.5
    ack = handlers.set_mission_current(set_mission_current_command(3))
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    assert handlers.set_mission_current(set_mission_current_command(-1)).result == mavlink.MAV_RESULT_ACCEPTED
    refused = handlers.set_mission_current(set_mission_current_command(42))
    assert handlers.set_mission_current(set_mission_current_command(1.5)).result == mavlink.MAV_RESULT_DENIED
    # THEN item 3 is current, MISSION_CURRENT is due for it, and the refusal says why
    assert c.mission_current_seq == 3
    assert MissionCurrentChanged(3, MissionState.NOT_STARTED) in c.pop_events()
    assert refused.result == mavlink.MAV_RESULT_DENIED and refused.reason == "No mission item 42"


def test_mission_start_arms_a_disarmed_vehicle_like_px4(tracked: IdealVehicle) -> None:
    c = tracked.commander
    c.set_mission(square_mission())
    assert not c.armed
    assert c.start_mission(first=0).accepted
    assert c.armed and c.mode == modes.MISSION


def test_mission_commands_refused_without_a_mission_or_out_of_range(vehicle: IdealVehicle) -> None:
    c = vehicle.commander
    assert c.mission_state == MissionState.NO_MISSION
    assert c.start_mission().reason == "Mission refused: no mission"
    c.set_mission(square_mission())
    assert c.start_mission(first=7).result == "DENIED"
    c.set_mode(*modes.MISSION)
    c.set_mission([])
    assert c.arm().reason == "Arming denied: no mission"


def test_uploading_a_new_mission_in_flight_holds(tracked: IdealVehicle) -> None:
    c = tracked.commander
    c.set_mission(square_mission())
    c.start_mission()
    tracked.run_until(lambda: c.mission_current_seq == 2, timeout_s=20.0)
    c.set_mission(square_mission())
    assert (
        c.mode == modes.LOITER and c.mission_state == MissionState.NOT_STARTED and c.mission_current_seq == 0
    )


def test_item_positions_absolute_and_relative_altitudes() -> None:
    # GIVEN the local origin at HOME and home 0.3 m below it, off the origin (where the vehicle armed)
    origin = GeodeticPoint(*HOME)
    home = Home.at(origin, (1.0, 2.0, 0.3))
    rel = mission_item(0, WP, (10.0, -5.0, -7.0))
    # THEN latitude/longitude are placed around the origin, a relative altitude above home
    here = (0.0, 0.0, 0.0)
    assert item_position_ned(rel, here, origin, home) == pytest.approx((10.0, -5.0, -6.7), abs=1e-6)
    # AND an AMSL altitude around the origin's
    amsl = dataclasses.replace(rel, alt_m=HOME[2] + 7.0, alt_relative=False)
    assert item_position_ned(amsl, here, origin, home) == pytest.approx((10.0, -5.0, -7.0), abs=1e-6)
    no_pos = mission_item(1, WP, None)
    assert item_position_ned(no_pos, (1.0, 2.0, -3.0), origin, home) == (1.0, 2.0, -3.0)
