"""The land detector on simulated time: ground contact, maybe landed, landed, lift-off."""

from __future__ import annotations

import math

from autopilot.navigation.config import LandDetectorConfig
from autopilot.navigation.land_detector import GROUND_CONTACT_TIME_S, LandDetector, LandPhase

CONFIG = LandDetectorConfig()
STEP_US = 20_000


def run(
    detector: LandDetector, t0_us: int, duration_s: float, **inputs: float
) -> tuple[int, list[LandPhase]]:
    """Feed constant inputs for ``duration_s``; return the end time and the phases seen."""
    args = {"vel_down_mps": 0.0, "speed_xy_mps": 0.0, "height_m": 0.0, "thrust_fraction": 0.5} | inputs
    phases, t_us = [], t0_us
    for _ in range(round(duration_s * 1e6 / STEP_US)):
        phases.append(detector.update(t_us, **args))
        t_us += STEP_US
    return t_us, phases


def flying_detector() -> tuple[LandDetector, int]:
    detector = LandDetector(CONFIG)
    t_us, phases = run(detector, 0, 0.2, vel_down_mps=-1.0, thrust_fraction=0.7)  # lift-off
    assert phases[-1] == LandPhase.FLYING
    return detector, t_us


def test_starts_landed_and_lifts_off_when_thrust_is_up_and_climbing() -> None:
    detector = LandDetector(CONFIG)
    # GIVEN spool-up thrust but no climb yet: still landed
    t_us, phases = run(detector, 0, 1.0, thrust_fraction=0.6)
    assert set(phases) == {LandPhase.LANDED}
    # WHEN it climbs with thrust
    _, phases = run(detector, t_us, 0.1, vel_down_mps=-0.5, thrust_fraction=0.6)
    # THEN it is flying at once
    assert phases[0] == LandPhase.FLYING and not detector.landed


def test_touchdown_goes_through_ground_contact_and_maybe_landed_to_landed() -> None:
    detector, t0_us = flying_detector()
    # WHEN it sits still with low thrust (the controller pushes down on the ground)
    _, phases = run(detector, t0_us, 3.0, thrust_fraction=0.1)
    times_s = [k * STEP_US * 1e-6 for k in range(len(phases))]
    first = {p: next(t for t, q in zip(times_s, phases, strict=True) if q == p) for p in set(phases)}
    # THEN ground contact holds first, then maybe landed, then landed after LNDMC_TRIG_TIME
    assert phases[0] == LandPhase.FLYING
    assert first[LandPhase.MAYBE_LANDED] >= GROUND_CONTACT_TIME_S - 1e-9
    assert first[LandPhase.LANDED] - first[LandPhase.MAYBE_LANDED] >= CONFIG.trigger_time_s - 1e-9
    assert first[LandPhase.LANDED] < GROUND_CONTACT_TIME_S + CONFIG.trigger_time_s + 0.05
    assert detector.landed


def test_hover_and_descent_are_never_landed() -> None:
    detector, t_us = flying_detector()
    t_us, phases = run(detector, t_us, 5.0, thrust_fraction=0.5, height_m=0.5)  # hovering low
    assert set(phases) == {LandPhase.FLYING}
    _, phases = run(detector, t_us, 5.0, vel_down_mps=0.7, thrust_fraction=0.2, height_m=0.5)  # sinking fast
    assert set(phases) == {LandPhase.FLYING}


def test_no_landing_high_above_home_unless_the_height_is_unknown() -> None:
    detector, t_us = flying_detector()
    _, phases = run(detector, t_us, 3.0, thrust_fraction=0.1, height_m=CONFIG.height_max_m + 1.0)
    assert LandPhase.LANDED not in phases
    # the estimate is not trusted (EKF failsafe): the height check is skipped
    _, phases = run(detector, t_us + 3_000_000, 3.0, thrust_fraction=0.1, height_m=math.nan)
    assert phases[-1] == LandPhase.LANDED


def test_sliding_on_the_ground_is_contact_but_not_landed() -> None:
    detector, t_us = flying_detector()
    _, phases = run(detector, t_us, 3.0, thrust_fraction=0.1, speed_xy_mps=CONFIG.xy_vel_max_mps + 0.5)
    assert phases[-1] == LandPhase.GROUND_CONTACT and not detector.landed


def test_a_landing_descent_that_stops_is_a_touchdown_at_once() -> None:
    # GIVEN a landing descent at 0.7 m/s, 0.2 m above home
    detector, t_us = flying_detector()
    t_us, _ = run(detector, t_us, 1.0, vel_down_mps=0.7, height_m=0.2, landing=True)
    assert not detector.touchdown
    # WHEN the descent stops (the ground), thrust still at hover
    detector.update(t_us, 0.05, 0.0, 0.0, 0.5, landing=True)
    # THEN that very update is the touchdown, long before ground contact is confirmed; it holds
    assert detector.touchdown and detector.phase == LandPhase.FLYING
    t_us, _ = run(detector, t_us + STEP_US, 0.5, vel_down_mps=0.0, thrust_fraction=0.1, landing=True)
    assert detector.touchdown
    # AND ends once the landing is confirmed
    run(detector, t_us, 2.0, vel_down_mps=0.0, thrust_fraction=0.1, landing=True)
    assert detector.landed and not detector.touchdown


def test_starting_a_descent_or_stopping_one_that_is_no_landing_is_no_touchdown() -> None:
    # GIVEN a hover low down WHEN a landing descent begins (the speed rises from zero) THEN no touchdown
    detector, t_us = flying_detector()
    t_us, _ = run(detector, t_us, 0.5, vel_down_mps=0.0, height_m=1.0, landing=True)
    for k in range(20):
        detector.update(t_us, 0.035 * k, 0.0, 1.0, 0.45, landing=True)
        t_us += STEP_US
        assert not detector.touchdown
    # GIVEN a descent that is not a landing WHEN it stops low down THEN no touchdown
    t_us, _ = run(detector, t_us, 0.5, vel_down_mps=0.7, height_m=1.0)
    run(detector, t_us, 0.5, vel_down_mps=0.0, height_m=1.0)
    assert not detector.touchdown
    # GIVEN a landing descent high up WHEN it stops THEN no touchdown (the ground is not there)
    t_us, _ = run(detector, t_us, 0.5, vel_down_mps=0.7, height_m=10.0, landing=True)
    run(detector, t_us, 0.1, vel_down_mps=0.0, height_m=10.0, landing=True)
    assert not detector.touchdown
