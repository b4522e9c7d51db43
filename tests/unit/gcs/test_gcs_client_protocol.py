"""Protocol tests of the client library against a real MAVLink peer on a UDP socket (127.0.0.1).

The peer (gcs_vehicle_peer.VehiclePeer) answers each protocol as the MAVLink spec says a vehicle does,
and can lose or refuse chosen messages; flying is left to the end-to-end tests.
"""

from __future__ import annotations

import asyncio
from collections.abc import Awaitable, Callable
from typing import Any

import pytest

from flightkit.addresses import LinkAddress
from flightkit.transport import mavlink
from gcs.client import (
    CommandDeniedError,
    GcsTimeoutError,
    LinkLostError,
    MissionItem,
    MissionRefusedError,
    NoVehicleError,
    ParamError,
    Vehicle,
)
from tests.unit.gcs.gcs_vehicle_peer import VehiclePeer

pytestmark = pytest.mark.timeout(30)

HOME = (47.397742, 8.545594)


def square_mission() -> list[MissionItem]:
    lat, lon = HOME
    return [
        MissionItem.at(mavlink.MAV_CMD_NAV_TAKEOFF, lat, lon, 5.0),
        MissionItem(mavlink.MAV_CMD_DO_CHANGE_SPEED, mavlink.MAV_FRAME_MISSION, (1.0, 2.0, -1.0, 0.0)),
        MissionItem.at(mavlink.MAV_CMD_NAV_WAYPOINT, lat + 9e-5, lon, 5.0),
        MissionItem.at(mavlink.MAV_CMD_NAV_LAND, lat, lon, 0.0),
    ]


def run(
    body: Callable[[Vehicle, VehiclePeer], Awaitable[Any]], link_timeout_s: float = 5.0, **peer: Any
) -> Any:
    """Connect a client to a fresh peer, with short protocol timeouts, and run ``body``."""

    async def scenario() -> Any:
        vehicle = await Vehicle.open("udpin:127.0.0.1:0", link_timeout_s=link_timeout_s)
        address = LinkAddress("udpout", "127.0.0.1", vehicle.connection.link.local_port)
        vehicle_peer = VehiclePeer(address, **peer)
        await vehicle_peer.start()
        try:
            await vehicle.wait_heartbeat(2.0)
            vehicle.mission.timeout_s = vehicle.commands.timeout_s = vehicle.params.timeout_s = 0.2
            return await body(vehicle, vehicle_peer)
        finally:
            await vehicle_peer.stop()
            await vehicle.close()

    return asyncio.run(scenario())


def test_connect_hears_the_vehicle_and_sends_a_gcs_heartbeat_every_second() -> None:
    async def body(vehicle: Vehicle, peer: VehiclePeer) -> None:
        assert vehicle.connection.target == (1, 1)

        def beats() -> int:
            return sum(m.type == mavlink.MAV_TYPE_GCS for m in peer.of_type("HEARTBEAT"))

        await asyncio.sleep(0.2)
        assert beats() == 1  # at once when the vehicle is heard: a command shorter than a second counts
        await asyncio.sleep(2.3)
        assert beats() == 3  # then one per wall-clock second

    run(body)


def test_no_vehicle_is_a_typed_error_naming_the_link() -> None:
    async def scenario() -> None:
        vehicle = await Vehicle.open("udpin:127.0.0.1:0")
        try:
            with pytest.raises(NoVehicleError, match="no vehicle heard on udpin:127.0.0.1:0"):
                await vehicle.wait_heartbeat(0.3)
        finally:
            await vehicle.close()

    asyncio.run(scenario())


def test_mission_upload_then_download_gives_the_same_items() -> None:
    async def body(vehicle: Vehicle, peer: VehiclePeer) -> list[MissionItem]:
        await vehicle.mission.upload(square_mission())
        assert [m.command for m in peer.mission] == [22, 178, 16, 21]
        assert all(m.mission_type == 0 for m in peer.mission)
        return await vehicle.mission.download()

    assert run(body) == square_mission()


def test_mission_upload_recovers_lost_count_and_lost_item_by_resending() -> None:
    async def body(vehicle: Vehicle, peer: VehiclePeer) -> None:
        await vehicle.mission.upload(square_mission())
        assert len(peer.of_type("MISSION_COUNT")) == 2
        assert len(peer.mission) == 4

    run(body, drop_first={"MISSION_COUNT": 1, "MISSION_ITEM_INT": 1})


def test_mission_upload_refusal_carries_the_vehicles_code() -> None:
    async def body(vehicle: Vehicle, peer: VehiclePeer) -> None:
        with pytest.raises(MissionRefusedError, match="MAV_MISSION_INVALID_PARAM4") as refused:
            await vehicle.mission.upload(square_mission())
        assert (refused.value.code, refused.value.item) == (mavlink.MAV_MISSION_INVALID_PARAM4, 2)

    run(body, refuse_item=(2, mavlink.MAV_MISSION_INVALID_PARAM4))


def test_mission_upload_gives_up_with_a_timeout_when_nobody_answers() -> None:
    async def body(vehicle: Vehicle, peer: VehiclePeer) -> None:
        vehicle.mission.retries = 2
        with pytest.raises(GcsTimeoutError, match="mission upload: no answer after 3 tries"):
            await vehicle.mission.upload(square_mission())

    run(body, drop_first={"MISSION_COUNT": 99})


def test_mission_download_recovers_lost_requests_and_clear_empties_it() -> None:
    async def body(vehicle: Vehicle, peer: VehiclePeer) -> tuple[list[MissionItem], list[MissionItem]]:
        await vehicle.mission.upload(square_mission())
        peer.drop_first = {"MISSION_REQUEST_LIST": 1, "MISSION_REQUEST_INT": 1}
        before = await vehicle.mission.download()
        await vehicle.mission.clear()
        return before, await vehicle.mission.download()

    before, after = run(body)
    assert before == square_mission()
    assert after == []


def test_denied_command_carries_result_and_statustext_reason() -> None:
    async def body(vehicle: Vehicle, peer: VehiclePeer) -> None:
        with pytest.raises(CommandDeniedError) as denied:
            await vehicle.commands.arm()
        assert denied.value.result_name == "MAV_RESULT_DENIED"
        assert denied.value.reason == "Arming denied: GPS fix too weak"
        assert str(denied.value) == (
            "MAV_CMD_COMPONENT_ARM_DISARM refused: MAV_RESULT_DENIED: Arming denied: GPS fix too weak"
        )

    run(body, deny={400: (mavlink.MAV_RESULT_DENIED, "Arming denied: GPS fix too weak")})


@pytest.mark.parametrize("chunks_before_ack", [None, 1, 0], ids=["before the ACK", "split by it", "after it"])
def test_a_denial_reason_longer_than_one_statustext_arrives_whole(chunks_before_ack: int | None) -> None:
    reason = "Arming denied: sensors missing; no 3D GPS fix; EKF not healthy; home position not set"

    async def body(vehicle: Vehicle, peer: VehiclePeer) -> None:
        with pytest.raises(CommandDeniedError) as denied:
            await vehicle.commands.arm()
        assert denied.value.reason == reason

    run(body, deny={400: (mavlink.MAV_RESULT_DENIED, reason)}, chunks_before_ack=chunks_before_ack)


def test_command_retries_increment_confirmation_until_acknowledged() -> None:
    async def body(vehicle: Vehicle, peer: VehiclePeer) -> None:
        await vehicle.commands.start_mission()
        assert [m.confirmation for m in peer.of_type("COMMAND_LONG")] == [0, 1, 2]

    run(body, drop_first={"COMMAND_LONG": 2})


def test_command_without_ack_times_out_after_its_retries() -> None:
    async def body(vehicle: Vehicle, peer: VehiclePeer) -> None:
        with pytest.raises(GcsTimeoutError, match="no COMMAND_ACK for MAV_CMD_NAV_LAND after 4 tries"):
            await vehicle.commands.land()

    run(body, drop_first={"COMMAND_LONG": 99})


@pytest.mark.parametrize("bytewise", [False, True])
def test_param_set_is_verified_for_real_and_integer_params(bytewise: bool) -> None:
    async def body(vehicle: Vehicle, peer: VehiclePeer) -> None:
        assert (await vehicle.params.get("CTRL_TYPE")).value == 1
        assert (await vehicle.params.set("CTRL_TYPE", 0)).value == 0
        assert peer.params["CTRL_TYPE"].value == 0
        assert (await vehicle.params.set("NAV_ACC_RAD", 0.5)).value == 0.5
        with pytest.raises(ParamError, match="NAV_ACC_RAD: vehicle kept 0.5, refused 50"):
            await vehicle.params.set("NAV_ACC_RAD", 50)

    run(body, bytewise_params=bytewise)


def test_param_list_recovers_a_lost_request_and_unknown_names_are_errors() -> None:
    async def body(vehicle: Vehicle, peer: VehiclePeer) -> None:
        params = await vehicle.params.list_all()
        assert [p.name for p in params] == ["CTRL_TYPE", "NAV_ACC_RAD", "MPC_XY_P"]
        assert params[2].value == pytest.approx(0.95)
        with pytest.raises(ParamError, match="parameter NO_SUCH not found"):
            await vehicle.params.get("NO_SUCH")
        before = len(peer.of_type("PARAM_REQUEST_READ"))
        with pytest.raises(ParamError, match="longer than MAVLink's 16 characters"):
            await vehicle.params.set("SEVENTEEN_LETTERS", 1.0)
        assert len(peer.of_type("PARAM_REQUEST_READ")) == before  # nothing sent

    run(body, drop_first={"PARAM_REQUEST_LIST": 1})


def test_stream_raises_link_lost_when_heartbeats_stop_and_unsubscribes() -> None:
    async def body(vehicle: Vehicle, peer: VehiclePeer) -> None:
        peer.sending_heartbeats = False
        stream = vehicle.telemetry.status()
        with pytest.raises(LinkLostError, match="link lost: no heartbeat from system 1 for 0.3 s"):
            async for _ in stream:
                pass
        assert not vehicle.connection._subscriptions

    run(body, link_timeout_s=0.3)


def test_an_outer_timeout_ends_a_loop_of_short_reads_while_messages_keep_coming() -> None:
    # fly-square reads its inbox 0.1 s at a time inside the flight's --timeout; on Python 3.11
    # asyncio.wait_for lost that outer cancellation when a message had just arrived, and the flight
    # never timed out
    async def body(vehicle: Vehicle, peer: VehiclePeer) -> float:
        loop = asyncio.get_running_loop()
        heartbeat = vehicle.connection.latest["HEARTBEAT"]
        with vehicle.connection.subscribe("HEARTBEAT") as inbox:

            async def feed() -> None:
                while True:
                    inbox.put(heartbeat)
                    await asyncio.sleep(0)

            feeder = asyncio.create_task(feed())
            start_s = loop.time()
            try:
                with pytest.raises(TimeoutError):
                    async with asyncio.timeout(0.05):
                        while loop.time() - start_s < 2.0:
                            await inbox.get(0.1)
            finally:
                feeder.cancel()
            return loop.time() - start_s

    assert run(body) < 1.0
