"""No stalls, on real sockets.

- The real plant (:class:`sitl.plant.Plant` behind its :class:`sitl.bridge.HilBridge`) and the real
  autopilot wiring (:class:`autopilot.app.Autopilot` on the real :class:`autopilot.hil.HilLink`) in
  lockstep over loopback UDP, a pymavlink ground station on its GCS link: frames whose vehicle-level
  controller raises (a test double installed through ``FlightCore.controller``) are answered, the
  vehicle hovers on, the ground station hears of it in STATUSTEXTs held back when they repeat, and
  SYS_STATUS counts them.
- Telemetry built from a broken estimate (NaN, infinite, beyond float32) keeps streaming, with the
  documented values for "unknown".
"""

from __future__ import annotations

import argparse
import asyncio
import dataclasses
import math
import re
from collections.abc import Callable

import numpy as np
import pytest

from autopilot.app import Autopilot
from autopilot.flight import FlightCore
from autopilot.hil import HilLink
from autopilot.records import EstimateRecord, EstimatorReport, FlightRecord
from autopilot.services.links import LinkSet
from autopilot.services.streams import StreamScheduler
from autopilot.telemetry import Telemetry
from autopilot.topics import AttitudeThrustSetpoint, EstimatedState, TorqueThrustSetpoint
from flightkit.addresses import LinkAddress
from flightkit.airframe import load_airframe
from flightkit.mavfields import INT16_MAX, INT32_MAX, UINT16_MAX
from launcher.ports import free_udp_ports
from sitl.bridge import HilBridge
from sitl.plant import Plant, PlantConfig
from tests.protocol.services.harness import GroundStation, run
from tests.unit.autopilot.test_flight_core import FRAME_US, _defaults, _run_at_rest

pytestmark = pytest.mark.timeout(240)

HOVER_M = 3.0
BURST = 30  # frames failing in a row: 0.12 s, held motors, below the 0.2 s of flight termination


class FailsNext:
    """A vehicle-level controller that raises in the next ``failing`` frames and otherwise flies the
    one it wraps."""

    def __init__(self, inner) -> None:  # noqa: ANN001 - any VehicleController
        self.inner = inner
        self.failing = 0

    def update(self, state: EstimatedState, setpoint: AttitudeThrustSetpoint) -> TorqueThrustSetpoint:
        if self.failing > 0:
            self.failing -= 1
            raise RuntimeError("injected")
        return self.inner.update(state, setpoint)

    def reset(self, state: EstimatedState, last: TorqueThrustSetpoint | None) -> None:
        self.inner.reset(state, last)


def _statustexts(gcs: GroundStation) -> list[str]:
    """Every STATUSTEXT the ground station received, chunks joined."""
    texts: list[str] = []
    parts: dict[int, list[str]] = {}
    for m in gcs.log:
        if m.get_type() != "STATUSTEXT":
            continue
        if m.id == 0:
            texts.append(m.text)
            continue
        parts.setdefault(m.id, []).append(m.text)
        if len(m.text) < 50:
            texts.append("".join(parts.pop(m.id)))
    return texts


async def _until(condition: Callable[[], bool], timeout_s: float, what: str) -> None:
    try:
        async with asyncio.timeout(timeout_s):
            while not condition():
                await asyncio.sleep(0.005)
    except TimeoutError:
        raise AssertionError(f"no {what} within {timeout_s:g} s") from None


def test_frames_that_raise_in_lockstep_are_answered_and_the_hover_goes_on() -> None:
    async def scenario() -> None:
        plant = Plant(PlantConfig(airframe=load_airframe(), seed=0))
        bridge = HilBridge(plant, speed=0.0)
        (port,) = free_udp_ports(1)
        await bridge.open("127.0.0.1", port)
        gcs = await GroundStation.open()
        links = await LinkSet.open([LinkAddress("udpout", "127.0.0.1", gcs.port)])
        opts = argparse.Namespace(
            state_dir=None, controller="mpc", params=None, param_values={}, signing_key=None
        )
        app = Autopilot(opts, links)
        hil = HilLink(LinkAddress("udpout", "127.0.0.1", port), 1, app, app.on_truth)
        await hil.open()
        running = asyncio.create_task(bridge.run())
        core = app.core
        try:
            # GIVEN a vehicle hovering at 3 m
            await _until(lambda: core.commander.prearm_ok, 60, "pre-arm checks")
            assert core.commander.arm().accepted and core.commander.takeoff(HOVER_M).accepted
            hover_us = core.record.time_us + 8_000_000
            await _until(lambda: core.record.time_us > hover_us, 60, "the hover")
            hover_m = -plant.state.pos_ned_m[2]
            assert abs(hover_m - HOVER_M) < 0.2
            mpc = core.controller("mpc")
            failing = FailsNext(mpc.vehicle)
            mpc.vehicle = failing

            async def fail(frames: int) -> None:
                answered = bridge.stats.frames_answered
                failing.failing = frames
                await _until(lambda: bridge.stats.frames_answered >= answered + frames + 250, 60, "1 s more")

            # WHEN one frame raises, then (within a second of wall time) a burst of 30, then another
            await fail(1)
            await fail(BURST)
            await asyncio.sleep(1.1)  # the STATUSTEXT limiter's window (wall clock)
            await fail(1)
            # THEN every frame was answered (the plant went on) and the vehicle hovers where it was
            assert core.record.frame_errors == BURST + 2 and core.commander.armed
            assert abs(-plant.state.pos_ned_m[2] - hover_m) < 0.1
            # AND the ground station heard of each, repeats held back and counted in the next text
            await asyncio.sleep(0.2)
            texts = [t for t in _statustexts(gcs) if t.startswith("frame failed")]
            assert 1 < len(texts) <= 7, texts
            assert all(t.startswith("frame failed, motors held: RuntimeError in test_no_stalls.py:update")
                       for t in texts)
            held = [int(m.group(1)) for t in texts if (m := re.search(r"\((\d+) more held back\)", t))]
            assert held and len(texts) + sum(held) == BURST + 2, texts
            errors = [m.errors_count2 for m in gcs.log if m.get_type() == "SYS_STATUS"]
            assert errors[-1] == BURST + 2
        finally:
            bridge.stop()
            await running
            hil.close()
            bridge.close()
            links.close()
            gcs.close()

    run(scenario, timeout_s=200)


class BrokenEstimate:
    """A flight core whose estimate went bad: the record of an aligned, armed core with a NaN / infinite
    estimate and motors, variances that make no sense, and the real commander (home and origin set)."""

    def __init__(self, core: FlightCore) -> None:
        self.commander = core.commander
        self._core = core
        record = core.record
        nan = math.nan
        state = EstimatedState(
            record.time_us, np.full(3, nan), np.array([1e300, -math.inf, nan]), np.full(4, nan),
            np.full(3, math.inf), np.full(3, nan), valid=False,
        )
        self.record: FlightRecord = dataclasses.replace(
            record, estimate=EstimateRecord(state, record.estimate.validity), motors=(nan,) * 4,
        )
        self._report = EstimatorReport(record.time_us, core.estimator_report().health, (nan, 1.0, -1.0))

    def estimator_report(self) -> EstimatorReport:
        return self._report

    def take_solves(self):  # type: ignore[no-untyped-def]
        return self._core.take_solves()


def test_telemetry_built_from_a_broken_estimate_keeps_streaming_with_unknown_values() -> None:
    async def scenario() -> None:
        core = FlightCore(_defaults(), load_airframe())
        _run_at_rest(core, 0, 2500)
        assert core.commander.arm().accepted
        gcs = await GroundStation.open()
        links = await LinkSet.open([LinkAddress("udpout", "127.0.0.1", gcs.port)])
        try:
            streams = StreamScheduler(links)
            Telemetry(BrokenEstimate(core), links).register(streams)  # type: ignore[arg-type]
            # WHEN 2 s of frames pass
            t0_us = core.record.time_us
            for k in range(1, 501):
                streams.tick(t0_us + k * FRAME_US)
                if k % 50 == 0:
                    await asyncio.sleep(0.01)
            await asyncio.sleep(0.2)
            # THEN every stream came at its rate, none failed
            assert streams.builder_errors == 0
            counts = {t: gcs.count(t) for t in ("SYS_STATUS", "ATTITUDE", "LOCAL_POSITION_NED",
                                                 "GLOBAL_POSITION_INT", "VFR_HUD", "ESTIMATOR_STATUS",
                                                 "SERVO_OUTPUT_RAW", "HOME_POSITION", "GPS_RAW_INT")}
            assert counts == {"SYS_STATUS": 2, "ATTITUDE": 40, "LOCAL_POSITION_NED": 20,
                              "GLOBAL_POSITION_INT": 20, "VFR_HUD": 8, "ESTIMATOR_STATUS": 2,
                              "SERVO_OUTPUT_RAW": 20, "HOME_POSITION": 1, "GPS_RAW_INT": 10}
            latest = {m.get_type(): m for m in gcs.log}
            # AND with the documented values: NaN floats, ±inf beyond float32, integer maxima
            local = latest["LOCAL_POSITION_NED"]
            assert math.isnan(local.x) and local.vx == math.inf and local.vy == -math.inf
            assert math.isnan(latest["ATTITUDE"].roll) and latest["ATTITUDE"].rollspeed == math.inf
            glob = latest["GLOBAL_POSITION_INT"]
            assert (glob.lat, glob.lon, glob.alt, glob.relative_alt) == (INT32_MAX,) * 4
            assert (glob.vx, glob.vy, glob.vz, glob.hdg) == (INT16_MAX, INT16_MAX, INT16_MAX, UINT16_MAX)
            hud = latest["VFR_HUD"]
            assert (hud.heading, hud.throttle) == (INT16_MAX, UINT16_MAX) and math.isnan(hud.alt)
            assert latest["SERVO_OUTPUT_RAW"].servo1_raw == UINT16_MAX
            estimator = latest["ESTIMATOR_STATUS"]
            assert math.isnan(estimator.pos_horiz_accuracy) and math.isnan(estimator.pos_vert_accuracy)
        finally:
            links.close()
            gcs.close()

    run(scenario, timeout_s=120)
