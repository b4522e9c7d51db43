"""Wind: mean plus seeded Gauss-Markov gusts, and the drag it causes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flightkit.airframe import Airframe
from sitl.dynamics import QuadrotorModel
from sitl.wind import Wind, WindConfig
from tests.unit.sitl.helpers import airborne_at_hover, hover_command, run


def _series(config: WindConfig, seed: int, steps: int, dt_s: float) -> np.ndarray:
    wind = Wind(config, np.random.default_rng(seed), dt_s)
    return np.array([wind.advance() for _ in range(steps)])


def test_no_wind_means_no_gusts() -> None:
    assert np.all(_series(WindConfig(), 0, 1000, 0.001) == 0.0)


def test_gusts_have_the_configured_mean_spread_and_correlation() -> None:
    # GIVEN a 5 m/s wind with the default gusts (σ 1 m/s horizontal, 0.5 m/s vertical, τ 2 s)
    config = WindConfig(mean_ned_mps=(3.0, 4.0, 0.0))
    series = _series(config, 1, 400_000, 0.01)  # 4000 s = 2000 correlation times
    # THEN the statistics match
    assert series.mean(axis=0) == pytest.approx([3.0, 4.0, 0.0], abs=0.1)
    assert series.std(axis=0) == pytest.approx([1.0, 1.0, 0.5], rel=0.1)
    gust = series[:, 0] - series[:, 0].mean()
    lag = 200  # one correlation time
    correlation = np.dot(gust[:-lag], gust[lag:]) / np.dot(gust, gust)
    assert correlation == pytest.approx(math.exp(-1.0), abs=0.08)


def test_same_seed_gives_the_same_gusts_and_another_seed_other_ones() -> None:
    config = WindConfig(mean_ned_mps=(2.0, 0.0, 0.0))
    a, b, c = (_series(config, seed, 500, 0.001) for seed in (7, 7, 8))
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_a_hovering_vehicle_is_carried_along_by_the_wind(airframe: Airframe) -> None:
    # GIVEN hover thrust, level, in a steady 5 m/s north wind
    model = QuadrotorModel(airframe)
    c = hover_command(airframe)
    end = run(model, airborne_at_hover(airframe, -100.0), (c, c, c, c), 30.0, wind_ned_mps=(5.0, 0.0, 0.0))
    # THEN drag on the air-relative velocity brings it to the wind's speed (time constant m / c_xy)
    assert end.vel_ned_mps[0] == pytest.approx(5.0, abs=0.01)
    assert end.vel_ned_mps[1] == pytest.approx(0.0, abs=1e-9)
    assert end.pos_ned_m[2] == pytest.approx(-100.0, abs=1e-6)
