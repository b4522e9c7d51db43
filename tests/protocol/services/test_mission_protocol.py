"""The mission protocol against a pymavlink ground station on real sockets."""

from __future__ import annotations

import asyncio
import math
from pathlib import Path

import pytest

from autopilot.navigation import modes
from autopilot.services.mission_items import MissionType
from flightkit.transport import mavlink
from tests.protocol.services.harness import (
    GroundStation,
    Vehicle,
    connected,
    fence_item,
    rally_points,
    run,
    square_fence,
    square_mission,
    unwritable_state_dir,
    waypoint,
)

MISSION = MissionType.MISSION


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
            assert [it.command for it in vehicle.missions.items(MISSION)] == [i["command"] for i in items]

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
            assert len(vehicle.missions.items(MISSION)) == len(square_mission())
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
            takeoff, rel, amsl, amsl_int = vehicle.missions.items(MISSION)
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
            stored = vehicle.missions.items(MISSION)
            assert [round(it.lat_deg, 5) for it in stored] == [47.3977, 47.3978, 47.3979]

    run(scenario)


def test_clear_and_empty_upload_remove_the_mission() -> None:
    async def scenario() -> None:
        async with connected() as (vehicle, gcs):
            assert await gcs.upload(square_mission()) == mavlink.MAV_MISSION_ACCEPTED
            assert await gcs.clear() == mavlink.MAV_MISSION_ACCEPTED
            assert vehicle.missions.items(MISSION) == ()
            assert await gcs.download() == []

            assert await gcs.upload(square_mission()) == mavlink.MAV_MISSION_ACCEPTED
            assert await gcs.upload([]) == mavlink.MAV_MISSION_ACCEPTED
            assert vehicle.missions.items(MISSION) == ()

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


def test_too_many_items_is_no_space() -> None:
    async def scenario() -> None:
        async with connected() as (vehicle, gcs):
            assert await gcs.upload(square_mission()) == mavlink.MAV_MISSION_ACCEPTED
            too_many = [waypoint(k, 47.3977, 8.5455, 5.0) for k in range(vehicle.missions.max_items + 1)]
            assert await gcs.upload(too_many) == mavlink.MAV_MISSION_NO_SPACE
            assert len(vehicle.missions.items(MISSION)) == len(square_mission())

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
            assert len(vehicle.missions.items(MISSION)) == 3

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

            # (a late repeat of the first upload's ACCEPTED, answering a retried last item on a
            # loaded machine, is not this upload's answer)
            ack = await gcs.expect(
                "MISSION_ACK", 1.0, where=lambda m: m.type != mavlink.MAV_MISSION_ACCEPTED
            )

            assert ack is not None and ack.type == mavlink.MAV_MISSION_OPERATION_CANCELLED
            requests = [m for m in gcs.log if m.get_type() == "MISSION_REQUEST_INT"][-4:]
            assert [m.seq for m in requests] == [0, 0, 0, 0]  # first request + 3 retries
            assert len(vehicle.missions.items(MISSION)) == len(square_mission())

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
            assert vehicle.flight.mission_current_seq == 3  # the flight logic's, which owns it

            gcs.mav.mission_set_current_send(1, 1, 42)
            text = await gcs.expect("STATUSTEXT")
            assert text is not None and "42" in text.text
            assert vehicle.flight.mission_current_seq == 3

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
            vehicle.flight.mode = modes.MISSION  # the flight logic flies on to item 2
            vehicle.flight.mission_state = mavlink.MISSION_STATE_ACTIVE
            vehicle.flight.mission_current_seq = 2
            vehicle.mission_server.report_progress()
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
            assert len(vehicle.missions.items(MISSION)) == len(items)
        finally:
            await vehicle.stop()
            first.close()
            second.close()

    run(scenario)


FENCE, RALLY = MissionType.FENCE, MissionType.RALLY


def test_fence_upload_download_and_clear_keep_the_mission(tmp_path: Path) -> None:
    async def scenario() -> None:
        async with connected(tmp_path) as (vehicle, gcs):
            mission, fence = square_mission(), square_fence()
            assert await gcs.upload(mission) == mavlink.MAV_MISSION_ACCEPTED

            assert await gcs.upload(fence, mission_type=FENCE) == mavlink.MAV_MISSION_ACCEPTED

            downloaded = await gcs.download(mission_type=FENCE)
            assert isinstance(downloaded, list)
            assert [_fields(m) for m in downloaded] == _expected(fence)
            assert [m.param1 for m in downloaded] == [i["param1"] for i in fence]
            assert {m.mission_type for m in downloaded} == {FENCE} and not any(m.current for m in downloaded)
            assert [_fields(m) for m in await gcs.download()] == _expected(mission)  # mission untouched

            assert await gcs.clear(FENCE) == mavlink.MAV_MISSION_ACCEPTED
            assert await gcs.download(mission_type=FENCE) == []
            assert [_fields(m) for m in await gcs.download()] == _expected(mission)

    run(scenario)


def test_a_mission_upload_or_clear_keeps_the_fence_also_after_a_restart(tmp_path: Path) -> None:
    async def scenario() -> None:
        fence = square_fence()
        async with connected(tmp_path) as (vehicle, gcs):
            assert await gcs.upload(fence, mission_type=FENCE) == mavlink.MAV_MISSION_ACCEPTED
            assert await gcs.upload(square_mission(2)) == mavlink.MAV_MISSION_ACCEPTED
            assert await gcs.upload(square_mission(3)) == mavlink.MAV_MISSION_ACCEPTED
            assert await gcs.clear() == mavlink.MAV_MISSION_ACCEPTED
            assert await gcs.upload(square_mission()) == mavlink.MAV_MISSION_ACCEPTED
        async with connected(tmp_path) as (vehicle, gcs):  # the same state folder
            assert [_fields(m) for m in await gcs.download(mission_type=FENCE)] == _expected(fence)
            assert [_fields(m) for m in await gcs.download()] == _expected(square_mission())

            assert await gcs.clear(mavlink.MAV_MISSION_TYPE_ALL) == mavlink.MAV_MISSION_ACCEPTED
            assert await gcs.download(mission_type=FENCE) == [] and await gcs.download() == []

    run(scenario)


def test_rally_points_upload_and_download_beside_mission_and_fence() -> None:
    async def scenario() -> None:
        async with connected() as (vehicle, gcs):
            assert await gcs.upload(square_mission()) == mavlink.MAV_MISSION_ACCEPTED
            assert await gcs.upload(square_fence(), mission_type=FENCE) == mavlink.MAV_MISSION_ACCEPTED
            rally = rally_points()

            assert await gcs.upload(rally, mission_type=RALLY) == mavlink.MAV_MISSION_ACCEPTED

            assert [_fields(m) for m in await gcs.download(mission_type=RALLY)] == _expected(rally)
            assert [it.alt_m for it in vehicle.missions.items(RALLY)] == [10.0, 10.0]
            assert len(vehicle.missions.items(FENCE)) == len(square_fence())
            assert len(vehicle.missions.items(MISSION)) == len(square_mission())
            assert await gcs.clear(RALLY) == mavlink.MAV_MISSION_ACCEPTED
            assert vehicle.missions.items(RALLY) == () and len(vehicle.missions.items(FENCE)) == 6

    run(scenario)


INCLUSION = mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
BAD_FENCES = {  # name: (fence items, expected MAV_MISSION_RESULT, seq named in the STATUSTEXT)
    "two vertices": (
        [fence_item(k, INCLUSION, 2.0, 47.397 + 1e-3 * k, 8.545) for k in range(2)],
        mavlink.MAV_MISSION_INVALID_PARAM1,
        0,
    ),
    "vertex counts disagree": (
        [fence_item(k, INCLUSION, 4.0 if k < 2 else 3.0, 47.397 + 1e-3 * k, 8.545) for k in range(4)],
        mavlink.MAV_MISSION_INVALID_PARAM1,
        2,
    ),
    "polygon ends short": (
        square_fence()[:3],
        mavlink.MAV_MISSION_INVALID_PARAM1,
        2,
    ),
    "radius 0": (
        [fence_item(0, mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, 0.0, 47.397, 8.545)],
        mavlink.MAV_MISSION_INVALID_PARAM1,
        0,
    ),
    "NaN radius": (
        [fence_item(0, mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, math.nan, 47.397, 8.545)],
        mavlink.MAV_MISSION_INVALID_PARAM1,
        0,
    ),
    "latitude 91": (
        [*square_fence()[:4], fence_item(4, mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, 8.0, 91.0, 8.545)],
        mavlink.MAV_MISSION_INVALID_PARAM5_X,
        4,
    ),
    "local frame": (
        [dict(item, frame=mavlink.MAV_FRAME_LOCAL_NED) for item in square_fence()],
        mavlink.MAV_MISSION_UNSUPPORTED_FRAME,
        0,
    ),
    "a waypoint": (square_mission(), mavlink.MAV_MISSION_UNSUPPORTED, 0),
}


@pytest.mark.parametrize("name", BAD_FENCES)
def test_a_rejected_fence_item_gets_its_error_code_and_leaves_the_old_fence(name: str) -> None:
    items, code, seq = BAD_FENCES[name]

    async def scenario() -> None:
        async with connected() as (vehicle, gcs):
            assert await gcs.upload(square_fence(), mission_type=FENCE) == mavlink.MAV_MISSION_ACCEPTED
            since = len(gcs.log)

            assert await gcs.upload(items, mission_type=FENCE) == code

            await asyncio.sleep(0.05)
            texts = gcs.texts(since)
            assert any(t.startswith(f"fence item {seq} rejected: ") for t in texts), texts
            assert [_fields(m) for m in await gcs.download(mission_type=FENCE)] == _expected(square_fence())

    run(scenario)


def test_fence_items_in_a_mission_upload_are_unsupported() -> None:
    async def scenario() -> None:
        async with connected() as (vehicle, gcs):
            assert await gcs.upload(square_fence()) == mavlink.MAV_MISSION_UNSUPPORTED
            assert await gcs.upload(rally_points()) == mavlink.MAV_MISSION_UNSUPPORTED
            assert vehicle.missions.items(MISSION) == ()

    run(scenario)


def test_an_item_of_another_type_during_an_upload_is_dropped_and_the_expected_one_requested() -> None:
    async def scenario() -> None:
        async with connected(retry_timeout_s=5.0) as (vehicle, gcs):  # no retry timer within the test
            fence = square_fence()
            gcs.mav.mission_count_send(1, 1, len(fence), FENCE)
            assert await gcs.expect("MISSION_REQUEST_INT", where=lambda m: m.seq == 0) is not None

            gcs.mav.mission_item_int_send(1, 1, **fence[0], mission_type=MISSION)

            again = await gcs.expect("MISSION_REQUEST_INT", 0.5)
            assert again is not None and (again.seq, again.mission_type) == (0, FENCE)
            assert vehicle.missions.items(MISSION) == ()

    run(scenario)


def test_unknown_mission_types_are_unsupported_and_all_is_for_clearing_only() -> None:
    async def scenario() -> None:
        async with connected() as (vehicle, gcs):
            every = mavlink.MAV_MISSION_TYPE_ALL
            assert await gcs.upload(square_mission(), mission_type=every) == mavlink.MAV_MISSION_UNSUPPORTED
            assert await gcs.upload(square_mission(), mission_type=7) == mavlink.MAV_MISSION_UNSUPPORTED
            assert await gcs.download(mission_type=7) == mavlink.MAV_MISSION_UNSUPPORTED
            assert await gcs.clear(7) == mavlink.MAV_MISSION_UNSUPPORTED

    run(scenario)
