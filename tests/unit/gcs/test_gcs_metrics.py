"""Flight metrics on synthetic trajectories whose answers are known in closed form."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gcs.csvlog import COLUMNS, TEXT_COLUMNS, FlightLog
from gcs.metrics import cross_track_m, flight_metrics, square_corners_ne, step_response

SIDE_M, ALT_M = 10.0, 5.0


def flight_log(n: int, **columns: np.ndarray | float | str) -> FlightLog:
    """A log of ``n`` rows: the given columns, every other one NaN / empty."""
    data: dict[str, np.ndarray] = {}
    for name in COLUMNS:
        value = columns.get(name, "" if name in TEXT_COLUMNS else np.nan)
        data[name] = np.broadcast_to(np.asarray(value), (n,)).copy()
    return FlightLog(data)


def square_offset_outward(offset_m: float, step_m: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """Points along the square (north, east, south, west legs) shifted ``offset_m`` outwards, and the leg."""
    u = np.arange(0.0, SIDE_M, step_m)
    o = np.full_like(u, offset_m)
    legs = [
        np.column_stack([u, -o]),  # north, outside = west
        np.column_stack([SIDE_M + o, u]),  # east, outside = north
        np.column_stack([SIDE_M - u, SIDE_M + o]),  # south, outside = east
        np.column_stack([-o, SIDE_M - u]),  # west, outside = south
    ]
    phase = np.concatenate([np.full(len(u), f"leg{k + 1}") for k in range(4)])
    return np.concatenate(legs), phase


def legs_log(truth_ne: np.ndarray, phase: np.ndarray, est_ne: np.ndarray | None = None) -> FlightLog:
    est = truth_ne if est_ne is None else est_ne
    n = len(truth_ne)
    truth = {"truth_n_m": truth_ne[:, 0], "truth_e_m": truth_ne[:, 1], "truth_d_m": -ALT_M}
    estimate = {"est_n_m": est[:, 0], "est_e_m": est[:, 1], "est_d_m": -ALT_M}
    return flight_log(n, time_s=np.arange(n) * 0.05, armed=1.0, phase=phase, **truth, **estimate)


def test_cross_track_of_a_path_offset_by_a_tenth_of_a_metre_is_a_tenth() -> None:
    # GIVEN the square flown 0.1 m outside the reference all the way round
    points, phase = square_offset_outward(0.1)
    # WHEN the metrics are computed
    m = flight_metrics(legs_log(points, phase), SIDE_M, ALT_M)
    # THEN straight-leg and full-path cross-track are both 0.1 m
    for key in ("cross_track_straight_rmse_m", "cross_track_straight_max_m", "cross_track_full_rmse_m"):
        assert m[key] == pytest.approx(0.1, abs=1e-9), key
    assert m["cross_track_full_max_m"] == pytest.approx(0.1, abs=1e-9)
    assert cross_track_m(np.array([[5.0, 0.0], [5.0, 5.0]]), square_corners_ne(SIDE_M)) == pytest.approx(
        [0, 5]
    )


def test_corner_overshoot_counts_for_the_full_path_but_not_the_straight_legs() -> None:
    # GIVEN the offset path plus a 1 m overshoot beyond each corner (inside the 1.5 m exclusion)
    points, phase = square_offset_outward(0.1)
    overshoots = np.array([[11.0, -0.1], [10.1, 11.0], [-1.0, 10.1], [-0.1, -1.0]])
    points = np.concatenate([points, overshoots])
    phase = np.concatenate([phase, ["leg1", "leg2", "leg3", "leg4"]])
    # WHEN the metrics are computed
    m = flight_metrics(legs_log(points, phase), SIDE_M, ALT_M)
    # THEN the straight legs still show 0.1 m while the full path sees the overshoot
    assert m["cross_track_straight_rmse_m"] == pytest.approx(0.1, abs=1e-9)
    assert m["cross_track_straight_max_m"] == pytest.approx(0.1, abs=1e-9)
    assert m["cross_track_full_max_m"] == pytest.approx(math.hypot(1.0, 0.1), abs=1e-9)
    assert m["cross_track_full_rmse_m"] > 0.1


def test_estimate_cross_track_is_separate_from_truth() -> None:
    truth, phase = square_offset_outward(0.0)
    est, _ = square_offset_outward(0.2)
    m = flight_metrics(legs_log(truth, phase, est), SIDE_M, ALT_M)
    assert m["cross_track_straight_rmse_m"] == pytest.approx(0.0, abs=1e-9)
    assert m["est_cross_track_straight_rmse_m"] == pytest.approx(0.2, abs=1e-9)
    assert m["est_cross_track_straight_max_m"] == pytest.approx(0.2, abs=1e-9)


def test_altitude_and_ekf_errors_on_constant_offsets() -> None:
    # GIVEN a hover 0.1 m high, an estimate off by (0.3, 0, 0.4) m and 2° in yaw
    n = 200
    hover = {"time_s": np.arange(n) * 0.05, "armed": 1.0, "phase": "leg1"}
    truth = {"truth_n_m": 5.0, "truth_e_m": 0.0, "truth_d_m": -(ALT_M + 0.1)}
    est = {"est_n_m": 5.3, "est_e_m": 0.0, "est_d_m": -(ALT_M + 0.1) + 0.4}
    attitude = {"truth_roll_rad": 0.05, "truth_pitch_rad": -0.03, "truth_yaw_rad": 0.5}
    est_attitude = {"est_roll_rad": 0.05, "est_pitch_rad": -0.03, "est_yaw_rad": 0.5 + math.radians(2.0)}
    log = flight_log(n, **hover, **truth, **est, **attitude, **est_attitude)
    m = flight_metrics(log, SIDE_M, ALT_M)
    assert m["alt_legs_rmse_m"] == pytest.approx(0.1, abs=1e-9)
    assert m["ekf_pos_rmse_m"] == pytest.approx(0.5, abs=1e-9)
    assert m["ekf_att_rmse_deg"] == pytest.approx(2.0, abs=1e-6)
    assert m["armed_time_s"] == pytest.approx((n - 1) * 0.05)


def test_first_order_step_rise_and_settling_times() -> None:
    # GIVEN alt = A (1 - exp(-t / tau)) sampled at 1 kHz
    tau_s, t = 0.8, np.arange(0.0, 20.0, 0.001)
    alt = ALT_M * (1 - np.exp(-t / tau_s))
    liftoff_s = -tau_s * math.log(1 - 0.1 / ALT_M)
    # WHEN its step response is measured
    step = step_response(t, alt, ALT_M)
    # THEN the times from liftoff follow from the exponential, without overshoot
    assert step.liftoff_time_s == pytest.approx(liftoff_s, abs=2e-3)
    assert step.rise_time_s == pytest.approx(tau_s * math.log(20) - liftoff_s, abs=2e-3)
    assert step.settling_time_5pct_s == pytest.approx(tau_s * math.log(20) - liftoff_s, abs=2e-3)
    assert step.settling_time_2pct_s == pytest.approx(tau_s * math.log(50) - liftoff_s, abs=2e-3)
    assert step.overshoot_pct == pytest.approx(0.0)


def test_second_order_step_overshoot_matches_the_damping_ratio() -> None:
    zeta, omega = 0.5, 2.0
    t = np.arange(0.0, 30.0, 0.001)
    wd = omega * math.sqrt(1 - zeta**2)
    y = 1 - np.exp(-zeta * omega * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t))
    step = step_response(t, ALT_M * y, ALT_M)
    expected_pct = 100 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2))
    assert step.overshoot_pct == pytest.approx(expected_pct, abs=0.05)
    assert step.settling_time_2pct_s > step.settling_time_5pct_s > step.rise_time_s


def test_no_settling_and_no_liftoff_give_none_and_an_empty_log_gives_no_metrics() -> None:
    t = np.arange(0.0, 10.0, 0.05)
    oscillating = step_response(t, ALT_M * (1 - np.cos(t)), ALT_M)
    assert oscillating.rise_time_s is not None and oscillating.settling_time_2pct_s is None
    assert step_response(t, np.zeros_like(t), ALT_M).rise_time_s is None
    assert set(flight_metrics(flight_log(0), SIDE_M, ALT_M).values()) == {None}
