"""The estimator's parameters: sensor noise, gates, timeouts (published by the parameter server as EKF_*).

The noise defaults are the plant's sensor models (the plant team uses the same numbers); IMU white
noise is given per sample at the nominal IMU rate, random walks per square root of a second.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

from autopilot.paramspec import param


class HeightReference(IntEnum):
    """Values of EKF_HGT_REF (PX4's EKF2_HGT_REF numbering)."""

    BARO = 0  # the height follows the barometer; GPS altitude refines only the origin's AMSL altitude
    GPS = 1  # GPS altitude is fused into the height; the barometer's offset is estimated against it


@dataclass
class EkfConfig:
    """Every noise, gate and timing setting of :class:`~autopilot.estimation.NavigationEkf`."""

    height_ref: int = param(
        "EKF_HGT_REF", HeightReference.BARO.value, 0, 1, "",
        "Height reference: 0 barometer (GPS altitude cannot move the height), 1 GPS altitude",
        is_int=True,
    )
    imu_rate_hz: float = param(
        "EKF_IMU_RATE", 250.0, 50.0, 2000.0, "Hz", "Nominal IMU rate the per-sample IMU noise refers to"
    )
    imu_max_dt_s: float = param(
        "EKF_IMU_MAX_DT", 0.02, 0.005, 0.5, "s", "Longest IMU interval integrated; longer gaps are clamped"
    )
    accel_noise_mps2: float = param(
        "EKF_ACC_NOISE", 0.05, 0.001, 2.0, "m/s^2", "Accelerometer white noise, std per IMU sample"
    )
    gyro_noise_rps: float = param(
        "EKF_GYR_NOISE", 0.005, 0.0001, 0.5, "rad/s", "Gyro white noise, std per IMU sample"
    )
    accel_bias_rw: float = param(
        "EKF_ACC_B_NOISE", 1e-3, 1e-6, 0.1, "m/s^2/sqrt(s)", "Accelerometer bias random walk"
    )
    gyro_bias_rw: float = param("EKF_GYR_B_NOISE", 1e-4, 1e-7, 0.01, "rad/s/sqrt(s)", "Gyro bias random walk")
    accel_bias_init_mps2: float = param(
        "EKF_ACC_B_INIT", 0.03, 0.0, 1.0, "m/s^2", "Initial accelerometer bias uncertainty (std)"
    )
    gyro_bias_init_rps: float = param(
        "EKF_GYR_B_INIT", 0.003, 0.0, 0.2, "rad/s", "Initial gyro bias uncertainty (std)"
    )
    baro_noise_m: float = param("EKF_BARO_NOISE", 0.1, 0.001, 10.0, "m", "Barometric altitude noise (std)")
    baro_offset_rw: float = param(
        "EKF_BARO_B_NOISE", 0.005, 0.0, 1.0, "m/sqrt(s)", "Barometer offset (bias) random walk"
    )
    mag_noise_gauss: float = param(
        "EKF_MAG_NOISE", 0.005, 0.0001, 0.5, "gauss", "Magnetometer noise per axis (std)"
    )
    mag_declination_deg: float = param(
        "EKF_MAG_DECL", 3.2, -180.0, 180.0, "deg", "Magnetic declination, east positive"
    )
    mag_inclination_deg: float = param(
        "EKF_MAG_INCL", 63.5, -90.0, 90.0, "deg", "Magnetic inclination, down positive"
    )
    gps_pos_noise_m: float = param(
        "EKF_GPS_P_NOISE", 0.35, 0.01, 20.0, "m", "GPS horizontal position noise per axis (std)"
    )
    gps_alt_noise_m: float = param(
        "EKF_GPS_PV_NOISE", 0.8, 0.01, 50.0, "m", "GPS vertical position noise (std)"
    )
    gps_vel_noise_mps: float = param(
        "EKF_GPS_V_NOISE", 0.1, 0.01, 10.0, "m/s", "GPS velocity noise per axis (std)"
    )
    gps_pos_gate_sd: float = param(
        "EKF_GPS_P_GATE", 5.0, 1.0, 20.0, "SD", "GPS position innovation gate (standard deviations)"
    )
    gps_vel_gate_sd: float = param(
        "EKF_GPS_V_GATE", 5.0, 1.0, 20.0, "SD", "GPS velocity innovation gate (standard deviations)"
    )
    baro_gate_sd: float = param(
        "EKF_BARO_GATE", 5.0, 1.0, 20.0, "SD", "Barometer innovation gate (standard deviations)"
    )
    heading_gate_sd: float = param(
        "EKF_HDG_GATE", 2.6, 1.0, 20.0, "SD", "Magnetic heading innovation gate (standard deviations)"
    )
    align_time_s: float = param(
        "EKF_ALIGN_T", 0.5, 0.05, 10.0, "s", "Ground alignment window: accel and mag averaged this long"
    )
    tau_pos_s: float = param(
        "EKF_TAU_POS", 0.25, 0.0, 1.0, "s",
        "Output predictor: time constant of a position correction entering the published state (0: at once)",
    )
    tau_vel_s: float = param(
        "EKF_TAU_VEL", 0.25, 0.0, 1.0, "s",
        "Output predictor: time constant of a velocity correction entering the published state (0: at once)",
    )
    imu_timeout_s: float = param("EKF_IMU_TOUT", 0.1, 0.01, 5.0, "s", "IMU counts as timed out after this")
    sensor_timeout_s: float = param(
        "EKF_SENS_TOUT", 1.0, 0.1, 30.0, "s", "GPS, baro or mag counts as timed out after this"
    )
    fail_time_s: float = param(
        "EKF_FAIL_T", 1.0, 0.1, 30.0, "s", "Innovation test counts as persistently failing after this"
    )
    no_aid_timeout_s: float = param(
        "EKF_NOAID_TOUT",
        5.0,
        0.5,
        60.0,
        "s",
        "Position/velocity stay valid this long without GPS fusion; rejected GPS then resets them",
    )
