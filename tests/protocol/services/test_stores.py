"""The pure parts under the servers: parameter and mission stores, value encoding, text chunks."""

from __future__ import annotations

import json
import logging
import math
import struct
from pathlib import Path

import pytest

from autopilot.paramspec import ParamSpec
from autopilot.services.missions import MissionStore, check_item
from autopilot.services.params import ParamEncoding, ParamStore, decode_value, encode_value
from autopilot.services.statustext import split_text
from autopilot.topics import MissionItem
from flightkit.transport import mavlink
from tests.protocol.services.harness import vehicle_specs

GAIN = ParamSpec("GAIN", 0.95, 0.1, 5.0, "1/s", "a gain")
MODE = ParamSpec("MODE", 1, -3, 3, "", "a mode", "INT32")


def _f32(x: float) -> float:
    return struct.unpack("<f", struct.pack("<f", x))[0]


def _bits(n: int) -> float:
    return struct.unpack("<f", struct.pack("<i", n))[0]


# -- ParamStore -----------------------------------------------------------------------------------------


def test_store_checks_range_and_type_and_tells_listeners_of_changes_only() -> None:
    store = ParamStore([GAIN, MODE])
    changes: list[tuple[str, float]] = []
    store.add_listener(lambda name, value: changes.append((name, value)))

    assert store.set("GAIN", 2.0) and store.set("GAIN", 2.0) and store.set("MODE", -2.0)
    assert not store.set("GAIN", 9.0) and not store.set("MODE", 0.5) and not store.set("NOPE", 1.0)
    assert not store.set("GAIN", math.nan)

    assert changes == [("GAIN", 2.0), ("MODE", -2)]
    assert store.get("MODE") == -2 and isinstance(store.get("MODE"), int)
    assert dict(store.values()) == {"GAIN": 2.0, "MODE": -2}


def test_duplicate_parameter_names_are_refused() -> None:
    with pytest.raises(ValueError, match="GAIN"):
        ParamStore([GAIN, GAIN])


def test_store_saves_changed_values_atomically_and_loads_them(tmp_path: Path) -> None:
    store = ParamStore([GAIN, MODE], tmp_path)
    store.set("GAIN", 1.5)
    store.set("MODE", 1)  # the default: not written

    assert json.loads((tmp_path / "params.json").read_text()) == {"GAIN": 1.5}
    assert list(tmp_path.iterdir()) == [tmp_path / "params.json"]  # no temp file left behind
    assert ParamStore([GAIN, MODE], tmp_path).get("GAIN") == 1.5


def test_load_ignores_unknown_and_out_of_range_values_with_a_warning(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    (tmp_path / "params.json").write_text(json.dumps({"GAIN": 99.0, "MODE": -3, "OLD_NAME": 1.0, "X": "a"}))
    with caplog.at_level(logging.WARNING):
        store = ParamStore([GAIN, MODE], tmp_path)
    assert store.get("GAIN") == 0.95 and store.get("MODE") == -3
    assert "OLD_NAME" in caplog.text and "GAIN" in caplog.text


def test_unreadable_file_gives_defaults(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    (tmp_path / "params.json").write_text("{not json")
    with caplog.at_level(logging.WARNING):
        assert ParamStore(vehicle_specs(), tmp_path).get("CTRL_TYPE") == 1
    assert "unreadable" in caplog.text


# -- value encoding --------------------------------------------------------------------------------------


def test_c_cast_and_bytewise_encoding_of_int32() -> None:
    assert encode_value(MODE, -2, ParamEncoding.C_CAST) == -2.0
    assert struct.pack("<f", encode_value(MODE, -2, ParamEncoding.BYTEWISE)) == struct.pack("<i", -2)
    assert encode_value(GAIN, 0.95, ParamEncoding.BYTEWISE) == 0.95
    assert ParamEncoding.C_CAST.capability == mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST


@pytest.mark.parametrize(
    ("wire", "value"),
    [(3.0, 3.0), (-3.0, -3.0), (_bits(2), 2.0), (_bits(-1), -1.0), (0.5, 0.5), (_bits(1000), 1000.0)],
    ids=[
        "cast 3",
        "cast -3",
        "bytewise 2",
        "bytewise -1 (a NaN)",
        "not whole: refused later",
        "bytewise 1000: refused later as 1000",
    ],
)
def test_int32_set_accepts_c_cast_and_bytewise(wire: float, value: float) -> None:
    decoded = decode_value(MODE, wire)
    assert decoded == value or (math.isnan(value) and math.isnan(decoded))


def test_real32_bounds_rounded_to_float32_mean_the_bounds() -> None:
    tight = ParamSpec("TIGHT", 0.1, 0.1, 0.3, "", "bounds not exact in float32")
    assert _f32(0.3) > 0.3 and _f32(0.1) != 0.1
    assert decode_value(tight, _f32(0.3)) == 0.3 and decode_value(tight, _f32(0.1)) == 0.1
    assert decode_value(tight, _f32(0.2)) == _f32(0.2)


# -- STATUSTEXT chunks ----------------------------------------------------------------------------------


def test_text_chunks() -> None:
    assert split_text("short") == [b"short"]
    assert split_text("a" * 50) == [b"a" * 50]
    assert split_text("a" * 120) == [b"a" * 50, b"a" * 50, b"a" * 20]
    assert split_text("a" * 100) == [b"a" * 50, b"a" * 50, b""]  # an empty chunk ends it
    chunks = split_text("a" * 49 + "é" * 10)  # 69 bytes: only the last chunk may be short
    assert [len(c) for c in chunks] == [50, 19] and b"".join(chunks).decode() == "a" * 49 + "é" * 10


# -- MissionStore ---------------------------------------------------------------------------------------


def _item(seq: int, command: int = mavlink.MAV_CMD_NAV_WAYPOINT, **kw: object) -> MissionItem:
    fields: dict = dict(
        seq=seq,
        command=command,
        frame=mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        params=(0.0, 0.0, 0.0, math.nan),
        lat_deg=47.4,
        lon_deg=8.5,
        alt_m=5.0,
        alt_relative=True,
    )
    fields.update(kw)
    return MissionItem(**fields)


def test_mission_persists_with_nan_fields_and_reloads(tmp_path: Path) -> None:
    items = [
        _item(0, mavlink.MAV_CMD_NAV_TAKEOFF, lat_deg=math.nan, lon_deg=math.nan),
        _item(1),
        _item(
            2,
            mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH,
            frame=mavlink.MAV_FRAME_MISSION,
            lat_deg=math.nan,
            lon_deg=math.nan,
            alt_m=math.nan,
            alt_relative=False,
        ),
    ]
    MissionStore(tmp_path).replace(items)
    reloaded = MissionStore(tmp_path).items
    assert [(i.seq, i.command, i.frame) for i in reloaded] == [(i.seq, i.command, i.frame) for i in items]
    assert (
        math.isnan(reloaded[0].lat_deg) and math.isnan(reloaded[1].params[3]) and reloaded[1].lat_deg == 47.4
    )


def test_a_stored_mission_that_no_longer_validates_is_ignored(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    MissionStore(tmp_path).replace([_item(0), _item(1)])
    data = json.loads((tmp_path / "mission.json").read_text())
    data["items"][1]["command"] = mavlink.MAV_CMD_DO_SET_SERVO
    (tmp_path / "mission.json").write_text(json.dumps(data))
    with caplog.at_level(logging.WARNING):
        assert MissionStore(tmp_path).items == ()
    assert "UNSUPPORTED" in caplog.text


def test_store_refuses_invalid_missions_and_reports_changes() -> None:
    store = MissionStore(max_items=3)
    seen_items: list[int] = []
    seen_current: list[int] = []
    store.add_items_listener(lambda items: seen_items.append(len(items)))
    store.add_current_listener(seen_current.append)

    with pytest.raises(ValueError, match="seq"):
        store.replace([_item(1)])
    with pytest.raises(ValueError, match="at most 3"):
        store.replace([_item(k) for k in range(4)])
    store.replace([_item(0), _item(1)])
    assert store.set_current(1) and not store.set_current(2) and store.current_seq == 1
    store.clear()

    assert seen_items == [2, 0] and seen_current == [1, 0]


@pytest.mark.parametrize(
    ("item", "result"),
    [
        (_item(0), mavlink.MAV_MISSION_ACCEPTED),
        (
            _item(0, mavlink.MAV_CMD_NAV_LAND, lat_deg=math.nan, lon_deg=math.nan, alt_m=0.0),
            mavlink.MAV_MISSION_ACCEPTED,
        ),
        (_item(0, lat_deg=math.nan), mavlink.MAV_MISSION_INVALID_PARAM5_X),  # only takeoff/land may omit it
        (
            _item(
                0,
                mavlink.MAV_CMD_DO_CHANGE_SPEED,
                frame=mavlink.MAV_FRAME_MISSION,
                params=(1.0, -1.0, 0.0, 0.0),
            ),
            mavlink.MAV_MISSION_ACCEPTED,
        ),
        (
            _item(0, mavlink.MAV_CMD_DO_CHANGE_SPEED, params=(1.5, 2.0, 0.0, 0.0)),
            mavlink.MAV_MISSION_INVALID_PARAM1,
        ),
        (
            _item(0, mavlink.MAV_CMD_NAV_LOITER_TIME, params=(10.0, 0.0, 0.0, 0.0)),
            mavlink.MAV_MISSION_ACCEPTED,
        ),
        (_item(0, params=(0.0, -0.5, 0.0, 0.0)), mavlink.MAV_MISSION_INVALID_PARAM2),
    ],
)
def test_check_item(item: MissionItem, result: int) -> None:
    assert check_item(item) == result
