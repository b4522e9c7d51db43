"""Magnetometer: the earth's field at home rotated into the body (gauss, body FRD).

``field_ned = B · (cos I cos D, cos I sin D, sin I)`` with strength B, declination D (east of north
positive) and inclination I (down positive); the reading is ``R(q)ᵀ field_ned + bias + white noise``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from flightkit.frames import Quat, Vec3
from sitl.rotation import ned_to_body
from sitl.sensors.noise import NormalStream


@dataclass(frozen=True)
class MagConfig:
    """Field at home and sensor noise. Defaults: docs/plant.md (home near Zurich)."""

    rate_hz: float = 50.0
    field_strength_gauss: float = 0.48
    declination_deg: float = 3.2
    inclination_deg: float = 63.5
    noise_std_gauss: float = 0.005  # white, per sample
    bias_random_walk_gauss_per_sqrt_s: float = 0.0  # off: the autopilot's EKF has no mag bias state

    def noiseless(self) -> MagConfig:
        """The same field and rate with noise and bias off."""
        return dataclasses.replace(self, noise_std_gauss=0.0, bias_random_walk_gauss_per_sqrt_s=0.0)

    def field_ned_gauss(self) -> Vec3:
        """The earth field at home in NED (gauss)."""
        dec, inc = math.radians(self.declination_deg), math.radians(self.inclination_deg)
        b = self.field_strength_gauss
        return (b * math.cos(inc) * math.cos(dec), b * math.cos(inc) * math.sin(dec), b * math.sin(inc))


class Magnetometer:
    """A 3-axis magnetometer with its own generator."""

    def __init__(self, config: MagConfig, rng: np.random.Generator) -> None:
        self.config = config
        self.field_ned_gauss = config.field_ned_gauss()
        self._normals = NormalStream(rng, 6)
        self._walk = config.bias_random_walk_gauss_per_sqrt_s * math.sqrt(1.0 / config.rate_hz)
        self._noisy = config.noise_std_gauss > 0.0 or self._walk > 0.0
        self._bias = [0.0, 0.0, 0.0]

    def sample(self, quat_wxyz: Quat) -> Vec3:
        """One sample (gauss, body FRD) at the attitude ``quat_wxyz`` (body FRD → NED)."""
        bx, by, bz = ned_to_body(quat_wxyz, self.field_ned_gauss)
        if not self._noisy:
            return (bx, by, bz)
        n = self._normals.draw()
        b, s, w = self._bias, self.config.noise_std_gauss, self._walk
        b[0] += w * n[3]
        b[1] += w * n[4]
        b[2] += w * n[5]
        return (bx + b[0] + s * n[0], by + b[1] + s * n[1], bz + b[2] + s * n[2])
