"""Following a mission flight from the vehicle's messages: stage, phase, item, armed and landed state."""

from __future__ import annotations

import math
import time
from collections.abc import Sequence

import numpy as np

from flightkit.transport import mavlink
from gcs.client import MissionItem
from gcs.client.errors import enum_name
from gcs.client.statustext import continued, joined_texts, severity_name
from gcs.client.telemetry import from_heartbeat, landed_state_name
from gcs.metrics import cross_track_m


class FlightMonitor:
    """Follows the flight from the vehicle's messages: stage, phase, item, armed and landed state.

    ``phases`` names the flight phase of each mission item (none: ``flight`` while armed);
    ``path_ne`` (k, 2) north/east m, if given, is the path the status line shows the cross-track
    error to.
    """

    def __init__(
        self, items: list[MissionItem], phases: Sequence[str] = (), path_ne: np.ndarray | None = None
    ) -> None:
        self.items = items
        self.phases = tuple(phases)
        self.path_ne = path_ne
        self.stage = "waiting for the vehicle"
        self.armed = False
        self.armed_seen = False
        self.disarmed_at_s: float | None = None
        self.current_seq = 0
        self.mission_state = 0
        self.reached: set[int] = set()
        self.landed_state = ""
        self.mode = ""
        self.last_warning: str | None = None
        self._chunks: dict[int, list[mavlink.MAVLink_message]] = {}  # STATUSTEXT id -> chunks so far

    @property
    def last_seq(self) -> int:
        """Index of the final (land) item."""
        return len(self.items) - 1

    @property
    def mission_done(self) -> bool:
        """The land item was reached, the mission reported complete, or the vehicle disarmed on it."""
        on_last = self.current_seq == self.last_seq and self.disarmed_at_s is not None
        complete = self.mission_state == mavlink.MISSION_STATE_COMPLETE
        return self.armed_seen and (self.last_seq in self.reached or complete or on_last)

    @property
    def phase(self) -> str:
        """ground, the current item's phase (takeoff, leg1…leg4, land for the square), landed."""
        if not self.armed:
            return "landed" if self.armed_seen else "ground"
        return self.phases[self.current_seq] if 0 <= self.current_seq < len(self.phases) else "flight"

    def on_message(self, msg: mavlink.MAVLink_message) -> str | None:
        """Take one message; returns a line worth showing the user, if any."""
        msg_type = msg.get_type()
        if msg_type == "HEARTBEAT":
            status = from_heartbeat(msg)
            self.mode = str(status.mode)
            if status.armed:
                self.armed_seen = True
                self.disarmed_at_s = None
            elif self.armed:
                self.disarmed_at_s = time.monotonic()
            self.armed = status.armed
        elif msg_type == "MISSION_CURRENT":
            self.current_seq, self.mission_state = msg.seq, msg.mission_state
        elif msg_type == "MISSION_ITEM_REACHED":
            if self.armed_seen and msg.seq not in self.reached and msg.seq < len(self.items):
                self.reached.add(msg.seq)
                what = enum_name("MAV_CMD", self.items[msg.seq].command).removeprefix("MAV_CMD_")
                return f"reached item {msg.seq + 1}/{len(self.items)} ({what})"
        elif msg_type == "EXTENDED_SYS_STATE":
            self.landed_state = landed_state_name(msg)
        elif msg_type == "STATUSTEXT":
            chunks = [] if msg.id == 0 else self._chunks.setdefault(msg.id, [])
            if msg.chunk_seq == 0:
                chunks.clear()  # a new text (its id may repeat a lost one's)
            chunks.append(msg)
            if continued(msg):
                return None
            self._chunks.pop(msg.id, None)
            severity, text = joined_texts(chunks)[0]
            if severity <= mavlink.MAV_SEVERITY_WARNING:
                self.last_warning = text
            return f"vehicle {severity_name(severity)}: {text}"
        return None

    def status_line(self, latest: dict[str, mavlink.MAVLink_message]) -> str:
        """``phase  wp i/N  [xte … m]  alt … m  speed … m/s  mode`` from the newest estimate."""
        position = latest.get("LOCAL_POSITION_NED")
        parts = [f"{self.phase:<7}", f"wp {self.current_seq + 1}/{len(self.items)}"]
        if position is None:
            parts.append("no position yet")
        else:
            if self.path_ne is not None:
                xte = float(cross_track_m(np.array([[position.x, position.y]]), self.path_ne)[0])
                parts.append(f"xte {xte:5.2f} m")
            speed = math.hypot(position.vx, position.vy)
            parts += [f"alt {-position.z:5.2f} m", f"speed {speed:4.2f} m/s"]
            parts.append(f"t {position.time_boot_ms / 1e3:6.1f} s")
        return "  ".join([*parts, self.mode, self.landed_state.lower()])
