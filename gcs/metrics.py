"""Flight metrics of one square flight, computed from ``telemetry.csv`` (on truth unless named ``est_``).

Truth is around the true takeoff point (where the vehicle truly stood at arming), the estimate and
the reference around home (HOME_POSITION), as the CSV holds them: "5 m up" is 5 m above the ground
the vehicle left for the truth, and above the vehicle's own home for the estimate.

Definitions (docs/gcs.md has the long form). Every message is counted once, at the simulated time it
was sampled (the CSV's ``*_time_s`` columns), however many rows held it:

- takeoff step response on the true height above the takeoff point, from liftoff (0.1 m above the
  altitude at arming) to the start of the landing: rise time to 95 % of the takeoff altitude,
  overshoot in % of it, settling time into a band of ±2 % / ±5 % of it (``None`` if it does not
  stay in); threshold crossings are interpolated between samples. ``est_takeoff_*``: the same on
  the estimated height above home (what the controller saw);
- cross-track error: horizontal distance to the square path (the closed polyline of its corners),
  over the leg phases only (takeoff and landing left out); ``straight`` leaves out samples within
  1.5 m of a corner, ``full`` keeps them. On the estimate the path is where its items were placed,
  around the mission's home (``path_origin_*``: home moves at arming, by 0.11 m on seed 0).
  ``est_ref_lateral_*``: the estimate's distance from the reference at the same time, across the leg
  (the controller's own tracking error, without the reference's own distance from the path);
  ``est_ref_along_*`` the same along the leg, over the whole legs, corners included (a lag behind, or
  a lead on, the reference: where a leg speeds up and slows down at the vehicle's limits, planning for
  them shows here);
- altitude RMSE over the legs against the takeoff altitude (truth and estimate);
- control activity: RMS of the true roll and pitch rate on the straight legs (flying straight at
  constant speed needs none: this is how much the vehicle is jostled to hold the line);
- EKF error: estimated minus true position in the vehicle's frame (3-D, horizontal, vertical) and the
  attitude error angle, while armed, with the truth interpolated to each estimate's own sample time;
- home error: HOME_POSITION minus the true takeoff point as the flight ended (the home it flew
  around), horizontal distance and vertical (+: home above the ground the vehicle stood on);
- MPC health: the autopilot's totals of QPs not solved (``mpc_solve_failures``) and of steps the PID
  flew instead (``mpc_fallbacks``), the last values the log received (None if it received none);
- constraint activity, over the online solver's steps of the flight (DEBUG_FLOAT_ARRAY
  ``MPC_SOLVES``, :mod:`gcs.solve_stats`): steps heard and missed, the share of steps with each kind
  of constraint active (``mpc_active_share_<kind>``), the share the fallback flew, solve time p50 and
  p99 (wall clock: they vary with the machine's load); None without an online solver.

:data:`METRICS` names every key with its label and unit: ``gcs report`` shows them in that order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flightkit.frames import quat_from_euler
from gcs.csvlog import AXES, HOME_ERROR_COLUMNS, PATH_ORIGIN_COLUMNS, FlightLog
from gcs.solve_stats import SHARE_COLUMNS, SOLVE_COLUMNS

TAKEOFF_PHASE = "takeoff"
LEG_PHASES = ("leg1", "leg2", "leg3", "leg4")
LAND_PHASE = "land"
LIFTOFF_HEIGHT_M = 0.1
CORNER_EXCLUSION_M = 1.5
RISE_FRACTION = 0.95
MAX_INTERPOLATION_GAP_S = 0.2
"""Truth (25 Hz) and reference (10 Hz) are interpolated between samples at most this far apart."""


@dataclass(frozen=True)
class Metric:
    """One key of :func:`flight_metrics`: how the report shows it."""

    key: str
    label: str  # what it measures, with the unit in parentheses
    digits: int = 3  # decimals shown


METRICS: tuple[Metric, ...] = (
    Metric("armed_time_s", "time armed (s)", 1),
    Metric("takeoff_liftoff_time_s", "liftoff at simulated time (s)", 2),
    Metric("takeoff_rise_time_s", "takeoff rise time to 95 % (s)"),
    Metric("takeoff_overshoot_pct", "takeoff overshoot (%)"),
    Metric("takeoff_settling_time_2pct_s", "takeoff settling time ±2 % (s)"),
    Metric("takeoff_settling_time_5pct_s", "takeoff settling time ±5 % (s)"),
    Metric("cross_track_straight_rmse_m", "cross-track RMSE, straight legs (m)"),
    Metric("cross_track_straight_max_m", "cross-track max, straight legs (m)"),
    Metric("cross_track_full_rmse_m", "cross-track RMSE, full path (m)"),
    Metric("cross_track_full_max_m", "cross-track max, full path (m)"),
    Metric("alt_legs_rmse_m", "altitude RMSE on the legs (m)"),
    Metric("tilt_rate_straight_rms_dps", "roll/pitch rate RMS, straight legs (°/s)"),
    Metric("ekf_pos_rmse_m", "EKF position error RMSE (m)"),
    Metric("ekf_pos_horizontal_rmse_m", "EKF horizontal position error RMSE (m)"),
    Metric("ekf_pos_vertical_rmse_m", "EKF vertical position error RMSE (m)"),
    Metric("ekf_att_rmse_deg", "EKF attitude error RMSE (°)"),
    Metric("home_error_horizontal_m", "home − true takeoff point, horizontal (m)"),
    Metric("home_error_vertical_m", "home − true takeoff point, vertical, + up (m)"),
    Metric("est_cross_track_straight_rmse_m", "cross-track RMSE, straight legs, on the estimate (m)"),
    Metric("est_cross_track_straight_max_m", "cross-track max, straight legs, on the estimate (m)"),
    Metric("est_ref_lateral_straight_rmse_m", "estimate − reference across the leg, RMSE, straight legs (m)"),
    Metric("est_ref_lateral_straight_max_m", "estimate − reference across the leg, max, straight legs (m)"),
    Metric("est_ref_along_legs_rmse_m", "estimate − reference along the leg, RMSE, legs (m)"),
    Metric("est_ref_along_legs_max_m", "estimate − reference along the leg, max, legs (m)"),
    Metric("est_alt_legs_rmse_m", "altitude RMSE on the legs, on the estimate (m)"),
    Metric("est_takeoff_rise_time_s", "takeoff rise time to 95 %, on the estimate (s)"),
    Metric("est_takeoff_overshoot_pct", "takeoff overshoot, on the estimate (%)"),
    Metric("est_takeoff_settling_time_2pct_s", "takeoff settling time ±2 %, on the estimate (s)"),
    Metric("est_takeoff_settling_time_5pct_s", "takeoff settling time ±5 %, on the estimate (s)"),
    Metric("mpc_solve_failures", "MPC solve failures (QPs not solved, total)", 0),
    Metric("mpc_fallbacks", "MPC fallbacks to the PID (steps, total)", 0),
    Metric("mpc_solves", "solver steps heard (MPC_SOLVES)", 0),
    Metric("mpc_solves_missed", "solver steps not heard", 0),
    *(Metric(column, f"share of solver steps with {kind} active") for kind, column in SHARE_COLUMNS.items()),
    Metric("mpc_fallback_share", "share of solver steps the fallback flew", 4),
    Metric("mpc_solve_p50_ms", "solve time p50 (ms, wall clock)"),
    Metric("mpc_solve_p99_ms", "solve time p99 (ms, wall clock)"),
)
"""Every key :func:`flight_metrics` writes, in report order."""


def square_corners_ne(side_m: float) -> np.ndarray:
    """The square flown: from home north, then east, back to home; (5, 2) north/east metres."""
    return np.array([[0.0, 0.0], [side_m, 0.0], [side_m, side_m], [0.0, side_m], [0.0, 0.0]])


def cross_track_m(points_ne: np.ndarray, path_ne: np.ndarray) -> np.ndarray:
    """Distance (m) of each point (n, 2) to the nearest point of the polyline ``path_ne`` (k, 2)."""
    if len(points_ne) == 0:
        return np.zeros(0)
    starts, ends = path_ne[:-1], path_ne[1:]
    seg = ends - starts  # (k-1, 2)
    rel = points_ne[:, None, :] - starts[None, :, :]  # (n, k-1, 2)
    length2 = np.maximum((seg * seg).sum(axis=1), 1e-12)
    s = np.clip((rel * seg[None]).sum(axis=2) / length2, 0.0, 1.0)
    nearest = starts[None] + s[..., None] * seg[None]
    return np.sqrt(((points_ne[:, None, :] - nearest) ** 2).sum(axis=2)).min(axis=1)


def near_corners(points_ne: np.ndarray, corners_ne: np.ndarray, radius_m: float) -> np.ndarray:
    """True for points (n, 2) within ``radius_m`` of any corner."""
    d = np.sqrt(((points_ne[:, None, :] - corners_ne[None, :, :]) ** 2).sum(axis=2))
    return (d < radius_m).any(axis=1)


def rms(values: np.ndarray) -> float | None:
    """Root mean square of the finite values; None if there are none."""
    v = values[np.isfinite(values)]
    return float(np.sqrt(np.mean(v * v))) if v.size else None


def last_count(values: np.ndarray) -> int | None:
    """The last finite value as an integer; None if there is none."""
    v = values[np.isfinite(values)]
    return int(v[-1]) if v.size else None


def last_value(values: np.ndarray) -> float | None:
    """The last finite value; None if there is none."""
    v = values[np.isfinite(values)]
    return float(v[-1]) if v.size else None


def peak(values: np.ndarray) -> float | None:
    """Largest finite value; None if there are none."""
    v = values[np.isfinite(values)]
    return float(v.max()) if v.size else None


def interpolate_at(
    query_s: np.ndarray, time_s: np.ndarray, values: np.ndarray, max_gap_s: float = MAX_INTERPOLATION_GAP_S
) -> np.ndarray:
    """``values`` (n, k) sampled at increasing ``time_s`` (n,), linearly interpolated at ``query_s`` (m,).

    NaN where a query lies outside the samples or between two samples more than ``max_gap_s`` apart.
    """
    out = np.full((len(query_s), values.shape[1]), np.nan)
    if len(time_s) == 0 or len(query_s) == 0:
        return out
    if len(time_s) == 1:
        hit = query_s == time_s[0]
        out[hit] = values[0]
        return out
    i1 = np.clip(np.searchsorted(time_s, query_s, side="left"), 1, len(time_s) - 1)
    i0 = i1 - 1
    span = time_s[i1] - time_s[i0]
    inside = (query_s >= time_s[0]) & (query_s <= time_s[-1]) & (span <= max_gap_s) & (span > 0)
    w = np.where(inside, (query_s - time_s[i0]) / np.where(span > 0, span, 1.0), 0.0)[:, None]
    out[inside] = ((1.0 - w) * values[i0] + w * values[i1])[inside]
    return out


@dataclass(frozen=True)
class Samples:
    """The distinct samples of one message in a log: the row first holding each, its time, its values."""

    rows: np.ndarray  # (n,) row index
    time_s: np.ndarray  # (n,) simulated time it was sampled
    values: np.ndarray  # (n, k)


def samples(log: FlightLog, time_column: str, columns: list[str]) -> Samples:
    """The samples of ``columns`` (one message) in time order, one per message (see ``sample_rows``)."""
    rows, time_s = log.sample_rows(time_column)
    order = np.argsort(time_s, kind="stable")
    rows, time_s = rows[order], time_s[order]
    keep = np.concatenate(([True], np.diff(time_s) > 0)) if len(time_s) else np.zeros(0, dtype=bool)
    rows, time_s = rows[keep], time_s[keep]
    return Samples(rows, time_s, values_at(log, rows, columns))


def values_at(log: FlightLog, rows: np.ndarray, columns: list[str]) -> np.ndarray:
    """``columns`` of ``rows`` (n, k): the other fields of a message whose samples are already known."""
    return np.column_stack([log[c][rows] for c in columns]) if len(rows) else np.zeros((0, len(columns)))


def _position_samples(log: FlightLog, prefix: str, time_column: str) -> Samples:
    return samples(log, time_column, [f"{prefix}_{a}_m" for a in AXES])


@dataclass(frozen=True)
class StepResponse:
    """Takeoff altitude step response; times from liftoff (s), overshoot in % of the target."""

    liftoff_time_s: float | None
    rise_time_s: float | None
    overshoot_pct: float | None
    settling_time_2pct_s: float | None
    settling_time_5pct_s: float | None


def crossing_time(time_s: np.ndarray, y: np.ndarray, i: int, level: float) -> float:
    """When ``y`` reaches ``level`` between samples i − 1 and i (linear; sample i's time if i == 0)."""
    if i == 0 or y[i] == y[i - 1]:
        return float(time_s[i])
    w = (level - y[i - 1]) / (y[i] - y[i - 1])
    return float(time_s[i - 1] + min(max(w, 0.0), 1.0) * (time_s[i] - time_s[i - 1]))


def step_response(time_s: np.ndarray, alt_m: np.ndarray, target_m: float) -> StepResponse:
    """Step metrics of ``alt_m`` (rising from its first sample to ``target_m``) over the given window.

    Liftoff, rise and settling instants are interpolated between the samples around each crossing.
    """
    finite = np.isfinite(alt_m) & np.isfinite(time_s)
    time_s, alt_m = time_s[finite], alt_m[finite]
    if alt_m.size == 0:
        return StepResponse(None, None, None, None, None)
    liftoff_level = alt_m[0] + LIFTOFF_HEIGHT_M
    lifted = np.nonzero(alt_m > liftoff_level)[0]
    if lifted.size == 0:
        return StepResponse(None, None, None, None, None)
    t0 = crossing_time(time_s, alt_m, int(lifted[0]), liftoff_level)
    rise_level = RISE_FRACTION * target_m
    risen = np.nonzero(alt_m >= rise_level)[0]
    rise = crossing_time(time_s, alt_m, int(risen[0]), rise_level) - t0 if risen.size else None
    overshoot = max(0.0, (float(alt_m.max()) - target_m) / target_m * 100.0)
    return StepResponse(
        t0, rise, overshoot if risen.size else None,
        settling_time(time_s, alt_m, target_m, 0.02, t0), settling_time(time_s, alt_m, target_m, 0.05, t0),
    )


def settling_time(time_s: np.ndarray, y: np.ndarray, target: float, band: float, t0_s: float) -> float | None:
    """From ``t0_s`` until ``y`` (> 0 ``target``) enters ±``band`` × ``target`` of it for good (s,
    interpolated at the band's edge); 0 if it never leaves, None if it is outside at the last sample."""
    outside = np.nonzero(np.abs(y - target) > band * target)[0]
    if outside.size == 0:
        return 0.0
    last_out = int(outside[-1])
    if last_out == y.size - 1:
        return None
    edge = target * (1.0 + band) if y[last_out] > target else target * (1.0 - band)
    return crossing_time(time_s, y, last_out + 1, edge) - t0_s


def attitude_quats(euler_rad: np.ndarray) -> np.ndarray:
    """Quaternions (n, 4) of Z-Y-X Euler angles (n, 3); NaN rows stay NaN."""
    out = np.full((len(euler_rad), 4), np.nan)
    for i in np.nonzero(np.isfinite(euler_rad).all(axis=1))[0]:
        out[i] = quat_from_euler(*euler_rad[i])
    return out


def interpolate_quats(query_s: np.ndarray, time_s: np.ndarray, quats: np.ndarray) -> np.ndarray:
    """Quaternions (n, 4) at ``time_s`` normalised-linearly interpolated at ``query_s`` (shortest way)."""
    aligned = quats.copy()
    for i in range(1, len(aligned)):  # same hemisphere as the previous sample
        if float(aligned[i] @ aligned[i - 1]) < 0.0:
            aligned[i] = -aligned[i]
    q = interpolate_at(query_s, time_s, aligned)
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def angle_between_rad(q_a: np.ndarray, q_b: np.ndarray) -> np.ndarray:
    """Angle (rad) of the rotation between two attitude series (n, 4); NaN where either is NaN."""
    dot = np.abs(np.einsum("ij,ij->i", q_a, q_b))
    return 2.0 * np.arccos(np.minimum(1.0, dot))


def _leg_errors_m(log: FlightLog, est: Samples, corners: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(across, along) the leg: the parts of estimate minus reference (m, both absolute), at each
    estimate sample (NaN off the legs)."""
    ref = _position_samples(log, "ref", "ref_time_s")
    ref_at = interpolate_at(est.time_s, ref.time_s, ref.values[:, :2])
    across_m, along_m = np.full(len(est.time_s), np.nan), np.full(len(est.time_s), np.nan)
    phase = log["phase"][est.rows]
    for k, name in enumerate(LEG_PHASES):
        along = corners[k + 1] - corners[k]
        length = max(float(np.linalg.norm(along)), 1e-12)
        normal = np.array([-along[1], along[0]]) / length
        sel = phase == name
        across_m[sel] = np.abs((est.values[sel, :2] - ref_at[sel]) @ normal)
        along_m[sel] = np.abs((est.values[sel, :2] - ref_at[sel]) @ (along / length))
    return across_m, along_m


def flight_metrics(log: FlightLog, side_m: float, alt_m: float) -> dict[str, float | None]:
    """Every metric of the flight (keys carry units; None where the flight gave no data for it)."""
    phase = log["phase"]
    armed = log["armed"] == 1
    legs = np.isin(phase, LEG_PHASES)
    window = armed & (legs | (phase == TAKEOFF_PHASE)) & (np.cumsum(phase == LAND_PHASE) == 0)
    truth, est = truth_and_estimate(log)
    corners = square_corners_ne(side_m)

    def step(s: Samples) -> StepResponse:
        w = window[s.rows]
        return step_response(s.time_s[w], -s.values[w, 2], alt_m)

    def cross_track(s: Samples) -> tuple[np.ndarray, np.ndarray]:
        ne = s.values[legs[s.rows], :2]
        return cross_track_m(ne, corners), ~near_corners(ne, corners, CORNER_EXCLUSION_M)

    truth_step, est_step = step(truth), step(est)
    truth_xte, truth_straight = cross_track(truth)
    # roll and pitch rates come in the same message as the true position: the same samples
    rates = values_at(log, truth.rows, ["truth_p_radps", "truth_q_radps"])[legs[truth.rows]]
    tilt_rate = np.linalg.norm(rates[truth_straight], axis=1)
    # the estimate against the path its items were placed on: around the mission's home (home moves
    # at arming); a log without the columns counts it 0
    path_origin = np.nan_to_num(values_at(log, est.rows, list(PATH_ORIGIN_COLUMNS)))
    est_xte, est_straight = cross_track(Samples(est.rows, est.time_s, est.values[:, :2] - path_origin))
    on_legs_est = legs[est.rows]
    across, along = _leg_errors_m(log, est, corners)
    lateral = across[on_legs_est][est_straight]
    return {
        "armed_time_s": armed_time_s(log),
        "takeoff_liftoff_time_s": truth_step.liftoff_time_s,
        "takeoff_rise_time_s": truth_step.rise_time_s,
        "takeoff_overshoot_pct": truth_step.overshoot_pct,
        "takeoff_settling_time_2pct_s": truth_step.settling_time_2pct_s,
        "takeoff_settling_time_5pct_s": truth_step.settling_time_5pct_s,
        "cross_track_straight_rmse_m": rms(truth_xte[truth_straight]),
        "cross_track_straight_max_m": peak(truth_xte[truth_straight]),
        "cross_track_full_rmse_m": rms(truth_xte),
        "cross_track_full_max_m": peak(truth_xte),
        "alt_legs_rmse_m": rms(-truth.values[legs[truth.rows], 2] - alt_m),
        "tilt_rate_straight_rms_dps": _deg(rms(tilt_rate)),
        **estimator_error_metrics(log, truth, est),
        "est_cross_track_straight_rmse_m": rms(est_xte[est_straight]),
        "est_cross_track_straight_max_m": peak(est_xte[est_straight]),
        "est_ref_lateral_straight_rmse_m": rms(lateral),
        "est_ref_lateral_straight_max_m": peak(lateral),
        "est_ref_along_legs_rmse_m": rms(along[on_legs_est]),
        "est_ref_along_legs_max_m": peak(along[on_legs_est]),
        "est_alt_legs_rmse_m": rms(-est.values[on_legs_est, 2] - alt_m),
        "est_takeoff_rise_time_s": est_step.rise_time_s,
        "est_takeoff_overshoot_pct": est_step.overshoot_pct,
        "est_takeoff_settling_time_2pct_s": est_step.settling_time_2pct_s,
        "est_takeoff_settling_time_5pct_s": est_step.settling_time_5pct_s,
        **solver_counts(log),
    }


def truth_and_estimate(log: FlightLog) -> tuple[Samples, Samples]:
    """The samples of the true and of the estimated position (NED m)."""
    return _position_samples(log, "truth", "truth_time_s"), _position_samples(log, "est", "est_pos_time_s")


def armed_time_s(log: FlightLog) -> float | None:
    """From the first to the last armed row (s); None with fewer than two."""
    armed_times = log.time_s[log["armed"] == 1]
    return float(armed_times[-1] - armed_times[0]) if armed_times.size > 1 else None


def estimator_error_metrics(log: FlightLog, truth: Samples, est: Samples) -> dict[str, float | None]:
    """The EKF's position and attitude errors while armed, and home's error (see the module docstring)."""
    armed = log["armed"] == 1
    armed_est = armed[est.rows]
    # in the vehicle's frame: est − truth + (home − takeoff); a log without the home error counts it 0
    home_err = np.nan_to_num(values_at(log, est.rows, list(HOME_ERROR_COLUMNS))[armed_est])
    truth_at_est = interpolate_at(est.time_s[armed_est], truth.time_s, truth.values)
    pos_err = est.values[armed_est] - truth_at_est + home_err
    home_horizontal_m, home_vertical_m = _home_error_m(log, armed)
    att_err = _attitude_error_rad(log, truth)
    return {
        "ekf_pos_rmse_m": rms(np.linalg.norm(pos_err, axis=1)),
        "ekf_pos_horizontal_rmse_m": rms(np.linalg.norm(pos_err[:, :2], axis=1)),
        "ekf_pos_vertical_rmse_m": rms(pos_err[:, 2]),
        "ekf_att_rmse_deg": _deg(rms(att_err)),
        "home_error_horizontal_m": home_horizontal_m,
        "home_error_vertical_m": home_vertical_m,
    }


def solver_counts(log: FlightLog) -> dict[str, int | None]:
    """The MPC's totals of QPs not solved and of steps the PID flew instead, as last logged."""
    return {
        "mpc_solve_failures": last_count(log["mpc_solve_failures"]),
        "mpc_fallbacks": last_count(log["mpc_fallbacks"]),
        **{column: last_value(log[column]) for column in SOLVE_COLUMNS},
    }


def _attitude_error_rad(log: FlightLog, truth: Samples) -> np.ndarray:
    """Attitude error angle at each estimated-attitude sample while armed, truth (the samples of the
    true position, which carry the true attitude too) interpolated to it."""
    names = ("roll_rad", "pitch_rad", "yaw_rad")
    truth_euler = values_at(log, truth.rows, [f"truth_{n}" for n in names])
    est = samples(log, "est_att_time_s", [f"est_{n}" for n in names])
    armed = log["armed"][est.rows] == 1
    truth_q = interpolate_quats(est.time_s[armed], truth.time_s, attitude_quats(truth_euler))
    return angle_between_rad(attitude_quats(est.values[armed]), truth_q)


def _home_error_m(log: FlightLog, armed: np.ndarray) -> tuple[float | None, float | None]:
    """(horizontal, vertical + up) HOME_POSITION minus the true takeoff point at the last armed row."""
    last = np.nonzero(armed)[0][-1:]
    if last.size == 0:
        return None, None
    north, east, down = values_at(log, last, list(HOME_ERROR_COLUMNS))[0]
    if not math.isfinite(down):
        return None, None
    return float(math.hypot(north, east)), -float(down)


def _deg(value_rad: float | None) -> float | None:
    return None if value_rad is None else math.degrees(value_rad)
