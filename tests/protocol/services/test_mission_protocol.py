"""The mission protocol against a pymavlink ground station on real sockets."""

from __future__ import annotations

import asyncio
import math
from pathlib import Path

import pytest

from flightkit.transport import mavlink
from tests.protocol.services.harness import (
    GroundStation,
    Vehicle,
    connected,
    run,
    square_mission,
    unwritable_state_dir,
    waypoint,
)

MISSION = mavlink.MAV_MISSION_TYPE_MISSION


def _fields(item: mavlink.MAVLink_message) -> tuple:
    return (item.seq, item.frame, item.command, item.x, item.y, round(item.z, 3), item.autocontinue)


def _expected(items: list[dict]) -> list[tuple]:
    return [
        (i["seq"], i["frame"], i["command"], i["x"], i["y"], round(i["z"], 3), i["autocontinue"])
        for i in items
    ]


@pytest.mark.parametrize("legacy_request", [False, True], ids=["MISSION_REQUEST_INT", "MISSION_REQUEST"])
def test_upload_then_download_returns_the_mission(legacy_request: bool) -> None:
    async def scenario() -> None:
        async with connected() as (vehicle, gcs):
            items = square_mission()
            assert await gcs.upload(items) == mavlink.MAV_MISSION_ACCEPTED
            assert [it.command for it in vehicle.missions.items] == [i["command"] for i in items]

            downloaded = await gcs.download(legacy_request=legacy_request)

            assert isinstance(downloaded, list)
            assert all(m.get_type() == "MISSION_ITEM_INT" for m in downloaded)
            assert [_fields(m) for m in downloaded] == _expected(items)
            assert [m.current for m in downloaded] == [1] + [0] * (len(items) - 1)

    run(scenario)


def test_a_mission_that_cannot_be_saved_is_taken_and_the_ground_station_told(tmp_path: Path) -> None:
    async def scenario() -> None:
        async with connected(unwritable_state_dir(tmp_path)) as (vehicle, gcs):
            since = len(gcs.log)
            assert await gcs.upload(square_mission()) == mavlink.MAV_MISSION_ACCEPTED
            await asyncio.sleep(0.05)
            texts = gcs.texts(since)
            assert len(vehicle.missions.items) == len(square_mission())
            assert any(t.startswith("mission not saved") for t in texts), texts

    run(scenario)


def test_takeoff_without_position_and_the_float_frames_inside_mission_item_int() -> None:
    async def scenario() -> None:
        async with connected() as (vehicle, gcs):
            items = [
                dict(waypoint(0, 0.0, 0.0, 3.0), command=mavlink.MAV_CMD_NAV_TAKEOFF),  # x = y = 0: here
                waypoint(1, 47.3978, 8.5457, 4.0, frame=mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT),
                waypoint(2, 47.3979, 8.5458, 492.0, frame=mavlink.MAV_FRAME_GLOBAL),
                waypoint(3, 47.3980, 8.5459, 492.0, frame=mavlink.MAV_FRAME_GLOBAL_INT),
            ]
            assert await gcs.upload(items) == mavlink.MAV_MISSION_ACCEPTED
            takeoff, rel, amsl, amsl_int = vehicle.missions.items
            assert math.isnan(takeoff.lat_deg) and takeoff.alt_relative and takeoff.alt_m == 3.0
            assert rel.lat_deg == pytest.approx(47.3978) and rel.alt_relative  # degE7 despite the float frame
            assert amsl.lon_deg == pytest.approx(8.5458) and not amsl.alt_relative
            assert amsl_int.lat_deg == pytest.approx(47.3980) and not amsl_int.alt_relative
            assert [_fields(m) for m in await gcs.download()] == _expected(items)

    run(scenario)


def test_legacy_mission_item_upload_is_accepted_and_requested_with_mission_request() -> None:
    async def scenario() -> None:
        async with connected() as (vehicle, gcs):
            items = [
                waypoint(k, 47.3977 + 1e-4 * k, 8.5455, 5.0, frame=mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT)
                for k in range(3)
            ]
            assert await gcs.upload(items, legacy=True) == mavlink.MAV_MISSION_ACCEPTED
            assert (
                gcs.count("MISSION_REQUEST") >= 2
            )  # after the first MISSION_ITEM the vehicle asks the old way
            assert [round(it.lat_deg, 5) for it in vehicle.missions.items] == [47.3977, 47.3978, 47.3979]

    run(scenario)


def test_clear_and_empty_upload_remove_the_mission() -> None:
    async def scenario() -> None:
        async with connected() as (vehicle, gcs):
            assert await gcs.upload(square_mission()) == mavlink.MAV_MISSION_ACCEPTED
            assert await gcs.clear() == mavlink.MAV_MISSION_ACCEPTED
            assert vehicle.missions.items == ()
            assert await gcs.download() == []

            assert await gcs.upload(square_mission()) == mavlink.MAV_MISSION_ACCEPTED
            assert await gcs.upload([]) == mavlink.MAV_MISSION_ACCEPTED
            assert vehicle.missions.items == ()

    run(scenario)


BAD_ITEMS = {  # name: (fields overriding item 1 of a three-waypoint mission, expected MAV_MISSION_RESULT)
    "local frame": (dict(frame=mavlink.MAV_FRAME_LOCAL_NED), mavlink.MAV_MISSION_UNSUPPORTED_FRAME),
    "mission frame with position": (
        dict(frame=mavlink.MAV_FRAME_MISSION),
        mavlink.MAV_MISSION_UNSUPPORTED_FRAME,
    ),
    "latitude 91": (dict(x=910_000_000), mavlink.MAV_MISSION_INVALID_PARAM5_X),
    "longitude -181": (dict(y=-1_810_000_000), mavlink.MAV_MISSION_INVALID_PARAM6_Y),
    "altitude NaN": (dict(z=math.nan), mavlink.MAV_MISSION_INVALID_PARAM7),
    "altitude 20 km": (dict(z=20_000.0), mavlink.MAV_MISSION_INVALID_PARAM7),
    "takeoff to 0 m": (dict(command=mavlink.MAV_CMD_NAV_TAKEOFF, z=0.0), mavlink.MAV_MISSION_INVALID_PARAM7),
    "negative hold time": (dict(param1=-1.0), mavlink.MAV_MISSION_INVALID_PARAM1),
    "NaN acceptance radius": (dict(param2=math.nan), mavlink.MAV_MISSION_INVALID_PARAM2),
    "yaw 720": (dict(param4=720.0), mavlink.MAV_MISSION_INVALID_PARAM4),
    "loiter NaN seconds": (
        dict(command=mavlink.MAV_CMD_NAV_LOITER_TIME, param1=math.nan),
        mavlink.MAV_MISSION_INVALID_PARAM1,
    ),
    "speed type 7": (
        dict(command=mavlink.MAV_CMD_DO_CHANGE_SPEED, param1=7.0, param2=2.0),
        mavlink.MAV_MISSION_INVALID_PARAM1,
    ),
    "speed -5": (
        dict(command=mavlink.MAV_CMD_DO_CHANGE_SPEED, param1=1.0, param2=-5.0),
        mavlink.MAV_MISSION_INVALID_PARAM2,
    ),
    "unsupported command": (dict(command=mavlink.MAV_CMD_DO_SET_SERVO), mavlink.MAV_MISSION_UNSUPPORTED),
}


@pytest.mark.parametrize("name", BAD_ITEMS)
def test_a_rejected_item_gets_its_error_code_and_leaves_the_old_mission(name: str) -> None:
    override, code = BAD_ITEMS[name]

    async def scenario() -> None:
        async with connected() as (vehicle, gcs):
            old = square_mission()
            assert await gcs.upload(old) == mavlink.MAV_MISSION_ACCEPTED
            bad = [waypoint(k, 47.3977, 8.5455 + 1e-4 * k, 5.0) for k in range(3)]
            bad[1].update(override)

            assert await gcs.upload(bad) == code

            assert [_fields(m) for m in await gcs.download()] == _expected(old)
            assert gcs.count("STATUSTEXT") >= 1

    run(scenario)


def test_too_many_items_is_no_space_and_fence_or_rally_uploads_are_unsupported() -> None:
    async def scenario() -> None:
        async with connected() as (vehicle, gcs):
            assert await gcs.upload(square_mission()) == mavlink.MAV_MISSION_ACCEPTED
            too_many = [waypoint(k, 47.3977, 8.5455, 5.0) for k in range(vehicle.missions.max_items + 1)]
            assert await gcs.upload(too_many) == mavlink.MAV_MISSION_NO_SPACE
            fence = [
                dict(
                    waypoint(0, 47.3977, 8.5455, 0.0),
                    command=mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                )
            ]
            assert (
                await gcs.upload(fence, mission_type=mavlink.MAV_MISSION_TYPE_FENCE)
                == mavlink.MAV_MISSION_UNSUPPORTED
            )
            assert (
                await gcs.upload(fence, mission_type=mavlink.MAV_MISSION_TYPE_RALLY)
                == mavlink.MAV_MISSION_UNSUPPORTED
            )
            assert len(vehicle.missions.items) == len(square_mission())

            assert await gcs.download(mission_type=mavlink.MAV_MISSION_TYPE_FENCE) == []
            assert await gcs.download(mission_type=mavlink.MAV_MISSION_TYPE_RALLY) == []
            assert await gcs.clear(mavlink.MAV_MISSION_TYPE_FENCE) == mavlink.MAV_MISSION_ACCEPTED
            assert len(vehicle.missions.items) == len(square_mission())

    run(scenario)


def test_out_of_sequence_item_is_dropped_and_the_expected_one_requested_again() -> None:
    async def scenario() -> None:
        async with connected(retry_timeout_s=5.0) as (vehicle, gcs):  # no retry timer within the test
            items = [waypoint(k, 47.3977, 8.5455 + 1e-4 * k, 5.0) for k in range(3)]
            gcs.mav.mission_count_send(1, 1, 3, MISSION)
            assert await gcs.expect("MISSION_REQUEST_INT", where=lambda m: m.seq == 0) is not None

            gcs.mav.mission_item_int_send(1, 1, **items[2], mission_type=MISSION)  # skips 0 and 1

            again = await gcs.expect("MISSION_REQUEST_INT", 0.5)
            assert again is not None and again.seq == 0
            for k, item in enumerate(items):
                gcs.mav.mission_item_int_send(1, 1, **item, mission_type=MISSION)
                if k < 2:
                    assert await gcs.expect("MISSION_REQUEST_INT", where=lambda m, k=k: m.seq == k + 1)
            ack = await gcs.expect("MISSION_ACK")
            assert ack is not None and ack.type == mavlink.MAV_MISSION_ACCEPTED
            assert len(vehicle.missions.items) == 3

    run(scenario)


def test_download_request_beyond_the_mission_is_invalid_sequence() -> None:
    async def scenario() -> None:
        async with connected() as (vehicle, gcs):
            assert await gcs.upload(square_mission()) == mavlink.MAV_MISSION_ACCEPTED
            gcs.mav.mission_request_int_send(1, 1, 99, MISSION)
            ack = await gcs.expect("MISSION_ACK")
            assert ack is not None and ack.type == mavlink.MAV_MISSION_INVALID_SEQUENCE

    run(scenario)


def test_silent_ground_station_upload_times_out_after_the_retries_and_keeps_the_old_mission() -> None:
    async def scenario() -> None:
        async with connected(retry_timeout_s=0.02, max_retries=3) as (vehicle, gcs):
            assert await gcs.upload(square_mission()) == mavlink.MAV_MISSION_ACCEPTED
            gcs.drain()
            gcs.mav.mission_count_send(1, 1, 5, MISSION)  # and then never sends an item

            ack = await gcs.expect("MISSION_ACK", 1.0)

            assert ack is not None and ack.type == mavlink.MAV_MISSION_OPERATION_CANCELLED
            requests = [m for m in gcs.log if m.get_type() == "MISSION_REQUEST_INT"][-4:]
            assert [m.seq for m in requests] == [0, 0, 0, 0]  # first request + 3 retries
            assert len(vehicle.missions.items) == len(square_mission())

    run(scenario)


def test_set_current_answers_mission_current_and_bad_seq_gets_statustext() -> None:
    async def scenario() -> None:
        async with connected() as (vehicle, gcs):
            assert await gcs.upload(square_mission()) == mavlink.MAV_MISSION_ACCEPTED
            gcs.drain()
            gcs.mav.mission_set_current_send(1, 1, 3)
            current = await gcs.expect("MISSION_CURRENT", where=lambda m: m.seq == 3)
            assert current is not None and current.total == len(square_mission())
            assert current.mission_state == mavlink.MISSION_STATE_NOT_STARTED
            assert vehicle.missions.current_seq == 3

            gcs.mav.mission_set_current_send(1, 1, 42)
            text = await gcs.expect("STATUSTEXT")
            assert text is not None and "42" in text.text
            assert vehicle.missions.current_seq == 3

            ack = await gcs.command_long(mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, 1)
            assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED
            assert vehicle.missions.current_seq == 1
            ack = await gcs.command_long(mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, 42)
            assert ack is not None and ack.result == mavlink.MAV_RESULT_DENIED

    run(scenario)


def test_progress_messages_for_the_flight_logic() -> None:
    async def scenario() -> None:
        async with connected() as (vehicle, gcs):
            gcs.drain()
            vehicle.run_streams(1.0)  # MISSION_CURRENT streams at 1 Hz
            empty = await gcs.expect("MISSION_CURRENT")
            assert empty is not None and empty.mission_state == mavlink.MISSION_STATE_NO_MISSION
            assert empty.total == 0xFFFF

            assert await gcs.upload(square_mission()) == mavlink.MAV_MISSION_ACCEPTED
            gcs.drain()
            vehicle.mission_server.set_mission_state(mavlink.MISSION_STATE_ACTIVE, 1)
            vehicle.missions.set_current(2)
            vehicle.mission_server.item_reached(1)

            active = await gcs.expect("MISSION_CURRENT", where=lambda m: m.seq == 2)
            reached = await gcs.expect("MISSION_ITEM_REACHED")
            assert active is not None and active.mission_state == mavlink.MISSION_STATE_ACTIVE
            assert active.mission_mode == 1
            assert reached is not None and reached.seq == 1

    run(scenario)


def test_a_second_ground_station_is_denied_while_an_upload_runs() -> None:
    async def scenario() -> None:
        first, second = await GroundStation.open(), await GroundStation.open()
        vehicle = await Vehicle.start([first.port, second.port], retry_timeout_s=5.0)
        try:
            await first.wait_connected()
            await second.wait_connected()
            items = square_mission()
            first.mav.mission_count_send(1, 1, len(items), MISSION)
            request = await first.expect("MISSION_REQUEST_INT")
            assert request is not None and request.seq == 0

            assert await second.upload(square_mission(2)) == mavlink.MAV_MISSION_DENIED

            for item in items:
                first.mav.mission_item_int_send(1, 1, **item, mission_type=MISSION)
                await first.expect(("MISSION_REQUEST_INT", "MISSION_ACK"))
            assert len(vehicle.missions.items) == len(items)
        finally:
            await vehicle.stop()
            first.close()
            second.close()

    run(scenario)
