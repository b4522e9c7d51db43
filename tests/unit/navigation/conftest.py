"""Fixtures for the navigation tests: a commander flown by an ideal "vehicle follows the reference" loop."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from autopilot.navigation.arming import VehicleHealth
from autopilot.navigation.commander import Commander
from autopilot.navigation.config import NavigationConfig
from autopilot.navigation.events import Event, ItemReached, StatusText
from autopilot.topics import EstimatedState, MissionItem
from flightkit.frames import GRAVITY_MPS2, ned_to_geodetic
from flightkit.home import GeodeticPoint

HOME = (47.397742, 8.545594, 488.0)
HEALTHY = VehicleHealth(ekf_healthy=True, gps_fix_ok=True, sensors_present=True, gcs_link_ok=True)
THRUST_TO_WEIGHT = 2.0
IDLE_THRUST = 0.05
PUSHING_THRUST = 0.1
STEP_US = 20_000  # the commander's 50 Hz


class IdealVehicle:
    """A kinematic vehicle that flies the reference exactly, 50 Hz, on simulated time.

    It cannot sink into the ground (z <= 0: pushing down it reports a low thrust fraction), idles
    on the ground while armed with the motors not engaged, and can be held in place (``stuck``) to play
    a vehicle that lags its reference. Its thrust fraction is what an ideal controller would command at
    thrust-to-weight 2 (hover 0.5).
    """

    def __init__(self, commander: Commander) -> None:
        self.commander = commander
        self.health = HEALTHY
        self.time_us = 0
        self.pos_ned_m = np.zeros(3)
        self.vel_ned_mps = np.zeros(3)
        self.thrust_fraction = 0.0
        self.stuck = False
        self.events: list[Event] = []
        self.log: list[tuple[float, np.ndarray, np.ndarray, int]] = []  # (t s, pos, ref vel, mode custom)

    @property
    def t_s(self) -> float:
        return self.time_us * 1e-6

    def state(self) -> EstimatedState:
        return EstimatedState(self.time_us, self.pos_ned_m.copy(), self.vel_ned_mps.copy(), valid=True)

    def step(self) -> None:
        """Commander update at now, then move to where the reference says the vehicle is one step later."""
        c = self.commander
        c.update(self.time_us, self.state(), self.health, self.thrust_fraction)
        self.events += c.pop_events()
        ref = c.reference(self.time_us, STEP_US * 1e-6, 1)
        self.log.append((self.t_s, self.pos_ned_m.copy(), ref.vel_ned_mps[0].copy(), c.custom_mode))
        self.time_us += STEP_US
        if not c.armed:
            self.vel_ned_mps = np.zeros(3)
            self.thrust_fraction = 0.0 if self.pos_ned_m[2] >= 0.0 else 0.5
            return
        if not c.motors_engaged:
            self.vel_ned_mps = np.zeros(3)
            self.thrust_fraction = IDLE_THRUST
            return
        if self.stuck:
            self.vel_ned_mps = np.zeros(3)
            self.thrust_fraction = 0.5
            return
        pos, vel, acc = ref.pos_ned_m[1].copy(), ref.vel_ned_mps[1].copy(), ref.acc_ned_mps2[1]
        if pos[2] >= 0.0 and vel[2] >= 0.0:  # on the ground, pushing down
            pos[2], vel[2] = 0.0, 0.0
            self.thrust_fraction = PUSHING_THRUST
        else:
            self.thrust_fraction = (GRAVITY_MPS2 - acc[2]) / (THRUST_TO_WEIGHT * GRAVITY_MPS2)
        self.pos_ned_m, self.vel_ned_mps = pos, vel

    def run_for(self, duration_s: float) -> None:
        for _ in range(round(duration_s * 1e6 / STEP_US)):
            self.step()

    def run_until(self, done: Callable[[], bool], timeout_s: float) -> float:
        """Step until ``done()``; return the time (s); fail the test on timeout."""
        end_us = self.time_us + round(timeout_s * 1e6)
        while not done():
            if self.time_us >= end_us:
                pytest.fail(f"condition not met within {timeout_s} s (t = {self.t_s:.2f} s)")
            self.step()
        return self.t_s

    def texts(self) -> list[str]:
        return [e.text for e in self.events if isinstance(e, StatusText)]

    def reached(self) -> list[int]:
        return [e.seq for e in self.events if isinstance(e, ItemReached)]

    @property
    def height_m(self) -> float:
        return -float(self.pos_ned_m[2])


def mission_item(
    seq: int, command: int, ned: tuple[float, float, float] | None = None, params=(0.0, 0.0, 0.0, 0.0)
):
    """A stored mission item; ``ned`` (m around HOME, alt relative) or no position."""
    if ned is None:
        lat = lon = alt = float("nan")
    else:
        lat, lon, _ = ned_to_geodetic(np.array(ned, dtype=float), *HOME)
        alt = -ned[2]
    return MissionItem(
        seq, command, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, tuple(params), lat, lon, alt, True
    )


@pytest.fixture
def make_vehicle() -> Callable[..., IdealVehicle]:
    """Build an ideal vehicle around a fresh commander with home set; keyword args override the config."""

    def make(**overrides: float) -> IdealVehicle:
        commander = Commander(dataclasses.replace(NavigationConfig(), **overrides))
        commander.set_origin(GeodeticPoint(*HOME))
        vehicle = IdealVehicle(commander)
        vehicle.step()
        vehicle.events.clear()
        return vehicle

    return make


@pytest.fixture
def vehicle(make_vehicle: Callable[..., IdealVehicle]) -> IdealVehicle:
    """An ideal vehicle with the default configuration, disarmed on the ground at home."""
    return make_vehicle()


@pytest.fixture
def hovering(vehicle: IdealVehicle) -> IdealVehicle:
    """The ideal vehicle armed, taken off to MIS_TAKEOFF_ALT and holding (AUTO.LOITER)."""
    assert vehicle.commander.arm().accepted
    assert vehicle.commander.takeoff(None).accepted
    vehicle.run_until(lambda: vehicle.commander.mode.sub == 3, timeout_s=5.0)
    vehicle.run_for(0.5)
    vehicle.events.clear()
    return vehicle
