"""Convergence at rest, bias recovery, and accuracy over a flown square with the plant's noise."""

from __future__ import annotations

import numpy as np
import pytest

from autopilot.estimation import EkfConfig, NavigationEkf
from tests.unit.estimation.simulation import (
    Estimates,
    SensorLog,
    at_rest,
    attitude_errors_rad,
    run,
    simulate,
    square_flight,
)

GYRO_BIAS0_RPS = (0.004, -0.005, 0.005)
ACCEL_BIAS0_MPS2 = (0.05, -0.04, 0.06)

Run = tuple[NavigationEkf, SensorLog, Estimates]


def _fly(log: SensorLog) -> tuple[NavigationEkf, Estimates]:
    ekf = NavigationEkf(EkfConfig())
    return ekf, run(ekf, log, record_every=5)


@pytest.fixture(scope="module")
def rest_run() -> Run:
    log = simulate(
        at_rest(yaw_deg=40), 30.0, seed=3, gyro_bias0_rps=GYRO_BIAS0_RPS, accel_bias0_mps2=ACCEL_BIAS0_MPS2
    )
    ekf, est = _fly(log)
    return ekf, log, est


@pytest.fixture(scope="module")
def square_run() -> Run:
    log = simulate(
        square_flight(), 48.0, seed=3, gyro_bias0_rps=GYRO_BIAS0_RPS, accel_bias0_mps2=ACCEL_BIAS0_MPS2
    )
    ekf, est = _fly(log)
    return ekf, log, est


def test_at_rest_attitude_and_position_converge(rest_run: Run) -> None:
    ekf, log, est = rest_run
    late = est.tick * 4e-3 > 20.0
    att_err_deg = np.degrees(np.linalg.norm(attitude_errors_rad(log.truth, est)[late], axis=1))
    pos_err_m = np.linalg.norm((est.pos_ned_m - log.truth.pos_ned_m[est.tick])[late], axis=1)
    # tilt error at rest is bounded by the unobservable accel bias (about 0.05 / g = 0.3 deg)
    assert att_err_deg.max() < 0.6
    assert pos_err_m.max() < 0.3
    assert ekf.health.healthy and ekf.state().valid


def test_gyro_bias_and_vertical_accel_bias_recovered_at_rest(rest_run: Run) -> None:
    ekf, log, _ = rest_run
    gyro_err = ekf.gyro_bias_rps - log.truth.gyro_bias_rps[-1]
    accel_err = ekf.accel_bias_mps2 - log.truth.accel_bias_mps2[-1]
    assert np.abs(gyro_err).max() < 1e-3  # from up to 5e-3
    assert abs(accel_err[2]) < 0.01  # from 0.06; horizontal needs motion (next test)


def test_horizontal_accel_bias_recovered_in_flight(square_run: Run) -> None:
    ekf, log, _ = square_run
    accel_err = ekf.accel_bias_mps2 - log.truth.accel_bias_mps2[-1]
    assert np.linalg.norm(accel_err[:2]) < 0.5 * np.linalg.norm(ACCEL_BIAS0_MPS2[:2])
    assert abs(accel_err[2]) < 0.01
    assert np.abs(ekf.gyro_bias_rps - log.truth.gyro_bias_rps[-1]).max() < 1e-3


def test_square_flight_accuracy_with_plant_noise(square_run: Run) -> None:
    # GIVEN a 10 m square at ~2 m/s and 5 m altitude with the plant's default sensor noise
    ekf, log, est = square_run
    flying = est.tick * 4e-3 > 3.0
    pos_err = (est.pos_ned_m - log.truth.pos_ned_m[est.tick])[flying]
    att_err = attitude_errors_rad(log.truth, est)[flying]
    vel_err = (est.vel_ned_mps - log.truth.vel_ned_mps[est.tick])[flying]
    # THEN horizontal position RMSE <= 0.2 m and attitude RMSE <= 1 deg
    assert np.sqrt(np.mean(np.sum(pos_err[:, :2] ** 2, axis=1))) <= 0.2
    assert np.degrees(np.sqrt(np.mean(np.sum(att_err**2, axis=1)))) <= 1.0
    assert np.sqrt(np.mean(np.sum(vel_err**2, axis=1))) <= 0.15
    assert np.sqrt(np.mean(pos_err[:, 2] ** 2)) <= 0.3
    health = ekf.health
    assert health.healthy
    assert health.gps_pos.rejected <= 2 and health.baro.rejected <= 5


def test_estimated_state_reports_rates_and_kinematic_acceleration(square_run: Run) -> None:
    ekf, log, _ = square_run
    state = ekf.state()
    # at the end the vehicle hovers: kinematic acceleration ~ 0 (gravity removed), rates ~ 0
    assert np.linalg.norm(state.accel_ned_mps2) < 0.3
    assert np.linalg.norm(state.rates_frd_rps) < 0.03
    assert state.time_us == log.imu[-1].time_us
