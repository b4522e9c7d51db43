"""Sensor models: statistics (mean, std) match their configuration, each from its own generator."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from flightkit.frames import GRAVITY_MPS2, geodetic_to_ned, quat_from_euler
from sitl.sensors.baro import BaroConfig, Barometer, isa_pressure_pa, isa_temperature_k, pressure_altitude_m
from sitl.sensors.gps import Gps, GpsConfig
from sitl.sensors.imu import Imu, ImuConfig
from sitl.sensors.mag import MagConfig, Magnetometer

AT_REST = ((0.0, 0.0, -GRAVITY_MPS2), (0.0, 0.0, 0.0))
HOME = (47.397742, 8.545594, 488.0)


def _imu_samples(config: ImuConfig, n: int, seed: int = 0) -> np.ndarray:
    imu = Imu(config, np.random.default_rng(seed))
    return np.array([imu.sample(*AT_REST) for _ in range(n)])


def test_imu_white_noise_has_the_configured_std_per_sample() -> None:
    white_only = dataclasses.replace(
        ImuConfig(), accel_bias_random_walk_mps2_per_sqrt_s=0.0, accel_bias_initial_std_mps2=0.0,
        gyro_bias_random_walk_rps_per_sqrt_s=0.0, gyro_bias_initial_std_rps=0.0,
    )
    s = _imu_samples(white_only, 20_000)
    truth = np.array([*AT_REST[0], *AT_REST[1]])
    assert s.mean(axis=0) == pytest.approx(truth, abs=4 * 0.05 / math.sqrt(20_000))
    assert s.std(axis=0) == pytest.approx([0.05] * 3 + [0.005] * 3, rel=0.03)


def test_imu_bias_walks_with_the_configured_density() -> None:
    walk_only = dataclasses.replace(
        ImuConfig(), accel_noise_std_mps2=0.0, accel_bias_initial_std_mps2=0.0, gyro_noise_std_rps=0.0,
        gyro_bias_initial_std_rps=0.0,
    )
    steps = np.diff(_imu_samples(walk_only, 20_000), axis=0)
    sqrt_dt = math.sqrt(1.0 / 250.0)
    assert steps.std(axis=0) == pytest.approx([1e-3 * sqrt_dt] * 3 + [1e-4 * sqrt_dt] * 3, rel=0.03)


def test_imu_initial_bias_is_seeded_with_the_configured_std() -> None:
    biases = np.array([Imu(ImuConfig(), np.random.default_rng(seed)).gyro_bias_rps for seed in range(400)])
    accel = np.array([Imu(ImuConfig(), np.random.default_rng(seed)).accel_bias_mps2 for seed in range(400)])
    assert biases.std() == pytest.approx(0.003, rel=0.1)
    assert accel.std() == pytest.approx(0.03, rel=0.1)
    again = Imu(ImuConfig(), np.random.default_rng(5))
    assert again.accel_bias_mps2 == Imu(ImuConfig(), np.random.default_rng(5)).accel_bias_mps2


def test_noiseless_imu_reads_the_truth() -> None:
    s = _imu_samples(ImuConfig().noiseless(), 10)
    assert np.all(s == np.array([0.0, 0.0, -GRAVITY_MPS2, 0.0, 0.0, 0.0]))


def test_isa_matches_the_standard_table() -> None:
    assert isa_pressure_pa(0.0) == pytest.approx(101_325.0)
    assert isa_pressure_pa(500.0) == pytest.approx(95_461.0, abs=5.0)  # ISA table
    assert isa_temperature_k(500.0) - 273.15 == pytest.approx(11.75)
    assert pressure_altitude_m(isa_pressure_pa(488.0)) == pytest.approx(488.0, abs=1e-9)


def test_baro_noise_and_consistency() -> None:
    baro = Barometer(BaroConfig(alt_bias_random_walk_m_per_sqrt_s=0.0), np.random.default_rng(0))
    samples = np.array([baro.sample(490.0) for _ in range(20_000)])
    pressure_hpa, alt_m, temperature_degc = samples.T
    assert alt_m.mean() == pytest.approx(490.0, abs=0.005)
    assert alt_m.std() == pytest.approx(0.1, rel=0.03)
    assert [pressure_altitude_m(p * 100.0) for p in pressure_hpa[:50]] == pytest.approx(alt_m[:50], abs=1e-6)
    assert np.all(temperature_degc == pytest.approx(isa_temperature_k(490.0) - 273.15))


def test_baro_bias_walks_with_the_configured_density() -> None:
    baro = Barometer(BaroConfig(alt_noise_std_m=0.0), np.random.default_rng(0))
    alt_m = np.array([baro.sample(0.0)[1] for _ in range(20_000)])
    assert np.diff(alt_m).std() == pytest.approx(0.005 * math.sqrt(1.0 / 50.0), rel=0.03)


def test_mag_reads_the_home_field_rotated_into_the_body() -> None:
    mag = Magnetometer(MagConfig().noiseless(), np.random.default_rng(0))
    north, east, down = mag.sample((1.0, 0.0, 0.0, 0.0))
    assert math.sqrt(north**2 + east**2 + down**2) == pytest.approx(0.48)
    assert math.degrees(math.atan2(east, north)) == pytest.approx(3.2)
    assert math.degrees(math.atan2(down, math.hypot(north, east))) == pytest.approx(63.5)  # points down
    # facing east (yaw +90°): body x sees the east component, body y (pointing south) minus north
    bx, by, bz = mag.sample(tuple(quat_from_euler(0.0, 0.0, math.pi / 2)))
    assert (bx, by, bz) == pytest.approx((east, -north, down), abs=1e-12)


def test_mag_noise_std() -> None:
    mag = Magnetometer(MagConfig(), np.random.default_rng(0))
    samples = np.array([mag.sample((1.0, 0.0, 0.0, 0.0)) for _ in range(20_000)])
    assert samples.mean(axis=0) == pytest.approx(MagConfig().field_ned_gauss(), abs=2e-4)
    assert samples.std(axis=0) == pytest.approx([0.005] * 3, rel=0.03)


def test_gps_noise_matches_the_configuration() -> None:
    gps = Gps(GpsConfig(), np.random.default_rng(0), *HOME)
    pos, vel = [], []
    for k in range(5000):
        gps.measure(k * 100_000, (10.0, -20.0, -5.0), (1.0, 2.0, -0.5))
        fix = gps.pop_ready(k * 100_000)
        assert fix is not None
        pos.append(geodetic_to_ned(fix.lat_deg, fix.lon_deg, fix.alt_m, *HOME))
        vel.append(fix.vel_ned_mps)
    pos_arr, vel_arr = np.array(pos), np.array(vel)
    assert pos_arr.mean(axis=0) == pytest.approx([10.0, -20.0, -5.0], abs=0.05)
    assert pos_arr.std(axis=0) == pytest.approx([0.35, 0.35, 0.8], rel=0.05)
    assert vel_arr.mean(axis=0) == pytest.approx([1.0, 2.0, -0.5], abs=0.01)
    assert vel_arr.std(axis=0) == pytest.approx([0.1, 0.1, 0.1], rel=0.05)
    assert (fix.fix_type, fix.eph_cm, fix.epv_cm, fix.satellites) == (3, 50, 80, 12)
    # AND by default the position error is white: one fix's error says nothing about the next one's
    err = pos_arr - [10.0, -20.0, -5.0]
    assert [_autocorrelation(err[:, i], 1) for i in range(3)] == pytest.approx([0.0] * 3, abs=0.05)


def _autocorrelation(x: np.ndarray, lag: int) -> float:
    x = x - x.mean()
    return float(np.dot(x[:-lag], x[lag:]) / np.dot(x, x))


def test_gps_correlated_error_is_a_gauss_markov_process_of_the_configured_sigma_and_time() -> None:
    # GIVEN a receiver whose error is only the slowly correlated part (σ 0.3 m per horizontal axis,
    # 0.5 m vertically, τ = 60 s), at rest for 200 correlation times
    config = dataclasses.replace(
        GpsConfig().noiseless(), horizontal_bias_std_m=0.3, vertical_bias_std_m=0.5, bias_time_constant_s=60.0
    )
    gps = Gps(config, np.random.default_rng(3), *HOME)
    err = []
    for k in range(120_000):
        gps.measure(k * 100_000, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        fix = gps.pop_ready(k * 100_000)
        assert fix is not None
        err.append(geodetic_to_ned(fix.lat_deg, fix.lon_deg, fix.alt_m, *HOME))
    err_arr = np.array(err)
    # THEN each axis has the configured σ, nearly the same from one fix to the next, e^-1 of it a τ later
    assert err_arr.std(axis=0) == pytest.approx([0.3, 0.3, 0.5], rel=0.15)
    next_fix, one_tau = math.exp(-0.1 / 60.0), math.exp(-1.0)
    assert [_autocorrelation(err_arr[:, i], 1) for i in range(3)] == pytest.approx([next_fix] * 3, abs=0.01)
    assert [_autocorrelation(err_arr[:, i], 600) for i in range(3)] == pytest.approx([one_tau] * 3, abs=0.1)
    # AND the first fix is already off by the full σ (no warm-up): its bias is the process's
    assert gps.bias_ned_m == pytest.approx(tuple(err_arr[-1]), abs=1e-6)


def test_gps_delivers_each_fix_after_its_latency() -> None:
    gps = Gps(GpsConfig(latency_ms=150.0).noiseless(), np.random.default_rng(0), *HOME)
    gps.measure(0, (1.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    gps.measure(100_000, (2.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert gps.pop_ready(149_999) is None
    first = gps.pop_ready(150_000)
    assert first is not None and first.measured_us == 0
    assert gps.pop_ready(200_000) is None
    second = gps.pop_ready(250_000)
    assert second is not None and geodetic_to_ned(second.lat_deg, second.lon_deg, second.alt_m, *HOME)[0] == (
        pytest.approx(2.0)
    )


def test_gps_course_over_ground() -> None:
    gps = Gps(GpsConfig().noiseless(), np.random.default_rng(0), *HOME)
    gps.measure(0, (0.0, 0.0, 0.0), (-1.0, -1.0, 0.0))
    fix = gps.pop_ready(0)
    assert fix is not None
    assert fix.course_deg == pytest.approx(225.0)
    assert fix.ground_speed_mps == pytest.approx(math.sqrt(2.0))
