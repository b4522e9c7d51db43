"""Ground alignment: level from the accelerometer, heading from the magnetometer."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.estimation import EkfConfig, NavigationEkf
from autopilot.estimation.config import HeightReference
from flightkit.frames import euler_from_quat
from tests.unit.estimation.simulation import SensorLog, at_rest, feed, simulate


def _align(log: SensorLog, config: EkfConfig | None = None) -> tuple[NavigationEkf, int]:
    ekf = NavigationEkf(config or EkfConfig())
    for k in range(len(log.imu)):
        feed(ekf, log, k)
        if ekf.aligned:
            return ekf, k
    raise AssertionError("never aligned")


@pytest.mark.parametrize(("roll_deg", "pitch_deg", "yaw_deg"), [(0, 0, 90), (4, -3, -135), (-2, 5, 10)])
def test_alignment_levels_from_accel_and_heads_from_mag(
    roll_deg: float, pitch_deg: float, yaw_deg: float
) -> None:
    # GIVEN a vehicle standing still with this attitude
    log = simulate(at_rest(roll_deg=roll_deg, pitch_deg=pitch_deg, yaw_deg=yaw_deg), 2.0, seed=7)
    # WHEN the filter aligns
    ekf, _ = _align(log)
    # THEN roll and pitch come from the accelerometer (error ~ accel bias / g) and yaw from the mag
    roll, pitch, yaw = np.degrees(euler_from_quat(ekf.state().quat_wxyz))
    assert roll == pytest.approx(roll_deg, abs=0.6)
    assert pitch == pytest.approx(pitch_deg, abs=0.6)
    assert (yaw - yaw_deg + 180) % 360 - 180 == pytest.approx(0.0, abs=1.5)


@pytest.mark.parametrize("height_ref", [HeightReference.BARO, HeightReference.GPS])
def test_alignment_takes_the_configured_window_and_the_first_fix_resets_position(
    height_ref: HeightReference,
) -> None:
    # GIVEN a vehicle at rest whose GPS has no fix yet
    log = simulate(at_rest(pos_ned_m=(3.0, -2.0, 0.0), yaw_deg=90), 2.0, seed=8)
    fixes = dict(log.gps)
    log.gps.clear()
    # WHEN it aligns THEN that takes the configured window, and nothing is valid without a fix
    ekf, tick = _align(log, EkfConfig(height_ref=height_ref))
    assert log.imu[tick].time_us / 1e6 == pytest.approx(EkfConfig().align_time_s, abs=0.01)
    assert ekf.health.attitude_valid
    assert not ekf.health.position_valid and not ekf.state().valid
    # WHEN the first fix arrives THEN position and velocity are reset to it; with the barometer as
    # height reference only horizontally: the height stays 0 where the filter aligned
    fix = fixes[(tick // 25 + 1) * 25]
    for k in range(tick + 1, len(log.imu)):
        ekf.predict(log.imu[k])
        if log.imu[k].time_us == fix.time_us:
            break
    assert ekf.fuse_gps(fix)
    expected = fix.pos_ned_m.copy()
    if height_ref == HeightReference.BARO:
        expected[2] = 0.0
    np.testing.assert_allclose(ekf.state().pos_ned_m, expected, atol=1e-3)  # the IMU moved it < 1 mm
    np.testing.assert_allclose(ekf.state().vel_ned_mps, fix.vel_ned_mps)
    assert ekf.health.position_valid and ekf.health.pos_resets == 1


def test_before_alignment_nothing_is_valid_and_no_update_is_fused() -> None:
    log = simulate(at_rest(), 0.3, seed=9)
    ekf = NavigationEkf(EkfConfig())
    for k in range(len(log.imu)):
        ekf.predict(log.imu[k])
        if k in log.gps:
            assert not ekf.fuse_gps(log.gps[k])
        if k in log.baro:
            assert not ekf.fuse_baro(log.baro[k])
    health = ekf.health
    assert not health.aligned and not health.attitude_valid and not health.healthy
    assert not ekf.state().valid


def test_yaw_reads_ninety_degrees_through_the_filter_after_alignment() -> None:
    # GIVEN a vehicle yawed 90 deg WHEN it aligns and filters for a while THEN it still reads 90 deg
    log = simulate(at_rest(yaw_deg=90), 10.0, seed=10)
    ekf = NavigationEkf(EkfConfig())
    for k in range(len(log.imu)):
        feed(ekf, log, k)
    yaw_deg = math.degrees(euler_from_quat(ekf.state().quat_wxyz)[2])
    assert yaw_deg == pytest.approx(90.0, abs=1.0)
    assert ekf.state().valid
