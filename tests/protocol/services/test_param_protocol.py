"""The parameter protocol against a pymavlink ground station on real sockets."""

from __future__ import annotations

import json
import struct
from pathlib import Path

from flightkit.transport import mavlink
from tests.protocol.services.harness import (
    connected,
    run,
    square_mission,
    unwritable_state_dir,
    value_of,
    vehicle_specs,
)

INT32 = mavlink.MAV_PARAM_TYPE_INT32
REAL32 = mavlink.MAV_PARAM_TYPE_REAL32


def test_list_sends_every_parameter_with_index_count_type_and_c_cast_values() -> None:
    async def scenario() -> None:
        async with connected() as (vehicle, gcs):
            params = await gcs.param_list()

            specs = vehicle_specs()
            assert sorted(params) == sorted(s.name for s in specs)
            assert {m.param_count for m in params.values()} == {len(specs)}
            assert sorted(m.param_index for m in params.values()) == list(range(len(specs)))
            ctrl = params["CTRL_TYPE"]
            assert ctrl.param_type == INT32 and value_of(ctrl) == 1.0
            acc = params["NAV_ACC_RAD"]
            assert acc.param_type == REAL32 and abs(value_of(acc) - 0.5) < 1e-6

    run(scenario)


def test_read_by_name_and_by_index() -> None:
    async def scenario() -> None:
        async with connected() as (vehicle, gcs):
            by_name = await gcs.param_read("COM_DL_LOSS_T")
            assert by_name is not None and value_of(by_name) == 5.0
            index = vehicle.params.index("NAV_DLL_ACT")
            by_index = await gcs.param_read(index=index)
            assert (
                by_index is not None and by_index.param_id == "NAV_DLL_ACT" and by_index.param_index == index
            )

            gcs.drain()
            gcs.mav.param_request_read_send(1, 1, b"NO_SUCH_PARAM", -1)
            text = await gcs.expect("STATUSTEXT")
            assert text is not None and "NO_SUCH_PARAM" in text.text

    run(scenario)


def test_set_in_range_is_echoed_with_the_new_value_and_applied() -> None:
    async def scenario() -> None:
        async with connected() as (vehicle, gcs):
            changes: list[tuple[str, float]] = []
            vehicle.params.add_listener(lambda name, value: changes.append((name, value)))

            acc = await gcs.param_set("NAV_ACC_RAD", 2.5)
            ctrl = await gcs.param_set("CTRL_TYPE", 0.0, INT32)

            assert acc is not None and value_of(acc) == 2.5
            assert ctrl is not None and value_of(ctrl) == 0.0 and ctrl.param_type == INT32
            assert vehicle.params.get("NAV_ACC_RAD") == 2.5 and vehicle.params.get("CTRL_TYPE") == 0
            assert changes == [("NAV_ACC_RAD", 2.5), ("CTRL_TYPE", 0)]

    run(scenario)


def _default(name: str) -> float:
    return next(s.default for s in vehicle_specs() if s.name == name)


def test_set_out_of_range_is_refused_with_the_old_value_and_a_statustext() -> None:
    async def scenario() -> None:
        async with connected() as (vehicle, gcs):
            for name, value, why in [
                ("CTRL_TYPE", 7.0, "out of range"),
                ("CTRL_TYPE", 0.5, "not an integer"),
                ("NAV_ACC_RAD", float("nan"), "not a finite number"),
                ("NAV_ACC_RAD", -1.0, "out of range"),
            ]:
                since = len(gcs.log)
                echo = await gcs.param_set(name, value)
                texts = [m.text for m in gcs.log[since:] if m.get_type() == "STATUSTEXT"]
                assert echo is not None and value_of(echo) == _default(name), name
                assert any(name in t and why in t for t in texts), texts
            assert vehicle.params.get("CTRL_TYPE") == 1
            assert abs(vehicle.params.get("NAV_ACC_RAD") - 0.5) < 1e-9

    run(scenario)


def test_a_value_that_cannot_be_saved_is_set_and_the_ground_station_told(tmp_path: Path) -> None:
    async def scenario() -> None:
        async with connected(unwritable_state_dir(tmp_path)) as (vehicle, gcs):
            since = len(gcs.log)
            echo = await gcs.param_set("NAV_ACC_RAD", 2.5)
            assert echo is not None and value_of(echo) == 2.5 and vehicle.params.get("NAV_ACC_RAD") == 2.5
            # the save comes 0.3 s after the change, off the loop; its failure is broadcast
            warned = await gcs.expect("STATUSTEXT", 2.0, lambda m: m.text.startswith("parameters not saved"))
            assert warned is not None, gcs.texts(since)
            # while saves fail, the next PARAM_SET is told at once, with its echo
            since = len(gcs.log)
            assert await gcs.param_set("NAV_ACC_RAD", 3.0) is not None
            assert any(t.startswith("parameters not saved") for t in gcs.texts(since)), gcs.texts(since)

    run(scenario)


def test_bytewise_int_from_mavsdk_style_clients_is_understood() -> None:
    async def scenario() -> None:
        async with connected() as (vehicle, gcs):
            bytewise_zero_bits = struct.unpack("<f", struct.pack("<i", 0))[0]
            bytewise_two = struct.unpack("<f", struct.pack("<i", 2))[0]  # a denormal float
            assert await gcs.param_set("NAV_DLL_ACT", bytewise_two, INT32) is not None
            assert vehicle.params.get("NAV_DLL_ACT") == 2
            assert await gcs.param_set("CTRL_TYPE", bytewise_zero_bits, INT32) is not None
            assert vehicle.params.get("CTRL_TYPE") == 0

    run(scenario)


def test_a_change_on_board_is_broadcast_as_param_value() -> None:
    async def scenario() -> None:
        async with connected() as (vehicle, gcs):
            gcs.drain()
            vehicle.params.set("CTRL_TYPE", 0)
            value = await gcs.expect("PARAM_VALUE")
            assert value is not None and value.param_id == "CTRL_TYPE" and value_of(value) == 0.0

    run(scenario)


def test_parameters_and_mission_survive_a_restart(tmp_path: Path) -> None:
    async def first_run() -> None:
        async with connected(tmp_path) as (vehicle, gcs):
            assert await gcs.param_set("NAV_ACC_RAD", 2.5) is not None
            assert await gcs.param_set("CTRL_TYPE", 0.0, INT32) is not None
            assert await gcs.upload(square_mission()) == mavlink.MAV_MISSION_ACCEPTED

    async def second_run() -> None:
        async with connected(tmp_path) as (vehicle, gcs):
            acc = await gcs.param_read("NAV_ACC_RAD")
            ctrl = await gcs.param_read("CTRL_TYPE")
            assert acc is not None and value_of(acc) == 2.5
            assert ctrl is not None and value_of(ctrl) == 0.0
            downloaded = await gcs.download()
            assert isinstance(downloaded, list)
            assert [m.command for m in downloaded] == [i["command"] for i in square_mission()]
            assert [m.x for m in downloaded] == [i["x"] for i in square_mission()]

    run(first_run)
    assert json.loads((tmp_path / "params.json").read_text()) == {"CTRL_TYPE": 0, "NAV_ACC_RAD": 2.5}
    run(second_run)
