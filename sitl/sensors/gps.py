"""GPS: position from the paper's eq (2) flat-earth conversion around home, NED velocity, optional latency.

Position error is white (horizontal per axis, vertical) plus an optional slowly correlated part, a
first-order Gauss-Markov process per axis (``b ← φ·b + σ·√(1 − φ²)·n`` each fix, φ = exp(−Δt/τ),
stationary from the first fix: standard deviation σ, correlation time τ), as a real receiver's error
wanders with the satellites' geometry, the atmosphere and multipath. Velocity error is white per axis.
A fix is measured when due and delivered ``latency_ms`` later; with latency 0 it goes out in the frame
it was measured in. Defaults and why: docs/plant.md.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from flightkit.frames import Vec3, ned_to_geodetic
from sitl.sensors.noise import NormalStream


@dataclass(frozen=True)
class GpsConfig:
    """GPS rate, noise and reported quality (the autopilot's EKF assumes these defaults)."""

    rate_hz: float = 10.0
    horizontal_noise_std_m: float = 0.35  # white, per axis (about 0.5 m horizontal)
    vertical_noise_std_m: float = 0.8
    velocity_noise_std_mps: float = 0.1  # white, per axis
    horizontal_bias_std_m: float = 0.0  # Gauss-Markov part per axis; off: see docs/plant.md
    vertical_bias_std_m: float = 0.0
    bias_time_constant_s: float = 60.0
    latency_ms: float = 0.0
    eph_cm: int = 50
    epv_cm: int = 80
    satellites: int = 12
    fix_type: int = 3

    def noise_scaled(self, scale: float) -> GpsConfig:
        """The same receiver with every error standard deviation (white position and velocity noise,
        the Gauss-Markov part) multiplied by ``scale`` (``--gps-noise-scale``); rate, latency and the
        reported quality (eph, epv) stay."""
        return dataclasses.replace(
            self,
            horizontal_noise_std_m=self.horizontal_noise_std_m * scale,
            vertical_noise_std_m=self.vertical_noise_std_m * scale,
            velocity_noise_std_mps=self.velocity_noise_std_mps * scale,
            horizontal_bias_std_m=self.horizontal_bias_std_m * scale,
            vertical_bias_std_m=self.vertical_bias_std_m * scale,
        )

    def noiseless(self) -> GpsConfig:
        """The same rate, latency and reported quality with every noise and bias off."""
        return dataclasses.replace(
            self, horizontal_noise_std_m=0.0, vertical_noise_std_m=0.0, velocity_noise_std_mps=0.0,
            horizontal_bias_std_m=0.0, vertical_bias_std_m=0.0,
        )


@dataclass(frozen=True, slots=True)
class GpsFix:
    """One fix as the receiver reports it."""

    measured_us: int  # simulated time of the measurement (µs)
    lat_deg: float
    lon_deg: float
    alt_m: float  # AMSL
    vel_ned_mps: Vec3
    eph_cm: int  # reported horizontal accuracy
    epv_cm: int  # reported vertical accuracy
    fix_type: int
    satellites: int

    @property
    def ground_speed_mps(self) -> float:
        """Horizontal speed (m/s)."""
        return math.hypot(self.vel_ned_mps[0], self.vel_ned_mps[1])

    @property
    def course_deg(self) -> float:
        """Course over ground, degrees clockwise from north in [0, 360)."""
        return math.degrees(math.atan2(self.vel_ned_mps[1], self.vel_ned_mps[0])) % 360.0


class Gps:
    """A GPS receiver at home ``(lat°, lon°, alt m AMSL)`` with its own generator."""

    def __init__(
        self, config: GpsConfig, rng: np.random.Generator, home_lat_deg: float, home_lon_deg: float,
        home_alt_m: float,
    ) -> None:
        self.config = config
        self._home = (home_lat_deg, home_lon_deg, home_alt_m)
        self._normals = NormalStream(rng, 9)
        self._latency_us = round(config.latency_ms * 1000.0)
        c = config
        bias_std = (c.horizontal_bias_std_m, c.horizontal_bias_std_m, c.vertical_bias_std_m)
        self._correlated = any(s > 0.0 for s in bias_std)
        self._bias_decay = math.exp(-1.0 / (c.rate_hz * c.bias_time_constant_s)) if self._correlated else 0.0
        self._bias_drive = tuple(s * math.sqrt(1.0 - self._bias_decay**2) for s in bias_std)
        self._noisy = (
            c.horizontal_noise_std_m > 0.0 or c.vertical_noise_std_m > 0.0
            or c.velocity_noise_std_mps > 0.0 or self._correlated
        )
        self._bias = [0.0, 0.0, 0.0]
        if self._correlated:  # stationary from the start: the first bias is drawn with the full σ
            self._bias = [s * n for s, n in zip(bias_std, self._normals.draw()[6:9], strict=True)]
        self._in_flight: deque[GpsFix] = deque()

    @property
    def bias_ned_m(self) -> Vec3:
        """The correlated part of the position error now (NED, m)."""
        return (self._bias[0], self._bias[1], self._bias[2])

    def measure(self, time_us: int, pos_ned_m: Vec3, vel_ned_mps: Vec3) -> None:
        """Take a fix of the true position and velocity now; it is delivered after the latency."""
        pos, vel = list(pos_ned_m), list(vel_ned_mps)
        if self._noisy:
            c, n, b = self.config, self._normals.draw(), self._bias
            stds = (c.horizontal_noise_std_m, c.horizontal_noise_std_m, c.vertical_noise_std_m)
            phi, drive = self._bias_decay, self._bias_drive
            for i in range(3):
                b[i] = phi * b[i] + drive[i] * n[6 + i]
                pos[i] += b[i] + stds[i] * n[i]
                vel[i] += c.velocity_noise_std_mps * n[3 + i]
        lat_deg, lon_deg, alt_m = ned_to_geodetic(pos, *self._home)
        c = self.config
        self._in_flight.append(
            GpsFix(time_us, lat_deg, lon_deg, alt_m, (vel[0], vel[1], vel[2]), c.eph_cm, c.epv_cm, c.fix_type,
                   c.satellites)
        )

    def pop_ready(self, time_us: int) -> GpsFix | None:
        """The newest fix whose latency has passed at ``time_us`` (older ready ones are dropped)."""
        ready = None
        while self._in_flight and self._in_flight[0].measured_us + self._latency_us <= time_us:
            ready = self._in_flight.popleft()
        return ready
