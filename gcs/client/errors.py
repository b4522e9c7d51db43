"""Typed errors of the ground-station client; every one is a :class:`GcsError`.

Each message is one line fit to show a user as it is.
"""

from __future__ import annotations

from flightkit.transport import mavlink


def enum_name(enum: str, value: int) -> str:
    """The MAVLink name of ``value`` in ``enum`` (e.g. ``MAV_RESULT_DENIED``), or the number."""
    entry = mavlink.enums.get(enum, {}).get(value)
    return entry.name if entry is not None else str(value)


class GcsError(Exception):
    """Base of every error the client raises."""


class NoVehicleError(GcsError):
    """No vehicle heartbeat arrived within the connect timeout."""


class LinkLostError(GcsError):
    """The vehicle's heartbeat stopped while an operation was waiting."""


class GcsTimeoutError(GcsError, TimeoutError):
    """A request was not answered after all its retries."""


class MissionRefusedError(GcsError):
    """The vehicle answered a mission transfer with a MISSION_ACK error ``code`` (MAV_MISSION_RESULT);
    ``item`` is the sequence number of the item it answered (an upload's last item sent), if any."""

    def __init__(self, operation: str, code: int, item: int | None = None) -> None:
        self.operation = operation
        self.code = code
        self.item = item
        self.code_name = enum_name("MAV_MISSION_RESULT", code)
        at = f" at seq {item}" if item is not None else ""
        super().__init__(f"mission {operation} refused: {self.code_name}{at}")


class MissionMismatchError(GcsError):
    """The mission read back differs from the one uploaded."""


class CommandDeniedError(GcsError):
    """A COMMAND_ACK with a result other than ACCEPTED; ``reason`` is the STATUSTEXT that came with it."""

    def __init__(self, command: int, result: int, reason: str | None) -> None:
        self.command = command
        self.command_name = enum_name("MAV_CMD", command)
        self.result = result
        self.result_name = enum_name("MAV_RESULT", result)
        self.reason = reason
        text = f"{self.command_name} refused: {self.result_name}"
        super().__init__(f"{text}: {reason}" if reason else text)


class FlightFailedError(GcsError):
    """The flight ended otherwise than planned (e.g. disarmed before the mission completed)."""


class ParamError(GcsError):
    """A parameter that does not exist, or a PARAM_SET the vehicle did not take."""


class SigningSetupError(GcsError):
    """The vehicle did not take a SETUP_SIGNING: refused (``reason``: its STATUSTEXT) or not heard."""
