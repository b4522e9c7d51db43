"""Commander mode transitions, flown by the ideal vehicle: arming, takeoff, hold, land, RTL, commands
refused in the wrong state."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from autopilot.navigation import modes
from autopilot.navigation.commander import Commander
from autopilot.navigation.config import LandDetectorConfig, NavigationConfig
from autopilot.navigation.events import ArmedChanged, ModeChanged, StatusText
from autopilot.navigation.land_detector import GROUND_CONTACT_TIME_S
from flightkit.frames import ned_to_geodetic

from .conftest import HEALTHY, HOME, IdealVehicle

ON_GROUND = mavlink.MAV_LANDED_STATE_ON_GROUND
IN_AIR = mavlink.MAV_LANDED_STATE_IN_AIR
TAKEOFF = mavlink.MAV_LANDED_STATE_TAKEOFF
LANDING = mavlink.MAV_LANDED_STATE_LANDING
NAN = float("nan")


def test_arm_is_denied_with_every_reason_while_prearm_fails(vehicle: IdealVehicle) -> None:
    # GIVEN no GPS fix and an unconverged EKF
    vehicle.health = dataclasses.replace(HEALTHY, gps_fix_ok=False, ekf_healthy=False)
    vehicle.step()
    c = vehicle.commander
    assert not c.prearm_ok and c.prearm_reasons == ("no 3D GPS fix", "EKF not healthy")
    # WHEN arming is asked
    outcome = c.arm()
    # THEN it is denied and the reason names both checks (the command server announces it)
    assert (outcome.accepted, outcome.result) == (False, "DENIED")
    assert outcome.reason == "Arming denied: no 3D GPS fix; EKF not healthy"
    assert not c.armed and c.pop_events() == []


def test_arm_is_denied_without_home() -> None:
    vehicle = IdealVehicle(Commander(NavigationConfig()))
    vehicle.step()
    assert vehicle.commander.arm().reason == "Arming denied: home position not set"


def test_arm_then_idle_on_the_ground(vehicle: IdealVehicle) -> None:
    c = vehicle.commander
    assert c.prearm_ok
    assert c.arm().accepted and c.armed
    assert ArmedChanged(True) in c.pop_events()
    vehicle.run_for(5.0)
    # armed without a takeoff: stays on the ground, no automatic disarm
    assert c.armed and c.landed_state == ON_GROUND and vehicle.height_m == 0.0
    assert c.arm().accepted  # arming twice is harmless


def test_takeoff_is_refused_while_disarmed(vehicle: IdealVehicle) -> None:
    outcome = vehicle.commander.takeoff(None)
    assert (outcome.accepted, outcome.result, outcome.reason) == (
        False,
        "TEMPORARILY_REJECTED",
        "Takeoff refused: not armed",
    )
    assert vehicle.commander.pop_events() == []


def test_takeoff_climbs_to_the_takeoff_altitude_without_overshoot_then_holds(vehicle: IdealVehicle) -> None:
    c = vehicle.commander
    c.arm()
    # WHEN takeoff is commanded
    assert c.takeoff(None).accepted
    t0_s = vehicle.t_s
    assert c.mode == modes.TAKEOFF and c.motors_engaged
    assert c.landed_state == ON_GROUND  # as PX4: until the land detector sees lift-off
    vehicle.run_until(lambda: c.landed_state != ON_GROUND, timeout_s=2.0)
    assert c.landed_state == TAKEOFF and vehicle.height_m > 0.0
    t95_s = vehicle.run_until(lambda: vehicle.height_m >= 0.95 * 5.0, timeout_s=4.0) - t0_s
    vehicle.run_until(lambda: c.mode == modes.LOITER, timeout_s=2.0)
    vehicle.run_for(3.0)
    heights = [-p[2] for _, p, _, _ in vehicle.log]
    # THEN it reaches 95 % of 5 m in about 2.2 s, never passes 5 m, and holds there in AUTO.LOITER
    assert 2.0 <= t95_s <= 2.4
    assert max(heights) <= 5.0 + 1e-9
    assert vehicle.height_m == pytest.approx(5.0) and c.landed_state == IN_AIR
    assert ModeChanged(4, 2, modes.TAKEOFF.custom_mode) in vehicle.events
    assert "Takeoff complete" in vehicle.texts()


def test_takeoff_to_a_given_altitude_and_bad_altitudes(vehicle: IdealVehicle) -> None:
    c = vehicle.commander
    c.arm()
    assert c.takeoff(-3.0).result == "DENIED"
    assert c.takeoff(12.0).accepted
    vehicle.run_until(lambda: c.mode == modes.LOITER, timeout_s=8.0)
    assert vehicle.height_m == pytest.approx(12.0)


def test_commands_refused_in_the_wrong_state(hovering: IdealVehicle) -> None:
    c = hovering.commander
    assert c.takeoff(None).result == "TEMPORARILY_REJECTED"  # already in air
    assert c.disarm().reason == "Disarm refused: in air"
    assert c.armed
    assert c.set_mode(1, 0).result == "DENIED"  # MANUAL not supported
    assert c.set_mode(*modes.MISSION).reason == "Mode refused: no mission"
    assert c.change_speed(100.0).result == "DENIED"
    # and on the ground
    c.disarm(force=True)
    assert not c.armed
    for outcome in (c.land(), c.return_to_launch(), c.reposition(HOME[0], HOME[1], HOME[2] + 5)):
        assert outcome.result == "TEMPORARILY_REJECTED" and outcome.reason


def test_hold_in_flight_brakes_smoothly_where_the_vehicle_is(hovering: IdealVehicle) -> None:
    c = hovering.commander
    lat, lon, alt = ned_to_geodetic(np.array([30.0, 0.0, -5.0]), *HOME)
    assert c.reposition(lat, lon, alt).accepted and c.mode == modes.LOITER
    hovering.run_for(5.0)  # cruising north
    assert hovering.vel_ned_mps[0] == pytest.approx(2.0)
    # WHEN POSCTL (hold) is selected mid-leg
    assert c.set_mode(*modes.POSCTL).accepted and c.mode == modes.POSCTL
    hovering.run_for(4.0)
    speeds = np.array([v for _, _, v, _ in hovering.log[-200:]])
    # THEN the reference decelerates without a jump and the vehicle stops short of the old target
    assert np.abs(np.diff(speeds[:, 0])).max() <= 2.0 * 0.02 + 1e-9
    assert np.linalg.norm(hovering.vel_ned_mps) == pytest.approx(0.0, abs=1e-9)
    assert 5.0 < hovering.pos_ned_m[0] < 30.0


def test_reposition_flies_to_the_point_and_holds(hovering: IdealVehicle) -> None:
    c = hovering.commander
    lat, lon, alt = ned_to_geodetic(np.array([6.0, -8.0, -7.0]), *HOME)
    assert c.reposition(lat, lon, alt).accepted
    hovering.run_for(12.0)
    assert hovering.pos_ned_m == pytest.approx([6.0, -8.0, -7.0])
    assert c.reposition(float("nan"), float("nan"), HOME[2] + 3.0).accepted  # altitude only
    hovering.run_for(5.0)
    assert hovering.pos_ned_m == pytest.approx([6.0, -8.0, -3.0])


def test_change_speed_sets_the_cruise_speed_of_the_next_leg(hovering: IdealVehicle) -> None:
    c = hovering.commander
    assert c.change_speed(4.0).accepted
    lat, lon, alt = ned_to_geodetic(np.array([40.0, 0.0, -5.0]), *HOME)
    c.reposition(lat, lon, alt)
    hovering.run_for(15.0)
    speeds = [np.linalg.norm(v) for _, _, v, _ in hovering.log]
    assert max(speeds) == pytest.approx(4.0)
    assert c.change_speed(-2.0).accepted  # back to MPC_XY_CRUISE
    c.reposition(*ned_to_geodetic(np.array([0.0, 0.0, -5.0]), *HOME))
    n = len(hovering.log)
    hovering.run_for(25.0)
    assert max(np.linalg.norm(v) for _, _, v, _ in hovering.log[n:]) == pytest.approx(2.0)


def test_land_then_landing_detected_then_disarm_after_com_disarm_land(hovering: IdealVehicle) -> None:
    c = hovering.commander
    # WHEN land is commanded at 5 m
    assert c.land().accepted and c.mode == modes.LAND
    hovering.step()
    assert c.landed_state == LANDING
    t_land_s = hovering.t_s
    hovering.run_until(lambda: "Landing detected" in hovering.texts(), timeout_s=15.0)
    t_detected_s = hovering.t_s - 0.02
    touchdown_s = next(t for t, p, _, _ in hovering.log if t > t_land_s and p[2] >= 0.0)
    # THEN the landing is detected after touchdown within ground contact + LNDMC_TRIG_TIME
    detect_delay_s = t_detected_s - touchdown_s
    assert GROUND_CONTACT_TIME_S + LandDetectorConfig().trigger_time_s <= detect_delay_s + 0.03 <= 1.5
    assert c.landed_state == ON_GROUND and c.armed
    # AND it disarms by itself COM_DISARM_LAND later
    t_disarm_s = hovering.run_until(lambda: not c.armed, timeout_s=5.0) - 0.02
    assert t_disarm_s - t_detected_s == pytest.approx(c.config.disarm_land_s, abs=0.021)
    assert ArmedChanged(False) in hovering.events and "Disarmed (landed)" in hovering.texts()
    assert hovering.height_m == 0.0


def test_disarm_after_landing_can_be_disabled(make_vehicle) -> None:
    vehicle = make_vehicle(disarm_land_s=-1.0)
    c = vehicle.commander
    c.arm()
    c.takeoff(2.0)
    vehicle.run_until(lambda: c.mode == modes.LOITER, timeout_s=5.0)
    c.land()
    vehicle.run_until(lambda: c.landed_state == ON_GROUND, timeout_s=10.0)
    vehicle.run_for(10.0)
    assert c.armed
    assert c.disarm().accepted and not c.armed  # on the ground: no force needed


def test_armed_without_taking_off_disarms_after_com_disarm_prflt(vehicle: IdealVehicle) -> None:
    c = vehicle.commander
    # WHEN the vehicle is armed and left on the ground
    t_arm_s = vehicle.t_s
    assert c.arm().accepted
    t_disarm_s = vehicle.run_until(lambda: not c.armed, timeout_s=15.0) - 0.02
    # THEN it disarms by itself COM_DISARM_PRFLT later, as PX4
    assert t_disarm_s - t_arm_s == pytest.approx(c.config.disarm_preflight_s, abs=0.041)
    assert "Disarmed (no takeoff)" in vehicle.texts()


def test_during_a_takeoffs_spin_up_the_vehicle_is_on_the_ground(vehicle: IdealVehicle) -> None:
    c = vehicle.commander
    c.arm()
    vehicle.stuck = True  # the motors spin up but the vehicle has not lifted off yet
    assert c.takeoff(None).accepted
    vehicle.run_for(0.2)
    assert c.landed_state == ON_GROUND and c.motors_engaged
    # WHEN land, return or a reposition is commanded before lift-off THEN each is refused: not in air
    for outcome in (c.land(), c.return_to_launch(), c.reposition(NAN, NAN, HOME[2] + 5.0)):
        assert outcome.result == "TEMPORARILY_REJECTED" and "not in air" in outcome.reason
    # AND a disarm is accepted without force, as on the ground
    assert c.disarm().accepted and not c.armed


def test_a_takeoff_that_never_leaves_the_ground_ends_in_a_preflight_disarm(vehicle: IdealVehicle) -> None:
    c = vehicle.commander
    c.arm()
    vehicle.stuck = True
    assert c.takeoff(None).accepted
    vehicle.run_until(lambda: not c.armed, timeout_s=20.0)
    texts = vehicle.texts()
    assert "Takeoff failed: still on ground" in texts and "Disarmed (no takeoff)" in texts
    assert "Landing detected" not in texts


def test_preflight_disarm_can_be_disabled(make_vehicle) -> None:
    vehicle = make_vehicle(disarm_preflight_s=-1.0)
    assert vehicle.commander.arm().accepted
    vehicle.run_for(30.0)
    assert vehicle.commander.armed


def test_rtl_climbs_first_then_flies_home_then_lands_and_disarms(hovering: IdealVehicle) -> None:
    c = hovering.commander
    c.reposition(*ned_to_geodetic(np.array([20.0, 15.0, -5.0]), *HOME))
    hovering.run_for(20.0)
    # WHEN RTL is commanded 25 m from home at 5 m
    n = len(hovering.log)
    assert c.return_to_launch().accepted and c.mode == modes.RTL
    hovering.run_until(lambda: not c.armed, timeout_s=60.0)
    path = np.array([p for _, p, _, _ in hovering.log[n:]])
    heights = -path[:, 2]
    horizontal = np.linalg.norm(path[:, :2] - [20.0, 15.0], axis=1)
    # THEN it climbs to RTL_RETURN_ALT (10 m) before moving horizontally
    first_move = np.argmax(horizontal > 1e-6)
    assert heights[first_move] == pytest.approx(c.config.return_alt_m)
    assert heights.max() == pytest.approx(c.config.return_alt_m)
    # AND flies home at that altitude, lands at home and disarms
    assert np.linalg.norm(path[-1]) == pytest.approx(0.0, abs=1e-6)
    assert "Disarmed (landed)" in hovering.texts()


def test_rtl_from_above_the_return_altitude_keeps_its_altitude(hovering: IdealVehicle) -> None:
    c = hovering.commander
    c.reposition(*ned_to_geodetic(np.array([10.0, 0.0, -15.0]), *HOME))
    hovering.run_for(15.0)
    n = len(hovering.log)
    c.return_to_launch()
    hovering.run_until(lambda: c.landed_state == LANDING, timeout_s=30.0)
    heights = [-p[2] for _, p, _, _ in hovering.log[n:]]
    assert max(heights) == pytest.approx(15.0) and hovering.pos_ned_m[:2] == pytest.approx([0.0, 0.0])


def test_mode_changes_are_announced_with_the_custom_mode(hovering: IdealVehicle) -> None:
    c = hovering.commander
    c.set_mode(*modes.RTL)
    assert c.custom_mode == (4 << 16) | (5 << 24)
    assert c.pop_events() == [ModeChanged(4, 5, c.custom_mode)]
    assert c.set_mode(*modes.RTL).accepted and c.pop_events() == []  # same mode: nothing happens


def test_mode_selected_while_disarmed_takes_effect_at_arming(vehicle: IdealVehicle) -> None:
    c = vehicle.commander
    assert c.set_mode(*modes.TAKEOFF).accepted and not c.armed
    assert c.set_mode(*modes.LAND).result == "TEMPORARILY_REJECTED"
    c.arm()
    assert c.mode == modes.TAKEOFF and c.motors_engaged
    vehicle.run_until(lambda: c.mode == modes.LOITER, timeout_s=5.0)
    assert vehicle.height_m == pytest.approx(c.config.takeoff_alt_m)


def test_force_disarm_in_air(hovering: IdealVehicle) -> None:
    c = hovering.commander
    assert c.disarm(force=True).accepted and not c.armed
    assert "Disarmed (forced)" in hovering.texts() + [
        e.text for e in c.pop_events() if isinstance(e, StatusText)
    ]
