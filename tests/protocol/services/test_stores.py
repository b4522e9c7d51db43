"""The pure parts under the servers: parameter and mission stores, value encoding, text chunks."""

from __future__ import annotations

import json
import logging
import math
import struct
from pathlib import Path

import pytest

from autopilot.paramspec import ParamSpec
from autopilot.services.mission_items import ItemSequence, MissionType, check_item, first_rejection
from autopilot.services.mission_store import MissionStore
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

MISSION, FENCE, RALLY = MissionType.MISSION, MissionType.FENCE, MissionType.RALLY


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
    MissionStore(tmp_path).replace(MISSION, items)
    reloaded = MissionStore(tmp_path).items(MISSION)
    assert [(i.seq, i.command, i.frame) for i in reloaded] == [(i.seq, i.command, i.frame) for i in items]
    assert (
        math.isnan(reloaded[0].lat_deg) and math.isnan(reloaded[1].params[3]) and reloaded[1].lat_deg == 47.4
    )


def test_a_stored_mission_that_no_longer_validates_is_ignored(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    MissionStore(tmp_path).replace(MISSION, [_item(0), _item(1)])
    data = json.loads((tmp_path / "mission.json").read_text())
    data["items"][1]["command"] = mavlink.MAV_CMD_DO_SET_SERVO
    (tmp_path / "mission.json").write_text(json.dumps(data))
    with caplog.at_level(logging.WARNING):
        assert MissionStore(tmp_path).items(MISSION) == ()
    assert "UNSUPPORTED" in caplog.text


def test_store_refuses_invalid_missions_and_reports_changes() -> None:
    store = MissionStore(max_items=3)
    seen_items: list[int] = []
    seen_fence: list[int] = []
    store.add_listener(MISSION, lambda items: seen_items.append(len(items)))
    store.add_listener(FENCE, lambda items: seen_fence.append(len(items)))

    with pytest.raises(ValueError, match="seq"):
        store.replace(MISSION, [_item(1)])
    with pytest.raises(ValueError, match="at most 3"):
        store.replace(MISSION, [_item(k) for k in range(4)])
    with pytest.raises(ValueError, match="UNSUPPORTED"):  # a waypoint is no fence item
        store.replace(FENCE, [_item(0)])
    store.replace(MISSION, [_item(0), _item(1)])
    store.clear(MISSION)

    assert seen_items == [2, 0] and seen_fence == []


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


MISSION_JSON_BEFORE_FENCES = """{
 "items": [
  {"seq": 0, "command": 22, "frame": 6, "params": [0.0, 0.0, 0.0, null], "lat_deg": null,
   "lon_deg": null, "alt_m": 5.0, "alt_relative": true, "autocontinue": true},
  {"seq": 1, "command": 16, "frame": 6, "params": [0.0, 0.5, 0.0, null], "lat_deg": 47.3978,
   "lon_deg": 8.5456, "alt_m": 5.0, "alt_relative": true, "autocontinue": true}
 ]
}"""


def _vertex(seq: int, count: float, lat_deg: float, lon_deg: float, **kw: object) -> MissionItem:
    command = kw.pop("command", mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION)
    fields: dict = dict(params=(count, 0.0, 0.0, 0.0), lat_deg=lat_deg, lon_deg=lon_deg, alt_m=0.0)
    fields.update(kw)
    return _item(seq, command, **fields)  # type: ignore[arg-type]


def _polygon(first_seq: int, n: int = 4, **kw: object) -> list[MissionItem]:
    return [_vertex(first_seq + k, n, 47.397 + 1e-3 * k, 8.545 + 1e-3 * (k % 2), **kw) for k in range(n)]


def _circle(seq: int, radius_m: float, **kw: object) -> MissionItem:
    command = kw.pop("command", mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION)
    fields: dict = dict(params=(radius_m, 0.0, 0.0, 0.0), alt_m=0.0)
    fields.update(kw)
    return _item(seq, command, **fields)  # type: ignore[arg-type]


def test_a_mission_file_written_before_fences_existed_still_loads(tmp_path: Path) -> None:
    (tmp_path / "mission.json").write_text(MISSION_JSON_BEFORE_FENCES)
    store = MissionStore(tmp_path)
    takeoff, waypoint = store.items(MISSION)
    assert takeoff.command == mavlink.MAV_CMD_NAV_TAKEOFF and math.isnan(takeoff.lat_deg)
    assert waypoint.lat_deg == 47.3978 and waypoint.params[1] == 0.5
    assert store.items(FENCE) == () and store.items(RALLY) == ()


def test_each_type_is_kept_in_its_own_file_and_reloads_without_touching_the_others(tmp_path: Path) -> None:
    fence = [*_polygon(0), _circle(4, 15.0), _item(5, mavlink.MAV_CMD_NAV_FENCE_RETURN_POINT)]
    rally = [_item(0, mavlink.MAV_CMD_NAV_RALLY_POINT, params=(0.0, 0.0, 0.0, 0.0), alt_m=12.0)]
    store = MissionStore(tmp_path)
    store.replace(MISSION, [_item(0), _item(1)])
    store.replace(FENCE, fence)
    store.replace(RALLY, rally)
    store.clear(MISSION)

    reloaded = MissionStore(tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fence.json", "mission.json", "rally.json"]
    assert reloaded.items(MISSION) == ()
    assert reloaded.items(FENCE) == tuple(fence)
    assert reloaded.items(RALLY)[0].alt_m == 12.0


INCLUSION = mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
EXCLUSION = mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION
CIRCLE_INCLUSION = mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION
RETURN_POINT = mavlink.MAV_CMD_NAV_FENCE_RETURN_POINT


@pytest.mark.parametrize(
    ("item", "result"),
    [
        (_vertex(0, 3.0, 47.4, 8.5), mavlink.MAV_MISSION_ACCEPTED),
        (_vertex(0, 2.0, 47.4, 8.5), mavlink.MAV_MISSION_INVALID_PARAM1),  # a polygon has 3 vertices or more
        (_vertex(0, 3.5, 47.4, 8.5), mavlink.MAV_MISSION_INVALID_PARAM1),
        (_vertex(0, math.nan, 47.4, 8.5), mavlink.MAV_MISSION_INVALID_PARAM1),
        (_vertex(0, 3.0, math.nan, 8.5), mavlink.MAV_MISSION_INVALID_PARAM5_X),
        (_vertex(0, 3.0, 47.4, 8.5, alt_m=math.nan), mavlink.MAV_MISSION_ACCEPTED),  # altitude unused
        (_vertex(0, 3.0, 47.4, 8.5, params=(3.0, -1.0, 0.0, 0.0)), mavlink.MAV_MISSION_INVALID_PARAM2),
        (_vertex(0, 3, 47.4, 8.5, frame=mavlink.MAV_FRAME_LOCAL_NED), mavlink.MAV_MISSION_UNSUPPORTED_FRAME),
        (_circle(0, 10.0), mavlink.MAV_MISSION_ACCEPTED),
        (_circle(0, 0.0), mavlink.MAV_MISSION_INVALID_PARAM1),
        (_circle(0, -5.0), mavlink.MAV_MISSION_INVALID_PARAM1),
        (_circle(0, math.nan, command=CIRCLE_INCLUSION), mavlink.MAV_MISSION_INVALID_PARAM1),
        (_item(0, RETURN_POINT, alt_m=math.nan), mavlink.MAV_MISSION_INVALID_PARAM7),
        (_item(0), mavlink.MAV_MISSION_UNSUPPORTED),  # a waypoint is no fence item
    ],
)
def test_check_fence_item(item: MissionItem, result: int) -> None:
    assert check_item(item, FENCE) == result


def test_rally_points_take_a_position_and_altitude_and_nothing_else() -> None:
    rally = _item(0, mavlink.MAV_CMD_NAV_RALLY_POINT)
    assert check_item(rally, RALLY) == mavlink.MAV_MISSION_ACCEPTED
    assert check_item(rally, FENCE) == mavlink.MAV_MISSION_UNSUPPORTED
    assert check_item(_item(0), RALLY) == mavlink.MAV_MISSION_UNSUPPORTED
    assert check_item(_item(0, mavlink.MAV_CMD_NAV_RALLY_POINT, lon_deg=200.0), RALLY) == (
        mavlink.MAV_MISSION_INVALID_PARAM6_Y
    )


POLYGON_SEQUENCES = {  # name: (fence items, (seq, result) of the first rejection or None)
    "two polygons of one kind, back to back": (_polygon(0, 3) + _polygon(3, 4), None),
    "an inclusion then an exclusion polygon": (_polygon(0, 3) + _polygon(3, 3, command=EXCLUSION), None),
    "a vertex disagrees on the count": (
        _polygon(0, 4)[:2] + [_vertex(2, 3.0, 47.39, 8.54)] + _polygon(0, 4)[3:],
        (2, mavlink.MAV_MISSION_INVALID_PARAM1),
    ),
    "a vertex disagrees on the group": (
        _polygon(0, 3)[:2] + [_vertex(2, 3.0, 47.39, 8.54, params=(3.0, 1.0, 0.0, 0.0))],
        (2, mavlink.MAV_MISSION_INVALID_PARAM2),
    ),
    "a circle inside a polygon": (
        _polygon(0, 4)[:2] + [_circle(2, 10.0)],
        (2, mavlink.MAV_MISSION_INVALID_PARAM1),
    ),
    "the list ends inside a polygon": (_polygon(0, 4)[:3], (2, mavlink.MAV_MISSION_INVALID_PARAM1)),
    "two return points": (
        [_item(0, mavlink.MAV_CMD_NAV_FENCE_RETURN_POINT), _item(1, mavlink.MAV_CMD_NAV_FENCE_RETURN_POINT)],
        (1, mavlink.MAV_MISSION_ERROR),
    ),
}


@pytest.mark.parametrize("name", POLYGON_SEQUENCES)
def test_a_polygon_s_vertices_come_together_with_one_count(name: str) -> None:
    items, expected = POLYGON_SEQUENCES[name]
    rejection = first_rejection(FENCE, items)
    assert (None if rejection is None else (rejection.seq, rejection.result)) == expected


def test_item_sequence_rejects_at_the_item_that_breaks_the_polygon() -> None:
    sequence = ItemSequence(FENCE)
    first, second, third = _polygon(0, 3)
    assert sequence.add(first) is None and sequence.add(second) is None
    assert sequence.end() is not None  # two of three vertices
    rejection = sequence.add(_circle(2, 5.0))
    assert rejection is not None and "2 of its 3 vertices" in str(rejection)
