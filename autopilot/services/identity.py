"""AUTOPILOT_VERSION: what the services here support, for ground stations that ask (MAVSDK, QGC).

Capabilities: MISSION_INT (missions are MISSION_ITEM_INT), COMMAND_INT, MAVLINK2 and the parameter
encoding the :class:`~autopilot.services.params.ParamServer` uses (bytewise by default, as PX4).
"""

from __future__ import annotations

from autopilot.services.params import ParamEncoding
from flightkit.transport import mavlink

SERVICE_CAPABILITIES = (
    mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
)


def sw_version(major: int, minor: int, patch: int) -> int:
    """MAVLink's software version word: major << 24 | minor << 16 | patch << 8 | FIRMWARE_VERSION_TYPE_DEV."""
    return major << 24 | minor << 16 | patch << 8 | mavlink.FIRMWARE_VERSION_TYPE_DEV


def autopilot_version_message(
    param_encoding: ParamEncoding, flight_sw_version: int = sw_version(0, 1, 0), uid: int = 0
) -> mavlink.MAVLink_autopilot_version_message:
    """AUTOPILOT_VERSION announcing :data:`SERVICE_CAPABILITIES` plus ``param_encoding``'s bit."""
    return mavlink.MAVLink_autopilot_version_message(
        SERVICE_CAPABILITIES | param_encoding.capability, flight_sw_version, 0, 0, 0,
        bytes(8), bytes(8), bytes(8), 0, 0, uid, bytes(18),
    )
