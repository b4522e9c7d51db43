"""A small pack hovered until it is low, critical and an emergency: the failsafe acts at each level,
and the pack's numbers reach the ground station in BATTERY_STATUS and SYS_STATUS.

GIVEN the real stack with a 60 mAh pack in the plant (``sitl --battery-capacity-mah 60``: about 36 s
of hover), COM_LOW_BAT_ACT 3 (return at critical, land at emergency), BAT_EMERGEN_THR 3 % and
BATTERY_STATUS at 5 Hz (so the short critical phase is seen), WHEN the vehicle takes off and hovers
10 m north of home, THEN below BAT_LOW_THR (15 %) it warns and keeps holding, below BAT_CRIT_THR
(7 %) it returns, below BAT_EMERGEN_THR it lands where it is, and it disarms on the ground;
BATTERY_STATUS carries the plant's falling voltage, the hover current, the consumed charge and the
charge state of each level; SYS_STATUS carries the same voltage and charge.
"""

from __future__ import annotations

import asyncio
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from flightkit.frames import ned_to_geodetic
from flightkit.transport import mavlink
from gcs.client import MissionItem, Vehicle, connect
from gcs.client.telemetry import Home
from launcher.stack import Stack
from tests.e2e.live import first, leftover_processes

pytestmark = [pytest.mark.e2e, pytest.mark.timeout(150)]
CAPACITY_MAH = 60.0
STEP_S = 60.0
RTL_MODE = 4 << 16 | 5 << 24
LAND_MODE = 4 << 16 | 6 << 24


@dataclass
class Heard:
    """What the ground station hears from take-off to the disarm."""

    texts: list[str] = field(default_factory=list)
    modes: list[int] = field(default_factory=list)
    batteries: list[mavlink.MAVLink_battery_status_message] = field(default_factory=list)
    sys_status: list[mavlink.MAVLink_sys_status_message] = field(default_factory=list)
    text_at_mode: dict[str, int] = field(default_factory=dict)  # text -> the mode heard when it came
    disarmed: bool = False  # a HEARTBEAT said disarmed after one said armed


async def hover_until_disarmed(vehicle: Vehicle, timeout_s: float) -> Heard:
    home: Home = await first(vehicle.telemetry.home(), lambda h: True, STEP_S, "home")
    await first(vehicle.telemetry.health(), lambda h: h.prearm_ok, STEP_S, "pre-arm checks passed")
    await vehicle.params.set("COM_LOW_BAT_ACT", 3)
    await vehicle.params.set("BAT_EMERGEN_THR", 0.03)  # 1.5 s of return between 7 % and 3 %
    await vehicle.commands.set_message_interval(mavlink.MAVLINK_MSG_ID_BATTERY_STATUS, 5.0)
    lat, lon, _ = ned_to_geodetic(np.array([10.0, 0.0, 0.0]), home.lat_deg, home.lon_deg, home.alt_amsl_m)
    await vehicle.mission.upload([
        MissionItem.at(mavlink.MAV_CMD_NAV_TAKEOFF, home.lat_deg, home.lon_deg, 5.0),
        MissionItem.at(mavlink.MAV_CMD_NAV_WAYPOINT, lat, lon, 5.0),
    ])
    heard = Heard()
    armed_seen = False
    deadline = time.monotonic() + timeout_s
    async with asyncio.timeout(timeout_s):
        messages = vehicle.telemetry.messages("STATUSTEXT", "HEARTBEAT", "BATTERY_STATUS", "SYS_STATUS")
        await vehicle.commands.arm()
        await vehicle.commands.start_mission()
        async for msg in messages:
            kind = msg.get_type()
            if kind == "STATUSTEXT":
                heard.texts.append(msg.text)
                heard.text_at_mode[msg.text] = heard.modes[-1] if heard.modes else 0
            elif kind == "BATTERY_STATUS":
                heard.batteries.append(msg)
            elif kind == "SYS_STATUS":
                heard.sys_status.append(msg)
            elif kind == "HEARTBEAT" and msg.get_srcComponent() == 1:
                armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
                if not heard.modes or heard.modes[-1] != msg.custom_mode:
                    heard.modes.append(msg.custom_mode)
                armed_seen |= armed
                if armed_seen and not armed:
                    heard.disarmed = True
                    break
            assert time.monotonic() < deadline
    return heard


def test_a_small_pack_drains_to_low_critical_and_emergency(tmp_path: Path) -> None:
    async def scenario() -> Heard:
        async with Stack(tmp_path, speed=0, sitl_args=["--battery-capacity-mah", str(CAPACITY_MAH)]) as stack:
            async with connect(stack.gcs_url, timeout_s=30) as vehicle:
                return await hover_until_disarmed(vehicle, 120.0)

    heard = asyncio.run(scenario())
    assert leftover_processes(tmp_path) == []

    low = next(t for t in heard.texts if t.startswith("Battery low ("))
    critical = next(t for t in heard.texts if t.startswith("Failsafe: battery critical ("))
    emergency = next(t for t in heard.texts if t.startswith("Failsafe: battery emergency ("))
    # each level once, in order: a warning, a return, a landing; then the disarm
    assert heard.texts.index(low) < heard.texts.index(critical) < heard.texts.index(emergency)
    assert critical.endswith("returning") and emergency.endswith("landing")
    assert heard.text_at_mode[low] not in (RTL_MODE, LAND_MODE)  # a low pack only warns
    assert heard.modes.index(RTL_MODE) < heard.modes.index(LAND_MODE)
    assert heard.disarmed

    # BATTERY_STATUS: the plant's pack, with the autopilot's charge state at each level
    remaining = [b.battery_remaining for b in heard.batteries]
    assert remaining == sorted(remaining, reverse=True) and remaining[0] > 50 and remaining[-1] < 3
    states = [b.charge_state for b in heard.batteries]
    for state in (mavlink.MAV_BATTERY_CHARGE_STATE_OK, mavlink.MAV_BATTERY_CHARGE_STATE_LOW,
                  mavlink.MAV_BATTERY_CHARGE_STATE_CRITICAL, mavlink.MAV_BATTERY_CHARGE_STATE_EMERGENCY):
        assert state in states
    assert states == sorted(states)
    volts = [sum(v for v in b.voltages if v != 65535) / 1000 for b in heard.batteries]
    assert 12.0 < volts[0] <= 12.6 and 9.5 < volts[-1] < 11.2 and volts[-1] < volts[0]
    hovering = [b.current_battery / 100 for b in heard.batteries if 20 < b.battery_remaining < 80]
    assert hovering and all(5.0 < amps < 7.5 for amps in hovering)  # ~70 W at 11-12 V
    assert heard.batteries[-1].current_consumed >= 0.97 * CAPACITY_MAH
    # SYS_STATUS: the same pack (voltage mV, remaining %), battery present
    status = heard.sys_status[-1]
    assert status.onboard_control_sensors_present & mavlink.MAV_SYS_STATUS_SENSOR_BATTERY
    assert 9500 < status.voltage_battery < 11200 and 0 <= status.battery_remaining < 3
