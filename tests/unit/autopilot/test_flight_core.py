"""The flight core frame by frame, without sockets: motors follow arming, launch and landing."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.app import CONFIG_CLASSES
from autopilot.flight import FlightCore
from autopilot.paramspec import specs_of
from autopilot.topics import BaroSample, GnssFix, ImuSample, MagSample
from flightkit.airframe import load_airframe
from flightkit.frames import GRAVITY_MPS2

HOME = (47.397742, 8.545594, 488.0)
FIELD_NED_GAUSS = 0.48 * np.array(
    [math.cos(math.radians(63.5)) * math.cos(math.radians(3.2)),
     math.cos(math.radians(63.5)) * math.sin(math.radians(3.2)),
     math.sin(math.radians(63.5))]
)
FRAME_US = 4000


def _defaults() -> dict[str, float]:
    return {spec.name: spec.default for cls in CONFIG_CLASSES for spec in specs_of(cls)}


def _run_at_rest(core: FlightCore, start_us: int, frames: int) -> list[tuple[float, ...]]:
    """Feed noise-free sensors of a vehicle standing level at home; the motor commands of each frame."""
    motors = []
    for k in range(frames):
        t = start_us + k * FRAME_US
        if k % 25 == 0:
            core.on_gps(GnssFix(t, *HOME, np.zeros(3), 0.5, 0.8, 3, 12))
        imu = ImuSample(t, np.array([0.0, 0.0, -GRAVITY_MPS2]), np.zeros(3))
        baro = BaroSample(t, HOME[2]) if k % 5 == 0 else None
        mag = MagSample(t, FIELD_NED_GAUSS.copy()) if k % 5 == 0 else None
        commands, _ = core.on_imu_frame(imu, baro, mag)
        motors.append(commands)
    return motors


@pytest.fixture
def aligned_core() -> FlightCore:
    core = FlightCore(_defaults(), load_airframe())
    _run_at_rest(core, 0, 2500)  # 10 s: aligned, origin fixed, pre-arm checks pass
    return core


def test_disarmed_motors_are_off_and_prearm_passes(aligned_core: FlightCore) -> None:
    assert aligned_core.motors == (0.0, 0.0, 0.0, 0.0)
    assert aligned_core.commander.prearm_ok, aligned_core.commander.prearm_reasons
    assert aligned_core.state.valid


def test_armed_on_the_ground_idles_then_takeoff_spins_up(aligned_core: FlightCore) -> None:
    core = aligned_core
    idle = core.allocator.config.cmd_min
    assert core.commander.arm().accepted
    motors = _run_at_rest(core, 2500 * FRAME_US, 50)
    assert all(m == (idle,) * 4 for m in motors[1:])
    assert core.commander.takeoff(5.0).accepted
    motors = _run_at_rest(core, 2550 * FRAME_US, 50)
    assert all(math.isfinite(c) and 0.0 <= c <= 1.0 for m in motors for c in m)
    hover_cmd = core.airframe.hover_rotor_speed_radps / core.airframe.rotor_speed_max_radps
    assert min(motors[-1]) > 0.9 * hover_cmd  # climbing: about hover thrust or more
    assert core.attitude_sp is not None and core.rate_sp is not None


def test_a_non_finite_imu_sample_never_reaches_the_motors(aligned_core: FlightCore) -> None:
    core = aligned_core
    assert core.commander.arm().accepted and core.commander.takeoff(5.0).accepted
    _run_at_rest(core, 2500 * FRAME_US, 50)
    t = 2550 * FRAME_US
    commands, armed = core.on_imu_frame(ImuSample(t, np.full(3, np.nan), np.full(3, np.nan)), None, None)
    assert armed and all(math.isfinite(c) for c in commands)
