"""What QGroundControl asks when it connects is answered by the real autopilot.

A pymavlink ground station (sysid 255, component 190, as QGC) on the GCS link plays QGC's start-up
sequence (its InitialConnectStateMachine and the home-position request) against the running stack:
heartbeat, AUTOPILOT_VERSION by REQUEST_MESSAGE and by the older REQUEST_AUTOPILOT_CAPABILITIES, the
optional requests QGC makes and tolerates refusals of, the full parameter list, HOME_POSITION on
request and as a stream, and the download of the mission, fence and rally point lists.
"""

from __future__ import annotations

import asyncio
import struct
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from autopilot.app import CONFIG_CLASSES
from autopilot.paramspec import specs_of
from flightkit.addresses import parse_link
from flightkit.frames import geodetic_to_ned
from flightkit.transport import MavlinkUdp, mavlink
from gcs.client import MissionItem, connect
from launcher.stack import Stack
from tests.e2e.live import PLANT_HOME, leftover_processes

M = mavlink
pytestmark = [pytest.mark.interop, pytest.mark.timeout(90)]
QGC_SYSID, QGC_COMPID = 255, M.MAV_COMP_ID_MISSIONPLANNER
WAIT_S = 10.0
PROTOCOL_VERSION, COMPONENT_METADATA, AVAILABLE_MODES = 300, 397, 435  # message ids not in pymavlink's common
GROUND_STREAMS = {
    "SYS_STATUS", "ATTITUDE", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT", "GPS_RAW_INT", "VFR_HUD",
    "EXTENDED_SYS_STATE", "HOME_POSITION", "MISSION_CURRENT", "SERVO_OUTPUT_RAW", "HIL_STATE_QUATERNION",
}
Accept = Callable[[M.MAVLink_message], bool]


class Station:
    """QGC's side of the link: a 1 Hz GCS heartbeat and waits for chosen messages from system 1."""

    def __init__(self, link: MavlinkUdp) -> None:
        self.link = link
        self.types_seen: set[str] = set()
        self._heartbeat = asyncio.create_task(self._beat())

    async def _beat(self) -> None:
        while True:
            self.link.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, M.MAV_STATE_ACTIVE)
            await asyncio.sleep(1.0)

    def close(self) -> None:
        self._heartbeat.cancel()
        self.link.close()

    async def wait(
        self, wanted: dict[str, Accept], timeout_s: float = WAIT_S
    ) -> dict[str, M.MAVLink_message]:
        """The first message of each wanted type that its test accepts, in whatever order they come."""
        found: dict[str, M.MAVLink_message] = {}
        deadline = time.monotonic() + timeout_s
        while len(found) < len(wanted):
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise AssertionError(f"no {sorted(set(wanted) - set(found))} within {timeout_s:g} s")
            try:
                msg = await self.link.recv(remaining)
            except TimeoutError:
                continue
            if msg.get_srcSystem() != 1:
                continue
            kind = msg.get_type()
            self.types_seen.add(kind)
            if kind in wanted and kind not in found and wanted[kind](msg):
                found[kind] = msg
        return found

    async def command(self, command: int, *params: float, then: str | None = None) -> M.MAVLink_message:
        """COMMAND_LONG to 1/1; its COMMAND_ACK (to us), after the message ``then`` if one is expected."""
        values = [*params, *[0.0] * (7 - len(params))]
        self.link.mav.command_long_send(1, 1, command, 0, *values)
        wanted: dict[str, Accept] = {"COMMAND_ACK": lambda m: m.command == command and _to_us(m)}
        if then is not None:
            wanted[then] = lambda m: True
        return (await self.wait(wanted))["COMMAND_ACK"]


def _to_us(msg: M.MAVLink_message) -> bool:
    return (msg.target_system, msg.target_component) == (QGC_SYSID, QGC_COMPID)


def wire_value(spec_type: str, value: float) -> float:
    """PARAM_VALUE.param_value for a value: REAL32 as is, INT32 bytewise (the bits of the int32)."""
    if spec_type == "REAL32":
        return struct.unpack("<f", struct.pack("<f", value))[0]
    return struct.unpack("<f", struct.pack("<i", int(value)))[0]


async def download(station: Station, mission_type: int) -> list[M.MAVLink_message]:
    """QGC's download: MISSION_REQUEST_LIST, MISSION_REQUEST_INT for each item, then MISSION_ACK."""
    mav = station.link.mav
    mav.mission_request_list_send(1, 1, mission_type)
    count = (await station.wait({"MISSION_COUNT": lambda m: m.mission_type == mission_type and _to_us(m)}))
    items = []
    for seq in range(count["MISSION_COUNT"].count):
        mav.mission_request_int_send(1, 1, seq, mission_type)
        accept: Accept = lambda m, seq=seq: m.seq == seq and m.mission_type == mission_type  # noqa: E731
        items.append((await station.wait({"MISSION_ITEM_INT": accept}))["MISSION_ITEM_INT"])
    mav.mission_ack_send(1, 1, M.MAV_MISSION_ACCEPTED, mission_type)
    return items


def test_qgroundcontrol_start_up_requests_are_answered(tmp_path: Path) -> None:
    specs = [spec for cls in CONFIG_CLASSES for spec in specs_of(cls)]
    home_lat, home_lon, home_alt = PLANT_HOME
    uploaded = [
        MissionItem.at(M.MAV_CMD_NAV_TAKEOFF, home_lat, home_lon, 5.0),
        MissionItem.at(M.MAV_CMD_NAV_WAYPOINT, home_lat + 1e-4, home_lon, 5.0, (0.0, 0.5, 0.0, 0.0)),
        MissionItem.at(M.MAV_CMD_NAV_LAND, home_lat, home_lon, 0.0),
    ]

    async def scenario() -> None:
        async with Stack(tmp_path, speed=0) as stack:
            async with connect(stack.api_url, timeout_s=30) as api:  # another station's mission is on board
                await api.mission.upload(uploaded)
            link = await MavlinkUdp.open(parse_link(stack.gcs_url), QGC_SYSID, QGC_COMPID)
            station = Station(link)
            try:
                await start_up(station)
            finally:
                station.close()

    async def start_up(station: Station) -> None:
        # the vehicle's heartbeat: a quadrotor, generic autopilot, PX4 custom mode AUTO.LOITER, MAVLink 2
        beat = (await station.wait({"HEARTBEAT": lambda m: m.get_srcComponent() == 1}, 30))["HEARTBEAT"]
        assert (beat.type, beat.autopilot) == (M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_GENERIC)
        assert beat.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        assert beat.custom_mode == (4 << 16 | 3 << 24)
        assert beat.get_msgbuf()[0] == M.PROTOCOL_MARKER_V2

        # AUTOPILOT_VERSION, by REQUEST_MESSAGE and by the command older QGC versions send
        expected_caps = (
            M.MAV_PROTOCOL_CAPABILITY_MISSION_INT | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
            | M.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
        )
        for request in ((M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION),
                        (M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1)):
            station.link.mav.command_long_send(1, 1, *request[:1], 0, request[1], 0, 0, 0, 0, 0, 0)
            got = await station.wait({
                "COMMAND_ACK": lambda m, c=request[0]: m.command == c and _to_us(m),
                "AUTOPILOT_VERSION": lambda m: True,
            })
            assert got["COMMAND_ACK"].result == M.MAV_RESULT_ACCEPTED
            assert got["AUTOPILOT_VERSION"].capabilities & expected_caps == expected_caps

        # what QGC asks next and does without: each gets one COMMAND_ACK, so QGC need not time out
        for message_id in (PROTOCOL_VERSION, COMPONENT_METADATA, AVAILABLE_MODES):
            ack = await station.command(M.MAV_CMD_REQUEST_MESSAGE, message_id)
            assert ack.result in (M.MAV_RESULT_DENIED, M.MAV_RESULT_UNSUPPORTED)
        ack = await station.command(M.MAV_CMD_REQUEST_PROTOCOL_VERSION, 1)
        assert ack.result == M.MAV_RESULT_UNSUPPORTED

        await parameters(station)
        await home_position(station)

        # the mission on board, then empty fence and rally lists, each of its own type
        items = await download(station, M.MAV_MISSION_TYPE_MISSION)
        assert [MissionItem.from_message(m) for m in items] == uploaded
        assert [m.seq for m in items] == [0, 1, 2]
        assert await download(station, M.MAV_MISSION_TYPE_FENCE) == []
        assert await download(station, M.MAV_MISSION_TYPE_RALLY) == []

        assert GROUND_STREAMS <= station.types_seen

    async def parameters(station: Station) -> None:
        """PARAM_REQUEST_LIST; the entries missing after the burst are read by index, as QGC does."""
        station.link.mav.param_request_list_send(1, 1)
        values: dict[int, M.MAVLink_message] = {}
        counts: set[int] = set()
        while True:
            try:
                got = await station.wait({"PARAM_VALUE": lambda m: m.param_index not in values}, 1.0)
            except AssertionError:
                missing = sorted(set(range(len(specs))) - set(values))
                if not missing:
                    break
                for index in missing:
                    station.link.mav.param_request_read_send(1, 1, b"", index)
                continue
            msg = got["PARAM_VALUE"]
            values[msg.param_index] = msg
            counts.add(msg.param_count)
        assert counts == {len(specs)}
        assert sorted(values) == list(range(len(specs)))
        for index, spec in enumerate(specs):
            msg = values[index]
            kind = M.MAV_PARAM_TYPE_INT32 if spec.param_type == "INT32" else M.MAV_PARAM_TYPE_REAL32
            assert (msg.param_id, msg.param_type) == (spec.name, kind)
            assert msg.param_value == wire_value(spec.param_type, spec.default), spec.name

    async def home_position(station: Station) -> None:
        """HOME_POSITION by REQUEST_MESSAGE (refused for now only until home is set), then streamed."""
        while True:
            ack = await station.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_HOME_POSITION)
            if ack.result == M.MAV_RESULT_ACCEPTED:
                break
            assert ack.result == M.MAV_RESULT_TEMPORARILY_REJECTED
            await asyncio.sleep(0.5)
        home = (await station.wait({"HOME_POSITION": lambda m: True}))["HOME_POSITION"]
        ned = geodetic_to_ned(home.latitude * 1e-7, home.longitude * 1e-7, home.altitude * 1e-3, *PLANT_HOME)
        assert np.abs(ned).max() < 2.0  # where the vehicle stands, as the estimate has it
        stamps = [home.time_usec]
        for _ in range(2):
            later: Accept = lambda m, after=stamps[-1]: m.time_usec > after  # noqa: E731
            stamps.append((await station.wait({"HOME_POSITION": later}))["HOME_POSITION"].time_usec)
        assert 1.9e6 <= stamps[2] - stamps[1] <= 2.1e6  # 0.5 Hz in simulated time

    asyncio.run(scenario())
    assert leftover_processes(tmp_path) == []
