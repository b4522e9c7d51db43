"""Step-response metrics of one ``gcs fly-step`` flight, from ``telemetry.csv`` (on truth unless named
``est_``).

The response is the displacement along the stepped axis from where the vehicle hovered: position
north, east or down (m) or heading (yaw, unwrapped, degrees), minus its mean over the
:data:`HOVER_S` before the step, divided by the step's size, so that 0 is the hover and 1 the target
whatever the step's sign and unit. Truth and estimate are each referred to their own hover (truth
around the true takeoff point, the estimate around home: see :mod:`gcs.metrics`). The window is from
the step instant to the landing instant; every message is counted once, at the time it was sampled.

- rise time: from the first crossing of 10 % to the first crossing of 90 % (s; None if 90 % is never
  reached); crossings are interpolated between samples;
- overshoot: the largest excursion beyond the target, in % of the step (0 if none);
- settling time: from the step instant until the response enters ±2 % / ±5 % of the step around the
  target for good (s; None if it is outside at the end of the window);
- steady-state error: |mean over the last :data:`STEADY_S` of the window − target|, in % of the step;
- hover: the RMS of the response over the :data:`HOVER_S` before the step, in % of the step (how still
  the vehicle was when the step came);
- peak rates in the window: roll/pitch rate magnitude √(p² + q²) and |yaw rate r| (°/s).

:data:`STEP_METRICS` names every key with its label and unit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gcs.csvlog import FlightLog
from gcs.metrics import Metric, crossing_time, peak, rms, samples, settling_time

UNITS = {"north": "m", "east": "m", "down": "m", "yaw": "deg"}
"""The axes a step can be flown on and the unit of its size: position (m) or heading (degrees)."""
AXES = tuple(UNITS)
HOVER_S = 1.0
STEADY_S = 1.0
RISE_FROM, RISE_TO = 0.1, 0.9
SETTLING_BANDS = (0.02, 0.05)

_METRIC_NAMES = (
    ("step_rise_time_s", "step rise time 10–90 % (s)", 3),
    ("step_overshoot_pct", "step overshoot (% of the step)", 2),
    ("step_settling_time_2pct_s", "step settling time ±2 % (s)", 3),
    ("step_settling_time_5pct_s", "step settling time ±5 % (s)", 3),
    ("step_steady_state_error_pct", "step steady-state error, last 1 s (% of the step)", 2),
    ("step_hover_rms_pct", "hover before the step, RMS (% of the step)", 2),
    ("step_peak_tilt_rate_dps", "step peak roll/pitch rate (°/s)", 1),
    ("step_peak_yaw_rate_dps", "step peak yaw rate (°/s)", 1),
)
STEP_METRICS: tuple[Metric, ...] = (
    *(Metric(key, label, digits) for key, label, digits in _METRIC_NAMES),
    *(Metric(f"est_{key}", label.replace(" (", ", on the estimate (", 1), digits)
      for key, label, digits in _METRIC_NAMES),
)
"""Every key :func:`step_metrics` writes, in report order."""


@dataclass(frozen=True)
class StepWindow:
    """The step flown: its axis (:data:`AXES`), size (m, or degrees for yaw), and the simulated times
    (s) of the step and of the end of the response window (the landing)."""

    axis: str
    size: float
    step_s: float
    end_s: float


@dataclass(frozen=True)
class StepResponse:
    """Step metrics of one normalised response (times in s from the step, percentages of the step)."""

    rise_time_s: float | None
    overshoot_pct: float | None
    settling_time_2pct_s: float | None
    settling_time_5pct_s: float | None
    steady_state_error_pct: float | None
    hover_rms_pct: float | None


NO_RESPONSE = StepResponse(None, None, None, None, None, None)


def _first_crossing_s(time_s: np.ndarray, r: np.ndarray, level: float) -> float | None:
    """When ``r`` first reaches ``level`` (interpolated), or None."""
    hit = np.nonzero(r >= level)[0]
    return crossing_time(time_s, r, int(hit[0]), level) if hit.size else None


def step_response(time_s: np.ndarray, r: np.ndarray, step_s: float, end_s: float) -> StepResponse:
    """Metrics of the normalised response ``r`` (0 hover, 1 target) sampled at ``time_s`` (s), for the
    step at ``step_s`` with the window ending at ``end_s``."""
    finite = np.isfinite(r) & np.isfinite(time_s)
    time_s, r = time_s[finite], r[finite]
    before = (time_s >= step_s - HOVER_S) & (time_s < step_s)
    inside = (time_s >= step_s) & (time_s < end_s)
    if not inside.any():
        return NO_RESPONSE
    hover = rms(r[before]) if before.any() else None
    t, y = time_s[inside], r[inside]
    t10, t90 = _first_crossing_s(t, y, RISE_FROM), _first_crossing_s(t, y, RISE_TO)
    rise = t90 - t10 if t10 is not None and t90 is not None else None
    steady = y[t >= end_s - STEADY_S]
    return StepResponse(
        rise_time_s=rise,
        overshoot_pct=max(0.0, (float(y.max()) - 1.0) * 100.0),
        settling_time_2pct_s=settling_time(t, y, 1.0, SETTLING_BANDS[0], step_s),
        settling_time_5pct_s=settling_time(t, y, 1.0, SETTLING_BANDS[1], step_s),
        steady_state_error_pct=abs(float(steady.mean()) - 1.0) * 100.0 if steady.size else None,
        hover_rms_pct=None if hover is None else hover * 100.0,
    )


def normalised_response(time_s: np.ndarray, values: np.ndarray, window: StepWindow) -> np.ndarray:
    """The displacement from the hover mean over the :data:`HOVER_S` before the step, over the step's
    size; ``values`` in m, or in rad for yaw (unwrapped here, the size in degrees)."""
    if window.axis == "yaw":
        finite = np.isfinite(values)
        unwrapped = values.copy()
        unwrapped[finite] = np.unwrap(values[finite])
        values, size = np.degrees(unwrapped), window.size
    else:
        size = window.size
    before = (time_s >= window.step_s - HOVER_S) & (time_s < window.step_s) & np.isfinite(values)
    hover = float(values[before].mean()) if before.any() else math.nan
    return (values - hover) / size


POSITION_COLUMNS = {"north": "n", "east": "e", "down": "d"}


def response_column(prefix: str, axis: str) -> str:
    """The telemetry.csv column of ``axis`` for ``prefix`` truth, est or ref (e.g. ``truth_n_m``)."""
    return f"{prefix}_yaw_rad" if axis == "yaw" else f"{prefix}_{POSITION_COLUMNS[axis]}_m"


def _response_of(log: FlightLog, prefix: str, window: StepWindow) -> StepResponse:
    """The step metrics of the truth (``prefix`` truth) or the estimate (est)."""
    if prefix == "truth":
        time_column = "truth_time_s"
    else:
        time_column = "est_att_time_s" if window.axis == "yaw" else "est_pos_time_s"
    s = samples(log, time_column, [response_column(prefix, window.axis)])
    return step_response(s.time_s, normalised_response(s.time_s, s.values[:, 0], window), window.step_s,
                         window.end_s)


def _peak_rates_dps(log: FlightLog, prefix: str, window: StepWindow) -> tuple[float | None, float | None]:
    """(peak roll/pitch rate magnitude, peak |yaw rate|) in the window (°/s)."""
    time_column = "truth_time_s" if prefix == "truth" else "est_att_time_s"
    s = samples(log, time_column, [f"{prefix}_{c}_radps" for c in ("p", "q", "r")])
    inside = (s.time_s >= window.step_s) & (s.time_s < window.end_s)
    rates = s.values[inside]
    tilt = peak(np.hypot(rates[:, 0], rates[:, 1]))
    yaw = peak(np.abs(rates[:, 2]))
    return (None if tilt is None else math.degrees(tilt)), (None if yaw is None else math.degrees(yaw))


def step_metrics(log: FlightLog, window: StepWindow | None) -> dict[str, float | None]:
    """Every metric of :data:`STEP_METRICS` (None where the flight gave no data for it; all None without
    a ``window``: the step was not flown)."""
    if window is None:
        return {m.key: None for m in STEP_METRICS}
    out: dict[str, float | None] = {}
    for prefix, key_prefix in (("truth", ""), ("est", "est_")):
        response = _response_of(log, prefix, window)
        tilt_dps, yaw_dps = _peak_rates_dps(log, prefix, window)
        values = (
            response.rise_time_s, response.overshoot_pct, response.settling_time_2pct_s,
            response.settling_time_5pct_s, response.steady_state_error_pct, response.hover_rms_pct,
            tilt_dps, yaw_dps,
        )
        out.update({f"{key_prefix}{key}": v for (key, _, _), v in zip(_METRIC_NAMES, values, strict=True)})
    return out

