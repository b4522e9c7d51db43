"""A plain pymavlink ground station that flies the square by itself, and what it hears.

Nothing of this project's ``gcs`` is used: :class:`OutsideClient` waits for home and the pre-arm
checks, sets ``CTRL_TYPE`` (and ``MIS_LAUNCH_GRID`` if asked), uploads the seven items of the square
with MISSION_ITEM_INT (its own flat-earth corners around HOME_POSITION: takeoff, speed, the four
corners north, east, south, back home, land), arms and sends MISSION_START at given vehicle times, and
listens until the vehicle has disarmed. A :class:`Track` keeps what a station can measure the flight
by: the relayed truth (HIL_STATE_QUATERNION) and the estimate (LOCAL_POSITION_NED) while armed, each
with the current mission item, the truth at arming (the true takeoff point) and the home the square
was placed around (with its x/y in the estimate's frame).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from pymavlink import mavutil

EARTH_RADIUS_M = 6_378_137.0  # WGS-84 equatorial radius, for the client's own flat-earth corners
LEG_ITEMS = range(2, 6)  # the four corners: takeoff 0, speed 1, corners 2-5, land 6
FLIGHT_TIMEOUT_S = 600.0  # wall
_UPLOAD_REPLIES = ("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK")

Item = tuple[int, int, float, float, float, tuple[float, ...]]
"""(command, frame, lat °, lon °, alt m, params 1-4) of one mission item."""


@dataclass(frozen=True)
class SquareSpec:
    """The square: side (m), altitude above home (m), speed (m/s)."""

    side_m: float = 10.0
    alt_m: float = 5.0
    speed_mps: float = 2.0

    @property
    def corners_ne_m(self) -> list[tuple[float, float]]:
        """The closed path around home (north, east m): home, north, north-east, east, home."""
        s = self.side_m
        return [(0.0, 0.0), (s, 0.0), (s, s), (0.0, s), (0.0, 0.0)]


@dataclass
class Track:
    """What one pymavlink client heard of a flight."""

    truth: list[tuple[float, float, float, float, int]] = field(default_factory=list)
    """(vehicle time s, lat °, lon °, alt m AMSL, item) of HIL_STATE_QUATERNION while armed."""
    estimate: list[tuple[float, float, float, float, int]] = field(default_factory=list)
    """(vehicle time s, north, east, down m in the estimate's frame, item) of LOCAL_POSITION_NED while
    armed."""
    takeoff: tuple[float, float, float] | None = None  # the truth at arming (lat °, lon °, alt m)
    mission_home: tuple[float, float, float, float, float, float] | None = None
    """The home the square was placed around: lat °, lon °, alt m, and its x, y, z (m) in the estimate's
    frame."""
    mission_start_s: float | None = None  # the vehicle time heard last before MISSION_START was sent
    reached: set[int] = field(default_factory=set)  # items MISSION_ITEM_REACHED named
    last_truth: tuple[float, float, float] | None = None
    item: int = -1
    armed: bool = False
    flown: bool = False  # armed once, then disarmed

    def take(self, msg: mavutil.mavlink.MAVLink_message) -> None:
        kind = msg.get_type()
        if kind == "HIL_STATE_QUATERNION":
            self.last_truth = (msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3)
            if self.armed:
                self.truth.append((msg.time_usec * 1e-6, *self.last_truth, self.item))
        elif kind == "LOCAL_POSITION_NED" and self.armed:
            self.estimate.append((msg.time_boot_ms * 1e-3, msg.x, msg.y, msg.z, self.item))
        elif kind == "MISSION_CURRENT":
            self.item = msg.seq
        elif kind == "MISSION_ITEM_REACHED":
            self.reached.add(msg.seq)
        elif kind == "HEARTBEAT" and msg.get_srcSystem() == 1 and msg.type != mavutil.mavlink.MAV_TYPE_GCS:
            armed = bool(msg.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            if armed and not self.armed:
                self.takeoff = self.last_truth
            self.flown |= self.armed and not armed
            self.armed = armed


def ned(lat: float, lon: float, alt: float, ref: tuple[float, float, float]) -> tuple[float, float, float]:
    """Flat-earth NED metres of a point around ``ref`` (lat, lon deg, alt m)."""
    north = math.radians(lat - ref[0]) * EARTH_RADIUS_M
    east = math.radians(lon - ref[1]) * EARTH_RADIUS_M * math.cos(math.radians(ref[0]))
    return north, east, -(alt - ref[2])


def listen(url: str, track: Track, stop: threading.Event) -> None:
    """Record what a vehicle sends on ``url`` until ``stop`` (a passive pymavlink client)."""
    link = mavutil.mavlink_connection(url, source_system=250)
    try:
        while not stop.is_set():
            msg = link.recv_match(blocking=True, timeout=0.2)
            if msg is not None:
                track.take(msg)
    finally:
        link.close()


class OutsideClient:
    """A plain pymavlink ground station that flies the square on its own."""

    def __init__(self, url: str, square: SquareSpec = SquareSpec()) -> None:
        self.link = mavutil.mavlink_connection(url, source_system=255)
        self.square_spec = square
        self.track = Track()
        self.vehicle_time_s = 0.0
        self.home: tuple[float, float, float, float, float, float] | None = None  # as Track.mission_home
        self.prearm_ok = False
        self._beat_s = -math.inf

    def recv(self, timeout_s: float = 0.5) -> mavutil.mavlink.MAVLink_message | None:
        """The next message (None after ``timeout_s``); a GCS HEARTBEAT every wall second meanwhile."""
        if time.monotonic() - self._beat_s >= 1.0:
            m = mavutil.mavlink
            self.link.mav.heartbeat_send(m.MAV_TYPE_GCS, m.MAV_AUTOPILOT_INVALID, 0, 0, m.MAV_STATE_ACTIVE)
            self._beat_s = time.monotonic()
        msg = self.link.recv_match(blocking=True, timeout=timeout_s)
        if msg is None:
            return None
        self.track.take(msg)
        kind = msg.get_type()
        if kind in ("ATTITUDE", "LOCAL_POSITION_NED"):
            self.vehicle_time_s = msg.time_boot_ms * 1e-3
        elif kind == "HOME_POSITION":
            self.home = (msg.latitude * 1e-7, msg.longitude * 1e-7, msg.altitude * 1e-3, msg.x, msg.y, msg.z)
        elif kind == "SYS_STATUS":
            health = msg.onboard_control_sensors_health
            self.prearm_ok = bool(health & mavutil.mavlink.MAV_SYS_STATUS_PREARM_CHECK)
        return msg

    def until(
        self, done: Callable[[mavutil.mavlink.MAVLink_message], bool], what: str, timeout_s: float = 120.0
    ) -> mavutil.mavlink.MAVLink_message:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            msg = self.recv()
            if msg is not None and done(msg):
                return msg
        raise TimeoutError(f"no {what} within {timeout_s:g} s")

    def command(self, command: int, *params: float) -> None:
        padded = [*params, *([0.0] * (7 - len(params)))]
        self.link.mav.command_long_send(1, 1, command, 0, *padded)
        ack = self.until(lambda m: m.get_type() == "COMMAND_ACK" and m.command == command, f"{command} ACK")
        if ack.result != mavutil.mavlink.MAV_RESULT_ACCEPTED:
            raise RuntimeError(f"command {command} refused: result {ack.result}")

    def set_param(self, name: str, value: float) -> None:
        self.link.mav.param_set_send(1, 1, name.encode(), value, mavutil.mavlink.MAV_PARAM_TYPE_REAL32)
        self.until(lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == name, f"PARAM_VALUE {name}")

    def upload(self, items: list[Item]) -> None:
        m = mavutil.mavlink
        self.link.mav.mission_count_send(1, 1, len(items), m.MAV_MISSION_TYPE_MISSION)
        while True:
            msg = self.until(lambda x: x.get_type() in _UPLOAD_REPLIES, "mission request")
            if msg.get_type() == "MISSION_ACK":
                if msg.type != m.MAV_MISSION_ACCEPTED:
                    raise RuntimeError(f"mission refused: {msg.type}")
                return
            command, frame, lat, lon, alt, params = items[msg.seq]
            self.link.mav.mission_item_int_send(
                1, 1, msg.seq, frame, command, 0, 1, *params, round(lat * 1e7), round(lon * 1e7), alt,
                m.MAV_MISSION_TYPE_MISSION,
            )

    def square(self) -> list[Item]:
        """The seven items around the home heard last (kept as the track's mission home)."""
        m = mavutil.mavlink
        assert self.home is not None
        self.track.mission_home = self.home
        lat0, lon0 = self.home[0], self.home[1]
        spec = self.square_spec

        def at(north: float, east: float) -> tuple[float, float]:
            lat = lat0 + math.degrees(north / EARTH_RADIUS_M)
            return lat, lon0 + math.degrees(east / (EARTH_RADIUS_M * math.cos(math.radians(lat0))))

        rel, none = m.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, (0.0, 0.0, 0.0, 0.0)
        items: list[Item] = [(m.MAV_CMD_NAV_TAKEOFF, rel, *at(0, 0), spec.alt_m, none)]
        speed = (1.0, spec.speed_mps, -1.0, 0.0)
        items.append((m.MAV_CMD_DO_CHANGE_SPEED, m.MAV_FRAME_MISSION, 0.0, 0.0, 0.0, speed))
        for north, east in spec.corners_ne_m[1:]:
            items.append((m.MAV_CMD_NAV_WAYPOINT, rel, *at(north, east), spec.alt_m, none))
        items.append((m.MAV_CMD_NAV_LAND, rel, *at(0, 0), 0.0, none))
        return items

    def fly(self, ctrl_type: int, arm_at_s: float, start_at_s: float, launch_grid_s: float | None) -> Track:
        """Fly the square with ``CTRL_TYPE`` ``ctrl_type``: arm at vehicle time ``arm_at_s``, MISSION_START
        at ``start_at_s`` (with ``MIS_LAUNCH_GRID`` set to ``launch_grid_s`` first, unless None)."""
        m = mavutil.mavlink
        self.until(lambda x: x.get_type() == "HEARTBEAT" and x.get_srcSystem() == 1, "vehicle heartbeat")
        self.until(lambda x: self.home is not None and self.prearm_ok, "home and pre-arm checks")
        self.set_param("CTRL_TYPE", ctrl_type)
        if launch_grid_s is not None:
            self.set_param("MIS_LAUNCH_GRID", launch_grid_s)
        self.upload(self.square())
        self.until(lambda x: self.vehicle_time_s >= arm_at_s, f"vehicle time {arm_at_s} s")
        self.command(m.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
        self.until(lambda x: self.vehicle_time_s >= start_at_s, f"vehicle time {start_at_s} s")
        self.track.mission_start_s = self.vehicle_time_s
        self.command(m.MAV_CMD_MISSION_START, 0.0, 0.0)
        end = time.monotonic() + FLIGHT_TIMEOUT_S
        while not self.track.flown:
            if time.monotonic() > end:
                raise TimeoutError("the flight did not end")
            self.recv()
        return self.track
