"""QGC WPL 110 files: round trip and one clear error per malformed line."""

from __future__ import annotations

from pathlib import Path

import pytest

from flightkit.home import Home
from flightkit.transport import mavlink
from gcs.client import MissionItem
from gcs.square import square_mission
from gcs.wpl import WplError, format_wpl, parse_wpl, read_wpl, write_wpl


def test_square_mission_survives_a_file_round_trip(tmp_path: Path) -> None:
    items = square_mission(Home(47.397742, 8.545594, 488.0), 10.0, 5.0, 2.0)
    items.append(
        MissionItem(
            mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_FRAME_LOCAL_NED, (0.5, 1.25, 0, 0), 12345, -20000, -3.5
        )
    )
    write_wpl(tmp_path / "square.txt", items)
    assert read_wpl(tmp_path / "square.txt") == items


def test_file_format_matches_qgc_wpl_110() -> None:
    text = format_wpl([MissionItem.at(mavlink.MAV_CMD_NAV_TAKEOFF, 47.397742, 8.545594, 5.0)])
    header, line = text.splitlines()
    assert header == "QGC WPL 110"
    head, params, position = ["0", "0", "6", "22"], ["0.0"] * 4, ["47.39774200", "8.54559400", "5.0"]
    assert line.split("\t") == [*head, *params, *position, "1"]


def test_mavproxy_style_file_with_spaces_parses() -> None:
    text = "QGC WPL 110\n0 0 3 16 0.000000 2.000000 0.000000 0.000000 47.3978 8.5456 10.000000 1\n\n"
    (item,) = parse_wpl(text)
    assert (item.frame, item.command, item.params[1], item.x, item.y, item.z) == (
        3,
        16,
        2.0,
        473978000,
        85456000,
        10,
    )


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "<text>:1: not a mission file"),
        ("QGC WPL 120\n", "<text>:1: not a mission file"),
        ("QGC WPL 110\n0 0 3 16 0 0 0 0 47 8 10\n", "<text>:2: expected 12 fields, found 11"),
        ("QGC WPL 110\n0 0 3 16 0 0 0 x 47 8 10 1\n", "<text>:2: a field is not a number"),
        ("QGC WPL 110\n1 0 3 16 0 0 0 0 47 8 10 1\n", "<text>:2: item index 1, expected 0"),
    ],
)
def test_malformed_files_name_the_line(text: str, message: str) -> None:
    with pytest.raises(WplError, match=message):
        parse_wpl(text)


def test_unreadable_file_is_a_wpl_error(tmp_path: Path) -> None:
    with pytest.raises(WplError, match="cannot read"):
        read_wpl(tmp_path / "missing.txt")
