"""PX4 custom-mode encoding, DO_SET_MODE decoding and the pre-arm checks."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as mavlink

from autopilot.navigation import modes
from autopilot.navigation.arming import VehicleHealth, prearm_failures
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
