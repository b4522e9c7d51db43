"""PX4 custom-mode encoding, DO_SET_MODE decoding, the pre-arm checks and the automatic disarm's timing."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as mavlink

from autopilot.navigation import modes
from autopilot.navigation.arming import AutoDisarm, VehicleHealth, prearm_failures
from autopilot.navigation.modes import FlightMode, decode_custom_mode, decode_set_mode, encode_custom_mode

CUSTOM = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED


def test_custom_mode_is_px4s_encoding() -> None:
    assert encode_custom_mode(4, 4) == 0x0404_0000  # AUTO.MISSION
    assert modes.POSCTL.custom_mode == 3 << 16
    assert modes.LOITER.custom_mode == (4 << 16) | (3 << 24)
    assert modes.RTL.custom_mode == (4 << 16) | (5 << 24)
    assert modes.OFFBOARD.custom_mode == 6 << 16


@pytest.mark.parametrize("mode", sorted(modes.SUPPORTED_MODES))
def test_custom_mode_round_trips(mode: FlightMode) -> None:
    assert decode_custom_mode(mode.custom_mode) == mode


@pytest.mark.parametrize(
    ("params", "expected"),
    [
        ((CUSTOM, 4.0, 4.0), modes.MISSION),
        ((CUSTOM | mavlink.MAV_MODE_FLAG_SAFETY_ARMED, 4.0, 3.0), modes.LOITER),  # as MAVSDK sends Hold
        ((CUSTOM, 4.0, 5.0), modes.RTL),
        ((CUSTOM, 4.0, 6.0), modes.LAND),
        ((CUSTOM, 4.0, 2.0), modes.TAKEOFF),
        ((CUSTOM, 3.0, 0.0), modes.POSCTL),
        ((CUSTOM, 3.0, math.nan), modes.POSCTL),
        ((1.0, 6.0, 0.0), modes.OFFBOARD),  # as MAVSDK sends Offboard before a takeoff or a go-to
    ],
)
def test_do_set_mode_decodes_main_and_sub_mode(
    params: tuple[float, float, float], expected: FlightMode
) -> None:
    assert decode_set_mode(*params) == expected


@pytest.mark.parametrize(
    "params",
    [
        (0.0, 4.0, 4.0),
        (mavlink.MAV_MODE_FLAG_SAFETY_ARMED, 4.0, 4.0),
        (CUSTOM, 4.5, 4.0),
        (CUSTOM, math.nan, 0.0),
        (CUSTOM, 4.0, 300.0),
        (math.nan, 4.0, 4.0),
    ],
)
def test_do_set_mode_without_a_custom_mode_is_refused_with_a_reason(
    params: tuple[float, float, float],
) -> None:
    with pytest.raises(ValueError, match=r"\w+"):
        decode_set_mode(*params)


def test_mode_names() -> None:
    assert modes.MISSION.name == "AUTO.MISSION" and modes.POSCTL.name == "POSCTL"
    assert FlightMode(1, 0).name == "MANUAL" and FlightMode(42, 0).name == "mode 42.0"


def test_prearm_checks_name_every_failing_check() -> None:
    healthy = VehicleHealth(ekf_healthy=True, gps_fix_ok=True, sensors_present=True, gcs_link_ok=False)
    assert prearm_failures(healthy, home_set=True) == []  # the GCS link is not a pre-arm check
    broken = VehicleHealth(ekf_healthy=False, gps_fix_ok=False, sensors_present=False, gcs_link_ok=True)
    reasons = prearm_failures(broken, home_set=False)
    assert reasons == ["sensors missing", "no 3D GPS fix", "EKF not healthy", "home position not set"]


LAND_S, PREFLIGHT_S = 2.0, 10.0  # COM_DISARM_LAND, COM_DISARM_PRFLT


def idle_until_disarm(auto: AutoDisarm, start_s: float, land_s: float = LAND_S) -> tuple[float, str] | None:
    """Feed 50 Hz updates idle on the ground from ``start_s`` for 30 s: (time, reason) of the disarm."""
    for k in range(1500):
        t_s = start_s + k * 0.02
        if why := auto.update(t_s, True, land_s, PREFLIGHT_S):
            return t_s, why
    return None


def test_armed_and_never_flown_disarms_com_disarm_prflt_after_it_stands_idle() -> None:
    # GIVEN a vehicle just armed WHEN it stands idle on the ground from 3 s on
    auto = AutoDisarm()
    auto.armed()
    # THEN it disarms COM_DISARM_PRFLT later, for "no takeoff"
    assert idle_until_disarm(auto, 3.0) == (pytest.approx(3.0 + PREFLIGHT_S), "no takeoff")


def test_after_a_flight_disarms_com_disarm_land_after_touchdown() -> None:
    auto = AutoDisarm()
    auto.armed()
    assert auto.update(0.0, False, LAND_S, PREFLIGHT_S) is None  # climbing
    auto.lifted_off()
    assert idle_until_disarm(auto, 40.0) == (pytest.approx(40.0 + LAND_S), "landed")
    auto.armed()  # a new arming forgets the flight
    assert idle_until_disarm(auto, 60.0) == (pytest.approx(60.0 + PREFLIGHT_S), "no takeoff")


def test_leaving_idle_restarts_the_count_and_a_negative_delay_never_disarms() -> None:
    auto = AutoDisarm()
    auto.armed()
    assert auto.update(0.0, True, LAND_S, PREFLIGHT_S) is None
    assert auto.update(9.0, False, LAND_S, PREFLIGHT_S) is None  # a launch is pending or under way
    assert auto.update(10.0, True, LAND_S, PREFLIGHT_S) is None  # counted from 10 s now, not 0 s
    assert auto.update(19.98, True, LAND_S, PREFLIGHT_S) is None
    assert auto.update(20.0, True, LAND_S, PREFLIGHT_S) == "no takeoff"
    auto.lifted_off()
    assert idle_until_disarm(auto, 30.0, land_s=-1.0) is None
