"""The solvers' health counters on the wire: NAMED_VALUE_INT ``MPC_FAIL`` / ``MPC_FALLBK`` from the real
autopilot wiring (:class:`autopilot.app.Autopilot`, frames fed as the HIL link feeds them) to a pymavlink
ground station over loopback UDP, at 1 Hz of simulated time and under SET_MESSAGE_INTERVAL; they are
the totals the flight core's record holds.
"""

from __future__ import annotations

import argparse
import asyncio
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

import numpy as np

from autopilot.app import Autopilot
from autopilot.control.registry import FlightController
from autopilot.services.links import LinkSet
from autopilot.topics import EstimatedState, ImuSample, ReferenceHorizon
from flightkit.addresses import LinkAddress
from flightkit.frames import GRAVITY_MPS2
from flightkit.transport import mavlink
from tests.protocol.services.harness import GroundStation, run

FRAME_US = 4000  # the 250 Hz IMU frame
NAMED_VALUE_INT = mavlink.MAVLINK_MSG_ID_NAMED_VALUE_INT
HOVER_NED_M = np.array([0.0, 0.0, -5.0])


@asynccontextmanager
async def linked_autopilot() -> AsyncIterator[tuple[Autopilot, GroundStation]]:
    """The autopilot (MPC flying) with one link to a ground station."""
    gcs = await GroundStation.open()
    links = await LinkSet.open([LinkAddress("udpout", "127.0.0.1", gcs.port)])
    try:
        yield Autopilot(argparse.Namespace(state_dir=None, controller="mpc", signing_key=None), links), gcs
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


def _counters(gcs: GroundStation, since: int) -> list[tuple[str, int, int]]:
    """(name, value, time_boot_ms) of every NAMED_VALUE_INT received since log index ``since``."""
    return [(m.name, m.value, m.time_boot_ms) for m in gcs.log[since:] if m.get_type() == "NAMED_VALUE_INT"]


def _step(ctl: FlightController, time_us: int, pos_ned_m: np.ndarray, target_ned_m: np.ndarray) -> None:
    """One position step of ``ctl`` from ``pos_ned_m`` towards a held ``target_ned_m``."""
    rows = ctl.reference.n + 1
    ref = ReferenceHorizon(
        time_us, ctl.reference.dt_s, np.tile(target_ned_m, (rows, 1)), np.zeros((rows, 3)),
        np.zeros((rows, 3)), np.zeros(rows),
    )
    ctl.position.update(EstimatedState(time_us=time_us, pos_ned_m=pos_ned_m, valid=True), ref)


def test_counters_stream_at_1_hz_and_keep_their_totals_across_controller_rebuilds() -> None:
    async def scenario() -> None:
        async with linked_autopilot() as (app, gcs):
            frames = Frames(app)
            # GIVEN a nominal autopilot WHEN 2.9 s of simulated time pass
            await frames.run(2.9)
            # THEN both counters arrive once a second, zero, stamped with the simulated time
            heard = _counters(gcs, 0)
            assert [(name, value) for name, value, _ in heard] == [("MPC_FAIL", 0), ("MPC_FALLBK", 0)] * 3
            stamps_ms = [t for _, _, t in heard]
            assert stamps_ms[0::2] == stamps_ms[1::2]
            assert stamps_ms[0::2] == [FRAME_US // 1000, 1000, 2000]  # due from the first frame on

            # WHEN, between two reports, an iteration limit of 10 (rebuilding the MPC) makes one QP
            # fail, a non-finite estimate is refused (a fallback without a solve), and the MPC is
            # rebuilt once more
            app.params.set("LMPC_MAX_ITER", 10)
            mpc = app.core.controller("mpc")
            _step(mpc, frames.time_us, HOVER_NED_M.copy(), HOVER_NED_M + [5.0, 0.0, 0.0])
            _step(mpc, frames.time_us + 20_000, np.array([0.0, 0.0, np.inf]), HOVER_NED_M)
            app.params.set("LMPC_MAX_ITER", 400)
            since = len(gcs.log)
            await frames.run(2.0)
            # THEN the totals since start are reported: one failure, two fallbacks
            assert [(name, value) for name, value, _ in _counters(gcs, since)] == [
                ("MPC_FAIL", 1), ("MPC_FALLBK", 2)
            ] * 2
            totals = app.core.record.diagnostics_of("mpc")  # carried over the rebuild
            assert totals.solver is not None and (totals.solver.failures, totals.fallbacks) == (1, 2)

    run(scenario)


def test_set_message_interval_and_request_message_apply_to_the_counters() -> None:
    async def scenario() -> None:
        async with linked_autopilot() as (app, gcs):
            frames = Frames(app)
            await frames.run(0.1)  # the ground station learns the vehicle's address
            # WHEN the ground station asks for 5 Hz THEN both come five times a second
            ack = await gcs.command_long(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, NAMED_VALUE_INT, 200_000)
            assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED
            since = len(gcs.log)
            await frames.run(2.0)
            assert abs(len(_counters(gcs, since)) - 2 * 10) <= 2  # window edges: one pair either way
            # WHEN it turns them off THEN none come, and a request sends both once
            await gcs.command_long(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, NAMED_VALUE_INT, -1)
            since = len(gcs.log)
            await frames.run(2.0)
            assert _counters(gcs, since) == []
            ack = await gcs.command_long(mavlink.MAV_CMD_REQUEST_MESSAGE, NAMED_VALUE_INT)
            assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED
            await asyncio.sleep(0.1)
            assert [name for name, _, _ in _counters(gcs, since)] == ["MPC_FAIL", "MPC_FALLBK"]

    run(scenario)
