"""Wind: a constant mean plus seeded gusts, the air the drag model sees (NED, m/s).

Gusts are a first-order Gauss-Markov process per axis (the simplest Dryden-like model: exponentially
correlated, stationary standard deviation σ, correlation time τ), exact in discrete time:
``g[k+1] = a·g[k] + σ·√(1 − a²)·n[k]`` with ``a = exp(−dt/τ)`` and ``n`` standard normal.
Default intensities follow MIL-HDBK-1797's low-altitude ratios (σ_vertical = 0.1·W,
σ_horizontal ≈ 2·σ_vertical near the ground) with W the mean wind speed; no wind means no gusts.
Gust steps (``--gust-step``, :class:`GustStep`) add a constant wind to the physics steps that start
in a window of simulated time; they leave the gusts' intensities as the mean wind sets them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flightkit.frames import Vec3
from flightkit.simclock import USEC_PER_S
from sitl.sensors.noise import NormalStream


@dataclass(frozen=True)
class GustStep:
    """``wind_ned_mps`` (NED, m/s) added to the wind from ``at_s`` (simulated s) for ``duration_s``
    (s; infinite: to the end of the flight)."""

    wind_ned_mps: Vec3
    at_s: float
    duration_s: float = math.inf

    def __post_init__(self) -> None:
        if not all(math.isfinite(v) for v in self.wind_ned_mps):
            raise ValueError(f"gust {self.wind_ned_mps} is not three finite numbers")
        if not (math.isfinite(self.at_s) and self.at_s >= 0.0):
            raise ValueError(f"time {self.at_s:g} s is not >= 0")
        if not self.duration_s > 0.0:
            raise ValueError(f"duration {self.duration_s:g} s is not > 0")


def parse_gust_step(text: str) -> GustStep:
    """``N,E,D@T_S[:DURATION_S]`` (e.g. ``0,4,0@25:3``: 4 m/s from the west from 25 s for 3 s;
    ``2,0,0@30``: 2 m/s more from the south from 30 s on); ``ValueError`` saying what is wrong."""
    wind, sep, when = text.partition("@")
    at, colon, duration = when.partition(":")
    try:
        parts = tuple(float(v) for v in wind.split(","))
        if not sep or len(parts) != 3 or (colon and not duration):
            raise ValueError
        return GustStep((parts[0], parts[1], parts[2]), float(at), float(duration) if colon else math.inf)
    except ValueError as exc:
        detail = f": {exc}" if str(exc) and "could not convert" not in str(exc) else ""
        raise ValueError(f"{text!r} is not N,E,D@T_S[:DURATION_S]{detail}") from None


@dataclass(frozen=True)
class WindConfig:
    """Mean wind, gust parameters and gust steps. ``None`` gust stds take the defaults from the mean
    speed."""

    mean_ned_mps: Vec3 = (0.0, 0.0, 0.0)
    gust_std_horizontal_mps: float | None = None
    gust_std_vertical_mps: float | None = None
    gust_correlation_time_s: float = 2.0
    steps: tuple[GustStep, ...] = ()

    def gust_stds_mps(self) -> Vec3:
        """Stationary gust standard deviations (north, east, down), m/s."""
        speed = math.sqrt(sum(v * v for v in self.mean_ned_mps))
        horizontal = 0.2 * speed if self.gust_std_horizontal_mps is None else self.gust_std_horizontal_mps
        vertical = 0.1 * speed if self.gust_std_vertical_mps is None else self.gust_std_vertical_mps
        return (horizontal, horizontal, vertical)


class Wind:
    """The wind over time, advanced once per physics step of ``dt_s`` (a whole number of µs)."""

    def __init__(self, config: WindConfig, rng: np.random.Generator, dt_s: float) -> None:
        self.mean_ned_mps = config.mean_ned_mps
        self.steady_ned_mps = config.mean_ned_mps
        """The mean plus the gust steps on now (m/s, NED)."""
        step_us = round(dt_s * USEC_PER_S)
        # (advance count, which step, off?, the step) in order: the wind of the n-th advance drives the
        # physics step from (n − 1)·dt, so a step is on from the advance after the first grid time >= T
        self._edges = sorted(
            (1 - (-round(t_s * USEC_PER_S) // step_us), i, off, step)
            for i, step in enumerate(config.steps)
            for off, t_s in ((False, step.at_s), (True, step.at_s + step.duration_s))
            if math.isfinite(t_s)
        )
        self._on: dict[int, GustStep] = {}
        self._steps_taken = 0
        self._switch_steps()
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
        """Mean wind and gust steps plus the current gust (m/s, NED)."""
        m, g = self.steady_ned_mps, self.gust_ned_mps
        return (m[0] + g[0], m[1] + g[1], m[2] + g[2])

    def _switch_steps(self) -> None:
        """Turn on and off the gust steps due by now."""
        edges = self._edges
        while edges and edges[0][0] <= self._steps_taken:
            _, i, off, step = edges.pop(0)
            if off:
                del self._on[i]
            else:
                self._on[i] = step
        m = self.mean_ned_mps
        on = [s.wind_ned_mps for s in self._on.values()]
        self.steady_ned_mps = (
            (m[0] + sum(w[0] for w in on), m[1] + sum(w[1] for w in on), m[2] + sum(w[2] for w in on))
            if on else m
        )

    def advance(self) -> Vec3:
        """Advance the gusts and the gust steps by one step; the new wind (m/s, NED)."""
        if self._edges:
            self._steps_taken += 1
            if self._edges[0][0] <= self._steps_taken:
                self._switch_steps()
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
