"""Step-response metrics (gcs/step_metrics.py) on synthetic responses whose rise, overshoot and settling
are known in closed form or computed here independently of the implementation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from gcs.csvlog import COLUMNS, TEXT_COLUMNS, FlightLog
from gcs.step_metrics import STEP_METRICS, StepWindow, step_metrics, step_response

RATE_HZ = 200.0
STEP_S, END_S = 2.0, 10.0


def first_order(t: np.ndarray, tau_s: float) -> np.ndarray:
    """Unit step response of 1 / (tau s + 1), stepped at STEP_S."""
    return np.where(t >= STEP_S, 1.0 - np.exp(-(t - STEP_S) / tau_s), 0.0)


def second_order(t: np.ndarray, omega: float, zeta: float) -> np.ndarray:
    """Unit step response of omega² / (s² + 2 zeta omega s + omega²) (zeta < 1), stepped at STEP_S."""
    x = np.maximum(t - STEP_S, 0.0)
    wd = omega * math.sqrt(1.0 - zeta**2)
    y = 1.0 - np.exp(-zeta * omega * x) * (np.cos(wd * x) + zeta / math.sqrt(1.0 - zeta**2) * np.sin(wd * x))
    return np.where(t >= STEP_S, y, 0.0)


def times() -> np.ndarray:
    return np.arange(0.0, 12.0, 1.0 / RATE_HZ)


def test_a_first_order_response_rises_and_settles_as_its_time_constant_says() -> None:
    tau_s = 0.5
    t = times()
    r = step_response(t, first_order(t, tau_s), STEP_S, END_S)
    # 10 % at tau ln(10/9), 90 % at tau ln 10
    assert r.rise_time_s == pytest.approx(tau_s * math.log(9.0), abs=1e-3)
    assert r.settling_time_2pct_s == pytest.approx(tau_s * math.log(50.0), abs=1e-3)
    assert r.settling_time_5pct_s == pytest.approx(tau_s * math.log(20.0), abs=1e-3)
    assert r.overshoot_pct == 0.0
    assert r.steady_state_error_pct == pytest.approx(0.0, abs=1e-4)
    assert r.hover_rms_pct == 0.0


def test_a_second_order_response_has_its_overshoot_rise_and_settling() -> None:
    omega, zeta = 4.0, 0.5
    t = times()
    r = step_response(t, second_order(t, omega, zeta), STEP_S, END_S)
    # overshoot in closed form; rise and settling found here on the exact function
    expected_pct = 100.0 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2))
    assert r.overshoot_pct == pytest.approx(expected_pct, abs=0.01)

    def y(x: float) -> float:
        return float(second_order(np.array([STEP_S + x]), omega, zeta)[0])

    t_peak = math.pi / (omega * math.sqrt(1 - zeta**2))
    rise = brentq(lambda x: y(x) - 0.9, 1e-6, t_peak) - brentq(lambda x: y(x) - 0.1, 1e-6, t_peak)
    assert r.rise_time_s == pytest.approx(rise, abs=1e-3)
    dense = np.linspace(0.0, END_S - STEP_S, 400_001)
    outside = np.abs(second_order(STEP_S + dense, omega, zeta) - 1.0) > 0.02
    assert r.settling_time_2pct_s == pytest.approx(dense[np.nonzero(outside)[0][-1]], abs=2e-3)


def test_a_response_that_stops_short_has_a_steady_state_error_and_never_settles_in_a_tighter_band() -> None:
    t = times()
    r = step_response(t, 0.97 * first_order(t, 0.3), STEP_S, END_S)
    assert r.steady_state_error_pct == pytest.approx(3.0, abs=1e-3)
    assert r.settling_time_2pct_s is None and r.settling_time_5pct_s is not None
    # the 10 % and 90 % levels are of the target, not of where the response ends
    rise_s = 0.3 * (math.log(1.0 - 0.1 / 0.97) - math.log(1.0 - 0.9 / 0.97))
    assert r.rise_time_s == pytest.approx(rise_s, abs=1e-3)


def test_no_sample_after_the_step_gives_no_metric() -> None:
    t = np.arange(0.0, STEP_S, 0.01)
    assert step_response(t, np.zeros_like(t), STEP_S, END_S).rise_time_s is None


def synthetic_log(t: np.ndarray, columns: dict[str, np.ndarray]) -> FlightLog:
    """A telemetry.csv read back: ``columns`` given, truth and estimate sampled at every row."""
    log = {c: (np.full(len(t), "") if c in TEXT_COLUMNS else np.full(len(t), np.nan)) for c in COLUMNS}
    log.update(time_s=t, truth_time_s=t, est_pos_time_s=t, est_att_time_s=t, ref_time_s=t, **columns)
    return FlightLog(log)


def test_a_climb_stepped_down_negative_is_measured_from_the_hover_on_truth_and_estimate() -> None:
    # GIVEN a 2 m climb (down −2) from a hover at 5 m, the estimate 0.1 m off the truth and lagging
    t = times()
    y = first_order(t, 0.5)
    tilt = np.where((t > STEP_S) & (t < STEP_S + 0.5), 0.8, 0.0)  # rad/s
    log = synthetic_log(t, {
        "truth_d_m": -5.0 - 2.0 * y, "est_d_m": -5.1 - 2.0 * first_order(t - 0.1, 0.5),
        "truth_p_radps": tilt, "truth_q_radps": tilt, "truth_r_radps": -0.1 * tilt,
        "est_p_radps": tilt, "est_q_radps": 0 * tilt, "est_r_radps": 0 * tilt,
    })
    m = step_metrics(log, StepWindow("down", -2.0, STEP_S, END_S))
    # THEN both rise as the response does, and the rates' peaks are read in °/s
    assert set(m) == {metric.key for metric in STEP_METRICS}
    assert m["step_rise_time_s"] == pytest.approx(0.5 * math.log(9.0), abs=1e-3)
    assert m["est_step_rise_time_s"] == pytest.approx(0.5 * math.log(9.0), abs=1e-3)
    assert m["est_step_settling_time_5pct_s"] == pytest.approx(m["step_settling_time_5pct_s"] + 0.1, abs=1e-3)
    assert m["step_overshoot_pct"] == 0.0 and m["step_steady_state_error_pct"] < 1e-3
    assert m["step_peak_tilt_rate_dps"] == pytest.approx(math.degrees(0.8 * math.sqrt(2)))
    assert m["step_peak_yaw_rate_dps"] == pytest.approx(math.degrees(0.08))
    assert m["est_step_peak_tilt_rate_dps"] == pytest.approx(math.degrees(0.8))


def test_a_yaw_step_across_the_wrap_is_measured_in_degrees() -> None:
    # GIVEN a heading going from 170° through 180° to 200° (−160°), as the Euler angle wraps
    t = times()
    yaw = np.radians(170.0 + 30.0 * second_order(t, 5.0, 0.6))
    wrapped = np.remainder(yaw + math.pi, math.tau) - math.pi
    log = synthetic_log(t, {"truth_yaw_rad": wrapped, "est_yaw_rad": wrapped})
    m = step_metrics(log, StepWindow("yaw", 30.0, STEP_S, END_S))
    assert m["step_overshoot_pct"] == pytest.approx(100.0 * math.exp(-math.pi * 0.6 / 0.8), abs=0.01)
    assert m["est_step_overshoot_pct"] == m["step_overshoot_pct"]
    assert m["step_steady_state_error_pct"] < 1e-3


def test_a_step_that_was_not_flown_has_every_metric_none() -> None:
    t = times()
    assert set(step_metrics(synthetic_log(t, {}), None).values()) == {None}
