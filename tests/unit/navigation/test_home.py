"""Home: set from the vehicle's own estimate (first valid position, arming, a gridded launch, DO_SET_HOME),
apart from the local origin, and what every height above home refers to."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from autopilot.navigation import modes
from autopilot.navigation.commander import Commander
from autopilot.navigation.config import NavigationConfig
from autopilot.navigation.events import HomeSet
from flightkit.home import GeodeticPoint

from .conftest import HOME, IdealVehicle, mission_item

ORIGIN = GeodeticPoint(*HOME)
WANDERED_NED = (2.0, -1.0, 0.3)  # where the estimate has the vehicle by now: 0.3 m below the origin


def homes_set(vehicle: IdealVehicle) -> list[tuple[float, float, float]]:
    return [e.home.ned_m for e in vehicle.events if isinstance(e, HomeSet)]


def test_no_home_before_an_origin_then_the_origin_with_the_estimated_height() -> None:
    # GIVEN a commander whose estimator has no origin yet
    vehicle = IdealVehicle(Commander(NavigationConfig()))
    vehicle.pos_ned_m = np.array(WANDERED_NED)
    vehicle.step()
    # THEN there is no home and arming is refused for it
    assert vehicle.commander.home is None
    assert "home position not set" in vehicle.commander.prearm_reasons
    # WHEN the origin is known THEN home is the origin (the mean of the fixes the vehicle stood on)
    # at the estimated height, and arming is allowed
    vehicle.commander.set_origin(ORIGIN)
    vehicle.step()
    assert homes_set(vehicle) == [(0.0, 0.0, 0.3)] and vehicle.commander.prearm_ok


def test_arming_sets_home_at_the_estimate_and_the_takeoff_climbs_above_it(vehicle: IdealVehicle) -> None:
    # GIVEN a vehicle whose estimate wandered since its first home (at the origin)
    c = vehicle.commander
    assert c.home is not None and c.home.ned_m == (0.0, 0.0, 0.0)
    vehicle.pos_ned_m = np.array(WANDERED_NED)
    vehicle.step()
    # WHEN it arms
    assert c.arm().accepted
    vehicle.step()
    # THEN home is where the estimate stands, in the local frame and on the earth, and was announced
    assert homes_set(vehicle) == [WANDERED_NED]
    expected = ORIGIN.geodetic_of(WANDERED_NED)
    assert (c.home.lat_deg, c.home.lon_deg, c.home.alt_amsl_m) == pytest.approx(expected.astuple(), abs=1e-9)
    assert c.home.alt_amsl_m == pytest.approx(HOME[2] - 0.3)
    # AND a takeoff to 5 m climbs to 5 m above home, not above the origin
    assert c.takeoff(5.0).accepted
    vehicle.run_until(lambda: c.mode == modes.LOITER, timeout_s=10.0)
    assert vehicle.pos_ned_m == pytest.approx([2.0, -1.0, 0.3 - 5.0], abs=1e-6)


def test_a_new_origin_altitude_keeps_home_where_it_is_in_the_local_frame(vehicle: IdealVehicle) -> None:
    # GIVEN a home WHEN the estimator refines the origin's altitude (GPS averaging)
    c = vehicle.commander
    c.set_origin(GeodeticPoint(ORIGIN.lat_deg, ORIGIN.lon_deg, ORIGIN.alt_m + 0.04))
    # THEN home stays at the same local position and its altitude follows the origin's
    assert c.home.ned_m == (0.0, 0.0, 0.0)
    assert c.home.alt_amsl_m == pytest.approx(HOME[2] + 0.04)


def test_a_gridded_launch_sets_home_where_the_climb_starts(make_vehicle: Callable[..., IdealVehicle]) -> None:
    # GIVEN MIS_LAUNCH_GRID 1 s, a vehicle armed at 0.5 s whose mission starts at 1.3 s
    vehicle = make_vehicle(launch_grid_s=1.0)
    c = vehicle.commander
    c.set_mission([mission_item(0, mavlink.MAV_CMD_NAV_TAKEOFF, (0.0, 0.0, -5.0))])
    vehicle.run_for(0.5 - vehicle.t_s)
    assert c.arm().accepted
    vehicle.run_for(1.3 - vehicle.t_s)
    assert c.start_mission().accepted
    # WHEN the estimate wanders before the grid instant (2 s)
    vehicle.pos_ned_m = np.array(WANDERED_NED)
    vehicle.run_for(2.1 - vehicle.t_s)
    # THEN home was set at arming, then again at the launch: where the climb starts
    assert homes_set(vehicle) == [(0.0, 0.0, 0.0), WANDERED_NED]
    vehicle.run_until(lambda: 0 in vehicle.reached(), timeout_s=10.0)
    assert vehicle.pos_ned_m[2] == pytest.approx(0.3 - 5.0, abs=0.05)  # the item's 5 m are above home


def test_do_set_home_to_a_location_is_kept_at_arming_and_here_is_not(vehicle: IdealVehicle) -> None:
    c = vehicle.commander
    there = ORIGIN.geodetic_of((10.0, 5.0, 0.0))
    # WHEN home is set to a location THEN it is there, and arming keeps it
    assert c.set_home(there.lat_deg, there.lon_deg, there.alt_m).accepted
    assert c.home.ned_m == pytest.approx((10.0, 5.0, 0.0), abs=1e-6)
    assert c.arm().accepted
    assert c.home.ned_m == pytest.approx((10.0, 5.0, 0.0), abs=1e-6)
    assert c.disarm().accepted
    # WHEN home is set to the current position THEN it is the estimate, and arming sets it again
    vehicle.pos_ned_m = np.array(WANDERED_NED)
    vehicle.step()
    assert c.set_home().accepted and c.home.ned_m == WANDERED_NED
    vehicle.pos_ned_m = np.array([0.0, 0.0, 0.0])
    vehicle.step()
    assert c.arm().accepted and c.home.ned_m == (0.0, 0.0, 0.0)


def test_do_set_home_refuses_a_bad_location_and_waits_for_an_origin() -> None:
    c = Commander(NavigationConfig())
    outcome = c.set_home()
    assert (outcome.accepted, outcome.result) == (False, "TEMPORARILY_REJECTED")
    c.set_origin(ORIGIN)
    for bad in ((91.0, 8.5, 488.0), (47.4, float("nan"), 488.0)):
        outcome = c.set_home(*bad)
        assert (outcome.accepted, outcome.reason) == (False, "Home refused: bad position")
