"""The :class:`Vehicle` facade (MAVSDK's ``System``): one connection, one client per MAVLink service."""

from __future__ import annotations

from collections.abc import AsyncIterator, Iterable
from contextlib import asynccontextmanager

from gcs.client.commands import CommandClient
from gcs.client.connection import DEFAULT_URL, Connection, Listener
from gcs.client.mission import MissionClient
from gcs.client.offboard import OffboardClient
from gcs.client.params import ParamClient
from gcs.client.signing import SigningClient
from gcs.client.telemetry import Telemetry, VehicleStatus, from_heartbeat


class Vehicle:
    """A vehicle on a link: ``commands``, ``mission``, ``offboard``, ``params``, ``signing`` and
    ``telemetry`` services."""

    def __init__(self, connection: Connection) -> None:
        self.connection = connection
        self.commands = CommandClient(connection)
        self.mission = MissionClient(connection)
        self.offboard = OffboardClient(connection)
        self.params = ParamClient(connection, self.commands)
        self.signing = SigningClient(connection)
        self.telemetry = Telemetry(connection)

    @classmethod
    async def open(
        cls,
        url: str = DEFAULT_URL,
        listeners: Iterable[Listener] = (),
        link_timeout_s: float = 5.0,
        signing_key: bytes | None = None,
    ) -> Vehicle:
        """Bind the link and start the GCS heartbeat (signed with ``signing_key`` if given); the vehicle
        may not be heard yet."""
        return cls(await Connection.open(url, listeners, link_timeout_s, signing_key))

    async def wait_heartbeat(self, timeout_s: float) -> VehicleStatus:
        """Wait for the vehicle; :class:`gcs.client.errors.NoVehicleError` after ``timeout_s``."""
        return from_heartbeat(await self.connection.wait_vehicle(timeout_s))

    async def close(self) -> None:
        """Stop the heartbeat and close the link."""
        await self.connection.close()

    async def __aenter__(self) -> Vehicle:
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.close()


@asynccontextmanager
async def connect(
    url: str = DEFAULT_URL,
    timeout_s: float = 10.0,
    listeners: Iterable[Listener] = (),
    link_timeout_s: float = 5.0,
    signing_key: bytes | None = None,
) -> AsyncIterator[Vehicle]:
    """``async with connect("udpin:0.0.0.0:14550") as vehicle:`` once the vehicle's heartbeat is heard."""
    vehicle = await Vehicle.open(url, listeners, link_timeout_s, signing_key)
    try:
        await vehicle.wait_heartbeat(timeout_s)
        yield vehicle
    finally:
        await vehicle.close()
