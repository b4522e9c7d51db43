"""Losing the ground station in flight: the vehicle returns home, lands and disarms, shown on truth.

GIVEN the real stack with a ground station (the project's client) that flew the vehicle 15 m north of
home and left it holding there, WHEN the ground station goes silent (no more GCS heartbeats),
THEN after COM_DL_LOSS_T (wall seconds) the autopilot announces the failsafe, switches to AUTO.RTL,
and the plant's true position (HIL_STATE_QUATERNION, relayed) climbs to the return altitude, comes
back over home, descends to the ground, and the vehicle disarms. The ground station coming back
during the return is announced and changes nothing: the vehicle goes on returning.
"""

from __future__ import annotations

import asyncio
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from flightkit.addresses import parse_link
from flightkit.frames import ned_to_geodetic
from flightkit.home import Home
from flightkit.transport import MavlinkUdp, mavlink
from gcs.client import MissionItem, Vehicle, connect
from launcher.stack import Stack
from tests.e2e.live import first, leftover_processes, truth_ned_m

pytestmark = [pytest.mark.e2e, pytest.mark.timeout(120)]
LOSS_S = 2.0  # COM_DL_LOSS_T for this test (default 5)
AWAY_N_M, ALT_M = 15.0, 5.0
RTL_RETURN_ALT_M = 10.0
RTL_CUSTOM_MODE = 4 << 16 | 5 << 24  # AUTO.RTL in PX4's encoding
STEP_S = 60.0
FAILSAFE_TEXT = "Failsafe: GCS link lost, returning"


@dataclass
class Observed:
    """What a listener on the GCS link hears after the ground station went away."""

    truth_ned_m: list[np.ndarray] = field(default_factory=list)
    texts: list[tuple[float, str]] = field(default_factory=list)  # (wall s since silence, text)
    modes: list[tuple[float, int]] = field(default_factory=list)  # (wall s since silence, custom_mode)
    armed: bool = True
    landed_state: int = mavlink.MAV_LANDED_STATE_UNDEFINED


async def fly_away(vehicle: Vehicle) -> np.ndarray:
    """Take off, fly AWAY_N_M north and hold there; the true position on the ground before take-off."""
    home: Home = await first(vehicle.telemetry.home(), lambda h: True, STEP_S, "home")
    await first(vehicle.telemetry.health(), lambda h: h.prearm_ok, STEP_S, "pre-arm checks passed")
    ground = truth_ned_m(vehicle.connection.latest["HIL_STATE_QUATERNION"])
    assert (await vehicle.params.set("COM_DL_LOSS_T", LOSS_S)).value == LOSS_S
    lat, lon, _ = ned_to_geodetic(np.array([AWAY_N_M, 0.0, 0.0]), home.lat_deg, home.lon_deg, home.alt_amsl_m)
    await vehicle.mission.upload([
        MissionItem.at(mavlink.MAV_CMD_NAV_TAKEOFF, home.lat_deg, home.lon_deg, ALT_M),
        MissionItem.at(mavlink.MAV_CMD_NAV_WAYPOINT, lat, lon, ALT_M),
    ])
    await vehicle.commands.arm()
    await vehicle.commands.start_mission()
    await first(
        vehicle.telemetry.mission_progress(), lambda p: p.state == mavlink.MISSION_STATE_COMPLETE,
        STEP_S, "the mission to complete",
    )
    return ground


async def listen(url: str, until_s: float) -> Observed:
    """Hear the vehicle on ``url``, silent until the failsafe, then with a GCS heartbeat every second
    (the ground station is back), until the vehicle disarmed on the ground."""
    seen = Observed()
    link = await MavlinkUdp.open(parse_link(url), 255, 190)
    silent_since = time.monotonic()
    next_heartbeat_s = math.inf
    try:
        while seen.armed or seen.landed_state != mavlink.MAV_LANDED_STATE_ON_GROUND:
            now_s = time.monotonic() - silent_since
            if now_s > until_s:
                raise AssertionError(f"not disarmed on the ground {until_s:g} s after the link loss: {seen}")
            if now_s >= next_heartbeat_s:
                link.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
                next_heartbeat_s += 1.0
            try:
                msg = await link.recv(0.2)
            except TimeoutError:
                continue
            kind = msg.get_type()
            if kind == "HIL_STATE_QUATERNION":
                seen.truth_ned_m.append(truth_ned_m(msg))
            elif kind == "STATUSTEXT":
                seen.texts.append((now_s, msg.text))
                if msg.text == FAILSAFE_TEXT:
                    next_heartbeat_s = now_s + 1.0
            elif kind == "HEARTBEAT" and msg.get_srcComponent() == 1:
                seen.armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
                if not seen.modes or seen.modes[-1][1] != msg.custom_mode:
                    seen.modes.append((now_s, msg.custom_mode))
            elif kind == "EXTENDED_SYS_STATE":
                seen.landed_state = msg.landed_state
    finally:
        link.close()
    return seen


def test_gcs_link_loss_in_flight_returns_lands_and_disarms(tmp_path: Path) -> None:
    async def scenario() -> tuple[np.ndarray, np.ndarray, Observed]:
        async with Stack(tmp_path, speed=0) as stack:
            async with connect(stack.gcs_url, timeout_s=30) as vehicle:
                ground = await fly_away(vehicle)
                away = truth_ned_m(vehicle.connection.latest["HIL_STATE_QUATERNION"])
            # the ground station is gone: its last heartbeat was at most 1 s ago
            await asyncio.sleep(0)  # asyncio releases the closed socket's port on the next loop turn
            return ground, away, await listen(stack.gcs_url, STEP_S)

    ground, away, seen = asyncio.run(scenario())
    assert leftover_processes(tmp_path) == []

    # the vehicle was holding 15 m north at 5 m when the link went
    assert abs(away[0] - ground[0] - AWAY_N_M) < 1.0 and abs(away[2] - ground[2] + ALT_M) < 0.5
    # the failsafe came after COM_DL_LOSS_T, announced, and switched to RTL
    texts = [text for _, text in seen.texts]
    assert FAILSAFE_TEXT in texts, texts
    failsafe_s = seen.texts[texts.index(FAILSAFE_TEXT)][0]
    assert LOSS_S - 1.2 <= failsafe_s <= LOSS_S + 1.5
    # the link came back during the return: announced, and the vehicle stayed in RTL to the end
    assert "GCS link regained" in texts[texts.index(FAILSAFE_TEXT):]
    rtl_from = [mode for _, mode in seen.modes].index(RTL_CUSTOM_MODE)
    assert {mode for _, mode in seen.modes[rtl_from:]} == {RTL_CUSTOM_MODE}, seen.modes
    # truth: up to the return altitude, back over home, down to the ground it took off from; disarmed
    path = np.array(seen.truth_ned_m) - ground
    assert -path[:, 2].min() > RTL_RETURN_ALT_M - 0.5
    end = path[-1]
    assert math.hypot(end[0], end[1]) < 1.0, end
    assert abs(end[2]) < 0.1, end
    assert not seen.armed
    assert seen.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND
    # PLANT_HOME is where the plant put the vehicle
    assert np.abs(ground[:2]).max() < 0.01
