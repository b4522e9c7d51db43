"""Async MAVLink ground-station client in the spirit of MAVSDK-Python.

    async with connect("udpin:0.0.0.0:14550") as vehicle:
        await vehicle.mission.upload(items)
        await vehicle.commands.arm()
        async for status in vehicle.telemetry.status():
            ...

Errors are typed (:mod:`gcs.client.errors`); streams are async generators; modes use PX4's encoding.
"""

from gcs.client.connection import DEFAULT_URL, Connection, Subscription
from gcs.client.errors import (
    CommandDeniedError,
    FlightFailedError,
    GcsError,
    GcsTimeoutError,
    LinkLostError,
    MissionMismatchError,
    MissionRefusedError,
    NoVehicleError,
    ParamError,
    SigningSetupError,
)
from gcs.client.mission import MissionItem
from gcs.client.modes import FlightMode
from gcs.client.params import Param
from gcs.client.vehicle import Vehicle, connect

__all__ = [
    "DEFAULT_URL",
    "CommandDeniedError",
    "Connection",
    "FlightFailedError",
    "FlightMode",
    "GcsError",
    "GcsTimeoutError",
    "LinkLostError",
    "MissionItem",
    "MissionMismatchError",
    "MissionRefusedError",
    "NoVehicleError",
    "Param",
    "ParamError",
    "SigningSetupError",
    "Subscription",
    "Vehicle",
    "connect",
]
