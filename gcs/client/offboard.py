"""Offboard setpoints (MAVSDK's ``offboard``): SET_POSITION_TARGET_LOCAL_NED, streamed as PX4 wants them.

A setpoint is position and velocity in the vehicle's local NED frame (LOCAL_POSITION_NED's, around
its origin) and a heading; acceleration and yaw rate are left free. PX4 (and this autopilot) stop
following a stream that falls silent for COM_OF_LOSS_T, so :meth:`OffboardClient.streaming` repeats
the setpoint on the wall clock while its block runs.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncIterator
from dataclasses import dataclass

from flightkit.transport import mavlink
from gcs.client.connection import Connection

STREAM_PERIOD_S = 0.05
"""Wall time between two sends of a streamed setpoint (20 Hz; COM_OF_LOSS_T is 1 s by default)."""
POSITION_VELOCITY_YAW_MASK = (
    mavlink.POSITION_TARGET_TYPEMASK_AX_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AY_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AZ_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
)
"""type_mask of a setpoint with position, velocity and heading (PX4's 0x9C0)."""


@dataclass(frozen=True)
class PositionTarget:
    """A setpoint in the vehicle's local NED frame: position (m), velocity (m/s), heading (rad)."""

    pos_ned_m: tuple[float, float, float]
    vel_ned_mps: tuple[float, float, float]
    yaw_rad: float


class OffboardClient:
    """Sends setpoints to the vehicle of ``connection``."""

    def __init__(self, connection: Connection) -> None:
        self._connection = connection

    def send(self, target: PositionTarget) -> None:
        """One SET_POSITION_TARGET_LOCAL_NED."""
        system, component = self._connection.target
        self._connection.mav.set_position_target_local_ned_send(
            0, system, component, mavlink.MAV_FRAME_LOCAL_NED, POSITION_VELOCITY_YAW_MASK,
            *target.pos_ned_m, *target.vel_ned_mps, 0.0, 0.0, 0.0, target.yaw_rad, 0.0,
        )

    @contextlib.asynccontextmanager
    async def streaming(
        self, target: PositionTarget, period_s: float = STREAM_PERIOD_S
    ) -> AsyncIterator[None]:
        """Send ``target`` now and every ``period_s`` (wall) until the block ends."""

        async def repeat() -> None:
            while True:
                self.send(target)
                await asyncio.sleep(period_s)

        task = asyncio.create_task(repeat())
        await asyncio.sleep(0)  # the first send goes out before the block's first command
        try:
            yield
        finally:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task
