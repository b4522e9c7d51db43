"""Jerk-limited 1-D profiles: limits respected, exact end states, continuity, time optimality."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.navigation.scurve import Profile1D, rest_to_rest, velocity_change

DT_S = 1e-3


def sampled(profile: Profile1D, extra_s: float = 0.5) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    ts = np.arange(0.0, profile.duration_s + extra_s, DT_S)
    s, v, a = np.array([profile.at(t) for t in ts]).T
    return s, v, a


@pytest.mark.parametrize(
    ("distance_m", "case"),
    [
        (10.0, "cruise reached"),
        (1.2, "acceleration limit reached, speed not"),
        (0.05, "neither limit reached"),
    ],
)
def test_rest_to_rest_respects_limits_and_stops_exactly(distance_m: float, case: str) -> None:
    v_max, a_max, j_max = 2.0, 2.0, 4.0
    profile = Profile1D(rest_to_rest(distance_m, v_max, a_max, j_max))
    s, v, a = sampled(profile)
    assert profile.end_s_m == pytest.approx(distance_m, abs=1e-9), case
    assert profile.end_v_mps == pytest.approx(0.0, abs=1e-9)
    assert profile.at(profile.duration_s + 1.0) == pytest.approx((distance_m, 0.0, 0.0), abs=1e-9)
    assert v.max() <= v_max + 1e-9 and v.min() >= -1e-9  # never backwards
    assert np.abs(a).max() <= a_max + 1e-9
    jerk = np.diff(a) / DT_S
    assert np.abs(jerk).max() <= j_max * (1 + 1e-6)  # acceleration is continuous: jerk bounded
    assert np.abs(np.diff(v)).max() <= a_max * DT_S + 1e-9
    assert np.all(np.diff(s) >= -1e-12) and s.max() <= distance_m + 1e-9  # monotone, no overshoot


def test_long_move_takes_the_analytic_minimum_time() -> None:
    # GIVEN a leg long enough to cruise, with both acceleration and jerk limits active
    v, a, j, d = 2.0, 2.0, 4.0, 10.0
    profile = Profile1D(rest_to_rest(d, v, a, j))
    # THEN T = d/v + v/a + a/j (S-curve with a plateau)
    assert profile.duration_s == pytest.approx(d / v + v / a + a / j)


@pytest.mark.parametrize(
    ("v0", "a0", "v1"),
    [(2.0, 0.0, 0.0), (1.0, 1.5, 0.0), (1.0, -1.5, 0.0), (0.1, -1.0, 0.0), (0.0, 0.0, 0.7), (1.5, 0.0, 0.7)],
)
def test_velocity_change_reaches_target_speed_at_zero_acceleration(v0: float, a0: float, v1: float) -> None:
    a_max, j_max = 2.0, 4.0
    profile = Profile1D(velocity_change(v0, a0, v1, a_max, j_max), v0, a0)
    _, v, a = sampled(profile, extra_s=0.0)
    assert profile.end_v_mps == pytest.approx(v1, abs=1e-9)
    assert profile.at(profile.duration_s)[2] == 0.0
    assert np.abs(a).max() <= a_max + 1e-9
    assert np.abs(np.diff(a) / DT_S).max() <= j_max * (1 + 1e-6)
    assert profile.at(0.0)[1:] == pytest.approx((v0, a0))


def test_profile_continues_at_its_final_speed() -> None:
    # GIVEN a profile that ends at 0.7 m/s (a landing crawl)
    profile = Profile1D(velocity_change(0.0, 0.0, 0.7, 3.0, 20.0))
    s_end = profile.end_s_m
    # THEN it goes on at that speed
    s, v, a = profile.at(profile.duration_s + 2.0)
    assert (s, v, a) == pytest.approx((s_end + 1.4, 0.7, 0.0))


def test_zero_distance_is_a_hold() -> None:
    profile = Profile1D(rest_to_rest(0.0, 2.0, 2.0, 4.0))
    assert profile.duration_s == 0.0 and profile.at(5.0) == (0.0, 0.0, 0.0)
    assert math.isfinite(profile.end_s_m)
