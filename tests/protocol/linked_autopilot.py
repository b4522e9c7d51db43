"""The real autopilot wiring (:class:`autopilot.app.Autopilot`) linked to a pymavlink ground station over
loopback UDP, fed IMU frames of a vehicle at rest as the HIL link feeds them (no plant)."""

from __future__ import annotations

import argparse
import asyncio
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

import numpy as np

from autopilot.app import Autopilot
from autopilot.services.links import LinkSet
from autopilot.topics import ImuSample
from flightkit.addresses import LinkAddress
from flightkit.frames import GRAVITY_MPS2
from tests.protocol.services.harness import GroundStation

FRAME_US = 4000  # the 250 Hz IMU frame


@asynccontextmanager
async def linked_autopilot() -> AsyncIterator[tuple[Autopilot, GroundStation]]:
    """The autopilot (MPC flying) with one link to a ground station."""
    gcs = await GroundStation.open()
    links = await LinkSet.open([LinkAddress("udpout", "127.0.0.1", gcs.port)])
    try:
        opts = argparse.Namespace(
            state_dir=None, controller="mpc", params=None, param_values={}, signing_key=None
        )
        yield Autopilot(opts, links), gcs
    finally:
        links.close()
        gcs.close()


class Frames:
    """Feeds the autopilot IMU frames of a vehicle at rest, each followed by the frame's telemetry."""

    def __init__(self, app: Autopilot) -> None:
        self.app = app
        self.time_us = 0

    async def run(self, duration_s: float) -> None:
        """``duration_s`` of simulated time, then a moment for the datagrams to arrive."""
        end_us = self.time_us + round(duration_s * 1e6)
        while self.time_us < end_us:
            self.time_us += FRAME_US
            imu = ImuSample(self.time_us, np.array([0.0, 0.0, -GRAVITY_MPS2]), np.zeros(3))
            self.app.on_imu_frame(imu, None, None)
            self.app.on_frame_answered(self.time_us)
        await asyncio.sleep(0.1)
