"""One update per frame for every sample that passed its gate; the covariance predicted on accumulated IMU."""

from __future__ import annotations

import copy
from dataclasses import replace

import numpy as np

from autopilot.estimation import EkfConfig, NavigationEkf
from autopilot.estimation.ekf import FusionResult
from tests.unit.estimation.simulation import SensorLog, feed, simulate, square_flight


def _flown(log: SensorLog, until_tick: int) -> NavigationEkf:
    """A filter fed the log up to (excluding) ``until_tick``."""
    ekf = NavigationEkf(EkfConfig())
    for k in range(until_tick):
        feed(ekf, log, k)
    return ekf


def _gps_tick(log: SensorLog, after_s: float) -> int:
    """The first tick after ``after_s`` with GPS, baro and mag samples."""
    return min(k for k in log.gps if k * 4e-3 > after_s and k in log.baro and k in log.mag)


def test_one_stacked_update_equals_the_sequential_updates() -> None:
    # GIVEN a filter in flight and a frame with a GPS fix and a baro sample
    log = simulate(square_flight(), 12.0, seed=21)
    tick = _gps_tick(log, 8.0)
    ekf = _flown(log, tick)
    ekf.predict(log.imu[tick])
    sequential = copy.deepcopy(ekf)
    # WHEN one filter fuses both in one update and the other one after the other
    result = ekf.fuse(gps=log.gps[tick], baro=log.baro[tick])
    assert sequential.fuse_gps(log.gps[tick]) and sequential.fuse_baro(log.baro[tick])
    # THEN both used both, and (linear measurements, independent noise) agree up to the attitude
    # reset between the sequential updates
    assert result == FusionResult(gps=True, baro=True, mag=False)
    batched_state, sequential_state = ekf.state(), sequential.state()
    np.testing.assert_allclose(batched_state.pos_ned_m, sequential_state.pos_ned_m, atol=1e-9)
    np.testing.assert_allclose(batched_state.vel_ned_mps, sequential_state.vel_ned_mps, atol=1e-9)
    np.testing.assert_allclose(ekf.covariance, sequential.covariance, atol=1e-10)


def test_a_rejected_sample_leaves_the_others_of_its_frame_fused() -> None:
    # GIVEN a frame whose GPS position is 20 m off
    log = simulate(square_flight(), 12.0, seed=22)
    tick = _gps_tick(log, 8.0)
    ekf = _flown(log, tick)
    ekf.predict(log.imu[tick])
    fix = log.gps[tick]
    before = ekf.health
    # WHEN the frame is fused
    result = ekf.fuse(replace(fix, pos_ned_m=fix.pos_ned_m + np.array([20.0, 0.0, 0.0])), log.baro[tick],
                      log.mag[tick])
    # THEN only the GPS position is rejected (and counted); velocity, baro and mag are fused
    after = ekf.health
    assert result == FusionResult(gps=False, baro=True, mag=True)
    assert after.gps_pos.rejected == before.gps_pos.rejected + 1
    assert after.gps_vel.fused == before.gps_vel.fused + 1
    assert after.baro.fused == before.baro.fused + 1 and after.mag.fused == before.mag.fused + 1
    assert abs(ekf.state().pos_ned_m[0] - log.truth.pos_ned_m[tick][0]) < 0.3


def test_reading_the_covariance_between_fusions_does_not_change_the_filter() -> None:
    # GIVEN two filters on the same log, one of which reads its covariance after every IMU sample
    log = simulate(square_flight(), 8.0, seed=23)
    quiet, observed = NavigationEkf(EkfConfig()), NavigationEkf(EkfConfig())
    for k in range(len(log.imu)):
        feed(quiet, log, k)
        feed(observed, log, k)
        read = observed.covariance
    # THEN the covariance read is the one predicted to the last sample, and both filters agree exactly
    np.testing.assert_array_equal(read, quiet.covariance)
    np.testing.assert_array_equal(observed.state().pos_ned_m, quiet.state().pos_ned_m)
    np.testing.assert_array_equal(observed.covariance_diag, np.diag(quiet.covariance))


def test_without_aiding_the_covariance_keeps_growing_on_the_imu_alone() -> None:
    # GIVEN a filter in flight whose aiding sensors all stop
    log = simulate(square_flight(), 12.0, seed=24)
    ekf = _flown(log, 8 * 250)
    var0 = ekf.covariance_diag
    # WHEN it runs on the IMU alone for a second
    for k in range(8 * 250, 9 * 250):
        ekf.predict(log.imu[k])
    # THEN position and velocity uncertainty grew (the covariance is predicted without fusions too)
    var1 = ekf.covariance_diag
    assert np.all(var1[0:6] > var0[0:6])
