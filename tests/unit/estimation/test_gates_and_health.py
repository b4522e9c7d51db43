"""Innovation gates reject outliers and count them; health flags follow sensor timeouts and failures."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from autopilot.estimation import EkfConfig, EkfHealth, NavigationEkf
from autopilot.topics import ImuSample
from tests.unit.estimation.simulation import IMU_PERIOD_US, SensorLog, at_rest, feed, simulate, square_flight

TICKS_PER_S = 1_000_000 // IMU_PERIOD_US


def _shift_gps(log: SensorLog, start_s: float, stop_s: float, offset_ned_m: tuple[float, ...]) -> int:
    """Move the GPS fixes in [start_s, stop_s) by ``offset_ned_m``; returns how many were moved."""
    moved = 0
    for k, fix in log.gps.items():
        if start_s * TICKS_PER_S <= k < stop_s * TICKS_PER_S:
            log.gps[k] = replace(fix, pos_ned_m=fix.pos_ned_m + np.asarray(offset_ned_m))
            moved += 1
    return moved


def _drop(samples: dict, start_s: float, stop_s: float) -> None:
    for k in [k for k in samples if start_s * TICKS_PER_S <= k < stop_s * TICKS_PER_S]:
        del samples[k]


def _health_at(
    log: SensorLog, times_s: list[float]
) -> tuple[NavigationEkf, dict[float, EkfHealth], np.ndarray]:
    """Run the log, taking the health at ``times_s`` and the position error at every tick."""
    ekf = NavigationEkf(EkfConfig())
    wanted = {round(t * TICKS_PER_S): t for t in times_s}
    health, pos_err = {}, []
    for k in range(len(log.imu)):
        feed(ekf, log, k)
        pos_err.append(np.linalg.norm(ekf.state().pos_ned_m - log.truth.pos_ned_m[k]))
        if k in wanted:
            health[wanted[k]] = ekf.health
    return ekf, health, np.asarray(pos_err)


def test_gps_jump_of_20_m_is_rejected_counted_and_does_not_move_the_estimate() -> None:
    # GIVEN a flight whose GPS position jumps 20 m north for 1.5 s, then comes back
    log = simulate(square_flight(), 30.0, seed=11)
    jumped = _shift_gps(log, 15.0, 16.5, (20.0, 0.0, 0.0))
    # WHEN the filter runs through it
    ekf, health, pos_err = _health_at(log, [14.9, 16.45, 18.0])
    # THEN every jumped fix is rejected and counted, velocity is still fused, the estimate stays put
    assert health[16.45].gps_pos.rejected - health[14.9].gps_pos.rejected == jumped == 15
    assert health[16.45].gps_vel.rejected == health[14.9].gps_vel.rejected
    assert health[16.45].gps_pos.failing  # rejected for longer than EKF_FAIL_T
    assert health[16.45].position_valid  # within EKF_NOAID_TOUT: dead reckoning on velocity
    assert pos_err[15 * TICKS_PER_S :].max() < 0.4
    assert not health[18.0].gps_pos.failing and health[18.0].healthy
    assert ekf.health.pos_resets == 1  # only the first fix


def test_fuse_gps_reports_rejection() -> None:
    log = simulate(square_flight(), 12.0, seed=12)
    ekf = NavigationEkf(EkfConfig())
    for k in range(len(log.imu) - 1):
        feed(ekf, log, k)
    last = max(log.gps)
    fix = log.gps[last]
    ekf.predict(log.imu[last])
    assert not ekf.fuse_gps(replace(fix, pos_ned_m=fix.pos_ned_m + np.array([0.0, 20.0, 0.0])))
    assert ekf.fuse_gps(fix)


def test_persistently_rejected_gps_resets_position_after_the_no_aid_timeout() -> None:
    # GIVEN a GPS that jumps 20 m east and stays there
    log = simulate(at_rest(), 20.0, seed=13)
    _shift_gps(log, 5.0, 20.0, (0.0, 20.0, 0.0))
    ekf, health, _ = _health_at(log, [7.0, 19.9])
    # THEN it is flagged as failing, and after EKF_NOAID_TOUT the filter follows the GPS again
    assert health[7.0].gps_pos.failing and not health[7.0].healthy
    assert health[19.9].pos_resets == 2
    assert ekf.state().pos_ned_m[1] == pytest.approx(20.0, abs=1.0)
    assert not health[19.9].gps_pos.failing


@pytest.mark.parametrize("sensor", ["gps", "baro", "mag"])
def test_sensor_timeout_flags_follow_simulated_time(sensor: str) -> None:
    # GIVEN a sensor that goes silent from 8 s to 12 s
    log = simulate(at_rest(yaw_deg=20), 16.0, seed=14)
    _drop(getattr(log, sensor), 8.0, 12.0)
    _, health, _ = _health_at(log, [7.9, 8.5, 9.5, 11.9, 13.0])
    channel = {"gps": "gps_pos", "baro": "baro", "mag": "mag"}[sensor]
    # THEN it times out after EKF_SENS_TOUT (1 s), which makes the filter unhealthy, until it is back
    assert not getattr(health[7.9], channel).timed_out and health[7.9].healthy
    assert not getattr(health[8.5], channel).timed_out
    assert getattr(health[9.5], channel).timed_out and getattr(health[11.9], channel).timed_out
    assert not health[9.5].healthy and health[9.5].any_timed_out
    assert not getattr(health[13.0], channel).timed_out and health[13.0].healthy
    # position stays valid while dead reckoning for less than EKF_NOAID_TOUT
    assert health[11.9].position_valid and health[11.9].attitude_valid


def test_gps_loss_longer_than_no_aid_timeout_invalidates_position() -> None:
    log = simulate(at_rest(), 16.0, seed=15)
    _drop(log.gps, 5.0, 17.0)
    ekf, health, _ = _health_at(log, [9.0, 11.0])
    assert health[9.0].position_valid and health[9.0].velocity_valid
    assert not health[11.0].position_valid and not health[11.0].velocity_valid
    assert not ekf.state().valid


def test_imu_timeout_and_bad_samples_are_flagged_and_counted() -> None:
    log = simulate(at_rest(), 4.0, seed=16)
    ekf = NavigationEkf(EkfConfig())
    for k in range(len(log.imu) // 2):
        feed(ekf, log, k)
    assert ekf.health.healthy
    last = log.imu[len(log.imu) // 2 - 1]
    # a repeated stamp, an older one, a non-finite sample: rejected, counted, state unchanged
    before = ekf.state()
    ekf.predict(last)
    ekf.predict(replace(last, time_us=last.time_us - 4000))
    ekf.predict(ImuSample(last.time_us + 4000, np.array([np.nan, 0.0, -9.8]), np.zeros(3)))
    assert ekf.health.imu_rejected == 3
    np.testing.assert_array_equal(ekf.state().pos_ned_m, before.pos_ned_m)
    # other sensors go on while the IMU is silent for longer than EKF_IMU_TOUT
    for k in range(len(log.imu) // 2, len(log.imu) // 2 + 50):
        if k in log.baro:
            ekf.fuse_baro(log.baro[k])
    health = ekf.health
    assert health.imu_timed_out and not health.attitude_valid and not health.healthy
    # the IMU comes back after the gap: clamped to EKF_IMU_MAX_DT, counted, and the filter recovers
    for k in range(len(log.imu) // 2 + 50, len(log.imu)):
        feed(ekf, log, k)
    assert ekf.health.imu_gaps == 1 and ekf.health.healthy
    assert np.linalg.norm(ekf.state().pos_ned_m - log.truth.pos_ned_m[-1]) < 0.5
