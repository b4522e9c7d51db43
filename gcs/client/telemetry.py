"""Telemetry as typed values and async streams (MAVSDK's ``telemetry``).

Each ``from_*`` function turns one MAVLink message into a typed value; each :class:`Telemetry`
stream is an async generator yielding such values as they arrive, unsubscribing in ``finally``.
A stream raises :class:`gcs.client.errors.LinkLostError` when the vehicle's heartbeat stops.
"""

from __future__ import annotations

from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass
from typing import TypeVar

from flightkit.home import Home, home_from_message
from flightkit.transport import mavlink
from gcs.client.connection import Connection
from gcs.client.errors import enum_name
from gcs.client.modes import FlightMode

T = TypeVar("T")
UINT16_MAX = 65535  # in SYS_STATUS and MISSION_CURRENT: not known / none


@dataclass(frozen=True)
class VehicleStatus:
    """From HEARTBEAT: armed, mode, MAV_STATE."""

    armed: bool
    mode: FlightMode
    system_status: int


@dataclass(frozen=True)
class Health:
    """From SYS_STATUS: whether arming is allowed, and the battery."""

    prearm_ok: bool
    sensors_health: int
    battery_remaining_pct: int | None
    """None: the vehicle does not estimate it (SYS_STATUS sends -1)."""
    battery_voltage_v: float | None
    """None: not sent (UINT16_MAX)."""


@dataclass(frozen=True)
class PositionNed:
    """From LOCAL_POSITION_NED: the estimate, NED around the local origin (m, m/s; home is at
    :class:`~flightkit.home.Home`'s north/east/down), on the vehicle's clock (s)."""

    time_s: float
    north_m: float
    east_m: float
    down_m: float
    vn_mps: float
    ve_mps: float
    vd_mps: float


@dataclass(frozen=True)
class GlobalPosition:
    """From GLOBAL_POSITION_INT: the estimate in degrees and metres."""

    lat_deg: float
    lon_deg: float
    alt_amsl_m: float
    alt_rel_m: float


@dataclass(frozen=True)
class MissionProgress:
    """From MISSION_CURRENT: item being flown, item count and MISSION_STATE."""

    current_seq: int
    total: int
    state: int

    @property
    def state_name(self) -> str:
        """E.g. ``ACTIVE`` or ``COMPLETE``."""
        return enum_name("MISSION_STATE", self.state).removeprefix("MISSION_STATE_")


def from_heartbeat(msg: mavlink.MAVLink_message) -> VehicleStatus:
    """HEARTBEAT → :class:`VehicleStatus`."""
    armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
    return VehicleStatus(armed, FlightMode.from_custom_mode(msg.custom_mode), msg.system_status)


def from_sys_status(msg: mavlink.MAVLink_message) -> Health:
    """SYS_STATUS → :class:`Health` (pre-arm bit MAV_SYS_STATUS_PREARM_CHECK in the health word)."""
    prearm = bool(msg.onboard_control_sensors_health & mavlink.MAV_SYS_STATUS_PREARM_CHECK)
    remaining = msg.battery_remaining if msg.battery_remaining >= 0 else None
    voltage = msg.voltage_battery / 1e3 if msg.voltage_battery != UINT16_MAX else None
    return Health(prearm, msg.onboard_control_sensors_health, remaining, voltage)


def from_local_position(msg: mavlink.MAVLink_message) -> PositionNed:
    """LOCAL_POSITION_NED → :class:`PositionNed`."""
    return PositionNed(msg.time_boot_ms / 1e3, msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz)


def from_global_position(msg: mavlink.MAVLink_message) -> GlobalPosition:
    """GLOBAL_POSITION_INT → :class:`GlobalPosition`."""
    return GlobalPosition(msg.lat / 1e7, msg.lon / 1e7, msg.alt / 1e3, msg.relative_alt / 1e3)


def from_mission_current(msg: mavlink.MAVLink_message) -> MissionProgress:
    """MISSION_CURRENT → :class:`MissionProgress`."""
    return MissionProgress(msg.seq, msg.total, msg.mission_state)


def landed_state_name(msg: mavlink.MAVLink_message) -> str:
    """EXTENDED_SYS_STATE → e.g. ``ON_GROUND``, ``IN_AIR``, ``LANDING``."""
    return enum_name("MAV_LANDED_STATE", msg.landed_state).removeprefix("MAV_LANDED_STATE_")


class Telemetry:
    """Async streams of the vehicle's telemetry."""

    def __init__(self, connection: Connection) -> None:
        self._connection = connection

    async def messages(self, *types: str) -> AsyncIterator[mavlink.MAVLink_message]:
        """Raw messages of ``types`` as they arrive."""
        subscription = self._connection.subscribe(*types)
        try:
            while True:
                yield await subscription.get()
        finally:
            subscription.close()

    def status(self) -> AsyncIterator[VehicleStatus]:
        """Armed state and mode, from each HEARTBEAT."""
        return self._typed("HEARTBEAT", from_heartbeat)

    def health(self) -> AsyncIterator[Health]:
        """Pre-arm state and battery, from each SYS_STATUS."""
        return self._typed("SYS_STATUS", from_sys_status)

    def position_ned(self) -> AsyncIterator[PositionNed]:
        """The estimated local position and velocity."""
        return self._typed("LOCAL_POSITION_NED", from_local_position)

    def global_position(self) -> AsyncIterator[GlobalPosition]:
        """The estimated global position."""
        return self._typed("GLOBAL_POSITION_INT", from_global_position)

    def home(self) -> AsyncIterator[Home]:
        """Home, whenever the vehicle reports it."""
        return self._typed("HOME_POSITION", home_from_message)

    def mission_progress(self) -> AsyncIterator[MissionProgress]:
        """Mission item being flown."""
        return self._typed("MISSION_CURRENT", from_mission_current)

    def landed_state(self) -> AsyncIterator[str]:
        """Landed state names."""
        return self._typed("EXTENDED_SYS_STATE", landed_state_name)

    async def _typed(
        self, msg_type: str, convert: Callable[[mavlink.MAVLink_message], T]
    ) -> AsyncIterator[T]:
        subscription = self._connection.subscribe(msg_type)
        try:
            while True:
                yield convert(await subscription.get())
        finally:
            subscription.close()
