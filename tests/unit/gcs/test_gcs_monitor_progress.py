"""Following a flight from its messages, and showing it on a terminal or in a log."""

from __future__ import annotations

import io

from flightkit.home import Home
from flightkit.transport import mavlink
from gcs.metrics import square_corners_ne
from gcs.monitor import FlightMonitor
from gcs.progress import Progress
from gcs.square import PHASES, square_mission

ARMED = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_SAFETY_ARMED
DISARMED = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
MISSION_MODE = 4 << 16 | 4 << 24


def monitor() -> FlightMonitor:
    items = square_mission(Home(47.4, 8.5, 488.0), 10.0, 5.0, 2.0)
    return FlightMonitor(items, PHASES, square_corners_ne(10.0))


def feed(m: FlightMonitor, *msgs: mavlink.MAVLink_message) -> list[str | None]:
    return [m.on_message(msg) for msg in msgs]


def beat(base_mode: int) -> mavlink.MAVLink_message:
    return mavlink.MAVLink_heartbeat_message(2, 0, base_mode, MISSION_MODE, 4, 3)


def test_a_completed_mission_is_done_once_disarmed_on_the_ground() -> None:
    m = monitor()
    feed(m, beat(DISARMED), beat(ARMED), mavlink.MAVLink_mission_current_message(3, 7, 3, 1))
    assert (m.phase, m.mode, m.mission_done, m.disarmed_at_s) == ("leg2", "AUTO.MISSION", False, None)
    lines = feed(m, mavlink.MAVLink_mission_item_reached_message(6), beat(DISARMED))
    assert lines[0] == "reached item 7/7 (NAV_LAND)"
    assert m.mission_done and m.disarmed_at_s is not None and m.phase == "landed"


def test_a_disarm_in_the_middle_is_not_done_and_keeps_the_last_warning() -> None:
    m = monitor()
    text = mavlink.MAVLink_statustext_message(mavlink.MAV_SEVERITY_CRITICAL, b"GCS lost: landing", 0, 0)
    lines = feed(m, beat(ARMED), mavlink.MAVLink_mission_current_message(4, 7, 3, 1), text, beat(DISARMED))
    assert lines[2] == "vehicle critical: GCS lost: landing"
    assert not m.mission_done and m.last_warning == "GCS lost: landing"


def test_a_complete_mission_before_arming_does_not_count() -> None:
    m = monitor()
    feed(m, mavlink.MAVLink_mission_current_message(6, 7, mavlink.MISSION_STATE_COMPLETE, 0))
    assert not m.mission_done


def test_status_line_shows_phase_item_cross_track_altitude_and_speed() -> None:
    m = monitor()
    feed(m, beat(ARMED), mavlink.MAVLink_mission_current_message(2, 7, 3, 1))
    position = mavlink.MAVLink_local_position_ned_message(12_300, 4.0, 0.25, -5.1, 2.0, 0.0, 0.0)
    line = m.status_line({"LOCAL_POSITION_NED": position})
    assert line.split() == "leg1 wp 3/7 xte 0.25 m alt 5.10 m speed 2.00 m/s t 12.3 s AUTO.MISSION".split()


def test_progress_rewrites_one_line_on_a_tty_and_prints_plain_lines_otherwise() -> None:
    tty = io.StringIO()
    shown = Progress(tty, is_tty=True)
    shown.update("leg1 long status", force=True)
    shown.update("leg2", force=True)
    shown.note("reached item 3/7")
    assert tty.getvalue() == "\rleg1 long status\rleg2            \nreached item 3/7\n"
    plain = io.StringIO()
    shown = Progress(plain, is_tty=False)
    for text in ("a", "b", "c"):
        shown.update(text)  # within one second: only the first
    shown.update("d", force=True)
    assert plain.getvalue() == "a\nd\n"


def test_a_statustext_sent_in_chunks_is_one_line() -> None:
    m = monitor()
    text = "Failsafe: EKF position lost for 2.0 s in flight; landing where the vehicle is"
    chunks = [text[:50].encode(), text[50:].encode()]
    critical = mavlink.MAV_SEVERITY_CRITICAL
    msgs = [mavlink.MAVLink_statustext_message(critical, c, 3, seq) for seq, c in enumerate(chunks)]
    assert feed(m, *msgs) == [None, f"vehicle critical: {text}"]
    assert m.last_warning == text
