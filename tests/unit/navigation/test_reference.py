"""The position reference: legs stop at corners, respect every axis limit, are continuous; takeoff,
landing descent, braking and the preview horizon."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.navigation import maneuvers
from autopilot.navigation.config import NavigationConfig
from autopilot.navigation.reference import (
    ReferenceQueue,
    Segment,
    SegmentKind,
    leg_segment,
)
from flightkit.airframe import load_airframe
from flightkit.frames import GRAVITY_MPS2

CONFIG = NavigationConfig()
LIMITS = CONFIG.limits()
DT_S = 1e-3


def chain(points: list[tuple[float, float, float]], start_s: float = 0.0) -> list[Segment]:
    """Legs through ``points``, each starting when the previous ends."""
    legs, t_s = [], start_s
    for a, b in zip(points, points[1:], strict=False):
        legs.append(leg_segment(a, b, t_s, LIMITS))
        t_s = legs[-1].end_s
    return legs


def sample_queue(queue: ReferenceQueue, t0_s: float, t1_s: float) -> tuple[np.ndarray, ...]:
    ts = np.arange(t0_s, t1_s, DT_S)
    rows = [queue.sample(t) for t in ts]
    return ts, *(np.array([r[i] for r in rows]) for i in range(3))


SQUARE = [(0.0, 0.0, -5.0), (10.0, 0.0, -5.0), (10.0, 10.0, -5.0), (0.0, 10.0, -5.0), (0.0, 0.0, -5.0)]


def test_square_stops_at_every_corner_within_limits_and_is_continuous() -> None:
    # GIVEN the four legs of a 10 m square at 5 m, queued back to back
    legs = chain(SQUARE)
    queue = ReferenceQueue(SQUARE[0])
    queue.extend(legs)
    ts, pos, vel, acc = sample_queue(queue, 0.0, legs[-1].end_s + 1.0)
    # THEN the reference is at rest exactly at each corner when its leg ends
    for leg, corner in zip(legs, SQUARE[1:], strict=True):
        p, v, a = queue.sample(leg.end_s)
        assert p == pytest.approx(corner, abs=1e-9)
        assert v == pytest.approx((0, 0, 0), abs=1e-9) and a == pytest.approx((0, 0, 0), abs=1e-9)
    # AND never exceeds the cruise speed, the horizontal acceleration, the jerk
    speed = np.linalg.norm(vel, axis=1)
    assert speed.max() == pytest.approx(LIMITS.speed_xy_mps)
    assert np.linalg.norm(acc, axis=1).max() <= LIMITS.acc_xy_mps2 + 1e-9
    assert np.linalg.norm(np.diff(acc, axis=0), axis=1).max() / DT_S <= LIMITS.jerk_xy_mps3 * (1 + 1e-6)
    # AND is continuous in position and velocity (no jumps at the corners)
    assert np.linalg.norm(np.diff(pos, axis=0), axis=1).max() <= LIMITS.speed_xy_mps * DT_S + 1e-9
    assert np.linalg.norm(np.diff(vel, axis=0), axis=1).max() <= LIMITS.acc_xy_mps2 * DT_S + 1e-9
    # AND stays on the straight lines of the square (no corner cutting)
    on_edge = (np.isclose(pos[:, 0], 0) | np.isclose(pos[:, 0], 10)) | (
        np.isclose(pos[:, 1], 0) | np.isclose(pos[:, 1], 10)
    )
    assert on_edge.all() and np.allclose(pos[:, 2], -5.0)


def test_diagonal_leg_respects_each_axis_limit() -> None:
    # GIVEN a leg climbing 20 m while moving 10 m north: the vertical limits bind
    leg = leg_segment((0.0, 0.0, 0.0), (10.0, 0.0, -20.0), 0.0, LIMITS)
    ts = np.arange(0.0, leg.end_s, DT_S)
    vel = np.array([leg.sample(t)[1] for t in ts])
    acc = np.array([leg.sample(t)[2] for t in ts])
    assert np.abs(vel[:, 0]).max() <= LIMITS.speed_xy_mps + 1e-9
    assert (-vel[:, 2]).max() == pytest.approx(LIMITS.speed_up_mps)
    assert np.abs(acc[:, 2]).max() <= LIMITS.acc_up_mps2 + 1e-9
    assert leg.end_ned == pytest.approx((10.0, 0.0, -20.0))


def test_takeoff_profile_is_fast_monotone_and_never_overshoots() -> None:
    # GIVEN the default takeoff to MIS_TAKEOFF_ALT = 5 m
    target_m = CONFIG.takeoff_alt_m
    (climb,) = maneuvers.takeoff((0.0, 0.0, 0.0), -target_m, 0.0, LIMITS)
    ts = np.arange(0.0, climb.end_s + 1.0, DT_S)
    height = np.array([-climb.sample(t)[0][2] for t in ts])
    climb_rate = np.array([-climb.sample(t)[1][2] for t in ts])
    up_acc = np.array([-climb.sample(t)[2][2] for t in ts])
    # THEN it climbs monotonically and never passes the target
    assert np.all(np.diff(height) >= -1e-12)
    assert height.max() <= target_m + 1e-9
    # AND a tracker that follows it is at 95 % of 5 m after about 2.2 s, at the top at about 2.6 s
    t95_s = ts[np.argmax(height >= 0.95 * target_m)]
    assert 2.0 <= t95_s <= 2.3
    assert 2.4 <= climb.end_s <= 2.8
    assert climb_rate.max() == pytest.approx(LIMITS.speed_up_mps) and up_acc.max() == pytest.approx(
        LIMITS.acc_up_mps2
    )
    assert climb.kind == SegmentKind.TAKEOFF


def test_takeoff_acceleration_is_feasible_for_the_airframe() -> None:
    # GIVEN the paper's airframe (thrust-to-weight 2) climbing at full climb speed against drag
    af = load_airframe()
    weight_n = af.mass_kg * GRAVITY_MPS2
    drag_n = af.drag_coeff_z_n_s_per_m * LIMITS.speed_up_mps
    # THEN the peak upward acceleration needs well under full thrust (room left for control)
    thrust_frac = (af.mass_kg * (GRAVITY_MPS2 + LIMITS.acc_up_mps2) + drag_n) / af.max_thrust_n
    assert af.max_thrust_n / weight_n == pytest.approx(2.0, rel=0.01)
    assert thrust_frac < 0.8
    # AND the braking at the top never asks for negative thrust
    assert af.mass_kg * (GRAVITY_MPS2 - LIMITS.acc_up_mps2) - drag_n > 0.0


def test_landing_descent_slows_to_land_speed_and_crawls_on() -> None:
    # GIVEN a landing from 10 m
    (descent,) = maneuvers.land((3.0, 4.0, -10.0), 0.0, LIMITS, CONFIG, 0.0)
    ts = np.arange(0.0, 30.0, 0.01)
    pos = np.array([descent.sample(t)[0] for t in ts])
    sink = np.array([descent.sample(t)[1][2] for t in ts])
    height = -pos[:, 2]
    # THEN it descends at MPC_Z_V_AUTO_DN up high and at MPC_LAND_SPEED below MPC_LAND_ALT2
    assert sink[height > 5.0].max() == pytest.approx(LIMITS.speed_down_mps)
    below = height <= CONFIG.land_slow_height_m
    assert np.allclose(sink[below], CONFIG.land_speed_mps)
    # AND keeps descending past the ground until the land detector ends it, right above the start
    assert height.min() < -1.0 and np.allclose(pos[:, :2], (3.0, 4.0))
    assert np.all(np.diff(height) <= 1e-12)
    assert descent.kind == SegmentKind.DESCENT


def test_brake_from_cruise_stops_smoothly_on_the_leg() -> None:
    # GIVEN a long leg at cruise speed
    (leg,) = chain([(0.0, 0.0, -5.0), (40.0, 0.0, -5.0)])
    queue = ReferenceQueue((0.0, 0.0, -5.0))
    queue.extend([leg])
    t_brake = 6.0
    assert queue.sample(t_brake)[1][0] == pytest.approx(LIMITS.speed_xy_mps)
    # WHEN it brakes
    brake = queue.brake(t_brake, LIMITS)
    ts, pos, vel, acc = sample_queue(queue, t_brake, brake.end_s + 0.5)
    # THEN the reference continues from where it was and comes to rest within the limits
    assert pos[0] == pytest.approx(leg.sample(t_brake)[0]) and vel[0] == pytest.approx(leg.sample(t_brake)[1])
    assert np.linalg.norm(vel[-1]) == pytest.approx(0.0, abs=1e-9)
    assert np.abs(acc).max() <= LIMITS.acc_xy_mps2 + 1e-9
    assert np.all(np.diff(pos[:, 0]) >= -1e-12) and np.allclose(pos[:, 1:], (0.0, -5.0))
    assert brake.end_ned[0] < leg.end_ned[0]


def test_brake_while_accelerating_is_continuous_in_acceleration() -> None:
    (leg,) = chain([(0.0, 0.0, -5.0), (40.0, 0.0, -5.0)])
    queue = ReferenceQueue()
    queue.extend([leg])
    t_brake = 0.3  # ramping up: acceleration is neither 0 nor at its limit
    _, v0, a0 = leg.sample(t_brake)
    assert 0.0 < a0[0] < LIMITS.acc_xy_mps2
    brake = queue.brake(t_brake, LIMITS)
    _, v, a = brake.sample(t_brake)
    assert v == pytest.approx(v0) and a == pytest.approx(a0)
    ts = np.arange(t_brake, brake.end_s, DT_S)
    acc = np.array([brake.sample(t)[2][0] for t in ts])
    assert np.abs(np.diff(acc)).max() / DT_S <= LIMITS.jerk_xy_mps3 * (1 + 1e-6)
    assert brake.sample(brake.end_s)[1] == pytest.approx((0.0, 0.0, 0.0), abs=1e-9)


def test_horizon_rows_are_the_reference_at_now_plus_k_dt_across_corners() -> None:
    # GIVEN two legs queued back to back and a horizon that straddles the corner
    legs = chain(SQUARE[:3])
    queue = ReferenceQueue(SQUARE[0], yaw_rad=0.3)
    queue.extend(legs)
    corner_s = legs[0].end_s
    t0_us = round((corner_s - 0.5) * 1e6)
    horizon = queue.sample_horizon(t0_us, 0.05, 20)
    # THEN it has n+1 rows, row k being the reference at t0 + k dt
    assert horizon.pos_ned_m.shape == (21, 3) and horizon.yaw_rad.shape == (21,)
    assert horizon.time_us == t0_us and horizon.dt_s == 0.05 and np.allclose(horizon.yaw_rad, 0.3)
    for k in (0, 5, 10, 20):
        p, v, a = queue.sample(t0_us * 1e-6 + k * 0.05)
        assert horizon.pos_ned_m[k] == pytest.approx(p) and horizon.vel_ned_mps[k] == pytest.approx(v)
        assert horizon.acc_ned_mps2[k] == pytest.approx(a)
    # AND the rows after the corner already move along the next leg (east)
    assert horizon.vel_ned_mps[-1][1] > 0.0 and horizon.pos_ned_m[-1][0] == pytest.approx(10.0)


def test_gap_before_a_later_segment_is_a_hold_at_the_corner() -> None:
    # GIVEN a second leg that starts 2 s after the first ends (a hold time)
    first = leg_segment(SQUARE[0], SQUARE[1], 0.0, LIMITS)
    second = leg_segment(SQUARE[1], SQUARE[2], first.end_s + 2.0, LIMITS)
    queue = ReferenceQueue(SQUARE[0])
    queue.extend([first, second])
    for t_s in np.arange(first.end_s, second.start_s, 0.1):
        p, v, _ = queue.sample(t_s)
        assert p == pytest.approx(SQUARE[1]) and v == pytest.approx((0, 0, 0), abs=1e-9)
    queue.prune(second.start_s + 0.1)
    assert queue.segments == [second]


def test_zero_length_leg_is_a_hold() -> None:
    leg = leg_segment((1.0, 2.0, -3.0), (1.0, 2.0, -3.0), 4.0, LIMITS)
    assert leg.end_s == 4.0 and leg.sample(10.0)[0] == (1.0, 2.0, -3.0)
    assert all(math.isfinite(x) for x in leg.sample(10.0)[1])
