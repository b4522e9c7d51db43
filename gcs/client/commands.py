"""Commands (MAVSDK's ``action``): COMMAND_LONG / COMMAND_INT with retries, answered by COMMAND_ACK.

A retry re-sends the command with ``confirmation`` + 1 (COMMAND_LONG) so the vehicle answers it
again without executing it twice. A result other than ACCEPTED raises :class:`CommandDeniedError`
carrying the STATUSTEXT that explained it, if one arrived.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from flightkit.transport import mavlink
from gcs.client.connection import GCS_SYSTEM_ID, Connection, Subscription
from gcs.client.errors import CommandDeniedError, GcsTimeoutError, enum_name
from gcs.client.modes import FlightMode
from gcs.client.statustext import continued, joined_texts

NAN = math.nan


class CommandClient:
    """Sends commands to the vehicle of ``connection``.

    ``timeout_s`` is the wait for an ACK per attempt (wall clock), ``retries`` the re-sends after the
    first; ``in_progress_timeout_s`` bounds the wait after a MAV_RESULT_IN_PROGRESS ACK.
    """

    def __init__(
        self,
        connection: Connection,
        timeout_s: float = 1.5,
        retries: int = 3,
        in_progress_timeout_s: float = 15.0,
        reason_wait_s: float = 0.3,
    ) -> None:
        self._connection = connection
        self.timeout_s = timeout_s
        self.retries = retries
        self.in_progress_timeout_s = in_progress_timeout_s
        self.reason_wait_s = reason_wait_s

    async def send_long(self, command: int, *params: float) -> mavlink.MAVLink_message:
        """COMMAND_LONG with up to 7 params (missing ones are 0); returns the accepting COMMAND_ACK."""
        values = [float(p) for p in params] + [0.0] * (7 - len(params))
        system, component = self._connection.target

        def send(attempt: int) -> None:
            self._connection.mav.command_long_send(system, component, command, attempt, *values)

        return await self._exchange(command, send)

    async def send_int(
        self, command: int, frame: int, params: tuple[float, float, float, float], x: int, y: int, z: float
    ) -> mavlink.MAVLink_message:
        """COMMAND_INT (``x``/``y`` = lat/lon degE7 in global frames); returns the accepting ACK."""
        system, component = self._connection.target

        def send(_attempt: int) -> None:
            self._connection.mav.command_int_send(system, component, frame, command, 0, 0, *params, x, y, z)

        return await self._exchange(command, send)

    async def arm(self) -> None:
        """Arm (refused unless the pre-arm checks pass)."""
        await self.send_long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)

    async def disarm(self, force: bool = False) -> None:
        """Disarm; ``force`` (21196) also in flight."""
        await self.send_long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196 if force else 0)

    async def takeoff(self, alt_m: float, lat_deg: float, lon_deg: float) -> None:
        """Take off above (lat, lon) to ``alt_m`` above home (COMMAND_INT, MAV_FRAME_GLOBAL_RELATIVE_ALT)."""
        await self.send_int(
            mavlink.MAV_CMD_NAV_TAKEOFF,
            mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
            (0.0, 0.0, 0.0, NAN),
            round(lat_deg * 1e7),
            round(lon_deg * 1e7),
            alt_m,
        )

    async def land(self) -> None:
        """Land where the vehicle is (NaN position and yaw = current)."""
        await self.send_long(mavlink.MAV_CMD_NAV_LAND, 0, 0, 0, NAN, NAN, NAN, NAN)

    async def return_to_launch(self) -> None:
        """Return to home and land."""
        await self.send_long(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH)

    async def start_mission(self, first_item: int = 0, last_item: int = 0) -> None:
        """MAV_CMD_MISSION_START from ``first_item`` (``last_item`` 0 = to the end)."""
        await self.send_long(mavlink.MAV_CMD_MISSION_START, first_item, last_item)

    async def set_mode(self, mode: FlightMode) -> None:
        """DO_SET_MODE with PX4's main and sub mode."""
        await self.send_long(
            mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode.main, mode.sub
        )

    async def set_message_interval(self, message_id: int, rate_hz: float) -> None:
        """Stream ``message_id`` at ``rate_hz`` (0 = stop); the rate is on the vehicle's clock."""
        interval_us = -1.0 if rate_hz == 0 else 1e6 / rate_hz
        await self.send_long(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, message_id, interval_us)

    async def request_message(self, message_id: int) -> None:
        """Ask for one ``message_id`` now (it arrives as an ordinary message)."""
        await self.send_long(mavlink.MAV_CMD_REQUEST_MESSAGE, message_id)

    async def _exchange(self, command: int, send: Callable[[int], None]) -> mavlink.MAVLink_message:
        with self._connection.subscribe("COMMAND_ACK", "STATUSTEXT") as inbox:
            texts: list[mavlink.MAVLink_message] = []
            for attempt in range(self.retries + 1):
                send(attempt)
                ack = await self._wait_ack(inbox, command, self.timeout_s, texts)
                if ack is None:
                    continue
                while ack is not None and ack.result == mavlink.MAV_RESULT_IN_PROGRESS:
                    ack = await self._wait_ack(inbox, command, self.in_progress_timeout_s, texts)
                if ack is None:
                    break
                if ack.result == mavlink.MAV_RESULT_ACCEPTED:
                    return ack
                if not texts or continued(texts[-1]):  # the explanation (or its end) may trail the ACK
                    await self._wait_text(inbox, self.reason_wait_s, texts)
                raise CommandDeniedError(command, ack.result, _reason(texts))
        raise GcsTimeoutError(f"no COMMAND_ACK for {enum_name('MAV_CMD', command)} after {attempt + 1} tries")

    @staticmethod
    async def _wait_ack(
        inbox: Subscription, command: int, timeout_s: float, texts: list[mavlink.MAVLink_message]
    ) -> mavlink.MAVLink_message | None:
        """The next ACK for ``command`` within ``timeout_s`` (None on timeout); collects STATUSTEXTs."""
        async for msg in inbox.within(timeout_s):
            if msg.get_type() == "STATUSTEXT":
                texts.append(msg)
            elif msg.command == command and msg.target_system in (0, GCS_SYSTEM_ID):
                return msg
        return None

    @staticmethod
    async def _wait_text(inbox: Subscription, timeout_s: float, texts: list[mavlink.MAVLink_message]) -> None:
        """Wait up to ``timeout_s`` for one whole STATUSTEXT (every chunk of a long one) into ``texts``."""
        async for msg in inbox.within(timeout_s):
            if msg.get_type() == "STATUSTEXT":
                texts.append(msg)
                if not continued(msg):
                    return


def _reason(texts: list[mavlink.MAVLink_message]) -> str | None:
    """The newest STATUSTEXT (chunks joined) of warning severity or worse, else the newest of any."""
    joined = joined_texts(texts)
    warnings = [text for severity, text in joined if severity <= mavlink.MAV_SEVERITY_WARNING]
    chosen = (warnings or [text for _, text in joined])[-1:]
    return chosen[0] if chosen else None
