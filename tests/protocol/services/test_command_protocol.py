"""The command protocol and the stream commands against a pymavlink ground station on real sockets."""

from __future__ import annotations

import asyncio

import pytest

from flightkit.transport import mavlink
from tests.protocol.services.harness import GCS_COMPID, GCS_SYSID, GroundStation, Vehicle, connected, run

ARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
ATTITUDE = mavlink.MAVLINK_MSG_ID_ATTITUDE


def test_supported_command_is_executed_and_acked_to_its_sender() -> None:
    async def scenario() -> None:
        async with connected() as (vehicle, gcs):
            ack = await gcs.command_long(ARM, 1)
            assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED
            assert (ack.target_system, ack.target_component) == (GCS_SYSID, GCS_COMPID)
            assert vehicle.arm.armed and vehicle.arm.executions == 1

    run(scenario)


def test_unsupported_command_is_unsupported() -> None:
    async def scenario() -> None:
        async with connected() as (vehicle, gcs):
            ack = await gcs.command_long(mavlink.MAV_CMD_DO_SET_SERVO, 1, 1500)
            assert ack is not None and ack.result == mavlink.MAV_RESULT_UNSUPPORTED

    run(scenario)


def test_retransmission_with_higher_confirmation_is_answered_again_but_not_executed_twice() -> None:
    async def scenario() -> None:
        async with connected() as (vehicle, gcs):
            first = await gcs.command_long(ARM, 1, confirmation=0)
            second = await gcs.command_long(ARM, 1, confirmation=1)
            third = await gcs.command_long(ARM, 1, confirmation=2)
            assert [a.result for a in (first, second, third)] == [mavlink.MAV_RESULT_ACCEPTED] * 3
            assert vehicle.arm.executions == 1

            again = await gcs.command_long(ARM, 0, confirmation=0)  # a new command: executed
            assert again is not None and again.result == mavlink.MAV_RESULT_ACCEPTED
            assert vehicle.arm.executions == 2 and not vehicle.arm.armed

    run(scenario)


def test_exactly_one_ack_per_command() -> None:
    async def scenario() -> None:
        async with connected() as (vehicle, gcs):
            since = len(gcs.log)
            for confirmation in range(3):
                await gcs.command_long(ARM, 1, confirmation=confirmation)
            await gcs.command_long(mavlink.MAV_CMD_DO_SET_SERVO)
            assert gcs.count("COMMAND_ACK", since) == 4

    run(scenario)


def test_refusal_reason_goes_out_as_statustext() -> None:
    async def scenario() -> None:
        async with connected() as (vehicle, gcs):
            vehicle.arm.allowed = False
            since = len(gcs.log)
            ack = await gcs.command_long(ARM, 1)
            assert ack is not None and ack.result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED
            texts = [m.text for m in gcs.log[since:] if m.get_type() == "STATUSTEXT"]
            assert texts == ["COMPONENT_ARM_DISARM: pre-arm checks failed"]
            assert not vehicle.arm.armed

    run(scenario)


def test_handler_exception_is_failed_and_counted_and_the_server_keeps_working() -> None:
    async def scenario() -> None:
        async with connected() as (vehicle, gcs):
            ack = await gcs.command_long(mavlink.MAV_CMD_USER_1)
            assert ack is not None and ack.result == mavlink.MAV_RESULT_FAILED
            assert vehicle.commands.handler_errors == 1
            ack = await gcs.command_long(ARM, 1)
            assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED

    run(scenario)


def test_command_int_position_is_degE7() -> None:
    async def scenario() -> None:
        async with connected() as (vehicle, gcs):
            gcs.mav.command_int_send(
                1,
                1,
                mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                mavlink.MAV_CMD_DO_REPOSITION,
                0,
                0,
                -1.0,
                0.0,
                0.0,
                float("nan"),
                473977420,
                85455940,
                7.5,
            )
            ack = await gcs.expect("COMMAND_ACK")
            assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED
            assert (ack.target_system, ack.target_component) == (GCS_SYSID, GCS_COMPID)
            lat, lon, alt = vehicle.reposition.targets[-1]
            assert lat == pytest.approx(47.397742, abs=1e-9) and lon == pytest.approx(8.545594, abs=1e-9)
            assert alt == 7.5

    run(scenario)


async def _count_after(vehicle: Vehicle, gcs: GroundStation, duration_s: float) -> int:
    """ATTITUDE messages received while the vehicle runs ``duration_s`` of simulated time."""
    since = len(gcs.log)
    vehicle.run_streams(duration_s)
    await asyncio.sleep(0.1)  # let the datagrams arrive
    return gcs.count("ATTITUDE", since)


def test_set_message_interval_changes_the_rate_on_simulated_time() -> None:
    async def scenario() -> None:
        async with connected() as (vehicle, gcs):
            assert abs(await _count_after(vehicle, gcs, 2.0) - 40) <= 1  # default 20 Hz (window edges: +-1)

            ack = await gcs.command_long(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, ATTITUDE, 200_000)  # 5 Hz
            assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED
            assert vehicle.streams.rate_hz(ATTITUDE, vehicle.links.links[0]) == 5.0
            assert abs(await _count_after(vehicle, gcs, 2.0) - 10) <= 1

            await gcs.command_long(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, ATTITUDE, -1)
            assert await _count_after(vehicle, gcs, 2.0) == 0

            await gcs.command_long(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, ATTITUDE, 0)
            assert abs(await _count_after(vehicle, gcs, 2.0) - 40) <= 1

            gcs.mav.command_long_send(
                1, 1, mavlink.MAV_CMD_GET_MESSAGE_INTERVAL, 0, ATTITUDE, 0, 0, 0, 0, 0, 0
            )
            interval = await gcs.expect("MESSAGE_INTERVAL")
            assert interval is not None and interval.interval_us == 50_000

            ack = await gcs.command_long(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 12345, 100_000)
            assert ack is not None and ack.result == mavlink.MAV_RESULT_DENIED

    run(scenario)


def test_request_message_sends_one_now() -> None:
    async def scenario() -> None:
        async with connected() as (vehicle, gcs):
            ack = await gcs.command_long(
                mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION
            )
            version = await gcs.expect("AUTOPILOT_VERSION")
            assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED
            assert version is not None
            for bit in ("MISSION_INT", "COMMAND_INT", "MAVLINK2", "PARAM_ENCODE_BYTEWISE"):
                assert version.capabilities & getattr(mavlink, f"MAV_PROTOCOL_CAPABILITY_{bit}"), bit
            assert not version.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST

            ack = await gcs.command_long(mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1)
            assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED
            assert await gcs.expect("AUTOPILOT_VERSION") is not None

            ack = await gcs.command_long(
                mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_HOME_POSITION
            )
            assert ack is not None and ack.result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED  # no home yet
            ack = await gcs.command_long(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_DEBUG)
            assert ack is not None and ack.result == mavlink.MAV_RESULT_DENIED

    run(scenario)
