"""Parameters: list, get, and set with verification (the vehicle's PARAM_VALUE must echo the value).

Integer parameters travel in the float ``param_value`` either bytewise or C-cast; which one the
vehicle uses is read once from AUTOPILOT_VERSION's capabilities, when an integer parameter first
appears.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

from flightkit.transport import mavlink
from gcs.client.commands import CommandClient
from gcs.client.connection import Connection, Subscription
from gcs.client.errors import GcsError, GcsTimeoutError, ParamError
from gcs.client.statustext import joined_texts

REAL32 = mavlink.MAV_PARAM_TYPE_REAL32
_INT_FORMATS = {
    mavlink.MAV_PARAM_TYPE_UINT8: "<B",
    mavlink.MAV_PARAM_TYPE_INT8: "<b",
    mavlink.MAV_PARAM_TYPE_UINT16: "<H",
    mavlink.MAV_PARAM_TYPE_INT16: "<h",
    mavlink.MAV_PARAM_TYPE_UINT32: "<I",
    mavlink.MAV_PARAM_TYPE_INT32: "<i",
}

PARAM_ID_BYTES = 16  # the length of param_id in PARAM_* messages: a longer name cannot be sent


@dataclass(frozen=True)
class Param:
    """One parameter as the vehicle reports it; ``value`` already decoded."""

    name: str
    value: float
    param_type: int
    index: int

    @property
    def is_int(self) -> bool:
        """True for the integer types."""
        return self.param_type in _INT_FORMATS


def float32(value: float) -> float:
    """``value`` rounded to single precision (what a PARAM_VALUE can carry)."""
    return struct.unpack("<f", struct.pack("<f", value))[0]


class ParamClient:
    """Parameter transfers with the vehicle of ``connection`` (wall-clock ``timeout_s`` per answer)."""

    def __init__(
        self, connection: Connection, commands: CommandClient, timeout_s: float = 1.0, retries: int = 3
    ) -> None:
        self._connection = connection
        self._commands = commands
        self.timeout_s = timeout_s
        self.retries = retries
        self._bytewise: bool | None = None

    async def list_all(self) -> list[Param]:
        """Every parameter, in index order; missing indices are asked for one by one."""
        system, component = self._connection.target
        mav = self._connection.mav
        found: dict[int, Param] = {}
        count: int | None = None
        with self._connection.subscribe("PARAM_VALUE") as inbox:
            mav.param_request_list_send(system, component)
            for _ in range(self.retries + 1):
                count = await self._collect(inbox, found) or count
                if count is not None and len(found) >= count:
                    return [found[i] for i in sorted(found)]
                if count is None:
                    mav.param_request_list_send(system, component)
                    continue
                for index in range(count):
                    if index not in found:
                        mav.param_request_read_send(system, component, b"", index)
        raise GcsTimeoutError(f"parameter list incomplete: {len(found)} of {count or '?'} received")

    async def get(self, name: str) -> Param:
        """One parameter by name; :class:`ParamError` if the vehicle does not know it (at once if it
        says so in a STATUSTEXT ``unknown parameter NAME``, else after the retries)."""
        if len(name.encode()) > PARAM_ID_BYTES:
            raise ParamError(f"parameter name {name!r} is longer than MAVLink's {PARAM_ID_BYTES} characters")
        system, component = self._connection.target
        with self._connection.subscribe("PARAM_VALUE", "STATUSTEXT") as inbox:
            for _ in range(self.retries + 1):
                self._connection.mav.param_request_read_send(system, component, name.encode(), -1)
                param = await self._wait_named(inbox, name, [])
                if param is not None:
                    return param
        raise ParamError(f"parameter {name} not found (no answer after {self.retries + 1} tries)")

    async def set(self, name: str, value: float) -> Param:
        """Set ``name`` to ``value`` and check the echo; :class:`ParamError` if the vehicle kept another."""
        current = await self.get(name)
        if current.is_int and not float(value).is_integer():
            raise ParamError(f"parameter {name} is an integer; {value:g} is not")
        wire = await self._encode(value, current.param_type)
        system, component = self._connection.target
        mav = self._connection.mav
        with self._connection.subscribe("PARAM_VALUE", "STATUSTEXT") as inbox:
            for _ in range(self.retries + 1):
                mav.param_set_send(system, component, name.encode(), wire, current.param_type)
                texts: list[mavlink.MAVLink_message] = []
                echo = await self._wait_named(inbox, name, texts)
                if echo is None:
                    continue
                if echo.value != (value if echo.is_int else float32(value)):
                    why = [t for _, t in joined_texts(texts) if t.startswith(f"refused {name}:")]
                    because = f" ({why[-1].removeprefix('refused ')})" if why else ""
                    kept = f"vehicle kept {echo.value:g}, refused {value:g}"
                    raise ParamError(f"parameter {name}: {kept}{because}")
                return echo
        raise GcsTimeoutError(f"parameter {name}: no PARAM_VALUE after {self.retries + 1} tries")

    async def _collect(self, inbox: Subscription, found: dict[int, Param]) -> int | None:
        """Gather PARAM_VALUEs until none arrives for ``timeout_s``; the last param_count seen."""
        count = None
        while True:
            try:
                msg = await inbox.get(self.timeout_s)
            except GcsTimeoutError:
                return count
            count = msg.param_count
            found[msg.param_index] = await self._decode(msg)

    async def _wait_named(
        self, inbox: Subscription, name: str, texts: list[mavlink.MAVLink_message]
    ) -> Param | None:
        """The PARAM_VALUE of ``name`` within ``timeout_s`` (None on timeout); the STATUSTEXTs meanwhile
        go into ``texts``, and one saying ``unknown parameter NAME`` raises :class:`ParamError`."""
        async for msg in inbox.within(self.timeout_s):
            if msg.get_type() == "STATUSTEXT":
                texts.append(msg)
                if msg.text == f"unknown parameter {name}":
                    raise ParamError(f"parameter {name} not found (the vehicle: {msg.text})")
            elif msg.param_id == name:
                return await self._decode(msg)
        return None

    async def _decode(self, msg: mavlink.MAVLink_message) -> Param:
        value = float(msg.param_value)
        fmt = _INT_FORMATS.get(msg.param_type)
        if fmt is not None and await self._is_bytewise():
            value = float(struct.unpack(fmt, struct.pack("<f", value)[: struct.calcsize(fmt)])[0])
        return Param(msg.param_id, value, msg.param_type, msg.param_index)

    async def _encode(self, value: float, param_type: int) -> float:
        fmt = _INT_FORMATS.get(param_type)
        if fmt is None or not await self._is_bytewise():
            return float(value)
        raw = struct.pack(fmt, int(value)).ljust(4, b"\0")
        return struct.unpack("<f", raw)[0]

    async def _is_bytewise(self) -> bool:
        """Whether the vehicle packs integers bytewise (else C-cast), from AUTOPILOT_VERSION."""
        if self._bytewise is None:
            version = self._connection.latest.get("AUTOPILOT_VERSION")
            if version is None:
                version = await self._request_version()
            capabilities = version.capabilities if version is not None else 0
            self._bytewise = bool(capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE)
        return self._bytewise

    async def _request_version(self) -> mavlink.MAVLink_message | None:
        """Ask for AUTOPILOT_VERSION; None (C-cast assumed) if the vehicle does not send one."""
        with self._connection.subscribe("AUTOPILOT_VERSION") as inbox:
            try:
                await self._commands.request_message(mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
                return await inbox.get(self.timeout_s)
            except GcsError:
                return None
