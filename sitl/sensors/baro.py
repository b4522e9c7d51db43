"""Barometer: ISA static pressure (hPa), pressure altitude (m AMSL) and temperature (°C).

The error lives in the altitude domain: ``alt_read = alt_true + bias + white noise`` with a random-walk
bias, and the pressure reported is the ISA pressure of ``alt_read``, so both fields agree. Temperature
is the ISA temperature at the true altitude (noise-free). ISA troposphere: T = 288.15 K − 6.5 K/km · h,
p = 101 325 Pa · (T / 288.15 K)^5.25588.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from sitl.sensors.noise import NormalStream

SEA_LEVEL_PRESSURE_PA = 101_325.0
SEA_LEVEL_TEMPERATURE_K = 288.15
LAPSE_RATE_K_PER_M = 0.0065
PRESSURE_EXPONENT = 5.25588  # g M / (R L)


def isa_temperature_k(alt_m: float) -> float:
    """ISA temperature (K) at ``alt_m`` metres AMSL (troposphere)."""
    return SEA_LEVEL_TEMPERATURE_K - LAPSE_RATE_K_PER_M * alt_m


def isa_pressure_pa(alt_m: float) -> float:
    """ISA static pressure (Pa) at ``alt_m`` metres AMSL (troposphere)."""
    return SEA_LEVEL_PRESSURE_PA * (isa_temperature_k(alt_m) / SEA_LEVEL_TEMPERATURE_K) ** PRESSURE_EXPONENT


def pressure_altitude_m(pressure_pa: float) -> float:
    """ISA altitude (m AMSL) of a static pressure (Pa): the inverse of :func:`isa_pressure_pa`."""
    ratio = (pressure_pa / SEA_LEVEL_PRESSURE_PA) ** (1.0 / PRESSURE_EXPONENT)
    return SEA_LEVEL_TEMPERATURE_K * (1.0 - ratio) / LAPSE_RATE_K_PER_M


def isa_density_ratio(alt_m: float) -> float:
    """ρ / ρ0 of the ISA at ``alt_m`` metres AMSL (troposphere)."""
    return (isa_temperature_k(alt_m) / SEA_LEVEL_TEMPERATURE_K) ** (PRESSURE_EXPONENT - 1.0)


@dataclass(frozen=True)
class BaroConfig:
    """Barometer rate and noise (the autopilot's EKF assumes these defaults)."""

    rate_hz: float = 50.0
    alt_noise_std_m: float = 0.1  # white, per sample
    alt_bias_random_walk_m_per_sqrt_s: float = 0.005

    def noiseless(self) -> BaroConfig:
        """The same rate with noise and bias off."""
        return dataclasses.replace(self, alt_noise_std_m=0.0, alt_bias_random_walk_m_per_sqrt_s=0.0)


class Barometer:
    """A static-pressure sensor with its own generator."""

    def __init__(self, config: BaroConfig, rng: np.random.Generator) -> None:
        self.config = config
        self._normals = NormalStream(rng, 2)
        self._walk_m = config.alt_bias_random_walk_m_per_sqrt_s * math.sqrt(1.0 / config.rate_hz)
        self._noisy = config.alt_noise_std_m > 0.0 or self._walk_m > 0.0
        self.bias_m = 0.0

    def sample(self, alt_amsl_m: float) -> tuple[float, float, float]:
        """One sample at the true altitude: (abs_pressure_hpa, pressure_alt_m, temperature_degc)."""
        alt_read_m = alt_amsl_m
        if self._noisy:
            n = self._normals.draw()
            self.bias_m += self._walk_m * n[1]
            alt_read_m += self.bias_m + self.config.alt_noise_std_m * n[0]
        return (
            isa_pressure_pa(alt_read_m) * 0.01,
            alt_read_m,
            isa_temperature_k(alt_amsl_m) - 273.15,
        )
