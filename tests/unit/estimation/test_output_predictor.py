"""The output predictor takes the filter's correction steps in gradually and keeps position = ∫ velocity."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.estimation.output_predictor import OutputPredictor

DT_S = 0.004


def run(predictor: OutputPredictor, seconds: float) -> None:
    for _ in range(round(seconds / DT_S)):
        predictor.advance(DT_S)


def test_a_position_step_is_taken_in_with_the_time_constant() -> None:
    # GIVEN the filter's position jumps 1 cm north
    predictor = OutputPredictor(tau_pos_s=0.2, tau_vel_s=0.2)
    predictor.absorb(np.array([0.01, 0.0, 0.0]), np.zeros(3))
    # THEN the published position has not moved yet
    assert predictor.pos_offset_m == pytest.approx([-0.01, 0.0, 0.0])
    # AND after one time constant 63 % of the step is in, after five all but 1 %
    run(predictor, 0.2)
    assert predictor.pos_offset_m[0] == pytest.approx(-0.01 * math.exp(-1.0), rel=1e-6)
    run(predictor, 1.0)
    assert abs(predictor.pos_offset_m[0]) < 0.01 * 0.01


def test_a_velocity_step_is_taken_in_and_the_position_follows_its_integral() -> None:
    # GIVEN the filter's velocity jumps by 1 cm/s east and its position does not
    predictor = OutputPredictor(tau_pos_s=0.2, tau_vel_s=0.2)
    predictor.absorb(np.zeros(3), np.array([0.0, 0.01, 0.0]))
    lags_m = []
    for _ in range(round(2.0 / DT_S)):
        predictor.advance(DT_S)
        lags_m.append(-predictor.pos_offset_m[1])
        if len(lags_m) == round(0.2 / DT_S):
            # THEN the published velocity has taken in 63 % of the step after one time constant
            assert predictor.vel_offset_mps[1] == pytest.approx(-0.01 * math.exp(-1.0), rel=1e-6)
    # AND the published position fell behind by part of the missing integral (at most 1 cm/s · τ)
    assert 0.0005 < max(lags_m) < 0.01 * 0.2
    # AND two seconds later both have joined the filter's state
    assert abs(predictor.vel_offset_mps[1]) < 1e-5 and abs(predictor.pos_offset_m[1]) < 1e-4


def test_zero_time_constants_publish_the_filter_state() -> None:
    predictor = OutputPredictor(tau_pos_s=0.0, tau_vel_s=0.0)
    predictor.absorb(np.array([0.05, 0.0, 0.0]), np.array([0.0, 0.02, 0.0]))
    run(predictor, 0.1)
    assert not predictor.pos_offset_m.any() and not predictor.vel_offset_mps.any()
