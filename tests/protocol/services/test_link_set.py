"""The LinkSet: addressing, broadcast and reply over two links, bad input, ground-station heartbeats."""

from __future__ import annotations

import asyncio
import math
import socket

from flightkit.transport import mavlink
from tests.protocol.services.harness import GroundStation, Vehicle, connected, run, value_of


def test_messages_for_another_system_are_ignored() -> None:
    async def scenario() -> None:
        async with connected() as (vehicle, gcs):
            since = len(gcs.log)
            gcs.mav.param_set_send(2, 1, b"CTRL_TYPE", 0.0, mavlink.MAV_PARAM_TYPE_INT32)
            gcs.mav.command_long_send(2, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
            gcs.mav.mission_clear_all_send(2, 1, mavlink.MAV_MISSION_TYPE_MISSION)
            await asyncio.sleep(0.2)
            assert [m.get_type() for m in gcs.log[since:] if m.get_type() != "HEARTBEAT"] == []
            assert vehicle.params.get("CTRL_TYPE") == 1 and vehicle.arm.executions == 0

            ack = await gcs.command_long(
                mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, target_system=0
            )  # broadcast
            assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED

    run(scenario)


def test_garbage_datagrams_are_counted_and_do_not_disturb_the_services() -> None:
    async def scenario() -> None:
        async with connected() as (vehicle, gcs):
            valid = mavlink.MAVLink_param_request_read_message(1, 1, b"CTRL_TYPE", -1).pack(
                mavlink.MAVLink(None)
            )
            garbage = [
                b"hello",
                b"\xfd\x09\x00\x00",
                valid[:-3],
                valid[:-1] + bytes([valid[-1] ^ 0xFF]),
                bytes(300),
            ]
            port = vehicle.links.links[0].local_port
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
                for datagram in garbage:
                    sock.sendto(datagram, ("127.0.0.1", port))
            reply = await gcs.param_read("CTRL_TYPE")

            stats = vehicle.links.stats
            assert stats.malformed_dropped == len(garbage)
            assert 0.0 < stats.drop_rate < 1.0
            assert reply is not None and value_of(reply) == 1.0

    run(scenario)


def test_a_failing_handler_is_counted_and_the_other_handlers_still_run() -> None:
    async def scenario() -> None:
        async with connected() as (vehicle, gcs):
            seen: list[str] = []

            def broken(msg: mavlink.MAVLink_message, link: object) -> None:
                raise ValueError("bad input")

            vehicle.links.subscribe("TIMESYNC", broken)
            vehicle.links.subscribe("TIMESYNC", lambda msg, link: seen.append(msg.get_type()))
            for _ in range(3):
                gcs.mav.timesync_send(0, 123)
            reply = await gcs.param_read("CTRL_TYPE")

            assert vehicle.links.handler_errors == 3
            assert seen == ["TIMESYNC"] * 3
            assert reply is not None

    run(scenario)


def test_broadcast_reaches_every_link_and_replies_only_the_asker() -> None:
    async def scenario() -> None:
        gcs, api = await GroundStation.open(), await GroundStation.open()
        vehicle = await Vehicle.start([gcs.port, api.port])
        try:
            await gcs.wait_connected()
            await api.wait_connected()
            api_since = len(api.log)

            echo = await gcs.param_set("NAV_ACC_RAD", 3.0)
            ack = await gcs.command_long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            await asyncio.sleep(0.05)

            assert echo is not None and ack is not None
            api_types = [m.get_type() for m in api.log[api_since:]]
            assert "PARAM_VALUE" in api_types  # a change is broadcast
            assert "COMMAND_ACK" not in api_types  # an answer is not
        finally:
            await vehicle.stop()
            gcs.close()
            api.close()

    run(scenario)


def test_ground_station_heartbeat_age_per_link() -> None:
    async def scenario() -> None:
        async with connected() as (vehicle, gcs):
            link = vehicle.links.links[0]
            gcs.mav.heartbeat_send(
                mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0
            )
            await asyncio.sleep(0.05)
            assert vehicle.links.gcs_heartbeat_s(link) is None  # not a ground station
            assert math.isinf(vehicle.links.gcs_heartbeat_age_s())

            gcs.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            await asyncio.sleep(0.05)
            assert vehicle.links.gcs_heartbeat_s(link) is not None
            assert 0.0 <= vehicle.links.gcs_heartbeat_age_s() < 0.5

            await asyncio.sleep(0.3)
            assert vehicle.links.gcs_heartbeat_age_s() >= 0.3

    run(scenario)
