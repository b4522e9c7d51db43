"""Wind: a constant mean plus seeded gusts, the air the drag model sees (NED, m/s).

Gusts are a first-order Gauss-Markov process per axis (the simplest Dryden-like model: exponentially
correlated, stationary standard deviation σ, correlation time τ), exact in discrete time:
``g[k+1] = a·g[k] + σ·√(1 − a²)·n[k]`` with ``a = exp(−dt/τ)`` and ``n`` standard normal.
Default intensities follow MIL-HDBK-1797's low-altitude ratios (σ_vertical = 0.1·W,
σ_horizontal ≈ 2·σ_vertical near the ground) with W the mean wind speed; no wind means no gusts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flightkit.frames import Vec3
from sitl.sensors.noise import NormalStream


@dataclass(frozen=True)
class WindConfig:
    """Mean wind and gust parameters. ``None`` gust stds take the defaults from the mean speed."""

    mean_ned_mps: Vec3 = (0.0, 0.0, 0.0)
    gust_std_horizontal_mps: float | None = None
    gust_std_vertical_mps: float | None = None
    gust_correlation_time_s: float = 2.0

    def gust_stds_mps(self) -> Vec3:
        """Stationary gust standard deviations (north, east, down), m/s."""
        speed = math.sqrt(sum(v * v for v in self.mean_ned_mps))
        horizontal = 0.2 * speed if self.gust_std_horizontal_mps is None else self.gust_std_horizontal_mps
        vertical = 0.1 * speed if self.gust_std_vertical_mps is None else self.gust_std_vertical_mps
        return (horizontal, horizontal, vertical)


class Wind:
    """The wind over time, advanced once per physics step."""

    def __init__(self, config: WindConfig, rng: np.random.Generator, dt_s: float) -> None:
        self.mean_ned_mps = config.mean_ned_mps
        self._stds = config.gust_stds_mps()
        self._a = math.exp(-dt_s / config.gust_correlation_time_s)
        self._gain = math.sqrt(1.0 - self._a * self._a)
        self._gusting = any(s > 0.0 for s in self._stds)
        self._normals = NormalStream(rng, 3)
        # start in the stationary distribution so the statistics hold from t = 0
        n = self._normals.draw() if self._gusting else (0.0, 0.0, 0.0)
        self.gust_ned_mps: Vec3 = (n[0] * self._stds[0], n[1] * self._stds[1], n[2] * self._stds[2])

    @property
    def wind_ned_mps(self) -> Vec3:
        """Mean wind plus the current gust (m/s, NED)."""
        m, g = self.mean_ned_mps, self.gust_ned_mps
        return (m[0] + g[0], m[1] + g[1], m[2] + g[2])

    def advance(self) -> Vec3:
        """Advance the gusts by one step; the new wind (m/s, NED)."""
        if self._gusting:
            a, k, s = self._a, self._gain, self._stds
            n = self._normals.draw()
            g = self.gust_ned_mps
            self.gust_ned_mps = (
                a * g[0] + k * s[0] * n[0],
                a * g[1] + k * s[1] * n[1],
                a * g[2] + k * s[2] * n[2],
            )
        return self.wind_ned_mps
