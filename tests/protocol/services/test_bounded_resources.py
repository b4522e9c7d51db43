"""What a sender cannot grow or slow down: the command table, refusal texts, parameter saves, and the
streams of other links; the services on real sockets against pymavlink ground stations."""

from __future__ import annotations

import asyncio
import json
import os
import time
from pathlib import Path

import pytest

from autopilot.services.commands import CommandResult, CommandServer
from autopilot.services.links import LinkSet
from autopilot.services.statustext import StatusText
from flightkit.addresses import LinkAddress
from flightkit.transport import mavlink
from gcs.client.statustext import joined_texts
from tests.packets import packed
from tests.protocol.services.harness import GroundStation, Vehicle, connected, run

ARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
ATTITUDE = mavlink.MAVLINK_MSG_ID_ATTITUDE


def command_from(sysid: int, compid: int, command: int, confirmation: int = 0) -> bytes:
    """An unsigned COMMAND_LONG (param1 = 1) from ``sysid``/``compid``."""
    msg = mavlink.MAVLink_command_long_message(1, 1, command, confirmation, 1, 0, 0, 0, 0, 0, 0)
    return packed(msg, None, sysid=sysid, compid=compid)


async def acks(gcs: GroundStation, n: int, timeout_s: float) -> int:
    """Wait until ``n`` COMMAND_ACKs are in the log (or ``timeout_s``); how many there are."""
    deadline = time.monotonic() + timeout_s
    while gcs.count("COMMAND_ACK") < n and time.monotonic() < deadline:
        await asyncio.sleep(0.02)
    return gcs.count("COMMAND_ACK")


def test_senders_with_ever_new_ids_do_not_grow_the_command_table() -> None:
    async def scenario() -> None:
        async with connected() as (vehicle, gcs):
            # WHEN 3000 commands come from 3000 different (system, component, command) senders
            n = 0
            for sysid in range(1, 16):
                for compid in range(200):
                    gcs.link.write(command_from(sysid, compid, mavlink.MAV_CMD_USER_2 + compid % 3))
                    n += 1
                await acks(gcs, n, 2.0)  # a window at a time: the socket buffer holds only so much
            # THEN each is answered, and the answers kept stay few
            assert await acks(gcs, n, 2.0) == n
            assert vehicle.commands.answers_kept <= 256
            # and a retransmission of a recent command is still answered without running it again
            gcs.link.write(command_from(7, 7, ARM))
            gcs.link.write(command_from(7, 7, ARM, confirmation=1))
            assert await acks(gcs, n + 2, 1.0) == n + 2 and vehicle.arm.executions == 1

    run(scenario, timeout_s=60)


def test_answers_kept_for_retransmissions_expire_after_the_window() -> None:
    async def scenario() -> None:
        gcs = await GroundStation.open()
        links = await LinkSet.open([LinkAddress("udpout", "127.0.0.1", gcs.port)])
        now_s = [0.0]
        server = CommandServer(links, StatusText(links), duplicate_window_s=5.0, wall_clock=lambda: now_s[0])
        server.register(ARM, lambda request: CommandResult.accepted())
        try:
            links.send(mavlink.MAVLink_heartbeat_message(2, 8, 0, 0, 4, 3))
            await gcs.wait_connected()
            for sysid in range(1, 51):
                gcs.link.write(command_from(sysid, 1, ARM))
            assert await acks(gcs, 50, 2.0) == 50 and server.answers_kept == 50
            now_s[0] = 6.0  # past the window
            gcs.link.write(command_from(99, 1, ARM))
            assert await acks(gcs, 51, 2.0) == 51 and server.answers_kept == 1
        finally:
            links.close()
            gcs.close()

    run(scenario)


def test_repeated_refusals_are_held_back_and_counted_in_the_next_text() -> None:
    async def scenario() -> None:
        async with connected() as (vehicle, gcs):
            vehicle.arm.allowed = False
            # WHEN the same refused command comes 30 times in a burst
            for sysid in range(1, 31):
                gcs.link.write(command_from(sysid, 1, ARM))
            assert await acks(gcs, 30, 2.0) == 30  # each still gets its ACK
            texts = [t for t in gcs.texts() if "pre-arm" in t]
            # THEN only the first three go out as STATUSTEXT
            assert texts == ["COMPONENT_ARM_DISARM: pre-arm checks failed"] * 3
            # AND the next one after the window says how many were held back
            await asyncio.sleep(1.0)
            gcs.link.write(command_from(99, 1, ARM))
            assert await acks(gcs, 31, 2.0) == 31
            await asyncio.sleep(0.05)
            statustexts = [m for m in gcs.log if m.get_type() == "STATUSTEXT"]
            assert [t for _, t in joined_texts(statustexts) if "pre-arm" in t][-1] == (
                "COMPONENT_ARM_DISARM: pre-arm checks failed (27 more held back)"
            )

    run(scenario)


def test_set_message_interval_changes_the_streams_of_the_asking_link_only() -> None:
    async def scenario() -> None:
        asking, other = await GroundStation.open(), await GroundStation.open()
        vehicle = await Vehicle.start([asking.port, other.port])
        try:
            await asking.wait_connected()
            await other.wait_connected()
            ack = await asking.command_long(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, ATTITUDE, 200_000)  # 5 Hz
            assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED
            since = len(asking.log), len(other.log)
            vehicle.run_streams(2.0)
            await asyncio.sleep(0.1)
            assert abs(asking.count("ATTITUDE", since[0]) - 10) <= 1
            assert abs(other.count("ATTITUDE", since[1]) - 40) <= 1  # still the default 20 Hz
            for gcs, interval_us in ((asking, 200_000), (other, 50_000)):
                await gcs.command_long(mavlink.MAV_CMD_GET_MESSAGE_INTERVAL, ATTITUDE)
                answer = [m for m in gcs.log if m.get_type() == "MESSAGE_INTERVAL"][-1]
                assert answer.interval_us == interval_us
        finally:
            await vehicle.stop()
            asking.close()
            other.close()

    run(scenario)


def test_a_flood_of_param_set_on_a_slow_disk_neither_waits_for_the_disk_nor_writes_each_value(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    real_fsync = os.fsync

    def slow_fsync(fd: int) -> None:  # a disk that takes 50 ms per flush
        time.sleep(0.05)
        real_fsync(fd)

    monkeypatch.setattr(os, "fsync", slow_fsync)

    async def scenario() -> None:
        async with connected(tmp_path) as (vehicle, gcs):
            # WHEN 200 PARAM_SET come in a burst
            started_s = time.monotonic()
            for i in range(200):
                gcs.mav.param_set_send(1, 1, b"NAV_ACC_RAD", 1.0 + i * 0.01, mavlink.MAV_PARAM_TYPE_REAL32)
            while gcs.count("PARAM_VALUE") < 200 and time.monotonic() - started_s < 5.0:
                await asyncio.sleep(0.01)
            echoed_s = time.monotonic() - started_s
            # THEN all are echoed long before 200 flushes could have been made (10 s), the file is
            # written a few times, not 200, and it holds the last value
            assert gcs.count("PARAM_VALUE") == 200 and echoed_s < 1.0, echoed_s
            await asyncio.sleep(1.5)
            assert json.loads((tmp_path / "params.json").read_text())["NAV_ACC_RAD"] == pytest.approx(2.99)
            assert vehicle.params.saves <= 4

    run(scenario)
