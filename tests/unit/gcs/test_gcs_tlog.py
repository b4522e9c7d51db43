"""The tlog is readable by pymavlink's own log reader, packet for packet."""

from __future__ import annotations

import time
from pathlib import Path

from pymavlink import mavutil

from flightkit.transport import mavlink
from gcs.tlog import TlogWriter


def received(msg: mavlink.MAVLink_message) -> mavlink.MAVLink_message:
    """``msg`` packed by a vehicle (sysid 1) and decoded as the link decodes it."""
    sender = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    return mavlink.MAVLink(None).parse_buffer(msg.pack(sender))[0]


def test_tlog_is_read_back_by_mavutil_with_types_values_and_timestamps(tmp_path: Path) -> None:
    # GIVEN three packets as the link received them
    packets = [
        received(mavlink.MAVLink_heartbeat_message(2, 0, 129, 4 << 16 | 4 << 24, 4, 3)),
        received(mavlink.MAVLink_local_position_ned_message(1234, 1.5, -2.0, -5.0, 0.1, 0.2, 0.3)),
        received(mavlink.MAVLink_statustext_message(6, b"Takeoff detected", 0, 0)),
    ]
    before_s = time.time()
    # WHEN they are logged
    writer = TlogWriter(tmp_path / "telemetry.tlog")
    for msg in packets:
        writer.write(msg)
    writer.close()
    # THEN pymavlink reads them back in order with their contents and wall timestamps
    log = mavutil.mavlink_connection(str(tmp_path / "telemetry.tlog"))
    read = []
    while (msg := log.recv_msg()) is not None:
        read.append(msg)
    assert [m.get_type() for m in read] == ["HEARTBEAT", "LOCAL_POSITION_NED", "STATUSTEXT"]
    assert read[1].x == 1.5 and read[1].time_boot_ms == 1234
    assert read[2].text == "Takeoff detected"
    assert read[1].get_srcSystem() == 1
    assert before_s - 1 <= read[0]._timestamp <= time.time() + 1
    assert writer.packets == 3
