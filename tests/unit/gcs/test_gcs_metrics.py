"""Flight metrics on synthetic trajectories whose answers are known in closed form."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from flightkit.frames import ned_to_geodetic, quat_from_euler
from flightkit.transport import mavlink
from gcs.csvlog import COLUMNS, TEXT_COLUMNS, FlightLog, TelemetryCsv, read_flight_csv
from gcs.metrics import cross_track_m, flight_metrics, square_corners_ne, step_response
from gcs.square import PHASES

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


def moving_flight_messages(speed_mps: float, yaw_rate_rps: float) -> list[mavlink.MAVLink_message]:
    """A vehicle flying north at ``speed_mps`` and turning at ``yaw_rate_rps``, 5 m up on leg 1, with a
    perfect estimator: truth at 25 Hz, estimate at 10 Hz and attitude at 20 Hz on other instants."""
    home = (47.397742, 8.545594, 488.0)
    sender, decoder = mavlink.MAVLink(None, srcSystem=1, srcComponent=1), mavlink.MAVLink(None)

    def rx(msg):
        return decoder.parse_buffer(msg.pack(sender))[0]

    armed = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    msgs = [rx(mavlink.MAVLink_heartbeat_message(2, 0, armed, 4 << 16 | 4 << 24, 4, 3))]
    msgs.append(rx(mavlink.MAVLink_mission_current_message(2, 7, 3, 0)))
    msgs.append(rx(mavlink.MAVLink_home_position_message(
        round(home[0] * 1e7), round(home[1] * 1e7), round(home[2] * 1e3), 0, 0, 0, [1, 0, 0, 0], 0, 0, 0, 0
    )))
    for ms in range(0, 10_000, 2):  # 500 Hz master clock, each stream on its own instants
        t = ms / 1e3
        pos = np.array([2.0 + speed_mps * t, 0.0, -ALT_M])
        yaw = yaw_rate_rps * t
        if ms % 40 == 6:  # truth, 25 Hz
            lat, lon, alt = ned_to_geodetic(pos, *home)
            q = quat_from_euler(0.0, 0.0, yaw)
            msgs.append(rx(mavlink.MAVLink_hil_state_quaternion_message(
                ms * 1000, q, 0, 0, yaw_rate_rps, round(lat * 1e7), round(lon * 1e7), round(alt * 1e3),
                round(speed_mps * 100), 0, 0, *[0] * 5,
            )))
        if ms % 100 == 70:  # estimate, 10 Hz
            msgs.append(rx(mavlink.MAVLink_local_position_ned_message(ms, *pos, speed_mps, 0, 0)))
        if ms % 50 == 24:  # attitude, 20 Hz
            msgs.append(rx(mavlink.MAVLink_attitude_message(ms, 0.0, 0.0, yaw, 0, 0, yaw_rate_rps)))
    return msgs


def test_a_perfect_estimate_scores_zero_error_though_the_streams_are_sampled_at_other_times(
    tmp_path: Path,
) -> None:
    # GIVEN a perfect estimator on a vehicle at 2 m/s turning at 30 °/s, logged through telemetry.csv,
    # where a row's truth and estimate can be up to 100 ms apart (0.2 m and 3° of motion)
    csv_log = TelemetryCsv(tmp_path / "telemetry.csv", PHASES)
    for msg in moving_flight_messages(2.0, math.radians(30.0)):
        csv_log.write(msg)
    csv_log.close()
    log = read_flight_csv(tmp_path / "telemetry.csv")
    row_error = np.abs(log["est_n_m"] - log["truth_n_m"])
    assert np.nanmax(row_error) > 0.1  # row by row the two are far apart
    # WHEN the metrics are computed
    m = flight_metrics(log, SIDE_M, ALT_M)
    # THEN estimate and truth are compared at the estimate's own time: no error left but quantisation
    # (1e-7° of lat/lon ≈ 1 cm, 1 mm of altitude)
    assert m["ekf_pos_rmse_m"] < 0.01
    assert m["ekf_pos_vertical_rmse_m"] < 0.002
    assert m["ekf_att_rmse_deg"] < 0.05


def test_crossings_are_interpolated_between_samples() -> None:
    # GIVEN a climb at 5/6 m/s from 0 to 5 m (reached at 6 s), sampled every 0.4 s: no sample at a crossing
    t = np.arange(0.0, 12.0, 0.4)
    alt = np.minimum(t * ALT_M / 6.0, ALT_M)
    # WHEN its step response is measured
    step = step_response(t, alt, ALT_M)
    # THEN liftoff (0.1 m) is at 0.12 s, 95 % (4.75 m) at 5.7 s and 98 % at 5.88 s, exactly
    assert step.liftoff_time_s == pytest.approx(0.12)
    assert step.rise_time_s == pytest.approx(5.7 - 0.12)
    assert step.settling_time_5pct_s == pytest.approx(5.7 - 0.12)
    assert step.settling_time_2pct_s == pytest.approx(5.88 - 0.12)
    assert step.overshoot_pct == pytest.approx(0.0)


def test_tracking_error_against_the_reference_leaves_out_the_references_own_offset() -> None:
    # GIVEN a reference 0.05 m east of leg 1 and the estimate 0.02 m east of the reference
    n = 200
    north = np.linspace(2.0, 8.0, n)
    base = {"time_s": np.arange(n) * 0.05, "armed": 1.0, "phase": "leg1"}
    ref = {"ref_n_m": north, "ref_e_m": 0.05, "ref_d_m": -ALT_M}
    est = {"est_n_m": north, "est_e_m": 0.07, "est_d_m": -ALT_M}
    # WHEN the metrics are computed
    m = flight_metrics(flight_log(n, **base, **ref, **est), SIDE_M, ALT_M)
    # THEN against the path the estimate is 0.07 m off, against the reference 0.02 m
    assert m["est_cross_track_straight_rmse_m"] == pytest.approx(0.07, abs=1e-9)
    assert m["est_ref_lateral_straight_rmse_m"] == pytest.approx(0.02, abs=1e-9)
    assert m["est_ref_lateral_straight_max_m"] == pytest.approx(0.02, abs=1e-9)


def test_the_lag_behind_the_reference_along_the_leg_is_measured_on_the_whole_leg() -> None:
    # GIVEN an estimate 0.3 m behind the reference along leg 1 (north), all the way to the corner
    n = 200
    north = np.linspace(0.0, SIDE_M, n)
    base = {"time_s": np.arange(n) * 0.05, "armed": 1.0, "phase": "leg1"}
    ref = {"ref_n_m": north, "ref_e_m": 0.0, "ref_d_m": -ALT_M}
    est = {"est_n_m": north - 0.3, "est_e_m": 0.0, "est_d_m": -ALT_M}
    # WHEN the metrics are computed
    m = flight_metrics(flight_log(n, **base, **ref, **est), SIDE_M, ALT_M)
    # THEN along the leg it is 0.3 m behind, across it on the reference
    assert m["est_ref_along_legs_rmse_m"] == pytest.approx(0.3, abs=1e-9)
    assert m["est_ref_along_legs_max_m"] == pytest.approx(0.3, abs=1e-9)
    assert m["est_ref_lateral_straight_rmse_m"] == pytest.approx(0.0, abs=1e-9)


def test_takeoff_and_altitude_are_also_measured_on_the_estimate() -> None:
    # GIVEN a truth that climbs in 3 s and holds 5 m while the estimate climbs in 2 s and reads 0.1 m low
    t = np.arange(0.0, 20.0, 0.05)
    truth_alt = np.clip(t / 3.0, 0.0, 1.0) * ALT_M
    phase = np.where(t < 10.0, "takeoff", "leg1")
    est_alt = np.clip(t / 2.0, 0.0, 1.0) * ALT_M - np.where(phase == "leg1", 0.1, 0.0)
    log = flight_log(
        len(t), time_s=t, armed=1.0, phase=phase, truth_d_m=-truth_alt, est_d_m=-est_alt,
        truth_n_m=5.0, truth_e_m=0.0, est_n_m=5.0, est_e_m=0.0,
    )
    # WHEN the metrics are computed
    m = flight_metrics(log, SIDE_M, ALT_M)
    # THEN each is its own step response and altitude error
    assert m["takeoff_rise_time_s"] == pytest.approx(0.95 * 3.0 - 0.1 / ALT_M * 3.0, abs=1e-9)
    assert m["est_takeoff_rise_time_s"] == pytest.approx(0.95 * 2.0 - 0.1 / ALT_M * 2.0, abs=1e-9)
    assert m["alt_legs_rmse_m"] == pytest.approx(0.0, abs=1e-9)
    assert m["est_alt_legs_rmse_m"] == pytest.approx(0.1, abs=1e-9)
    assert m["ekf_pos_vertical_rmse_m"] is not None


def test_mpc_counters_are_the_last_totals_received_and_none_without_any() -> None:
    # GIVEN totals that grew during the flight (NaN before the first report)
    fallbacks = np.array([np.nan, 0.0, 0.0, 3.0, 3.0, 7.0, 7.0])
    log = flight_log(7, time_s=np.arange(7) * 0.05, mpc_solve_failures=1.0, mpc_fallbacks=fallbacks)
    # THEN the metrics are the last values, as integers
    m = flight_metrics(log, SIDE_M, ALT_M)
    assert (m["mpc_solve_failures"], m["mpc_fallbacks"]) == (1, 7)
    assert isinstance(m["mpc_fallbacks"], int)
    # and a log that never received them has none
    m = flight_metrics(flight_log(7, time_s=np.arange(7) * 0.05), SIDE_M, ALT_M)
    assert m["mpc_solve_failures"] is None and m["mpc_fallbacks"] is None


def test_the_estimate_is_measured_against_the_path_where_its_items_were_placed() -> None:
    # GIVEN an estimate flying the square exactly, placed around a mission home that lies 0.11 m north of
    # the home the log is around (home moved at arming)
    truth, phase = square_offset_outward(0.0)
    est = truth + [0.11, 0.0]
    log = legs_log(truth, phase, est)
    log.columns["path_origin_n_m"][:] = 0.11
    log.columns["path_origin_e_m"][:] = 0.0
    # WHEN the metrics are computed THEN the estimate is on its path
    m = flight_metrics(log, SIDE_M, ALT_M)
    assert m["est_cross_track_straight_rmse_m"] == pytest.approx(0.0, abs=1e-9)
    # AND without the path origin the same estimate is 0.11 m off on the east and west legs
    log.columns["path_origin_n_m"][:] = np.nan
    m = flight_metrics(log, SIDE_M, ALT_M)
    assert m["est_cross_track_straight_rmse_m"] == pytest.approx(0.11 / math.sqrt(2.0), rel=0.02)
