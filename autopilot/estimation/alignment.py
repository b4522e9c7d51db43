"""Initial alignment on the ground: roll and pitch from the mean accelerometer, yaw from the mean mag.

The vehicle must be at rest during the window. The alignment also gives the initial covariance of
attitude and accelerometer bias: the tilt error of levelling is caused by the (unknown) horizontal
accelerometer bias, and the heading error by the tilt error through the field's inclination, so
these errors are correlated, and a filter that starts with them independent would be overconfident.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from autopilot.estimation.config import EkfConfig
from autopilot.estimation.measurements import heading_innovation
from autopilot.topics import ImuSample, MagSample
from flightkit.frames import GRAVITY_MPS2, quat_from_euler, quat_to_rotmat, wrap_pi


@dataclass(frozen=True)
class Alignment:
    """The result of a ground alignment."""

    time_us: int
    quat_wxyz: np.ndarray  # body FRD → NED
    att_accel_bias_cov: np.ndarray  # 6×6 covariance of [δθ (rad, NED), δb_a (m/s²)]


class GroundAligner:
    """Averages accelerometer and magnetometer samples until the window is full, then aligns."""

    def __init__(self, config: EkfConfig) -> None:
        self._config = config
        self._accel_sum = np.zeros(3)
        self._accel_count = 0
        self._accel_duration_s = 0.0
        self._mag_sum = np.zeros(3)
        self._mag_count = 0
        self._last_time_us = 0

    def add_imu(self, imu: ImuSample, dt_s: float) -> None:
        """Add one IMU sample that covers ``dt_s`` seconds of the window."""
        self._accel_sum += imu.accel_frd_mps2
        self._accel_count += 1
        self._accel_duration_s += dt_s
        self._last_time_us = imu.time_us

    def add_mag(self, mag: MagSample) -> None:
        """Add one magnetometer sample."""
        self._mag_sum += mag.field_frd_gauss
        self._mag_count += 1

    def result(self) -> Alignment | None:
        """The alignment once the accelerometer window is full and a mag sample has arrived, else None.

        None also while the field is too steep for a heading (see :mod:`.measurements`).
        """
        if self._accel_duration_s < self._config.align_time_s or self._mag_count == 0:
            return None
        cfg = self._config
        f = self._accel_sum / self._accel_count
        roll = math.atan2(-f[1], -f[2])
        pitch = math.atan2(f[0], math.hypot(f[1], f[2]))
        mag = self._mag_sum / self._mag_count
        level = quat_to_rotmat(quat_from_euler(roll, pitch, 0.0)) @ mag
        yaw = wrap_pi(math.radians(cfg.mag_declination_deg) - math.atan2(level[1], level[0]))
        quat = quat_from_euler(roll, pitch, yaw)

        rot = quat_to_rotmat(quat)
        # δθ_N, δθ_E = (R(b_a + n̄))_E / g, −(R(b_a + n̄))_N / g  (levelling absorbs the bias)
        tilt = np.vstack([rot[1], -rot[0]]) / GRAVITY_MPS2
        # δθ_D = c · δθ_NE + n_ψ  (tilt-compensated heading, see measurements.heading_innovation)
        mag_innov = heading_innovation(
            rot, mag, cfg.mag_declination_deg, cfg.mag_inclination_deg, cfg.mag_noise_gauss
        )
        if mag_innov is None:
            return None
        c = -mag_innov.h_att[:2]
        # independent sources: accel bias (3), mean accel noise (3), mean heading noise (1)
        jac = np.zeros((6, 7))
        jac[0:2, 0:3] = tilt
        jac[0:2, 3:6] = tilt
        jac[2, 0:6] = c @ jac[0:2, 0:6]
        jac[2, 6] = 1.0
        jac[3:6, 0:3] = np.eye(3)
        source_var = np.array(
            [cfg.accel_bias_init_mps2**2] * 3
            + [cfg.accel_noise_mps2**2 / self._accel_count] * 3
            + [mag_innov.var_rad2 / self._mag_count]
        )
        cov = (jac * source_var) @ jac.T
        return Alignment(self._last_time_us, quat, cov)
