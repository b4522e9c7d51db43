"""Touchdown: from the moment a landing meets the ground until disarm, no controller commands a body rate
above ``TOUCHDOWN_RATE_MAX_DPS``.

The real plant (:class:`sitl.plant.Plant` behind its :class:`sitl.bridge.HilBridge`) and the autopilot's
real HIL link (:class:`autopilot.hil.HilLink`) in lockstep over loopback UDP, the flight core between
them; the test takes off, lands, and reads the rate setpoint of every 250 Hz control step from the
flight core's record (for ``mpc-att`` the body rates its MPC plans for the next step), with the plant's
true height beside it (truth judges; it never reaches the autopilot), and the body-rate bound the flight
core hands the vehicle level.
"""

from __future__ import annotations

import asyncio
from dataclasses import dataclass

import numpy as np
import pytest

from autopilot.app import CONFIG_CLASSES
from autopilot.control.inner_loop import TOUCHDOWN_RATE_MAX_DPS
from autopilot.flight import FlightCore
from autopilot.hil import HilLink
from autopilot.paramspec import specs_of
from autopilot.topics import BaroSample, GnssFix, ImuSample, MagSample
from flightkit.addresses import LinkAddress
from flightkit.airframe import load_airframe
from flightkit.controllers import controller_info, controller_names
from launcher.ports import free_udp_ports
from sitl.bridge import HilBridge
from sitl.plant import Plant, PlantConfig

pytestmark = pytest.mark.timeout(240)

TAKEOFF_AT_S, HOVER_S, ALT_M = 12.0, 4.0, 1.5
END_S = 60.0  # simulated time by which the flight must have landed and disarmed
TOUCHDOWN_HEIGHT_M = 0.1  # true height below which the vehicle counts as touching down


@dataclass(frozen=True)
class Step:
    """One 250 Hz control step: simulated time, the plant's true height and ground contact, what the
    commander says, and the body-rate setpoint flown (deg/s, FRD; None when none is commanded)."""

    time_s: float
    true_height_m: float
    on_ground: bool
    touchdown: bool
    armed: bool
    landing: bool
    rates_dps: np.ndarray | None
    rate_limit_dps: np.ndarray | None  # the body-rate bound the flight core handed the vehicle level


class LandingFlight:
    """Arms at :data:`TAKEOFF_AT_S`, takes off to :data:`ALT_M`, hovers, lands; records every step."""

    def __init__(self, controller: str, plant: Plant) -> None:
        values = {spec.name: spec.default for cls in CONFIG_CLASSES for spec in specs_of(cls)}
        values["CTRL_TYPE"] = controller_info(controller).ctrl_type
        self.core = FlightCore(values, load_airframe())
        self.plant = plant
        self.steps: list[Step] = []
        self.done = asyncio.Event()
        self._landing_from_s: float | None = None
        self._hover_from_s: float | None = None

    def on_gps(self, fix: GnssFix) -> None:
        self.core.on_gps(fix)

    def on_imu_frame(
        self, imu: ImuSample, baro: BaroSample | None, mag: MagSample | None
    ) -> tuple[tuple[float, float, float, float], bool]:
        truth = self.plant.state  # the plant waits for this frame's answer: the truth at the frame
        motors, armed = self.core.on_imu_frame(imu, baro, mag)
        record, commander = self.core.record, self.core.commander
        rates = None if record.rate_sp is None else np.degrees(record.rate_sp.rates_frd_rps)
        sp = record.attitude_sp
        limit = None if sp is None or sp.rate_max_frd_rps is None else np.degrees(sp.rate_max_frd_rps)
        self.steps.append(
            Step(imu.time_us * 1e-6, -truth.pos_ned_m[2], truth.on_ground, commander.touchdown, armed,
                 self._landing_from_s is not None, rates, limit)
        )
        return motors, armed

    def on_frame_answered(self, time_us: int) -> None:
        t_s, commander = time_us * 1e-6, self.core.commander
        if self._hover_from_s is None and t_s >= TAKEOFF_AT_S and commander.prearm_ok:
            assert commander.arm().accepted and commander.takeoff(ALT_M).accepted
            self._hover_from_s = t_s + ALT_M / 1.0 + 2.0  # climbed (with margin) by then
        elif self._landing_from_s is None and self._hover_from_s is not None and (
            t_s >= self._hover_from_s + HOVER_S
        ):
            assert commander.land().accepted
            self._landing_from_s = t_s
        elif (self._landing_from_s is not None and not commander.armed) or t_s >= END_S:
            self.done.set()


async def fly_landing(controller: str) -> list[Step]:
    """One flight on seed 0: the plant and the autopilot's HIL link in lockstep over loopback UDP."""
    plant = Plant(PlantConfig(airframe=load_airframe(), seed=0))
    bridge = HilBridge(plant, speed=0.0)
    (port,) = free_udp_ports(1)
    await bridge.open("127.0.0.1", port)
    flight = LandingFlight(controller, plant)
    link = HilLink(LinkAddress("udpout", "127.0.0.1", port), 1, flight, lambda msg: None)
    await link.open()
    running = asyncio.create_task(bridge.run())
    try:
        await flight.done.wait()
    finally:
        bridge.stop()
        await running
        link.close()
        bridge.close()
    return flight.steps


@pytest.mark.parametrize("controller", controller_names())
def test_from_touchdown_to_disarm_no_body_rate_above_the_limit(controller: str) -> None:
    # GIVEN a takeoff to 1.5 m and a landing flown by the controller
    steps = asyncio.run(fly_landing(controller))
    # THEN it landed and disarmed
    assert not steps[-1].armed and steps[-1].on_ground and any(s.landing for s in steps)
    # AND the land detector saw the touchdown within two position steps of the plant's ground contact
    contact = next(i for i, s in enumerate(steps) if s.landing and s.on_ground)
    detected = next(i for i, s in enumerate(steps) if s.landing and s.touchdown)
    assert 0.0 <= steps[detected].time_s - steps[contact].time_s <= 0.04
    # AND from the touchdown (the detector's, or a true height below 0.1 m: whichever is first) until
    # disarm, every control step's body-rate setpoint stays within the limit
    first = next(
        i for i, s in enumerate(steps) if s.landing and (s.touchdown or s.true_height_m < TOUCHDOWN_HEIGHT_M)
    )
    commanded = np.array([s.rates_dps for s in steps[first:] if s.rates_dps is not None])
    assert len(commanded) > 50  # at least 0.2 s on the ground before the motors idle
    largest_dps = float(np.abs(commanded).max())
    assert largest_dps <= TOUCHDOWN_RATE_MAX_DPS + 1e-9, f"{largest_dps:.1f} deg/s after touchdown"
    # AND from the detector's touchdown every step's vehicle level was given the limit (a controller
    # that plans its rates, mpc-att, plans within it; here even unlimited it would plan under 12 deg/s)
    limits = [s.rate_limit_dps for s in steps[detected:] if s.rates_dps is not None]
    assert all(lim is not None and np.all(lim <= TOUCHDOWN_RATE_MAX_DPS + 1e-9) for lim in limits)
