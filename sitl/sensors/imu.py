"""IMU: accelerometer (specific force, m/s², body FRD) and gyroscope (rad/s, body FRD).

Each axis reads ``truth + bias + white noise``; the bias starts at a seeded random value and walks:
``bias += σ_rw · √dt · n`` once per sample (dt = 1 / rate). Defaults: docs/plant.md.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from flightkit.frames import Vec3
from sitl.sensors.noise import NormalStream


@dataclass(frozen=True)
class ImuConfig:
    """IMU rate and noise (the autopilot's EKF assumes these defaults)."""

    rate_hz: float = 250.0
    accel_noise_std_mps2: float = 0.05  # white, per sample
    accel_bias_random_walk_mps2_per_sqrt_s: float = 1e-3
    accel_bias_initial_std_mps2: float = 0.03
    gyro_noise_std_rps: float = 0.005  # white, per sample
    gyro_bias_random_walk_rps_per_sqrt_s: float = 1e-4
    gyro_bias_initial_std_rps: float = 0.003

    def noiseless(self) -> ImuConfig:
        """The same rate with every noise and bias off."""
        noise = {f.name: 0.0 for f in dataclasses.fields(self) if f.name != "rate_hz"}
        return dataclasses.replace(self, **noise)


class Imu:
    """A 3-axis accelerometer and gyroscope with their own generator."""

    def __init__(self, config: ImuConfig, rng: np.random.Generator) -> None:
        c = config
        self.config = config
        self._normals = NormalStream(rng, 12)
        self._white = (c.accel_noise_std_mps2,) * 3 + (c.gyro_noise_std_rps,) * 3
        dt_s = 1.0 / c.rate_hz
        self._walk = (
            (c.accel_bias_random_walk_mps2_per_sqrt_s * math.sqrt(dt_s),) * 3
            + (c.gyro_bias_random_walk_rps_per_sqrt_s * math.sqrt(dt_s),) * 3
        )
        initial = (c.accel_bias_initial_std_mps2,) * 3 + (c.gyro_bias_initial_std_rps,) * 3
        self._noisy = any(v > 0.0 for v in self._white + self._walk + initial)
        n = self._normals.draw() if self._noisy else [0.0] * 12
        self._bias = [s * v for s, v in zip(initial, n, strict=False)]

    @property
    def accel_bias_mps2(self) -> Vec3:
        """Current accelerometer bias (m/s², body FRD)."""
        return (self._bias[0], self._bias[1], self._bias[2])

    @property
    def gyro_bias_rps(self) -> Vec3:
        """Current gyroscope bias (rad/s, body FRD)."""
        return (self._bias[3], self._bias[4], self._bias[5])

    def sample(self, specific_force_frd_mps2: Vec3, rates_frd_rps: Vec3) -> tuple[float, ...]:
        """One sample: (ax, ay, az) m/s² then (gx, gy, gz) rad/s, body FRD."""
        truth = (*specific_force_frd_mps2, *rates_frd_rps)
        if not self._noisy:
            return truth
        n = self._normals.draw()
        bias, white, walk = self._bias, self._white, self._walk
        for i in range(6):
            bias[i] += walk[i] * n[6 + i]
        return tuple([truth[i] + bias[i] + white[i] * n[i] for i in range(6)])
