"""Failure injection without sockets: the sensor filter between the HIL decoding and the flight core,
and MAV_CMD_INJECT_FAILURE's answers (SYS_FAILURE_EN, sensor units, motors forwarded to the plant)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.failure_injection import (
    ACCEL,
    BARO,
    GARBAGE,
    GPS,
    GYRO,
    MAG,
    MOTOR,
    OFF,
    OK,
    STUCK,
    WRONG,
    FailureCommands,
    SensorFailures,
)
from autopilot.services.commands import CommandRequest
from autopilot.topics import BaroSample, GnssFix, ImuSample, MagSample
from flightkit.transport import mavlink


def imu(t_us: int, value: float) -> ImuSample:
    return ImuSample(t_us, np.full(3, value), np.full(3, -value))


def test_without_failures_every_sample_passes_untouched() -> None:
    f = SensorFailures()
    gps = GnssFix(0, 47.4, 8.5, 488.0, np.zeros(3), 0.5, 0.8, 3, 12)
    samples = (imu(0, 1.0), BaroSample(0, 488.0), MagSample(0, np.ones(3)))
    assert f.gps(gps) is gps
    assert f.imu(samples[0]) is samples[0]
    assert f.baro(samples[1]) is samples[1] and f.baro(None) is None
    assert f.mag(samples[2]) is samples[2] and f.mag(None) is None


def test_gps_off_keeps_every_fix_until_repaired() -> None:
    f = SensorFailures()
    gps = GnssFix(0, 47.4, 8.5, 488.0, np.zeros(3), 0.5, 0.8, 3, 12)
    f.inject(GPS, OFF)
    assert f.gps(gps) is None
    f.inject(GPS, OK)
    assert f.gps(gps) is gps


def test_a_stuck_baro_repeats_its_last_reading_at_the_new_time() -> None:
    f = SensorFailures()
    f.baro(BaroSample(0, 490.0))
    f.inject(BARO, STUCK)
    stuck = f.baro(BaroSample(20_000, 495.0))
    assert stuck == BaroSample(20_000, 490.0)
    f.inject(BARO, OFF)
    assert f.baro(BaroSample(40_000, 495.0)) is None


def test_a_stuck_gyro_freezes_the_rates_and_leaves_the_accelerometer_live() -> None:
    f = SensorFailures()
    f.imu(imu(0, 1.0))
    f.inject(GYRO, STUCK)
    out = f.imu(imu(4000, 2.0))
    assert out.time_us == 4000
    assert np.array_equal(out.gyro_frd_rps, np.full(3, -1.0))
    assert np.array_equal(out.accel_frd_mps2, np.full(3, 2.0))
    f.inject(ACCEL, STUCK)
    both = f.imu(imu(8000, 3.0))
    assert np.array_equal(both.accel_frd_mps2, np.full(3, 2.0))
    assert np.array_equal(both.gyro_frd_rps, np.full(3, -1.0))


def test_garbage_mag_readings_are_random_but_the_same_each_run() -> None:
    readings = []
    for _ in range(2):
        f = SensorFailures()
        f.inject(MAG, GARBAGE)
        readings.append([f.mag(MagSample(k, np.array([0.2, 0.0, 0.4]))).field_frd_gauss for k in range(50)])  # type: ignore[union-attr]
    assert np.array_equal(readings[0], readings[1])
    norms = [float(np.linalg.norm(r)) for r in readings[0]]
    assert np.std(norms) > 0.1  # nothing like a steady 0.48 gauss


@pytest.mark.parametrize(("unit", "failure_type"), [(GPS, STUCK), (GYRO, OFF), (MAG, WRONG), (7, OFF)])
def test_failures_this_input_cannot_make_are_refused(unit: int, failure_type: int) -> None:
    with pytest.raises(ValueError):
        SensorFailures().inject(unit, failure_type)


class Texts:
    def __init__(self) -> None:
        self.sent: list[str] = []

    def warning(self, text: str) -> None:
        self.sent.append(text)


def request(*params: float) -> CommandRequest:
    full = (*params, *([0.0] * (7 - len(params))))
    return CommandRequest(mavlink.MAV_CMD_INJECT_FAILURE, full, None, 255, 190, None)  # type: ignore[arg-type]


def commands(enabled: bool = True, plant: bool = True) -> tuple[FailureCommands, list, Texts]:
    forwarded: list[tuple[int, int, float]] = []

    def forward(failure_type: int, motor: int, fraction: float) -> bool:
        forwarded.append((failure_type, motor, fraction))
        return plant

    texts = Texts()
    return FailureCommands(lambda: enabled, SensorFailures(), forward, texts), forwarded, texts  # type: ignore[arg-type]


def test_nothing_is_injected_unless_sys_failure_en_is_1() -> None:
    handler, forwarded, _ = commands(enabled=False)
    result = handler.inject(request(GPS, OFF))
    assert result.result == mavlink.MAV_RESULT_DENIED and "SYS_FAILURE_EN" in result.reason
    assert not handler.sensors.failures and not forwarded


def test_a_motor_failure_goes_to_the_plant_and_a_sensor_failure_stays_here() -> None:
    handler, forwarded, texts = commands()
    assert handler.inject(request(MOTOR, WRONG, 2, 0.5)).result == mavlink.MAV_RESULT_ACCEPTED
    assert forwarded == [(WRONG, 2, 0.5)]
    assert handler.inject(request(GPS, OFF)).result == mavlink.MAV_RESULT_ACCEPTED
    assert handler.sensors.failures == {GPS: OFF}
    assert handler.inject(request(GPS, OK)).result == mavlink.MAV_RESULT_ACCEPTED
    assert texts.sent == [
        "Failure injected: motor 2 wrong", "Failure injected: gps off", "Failure cleared: gps"
    ]


def test_bad_or_unsupported_injections_are_answered_with_the_reason() -> None:
    handler, _, _ = commands()
    assert handler.inject(request(MOTOR, STUCK, 1)).result == mavlink.MAV_RESULT_UNSUPPORTED
    assert handler.inject(request(MOTOR, OFF, 7)).result == mavlink.MAV_RESULT_DENIED
    assert handler.inject(request(GYRO, OFF)).result == mavlink.MAV_RESULT_UNSUPPORTED
    assert handler.inject(request(math.nan, OFF)).result == mavlink.MAV_RESULT_DENIED
    no_plant, _, _ = commands(plant=False)
    assert no_plant.inject(request(MOTOR, OFF, 1)).result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED
