"""EKF_HGT_REF: with the barometer as height reference GPS altitude cannot move the height; with GPS
it does. The origin's AMSL altitude is what GPS says about it (barometer reference only)."""

from __future__ import annotations

import numpy as np
import pytest

from autopilot.estimation import EkfConfig, NavigationEkf
from autopilot.estimation.config import HeightReference
from autopilot.estimation.origin import ORIGIN_FIXES, LocalOrigin
from autopilot.topics import GnssFix
from tests.unit.estimation.simulation import GPS_EVERY, at_rest, run, simulate

STEP_AT_S, DURATION_S = 20.0, 40.0
GPS_STEP_M = 0.5  # GPS altitude reads this much lower from STEP_AT_S on
HOME = (47.397742, 8.545594, 488.0)


@pytest.fixture(scope="module")
def stepped_gps_heights() -> dict[HeightReference, np.ndarray]:
    """Height error (estimate − truth, m) at 1 s steps of a vehicle at rest whose GPS altitude steps down."""
    log = simulate(at_rest(), DURATION_S, seed=21)
    for k, gps in log.gps.items():
        if k * 4e-3 >= STEP_AT_S:
            gps.pos_ned_m[2] += GPS_STEP_M
    errors = {}
    for ref in HeightReference:
        est = run(NavigationEkf(EkfConfig(height_ref=ref)), log, record_every=250)
        errors[ref] = -(est.pos_ned_m[:, 2] - log.truth.pos_ned_m[est.tick, 2])
    return errors


def test_with_the_barometer_a_gps_altitude_step_does_not_move_the_height(
    stepped_gps_heights: dict[HeightReference, np.ndarray],
) -> None:
    up = stepped_gps_heights[HeightReference.BARO]
    before, after = int(STEP_AT_S) - 1, int(DURATION_S)
    # THEN the height above where the filter aligned stays with the truth (as the barometer drifts:
    # 0.005 m/√s), before and after the step
    assert np.abs(up).max() < 0.1
    assert abs(up[after] - up[before]) < 0.06


def test_with_gps_the_same_step_drags_the_height(
    stepped_gps_heights: dict[HeightReference, np.ndarray],
) -> None:
    up = stepped_gps_heights[HeightReference.GPS]
    before, after = int(STEP_AT_S) - 1, int(DURATION_S)
    # THEN the height follows GPS down by a good part of the step within 20 s
    assert up[after] - up[before] < -0.15


def _fixes(alt_noise: np.ndarray, start_us: int = 0) -> list[GnssFix]:
    period_us = GPS_EVERY * 4000
    return [
        GnssFix(start_us + k * period_us, HOME[0], HOME[1], HOME[2] + float(e), np.zeros(3), 0.5, 0.8, 3, 12)
        for k, e in enumerate(alt_noise)
    ]


@pytest.mark.parametrize("ref", list(HeightReference))
def test_origin_altitude_is_the_50_fix_mean_refined_from_gps_only_with_the_barometer(
    ref: HeightReference,
) -> None:
    # GIVEN a vehicle standing at HOME (down 0) whose GPS altitude has 0.8 m white noise, for 35 s
    noise = np.random.default_rng(5).normal(0.0, 0.8, 350)
    origin = LocalOrigin(EkfConfig(height_ref=ref))
    samples = [origin.on_fix(fix, 0.0) for fix in _fixes(noise)]
    # THEN no fix goes to the filter until the origin is found, then every one does
    assert samples[: ORIGIN_FIXES - 1] == [None] * (ORIGIN_FIXES - 1)
    assert all(s is not None for s in samples[ORIGIN_FIXES - 1 :])
    assert origin.point is not None
    first_mean = HOME[2] + noise[:ORIGIN_FIXES].mean()
    if ref == HeightReference.GPS:
        # AND with GPS as height reference the altitude stays the mean of the first fixes
        assert origin.point.alt_m == pytest.approx(first_mean, abs=1e-9)
        return
    # AND with the barometer it averages every fix since: closer to the truth than the first mean,
    # within 3 σ of what it reports
    error_m = origin.point.alt_m - HOME[2]
    assert origin.alt_std_m == pytest.approx(0.8 / np.sqrt(len(noise)), rel=0.2)
    assert abs(error_m) <= 3.0 * origin.alt_std_m
    assert abs(error_m - noise.mean()) < 0.02  # nearly the mean of all fixes


def test_a_gps_altitude_outlier_does_not_move_the_origin() -> None:
    origin = LocalOrigin(EkfConfig())
    for fix in _fixes(np.zeros(ORIGIN_FIXES + 10)):
        origin.on_fix(fix, 0.0)
    assert origin.point is not None and origin.point.alt_m == pytest.approx(HOME[2])
    (outlier,) = _fixes(np.array([30.0]), start_us=10_000_000)
    assert origin.on_fix(outlier, 0.0) is not None  # still placed for the EKF, which gates it itself
    assert origin.point.alt_m == pytest.approx(HOME[2])
