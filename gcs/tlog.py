"""Telemetry log in the standard tlog form: per packet an 8-byte big-endian wall-clock timestamp (µs since
the Unix epoch) followed by the raw packet as received. pymavlink's ``mavutil.mavlink_connection(path)``,
mavlogdump and MAVExplorer read it."""

from __future__ import annotations

import struct
import time
from pathlib import Path

from flightkit.transport import mavlink

FLUSH_PERIOD_S = 1.0


class TlogWriter:
    """Appends every packet handed to :meth:`write`; flushes to disk at least once a second."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.packets = 0
        self._file = open(path, "wb")
        self._last_flush_s = time.monotonic()

    def write(self, msg: mavlink.MAVLink_message) -> None:
        """Log one received message (its bytes exactly as they came off the link)."""
        if self._file.closed:
            return
        self._file.write(struct.pack(">Q", int(time.time() * 1e6)) + bytes(msg.get_msgbuf()))
        self.packets += 1
        now_s = time.monotonic()
        if now_s - self._last_flush_s >= FLUSH_PERIOD_S:
            self._file.flush()
            self._last_flush_s = now_s

    def close(self) -> None:
        """Flush and close."""
        self._file.close()
