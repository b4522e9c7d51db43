"""Flight metrics of one square flight, computed from ``telemetry.csv`` (all on truth unless named ``est_``).

Definitions (docs/gcs.md has the long form):

- takeoff step response on true altitude above home, from liftoff (first sample 0.1 m above the
  altitude at arming) to the start of the landing: rise time to 95 % of the takeoff altitude,
  overshoot in % of it, settling time into a band of ±2 % / ±5 % of it (``None`` if it never stays in);
- cross-track error: horizontal distance to the square path (the closed polyline of its corners);
  ``straight`` leaves out samples within 1.5 m of a corner, ``full`` keeps them; both over the legs;
- altitude RMSE over the legs against the takeoff altitude;
- EKF error: RMSE of |estimated − true| position (3-D) and of the attitude error angle, while armed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flightkit.frames import quat_from_euler
from gcs.csvlog import FlightLog

TAKEOFF_PHASE = "takeoff"
LEG_PHASES = ("leg1", "leg2", "leg3", "leg4")
LAND_PHASE = "land"
LIFTOFF_HEIGHT_M = 0.1
CORNER_EXCLUSION_M = 1.5
RISE_FRACTION = 0.95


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


def peak(values: np.ndarray) -> float | None:
    """Largest finite value; None if there are none."""
    v = values[np.isfinite(values)]
    return float(v.max()) if v.size else None


@dataclass(frozen=True)
class StepResponse:
    """Takeoff altitude step response; times from liftoff (s), overshoot in % of the target."""

    liftoff_time_s: float | None
    rise_time_s: float | None
    overshoot_pct: float | None
    settling_time_2pct_s: float | None
    settling_time_5pct_s: float | None


def step_response(time_s: np.ndarray, alt_m: np.ndarray, target_m: float) -> StepResponse:
    """Step metrics of ``alt_m`` (rising from its first sample to ``target_m``) over the given window."""
    finite = np.isfinite(alt_m)
    time_s, alt_m = time_s[finite], alt_m[finite]
    if alt_m.size == 0:
        return StepResponse(None, None, None, None, None)
    lifted = np.nonzero(alt_m > alt_m[0] + LIFTOFF_HEIGHT_M)[0]
    if lifted.size == 0:
        return StepResponse(None, None, None, None, None)
    t0 = float(time_s[lifted[0]])
    risen = np.nonzero(alt_m >= RISE_FRACTION * target_m)[0]
    rise = float(time_s[risen[0]]) - t0 if risen.size else None
    overshoot = max(0.0, (float(alt_m.max()) - target_m) / target_m * 100.0)

    def settling(band: float) -> float | None:
        outside = np.nonzero(np.abs(alt_m - target_m) > band * target_m)[0]
        if outside.size and outside[-1] == alt_m.size - 1:
            return None
        last_out = outside[-1] if outside.size else lifted[0]
        return float(time_s[min(last_out + 1, alt_m.size - 1)]) - t0

    return StepResponse(t0, rise, overshoot if risen.size else None, settling(0.02), settling(0.05))


def attitude_error_rad(log: FlightLog) -> np.ndarray:
    """Angle (rad) of the rotation between estimated and true attitude, per row."""
    names = ("roll_rad", "pitch_rad", "yaw_rad")
    truth = np.column_stack([log[f"truth_{n}"] for n in names])
    est = np.column_stack([log[f"est_{n}"] for n in names])
    out = np.full(len(log), np.nan)
    for i in np.nonzero(np.isfinite(truth).all(axis=1) & np.isfinite(est).all(axis=1))[0]:
        dot = abs(float(quat_from_euler(*truth[i]) @ quat_from_euler(*est[i])))
        out[i] = 2.0 * math.acos(min(1.0, dot))
    return out


def flight_metrics(log: FlightLog, side_m: float, alt_m: float) -> dict[str, float | None]:
    """Every metric of the flight (keys carry units; None where the flight gave no data for it)."""
    phase = log["phase"]
    armed = log["armed"] == 1
    legs = np.isin(phase, LEG_PHASES)
    climb_and_legs = armed & (np.isin(phase, LEG_PHASES) | (phase == TAKEOFF_PHASE))
    climb_and_legs &= np.cumsum(phase == LAND_PHASE) == 0  # up to the landing
    truth = log.truth_pos()
    est = log.est_pos()
    step = step_response(log.time_s[climb_and_legs], -truth[climb_and_legs, 2], alt_m)
    corners = square_corners_ne(side_m)
    truth_xte = cross_track_m(truth[legs, :2], corners)
    est_xte = cross_track_m(est[legs, :2], corners)
    straight = ~near_corners(truth[legs, :2], corners, CORNER_EXCLUSION_M)
    est_straight = ~near_corners(est[legs, :2], corners, CORNER_EXCLUSION_M)
    armed_times = log.time_s[armed]
    return {
        "armed_time_s": float(armed_times[-1] - armed_times[0]) if armed_times.size > 1 else None,
        "takeoff_liftoff_time_s": step.liftoff_time_s,
        "takeoff_rise_time_s": step.rise_time_s,
        "takeoff_overshoot_pct": step.overshoot_pct,
        "takeoff_settling_time_2pct_s": step.settling_time_2pct_s,
        "takeoff_settling_time_5pct_s": step.settling_time_5pct_s,
        "cross_track_straight_rmse_m": rms(truth_xte[straight]),
        "cross_track_straight_max_m": peak(truth_xte[straight]),
        "cross_track_full_rmse_m": rms(truth_xte),
        "cross_track_full_max_m": peak(truth_xte),
        "alt_legs_rmse_m": rms(-truth[legs, 2] - alt_m),
        "ekf_pos_rmse_m": rms(np.linalg.norm(est[armed] - truth[armed], axis=1)),
        "ekf_att_rmse_deg": _deg(rms(attitude_error_rad(log)[armed])),
        "est_cross_track_straight_rmse_m": rms(est_xte[est_straight]),
        "est_cross_track_straight_max_m": peak(est_xte[est_straight]),
    }


def _deg(value_rad: float | None) -> float | None:
    return None if value_rad is None else math.degrees(value_rad)
