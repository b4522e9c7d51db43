"""Failsafes in flight: GCS link loss -> return (NAV_DLL_ACT), EKF or sensor loss -> land."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from autopilot.navigation import modes
from autopilot.navigation.config import DataLinkLossAction
from autopilot.navigation.events import Severity, StatusText
from autopilot.navigation.mission_executor import MissionState
from flightkit.frames import ned_to_geodetic

from .conftest import HEALTHY, HOME, IdealVehicle, mission_item

LINK_LOST = dataclasses.replace(HEALTHY, gcs_link_ok=False)
EKF_BAD = dataclasses.replace(HEALTHY, ekf_healthy=False)


def fly_to(vehicle: IdealVehicle, ned: tuple[float, float, float]) -> None:
    vehicle.commander.reposition(*ned_to_geodetic(np.array(ned), *HOME))
    vehicle.run_for(15.0)
    vehicle.events.clear()


def test_gcs_link_loss_in_flight_returns_home_lands_and_disarms(hovering: IdealVehicle) -> None:
    c = hovering.commander
    fly_to(hovering, (15.0, 5.0, -5.0))
    # WHEN the ground station's heartbeat times out
    hovering.health = LINK_LOST
    hovering.step()
    # THEN the vehicle switches to RTL and says why
    assert c.mode == modes.RTL
    assert StatusText(Severity.CRITICAL, "Failsafe: GCS link lost, returning") in hovering.events
    # AND the link coming back is announced but RTL goes on
    hovering.run_for(3.0)
    hovering.health = HEALTHY
    hovering.step()
    assert "GCS link regained" in hovering.texts() and c.mode == modes.RTL
    hovering.run_until(lambda: not c.armed, timeout_s=60.0)
    assert np.linalg.norm(hovering.pos_ned_m) == pytest.approx(0.0, abs=1e-6)


def test_gcs_link_loss_during_a_mission_interrupts_it(hovering: IdealVehicle) -> None:
    c = hovering.commander
    c.set_mission([mission_item(0, mavlink.MAV_CMD_NAV_WAYPOINT, (30.0, 0.0, -5.0))])
    c.start_mission()
    hovering.run_for(4.0)
    hovering.health = LINK_LOST
    hovering.step()
    assert c.mode == modes.RTL and c.mission_state == MissionState.PAUSED


def test_gcs_link_loss_on_the_ground_does_nothing(vehicle: IdealVehicle) -> None:
    c = vehicle.commander
    c.arm()
    vehicle.health = LINK_LOST
    vehicle.run_for(2.0)
    assert c.mode == modes.LOITER and not any("Failsafe" in t for t in vehicle.texts())


@pytest.mark.parametrize(
    ("action", "mode"),
    [
        (DataLinkLossAction.HOLD, modes.LOITER),
        (DataLinkLossAction.LAND, modes.LAND),
        (DataLinkLossAction.DISABLED, None),
    ],
)
def test_gcs_link_loss_action_follows_nav_dll_act(make_vehicle, action: int, mode) -> None:
    vehicle = make_vehicle(datalink_loss_action=int(action))
    c = vehicle.commander
    c.arm()
    c.takeoff(None)
    vehicle.run_for(4.0)
    c.reposition(*ned_to_geodetic(np.array([20.0, 0.0, -5.0]), *HOME))
    vehicle.run_for(2.0)
    vehicle.health = LINK_LOST
    vehicle.step()
    assert c.mode == (mode or modes.LOITER)
    if action == DataLinkLossAction.HOLD:
        vehicle.run_for(5.0)
        assert np.linalg.norm(vehicle.vel_ned_mps) == 0.0 and vehicle.pos_ned_m[0] < 20.0


def test_ekf_loss_in_flight_lands_and_refuses_other_modes(hovering: IdealVehicle) -> None:
    c = hovering.commander
    fly_to(hovering, (10.0, 0.0, -8.0))
    # WHEN the estimator reports unhealthy
    hovering.health = EKF_BAD
    hovering.step()
    # THEN it lands where it is, says why, and does not let the operator fly on
    assert c.mode == modes.LAND
    assert StatusText(Severity.CRITICAL, "Failsafe: EKF unhealthy, landing") in hovering.events
    refused = c.set_mode(*modes.LOITER)
    assert refused.result == "TEMPORARILY_REJECTED" and "EKF" in refused.reason
    assert c.return_to_launch().result == "TEMPORARILY_REJECTED"
    # AND it lands (the land detector does without the untrusted height) and disarms
    hovering.run_until(lambda: not c.armed, timeout_s=30.0)
    assert hovering.pos_ned_m == pytest.approx([10.0, 0.0, 0.0], abs=1e-6)


def test_sensor_loss_in_flight_lands(hovering: IdealVehicle) -> None:
    c = hovering.commander
    hovering.health = dataclasses.replace(HEALTHY, sensors_present=False)
    hovering.step()
    assert c.mode == modes.LAND
    assert StatusText(Severity.CRITICAL, "Failsafe: sensors lost, landing") in hovering.events


def test_ekf_loss_wins_over_gcs_loss(hovering: IdealVehicle) -> None:
    c = hovering.commander
    fly_to(hovering, (10.0, 0.0, -5.0))
    hovering.health = dataclasses.replace(HEALTHY, ekf_healthy=False, gcs_link_ok=False)
    hovering.step()
    assert c.mode == modes.LAND and "GCS link lost" in hovering.texts()


def test_gcs_loss_during_ekf_landing_keeps_landing(hovering: IdealVehicle) -> None:
    c = hovering.commander
    hovering.health = EKF_BAD
    hovering.step()
    hovering.health = dataclasses.replace(EKF_BAD, gcs_link_ok=False)
    hovering.step()
    assert c.mode == modes.LAND
